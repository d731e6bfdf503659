"""Simulated identification process vs the static-response approach (Fig. 7a) on a small physical plant.

The plant is the one of ``tests/studies/test_runner.py``: four 0.05 kg masses on an SPD spring network
``K ≈ 1e4 N/m`` with every mode kept, so its static flexibility is exactly ``K⁻¹`` (eq. (99), reference
eq. (109)).  The loop is the Table 2 (4 kHz) controller with its noise and 16-bit quantization, with the
static and dynamic feedforward off (pre-operational phase, §9); the attitude loop is not modelled by this
plant.
"""

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from activemirror.control.config import DynamicFeedforwardConfig, StaticFeedforwardConfig
from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.errors import IdentificationError
from activemirror.fem_import.reduction.modal import ModalModel
from activemirror.fem_import.reduction.signals import Signals
from activemirror.identification import (
    StaticPlant,
    add_averaging_errors,
    identify_ldl,
    noise_level,
    random_commands,
    steady_response,
)
from activemirror.identification.simulated import SettledAverages
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.runner import CommandHistory, run_closed_loop

N_ACT, STEP_S, SETTLE = 4, 0.5, 0.6  # Table 3 step length; the last 40 % of each step averaged
KP = 1000.0  # Table 2, 4 kHz column [N/m]


def _physical_plant(seed=0):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(N_ACT, N_ACT))
    k = 1e4 * (np.eye(N_ACT) + 0.2 * (a @ a.T) / N_ACT)
    w2, x = scipy.linalg.eigh(k, 0.05 * np.eye(N_ACT))
    n_los = 4
    b = np.hstack([x.T, np.zeros((N_ACT, 3))])
    c = np.vstack([x, np.zeros((3 + 6 * n_los, N_ACT))])
    model = ModalModel(omega=np.sqrt(w2), zeta=np.full(N_ACT, 0.005), B=b, C_q=c,
                       D=np.zeros((c.shape[0], b.shape[1])),
                       inputs=Signals(("actuator_force", "attitude_torque"), (N_ACT, 3)),
                       outputs=Signals(("actuator_displacement", "attitude", "los_points"), (N_ACT, 3, 6 * n_los)),
                       mode_numbers=np.arange(1, N_ACT + 1), rigid=np.zeros(N_ACT, bool), cutoff_hz=1e4,
                       residualized=True)
    return model, k


def _run(model, p_req, seed, keep=False):
    preset = table2(4000)
    cfg = dataclasses.replace(preset.config,
                              static_feedforward=StaticFeedforwardConfig("off", command_period_s=STEP_S),
                              dynamic_feedforward=DynamicFeedforwardConfig("constant", (0.0,), (0.0,)))
    mirror = MirrorController(cfg, preset.dt_s, np.random.default_rng(seed), groups=np.zeros(N_ACT, int))
    rec = SettledAverages(N_ACT, preset.dt_s, STEP_S, SETTLE, keep_samples=keep)
    history = CommandHistory(STEP_S, p_req, np.zeros((p_req.shape[0], 3)), "identification")
    run_closed_loop(ModalEngine(model), mirror, history, recorder=rec, progress=False)
    return rec


def test_simulated_and_static_estimates_agree():
    """20 steps of ±100 µm: the diagonals of both estimates within 5 √2 predicted standard deviations.

    Prediction (Gauss–Markov, eq. (102) errors): a position error δ of the averages acts as a force error
    ``K̄ δ``, so row ``i`` has an effective force noise ``σ_i² = σ_F̄² + Σ_j K̄_ij² σ_p̄²`` and
    ``std(K̂_ii) = σ_i sqrt([(P_cᵀ P_c)⁻¹]_ii)``.  The two estimates are independent, so their difference has
    √2 times that standard deviation; 5 of them bound four diagonals with a wide margin.  Both are also
    within 5 predicted standard deviations of the true K̄ (Fig. 7a compares the two with each other).
    """
    model, k = _physical_plant()
    p_req = random_commands(np.random.default_rng(2), 20, N_ACT, 1e-4)
    rec = _run(model, p_req, seed=1)
    sim = rec.steady_data()
    assert rec.complete and rec.n_steps == 20 and rec.n_avg == 800
    est_sim = identify_ldl(sim.p_bar_m, sim.f_bar_n)

    clean = steady_response(StaticPlant(np.full(N_ACT, KP), np.linalg.inv(k), np.zeros(N_ACT)), p_req)
    noisy = add_averaging_errors(clean, noise_level(1), rec.n_avg, np.random.default_rng(3))
    est_static = identify_ldl(noisy.p_bar_m, noisy.f_bar_n)

    sp, sf = noise_level(1).std_of_mean(rec.n_avg)
    pc = clean.p_bar_m - clean.p_bar_m.mean(axis=0)
    std_diag = np.sqrt((sf**2 + (k**2).sum(axis=1) * sp**2) * np.diag(np.linalg.inv(pc.T @ pc)))
    d_sim, d_static = np.diag(est_sim.stiffness_n_per_m), np.diag(est_static.stiffness_n_per_m)
    assert np.all(np.abs(d_sim - d_static) < 5 * np.sqrt(2) * std_diag)
    assert np.all(np.abs(d_sim - np.diag(k)) < 5 * std_diag)
    assert np.all(np.abs(d_static - np.diag(k)) < 5 * std_diag)
    assert np.all(std_diag / np.diag(k) < 2e-4)  # i.e. agreement to better than 0.15 % (Fig. 7a scale)
    # the steady positions of the run are the static solution plus the averaged sensor noise
    assert np.std(sim.p_bar_m - clean.p_bar_m) < 2 * sp


