"""Static feedforward (eq. (56)–(57)), sub-stepping convergence (eq. (68)–(83)) and dynamic feedforward."""

import numpy as np
import pytest

from activemirror.control import (
    MirrorController,
    reference_groups,
    substep_iteration_matrix,
    substep_spectral_radius,
)
from activemirror.control.config import (
    ActuatorConfig,
    DelayConfig,
    DynamicFeedforwardConfig,
    MirrorConfig,
    PD2Gains,
    SensorConfig,
    ShapingConfig,
    StaticFeedforwardConfig,
)
from activemirror.control.feedforward import DynamicFeedforward, lumped_masses

DT = 1.0 / 4000.0


def _random_spd(n, lo, hi, seed):
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return (q * rng.uniform(lo, hi, n)) @ q.T


def _ideal_config(kp=0.0, substeps=1, period=0.05, mode="incremental"):
    """Noise-, quantization- and delay-free controller with unshaped steps and no dynamic feedforward."""
    return MirrorConfig(
        sensor=SensorConfig(None, 0.0, None),
        actuator=ActuatorConfig(None, 0.0, None, saturation_n=None),
        pd2=PD2Gains(kp, 0.0, 0.0),
        command_shaping=ShapingConfig("step"),
        force_shaping=ShapingConfig("step"),
        static_feedforward=StaticFeedforwardConfig(mode, command_period_s=period, substeps=substeps),
        dynamic_feedforward=DynamicFeedforwardConfig("constant", (0.0,), (0.0,)),
        delay=DelayConfig(0.0, False),
    )


def _run_static_plant(controller, k, n_samples, t0=0.0, s0=None):
    """Quasi-static plant S_{k+1} = K̄⁻¹ F_k (no dynamics), returning the displacement history."""
    n = k.shape[0]
    s = np.zeros(n) if s0 is None else s0
    hist = []
    for i in range(n_samples):
        f = controller.step(t0 + i * DT, s).force_n
        s = np.linalg.solve(k, f)
        hist.append(s)
    return np.array(hist)


@pytest.mark.parametrize("mode", ["absolute", "incremental"])
def test_exact_stiffness_reaches_the_command_in_one_step(mode):
    n = 12
    k = _random_spd(n, 200.0, 2000.0, seed=1)
    c = MirrorController(_ideal_config(mode=mode), DT, np.random.default_rng(0), np.zeros(n, int),
                         stiffness_n_per_m=k)
    rng = np.random.default_rng(2)
    s0 = np.zeros(n)
    for step in range(3):  # three successive command steps
        p_req = rng.uniform(-1e-5, 1e-5, n)
        t0 = step * 200 * DT
        c.command(t0, p_req)
        hist = _run_static_plant(c, k, 200, t0, s0)
        # eq. (56)/(57) with K̄_I = K̄: the static response is K̄⁻¹ K̄ p_req after the first sample
        np.testing.assert_allclose(hist, np.broadcast_to(p_req, hist.shape), rtol=0, atol=1e-12 * 1e-5)
        s0 = hist[-1]