def test_noise_of_a_reference_run():
    """§9 reference run at constant command: σ_p of the measured positions is the sensor's.

    Expected ``sqrt(30² nm² + lsb²/12)`` = 30.3 nm (Table 2 sensor, 16 bits over ±0.5 mm); 2 steps × 800
    samples × 4 actuators give a standard error of 0.8 %, and the real jitter of the masses adds about
    1 nm in quadrature, so the bound is 5 %.  σ_F is far above Table 3's 1e-5 N: the PD² derivative of the
    sensor noise (K_Da = 12 N·s/m on 30 nm at 4 kHz) dominates it — recorded, not asserted against the table.
    """
    model, _ = _physical_plant()
    p_req = np.tile(random_commands(np.random.default_rng(4), 1, N_ACT, 1e-4), (2, 1))
    noise = _run(model, p_req, seed=5, keep=True).noise()
    assert noise.sigma_p_m == pytest.approx(np.hypot(30e-9, 1e-3 / 2**16 / np.sqrt(12)), rel=0.05)
    assert noise.sigma_f_n > 1e-5 and noise.lsb_p_m == 0.0


def test_recorder_protocol_errors():
    rec = SettledAverages(2, 1 / 4000, 0.5, 0.6)
    with pytest.raises(IdentificationError, match="keep_samples"):
        rec.noise()
    rec.begin_step(0, 0.0, np.zeros(2))
    with pytest.raises(IdentificationError, match="nothing averaged"):
        rec.end_step()


def test_sample_block_equals_per_sample_calls():
    """A fused runner's blocks (any split of a step) give the same averages and kept samples as ``sample``."""
    from types import SimpleNamespace

    rng = np.random.default_rng(8)
    per_step, n_act = 40, 3
    p, f = rng.normal(size=(per_step, n_act)), rng.normal(size=(per_step, n_act))

    class Block(SimpleNamespace):
        def __len__(self):
            return self.measured_m.shape[0]

    one = SettledAverages(n_act, 1 / 80, 0.5, 0.6, keep_samples=True)
    blocks = SettledAverages(n_act, 1 / 80, 0.5, 0.6, keep_samples=True)
    for rec in (one, blocks):
        rec.begin_step(0, 0.0, np.zeros(n_act))
    for i in range(per_step):
        one.sample(0.0, SimpleNamespace(measured_m=p[i], force_n=f[i]), None, None)
    for lo, hi in ((0, 7), (7, 20), (20, 21), (21, 40)):  # the settled part starts at sample 24
        blocks.sample_block(Block(measured_m=p[lo:hi], force_n=f[lo:hi]))
    for rec in (one, blocks):
        rec.end_step()
    a, b = one.steady_data(), blocks.steady_data()
    np.testing.assert_allclose(b.p_bar_m, a.p_bar_m, rtol=1e-14)
    np.testing.assert_allclose(b.f_bar_n, a.f_bar_n, rtol=1e-14)
    np.testing.assert_allclose(a.p_bar_m[0], p[24:].mean(axis=0), rtol=1e-14)
    assert one.noise() == blocks.noise()
    assert not blocks.rows_kept(5).any() and blocks.rows_kept(5).shape == (5,)
    # window drift: second half (samples 32-39) minus first half (24-31) of the averaging window
    drift = p[32:].mean(axis=0) - p[24:32].mean(axis=0)
    for rec in (one, blocks):
        np.testing.assert_allclose(rec.window_drift()[0], drift, rtol=1e-12, atol=1e-15)
    split = SettledAverages(n_act, 1 / 80, 0.5, 0.6)  # blocks that end inside each half of the window
    split.begin_step(0, 0.0, np.zeros(n_act))
    for lo, hi in ((0, 26), (26, 33), (33, 40)):
        split.sample_block(Block(measured_m=p[lo:hi], force_n=f[lo:hi]))
    split.end_step()
    np.testing.assert_allclose(split.window_drift()[0], drift, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(split.steady_data().p_bar_m, a.p_bar_m, rtol=1e-14)