def test_substep_iterates_follow_eq81():
    n, substeps, per = 10, 6, 60
    k = _random_spd(n, 1000.0, 3000.0, seed=3)
    k_id = k @ (np.eye(n) + 0.3 * np.diag(np.random.default_rng(4).uniform(-1, 1, n)))
    k_id = 0.5 * (k_id + k_id.T)  # a rough (±30 %) symmetric estimate
    kp = 300.0  # inner iteration S ← K̄⁻¹(F2 + kp (p_req - S)) contracts by ≤ kp/λ_min(K̄) = 0.3 per sample
    cfg = _ideal_config(kp=kp, substeps=substeps, period=substeps * per * DT)
    c = MirrorController(cfg, DT, np.random.default_rng(0), np.zeros(n, int), stiffness_n_per_m=k_id)
    p_req = np.random.default_rng(5).uniform(-1e-5, 1e-5, n)
    c.command(0.0, p_req)
    hist = _run_static_plant(c, k, substeps * per)
    # settled position of each sub-step: the plant output at the end of the sub-step (the averaging window
    # holds converged samples only)
    p_bar = hist[per - 1:: per]
    # eq. (81): p̄_k = G ρ^k G⁻¹ (p̄_0 - p_req) + p_req with ρ, G the eigen-decomposition of
    # (K̄ + K_P)⁻¹ (K̄ - K̄_I), here computed independently of the library
    rho, g = np.linalg.eig(np.linalg.inv(k + kp * np.eye(n)) @ (k - k_id))
    p0 = np.zeros(n)
    for j in range(1, substeps + 1):
        pred = (g @ np.diag(rho**j) @ np.linalg.solve(g, p0 - p_req)).real + p_req
        np.testing.assert_allclose(p_bar[j - 1], pred, rtol=0, atol=1e-9 * np.abs(p_req).max())
    # the error decays at least as fast as the library's spectral radius predicts, and that radius is < 1
    sr = substep_spectral_radius(k, k_id, kp)
    assert sr == pytest.approx(np.abs(rho).max(), rel=1e-12) and sr < 1
    err = np.linalg.norm(p_bar - p_req, axis=1)
    cond = np.linalg.cond(g)
    assert np.all(err[1:] <= cond * sr ** np.arange(2, substeps + 1) * np.linalg.norm(p_req) * (1 + 1e-9))
    np.testing.assert_allclose(substep_iteration_matrix(k, k_id, kp), np.linalg.inv(k + kp * np.eye(n)) @ (k - k_id),
                               rtol=1e-10, atol=1e-14)


def test_substep_without_identified_stiffness_eq84():
    # eq. (84): K̄_I = 0 gives (I + K̄⁻¹ K_P)⁻¹, spectral radius λ_max/(λ_max + K_P) < 1 for K̄ SPD
    k = _random_spd(8, 100.0, 900.0, seed=6)
    lam = np.linalg.eigvalsh(k)
    assert substep_spectral_radius(k, np.zeros_like(k), 300.0) == pytest.approx(lam.max() / (lam.max() + 300.0))


def test_lumped_masses_of_the_reference_layout():
    g = reference_groups()
    m = lumped_masses(g, [7.2] + [3.0] * 6)
    np.testing.assert_allclose(m[g == 0], 7.2 / 36)
    np.testing.assert_allclose(m[g > 0], 3.0 / 25)


def test_dynamic_feedforward_forms():
    g = np.array([0, 0, 1, 2])
    rng = np.random.default_rng(7)
    v, a = rng.standard_normal(4), rng.standard_normal(4)
    k = _random_spd(4, 10.0, 100.0, seed=8)
    masses = lumped_masses(g, [2.0, 1.0, 0.5])
    # eq. (59): per-group constants (the last value repeats for the higher groups)
    f = DynamicFeedforward(DynamicFeedforwardConfig("constant", (12.0, 5.0), (0.2, 0.12)), g, 1.0, None, None)
    np.testing.assert_allclose(f.force(v, a), np.array([12, 12, 5, 5]) * v + np.array([.2, .2, .12, .12]) * a)
    # eq. (60): (K_Db^m M̄ii + K_Db^k K̄_I^ii) ṗ + K_D2b M̄ii p̈
    cfg = DynamicFeedforwardConfig("diagonal", kdb_mass_1_per_s=3.0, kdb_stiffness_s=0.01, kd2b_mass=0.9)
    f = DynamicFeedforward(cfg, g, 1.0, masses, k)
    np.testing.assert_allclose(f.force(v, a), (3.0 * masses + 0.01 * np.diag(k)) * v + 0.9 * masses * a)
    # eq. (61): K_Db^m M̄ii ṗ + K_Db^k K̄_I ṗ + K_D2b M̄ii p̈, with β = 0.5 (sign-preserving power)
    cfg = DynamicFeedforwardConfig("full", kdb_mass_1_per_s=3.0, kdb_stiffness_s=0.01, kd2b_mass=0.9)
    f = DynamicFeedforward(cfg, g, 0.5, masses, k)
    vb = np.sign(v) * np.sqrt(np.abs(v))
    np.testing.assert_allclose(f.force(v, a), 3.0 * masses * vb + 0.01 * k @ vb + 0.9 * masses * a)
