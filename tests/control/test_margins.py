"""Loop margins of the mirror loop against python-control, closed forms and the closed-loop eigenvalues.

* The cut loop ``P``, ``K`` closed again has the poles of ``analysis.closed_loop`` (plus poles at 0), and the
  modal form of ``P(z)`` equals the state-space one.
* Gain, phase and stability margins and their frequencies equal python-control's ``stability_margins`` (its
  polynomial method, on loops where it does not fall back to interpolated data) to 1e-9; the balanced disk
  margin equals ``disk_margins`` (SISO) on the same grid; the singular values of a MIMO loop equal
  ``singular_values_response``; the loop of one channel with the others closed equals python-control's
  ``feedback`` with the other channels fed back.
* Sampled P control of one mode (tests/control/conftest.py closed form): the gain margin is ``k_crit / K_P``.
* The Nyquist verdict equals ``max |z| < 1`` of the closed-loop eigenvalues on random small plants.
"""

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from activemirror.control.analysis import ModalPlant, closed_loop_eigenvalues, scale_pd2
from activemirror.control.config import DelayConfig, SensorConfig
from activemirror.control.loopsplit import (
    controller_response,
    loop_response,
    loop_split,
    plant_response,
    split_closed_loop,
)
from activemirror.control.margins import (
    frequency_grid,
    group_loop,
    least_damped_poles,
    loop_margins,
    noise_rms,
    nyquist_winding,
    open_loop_unstable_poles,
    siso_margins,
)
from activemirror.control.presets import table2

ct = pytest.importorskip("control", reason="python-control not installed (the dev extra)")


def _configs(ideal):
    full = table2(4000).config
    return {"ideal": ideal(), "delay": replace(ideal(), delay=DelayConfig(0.5, True)),
            "sensor": replace(ideal(), sensor=SensorConfig(filter_hz=500.0)), "table2": full}


def _pc_loop(split, dt):
    p, k = split.plant_ss(), split.controller_ss()
    return -(ct.ss(k.a, k.b, k.c, k.d, dt) * ct.ss(p.a, p.b, p.c, p.d, dt))


def _mimo_plant(seed=1, n_a=3, xi=0.02):
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * np.array([25.0, 60.0, 140.0, 330.0, 700.0])
    return ModalPlant(w, np.full(w.size, xi), rng.normal(size=(n_a, w.size)) * 2.0, 2e-5 * np.eye(n_a))


def test_split_closes_to_the_closed_loop_poles_and_its_modal_form_is_the_state_space():
    plant = _mimo_plant()
    cfg = table2(4000).config
    split = loop_split(plant, cfg, 1 / 4000)
    z_ref = closed_loop_eigenvalues(plant, cfg, 1 / 4000)
    z = np.linalg.eigvals(split_closed_loop(split))
    z_ref, z = z_ref[np.abs(z_ref) > 1e-9], z[np.abs(z) > 1e-9]
    assert z.size == z_ref.size
    assert max(np.min(np.abs(z - r)) for r in z_ref) < 1e-10
    w = np.geomspace(1.0, np.pi * 4000, 9)
    p = plant_response(split, w)
    assert np.allclose(p, split.plant_ss().response(w), rtol=1e-10, atol=1e-12 * np.abs(p).max())
    k = controller_response(split, w)
    assert np.allclose(k, np.diagonal(split.controller_ss().response(w), axis1=1, axis2=2), rtol=1e-10)


@pytest.mark.parametrize("f_hz, xi, x", [(40.0, 0.05, 3.0), (40.0, 0.2, 5.0), (150.0, 0.05, 6.0), (20.0, 0.01, 2.0)])
@pytest.mark.parametrize("name", ["ideal", "delay", "sensor", "table2"])
def test_siso_margins_equal_python_control(ideal_p_config, f_hz, xi, x, name):
    if (f_hz, name) == (20.0, "sensor"):
        pytest.skip("python-control falls back to interpolated data on this loop")
    dt = 1e-3
    cfg = _configs(ideal_p_config)[name]
    split = loop_split(ModalPlant(np.array([2 * np.pi * f_hz]), np.array([xi]), np.array([[x]])), cfg, dt)
    tf = ct.minreal(ct.ss2tf(_pc_loop(split, dt)), verbose=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a fallback to the 'frd' method would be a warning
        gm, pm, sm, wpc, wgc, wms = ct.stability_margins(tf, method="best")
    m = siso_margins(lambda w: loop_response(split, w)[:, 0, 0], np.concatenate([[0.0], frequency_grid(split)]))
    assert m.gain_margin == pytest.approx(gm, rel=1e-9)
    assert m.phase_crossover_rad_s == pytest.approx(wpc, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-9)
    assert m.gain_crossover_rad_s == pytest.approx(wgc, rel=1e-9)
    assert m.stability_margin == pytest.approx(sm, rel=1e-9)
    # python-control locates the minimum of |1 + L| by a generic optimiser; ours is no farther from -1 there
    assert abs(1 + tf(np.exp(1j * m.stability_margin_rad_s * dt))) <= abs(1 + tf(np.exp(1j * wms * dt))) + 1e-12
    grid = frequency_grid(split, 200)
    dm, _, _ = ct.disk_margins(tf, grid, skew=0.0, returnall=True)
    assert m.disk_margin <= dm.min() * (1 + 1e-12)
    assert m.disk_margin == pytest.approx(dm.min(), rel=1e-3)  # ours is refined between the grid points


def test_gain_margin_of_sampled_p_control_is_the_closed_form(sampled_single_mode, ideal_p_config):
    f_hz, xi, x, rate, kp = 20.0, 0.01, 1.0, 1000.0, 1500.0
    ref = sampled_single_mode(f_hz, xi, x, rate)
    split = loop_split(ModalPlant(np.array([ref.omega]), np.array([xi]), np.array([[x]])), ideal_p_config(kp), ref.h)
    m = siso_margins(lambda w: loop_response(split, w)[:, 0, 0], np.concatenate([[0.0], frequency_grid(split)]))
    assert m.gain_margin == pytest.approx(ref.k_crit / kp, rel=1e-10)


def test_mimo_singular_values_and_loop_at_a_time_equal_python_control():
    dt = 1 / 4000
    plant = _mimo_plant()
    split = loop_split(plant, table2(4000).config, dt)
    w = frequency_grid(split, 50, per_mode=3)
    sys = _pc_loop(split, dt)
    ours = np.linalg.svd(loop_response(split, w), compute_uv=False)
    theirs = np.asarray(ct.singular_values_response(sys, w).magnitude).reshape(plant.n_actuators, w.size)
    assert np.allclose(ours, theirs.T, rtol=1e-9, atol=0)
    # channel 1 with channels 0 and 2 closed: [(I + G E)^-1 G]_11, E = diag(1, 0, 1)
    closed = ct.feedback(sys, ct.ss([], [], [], np.diag([1.0, 0.0, 1.0]), dt))
    theirs_1 = closed.frequency_response(w).complex[1, 1]
    ours_1 = group_loop(loop_response(split, w), np.array([1]))[:, 0, 0]
    assert np.allclose(ours_1, theirs_1, rtol=1e-9, atol=0)


def test_common_margins_of_identical_decoupled_loops_are_the_single_loop_margins(ideal_p_config):
    dt = 1e-3
    cfg = _configs(ideal_p_config)["delay"]
    one = ModalPlant(np.array([2 * np.pi * 40.0]), np.array([0.05]), np.array([[3.0]]))
    three = ModalPlant(np.full(3, 2 * np.pi * 40.0), np.full(3, 0.05), 3.0 * np.eye(3))
    ref = siso_margins(lambda w: loop_response(loop_split(one, cfg, dt), w)[:, 0, 0],
                       np.concatenate([[0.0], frequency_grid(loop_split(one, cfg, dt))]))
    split = loop_split(three, cfg, dt)
    lm = loop_margins(split, [("pair", [0, 2])], omega_rad_s=np.concatenate([[0.0], frequency_grid(split, 2000)]))
    for g in (lm.whole, lm.groups[0]):
        assert g.common.gain_margin == pytest.approx(ref.gain_margin, rel=1e-9)
        assert g.common.phase_margin_deg == pytest.approx(ref.phase_margin_deg, rel=1e-9)
        assert g.loop_at_a_time_disk == pytest.approx(g.disk_margin, rel=1e-12)  # decoupled: the same bound
    assert lm.peak_s == pytest.approx(1.0 / ref.stability_margin, rel=1e-6)


@pytest.mark.parametrize("scale", [0.5, 2.0])
@pytest.mark.parametrize("seed", range(6))
def test_nyquist_verdict_equals_the_closed_loop_eigenvalues(seed, scale):
    # these plants put max |z| within 0.2 % of 1, on both sides, with the Table 2 gains x 0.5 and x 2
    plant = _mimo_plant(seed, n_a=2 + seed % 3, xi=0.005)
    cfg = scale_pd2(table2(4000).config, scale)
    dt = 1 / 4000
    split = loop_split(plant, cfg, dt)
    n = plant.n_actuators
    turns = nyquist_winding(lambda w: np.linalg.det(np.eye(n) + loop_response(split, w)),
                            np.concatenate([[0.0], frequency_grid(split, 400)]))
    outside, on = open_loop_unstable_poles(split)
    assert on == 0 and abs(turns - round(turns)) < 1e-6
    stable = np.abs(closed_loop_eigenvalues(plant, cfg, dt)).max() < 1.0
    assert (round(turns) == outside) == stable


def test_least_damped_poles_read_back_a_known_pole():
    dt = 1e-3
    s = -0.01 * 2 * np.pi * 50 + 1j * 2 * np.pi * 50 * math.sqrt(1 - 1e-4)
    z = np.array([np.exp(s * dt), np.exp(np.conj(s) * dt), 0.5, 0.0])
    poles = least_damped_poles(z, dt)
    assert len(poles) == 2
    assert poles[0].frequency_hz == pytest.approx(50.0, rel=1e-12)
    assert poles[0].damping_ratio == pytest.approx(0.01, rel=1e-10)
    assert poles[1].damping_ratio == pytest.approx(1.0)  # the real pole 0.5


def test_common_gain_margin_is_where_the_scaled_loop_loses_stability():
    """Scaling every PD² gain scales K(z) (the extrapolation is linear in the force history), so the common gain
    margin of the whole loop is the factor at which a closed-loop eigenvalue reaches the unit circle."""
    plant, cfg, dt = _mimo_plant(1, n_a=3, xi=0.005), table2(4000).config, 1 / 4000
    split = loop_split(plant, cfg, dt)
    lm = loop_margins(split, omega_rad_s=np.concatenate([[0.0], frequency_grid(split, 800)]))
    g = lm.whole.common.gain_margin
    assert g > 1.0 and lm.nyquist_stable
    below, above = (np.abs(closed_loop_eigenvalues(plant, scale_pd2(cfg, g * f), dt)).max() for f in (1 - 1e-6, 1 + 1e-6))
    assert below < 1.0 < above


def test_noise_rms_equals_the_discrete_lyapunov_solution():
    """Quantization as white noise: the RMS from the frequency-domain integral equals the covariance of the
    closed-loop state space (``scipy.linalg.solve_discrete_lyapunov``) driven by the same noises."""
    import scipy.linalg

    plant, cfg, dt = _mimo_plant(1, n_a=3, xi=0.02), table2(4000).config, 1 / 4000
    split = loop_split(plant, cfg, dt)
    sn, sa = 4.4e-9, 1.8e-6
    w = np.unique(np.concatenate([[0.0], frequency_grid(split, 4000, per_mode=41), [np.pi / dt]]))
    ours = noise_rms(split, w, sn, sa)
    p, k = split.plant_ss(), split.controller_ss()
    np_ = p.a.shape[0]
    a = split_closed_loop(split)
    # noise inputs: n enters the controller with S (u = K (S + n)); d adds to the plant input
    b_n = np.vstack([p.b @ k.d, k.b])
    b_d = np.vstack([p.b, np.zeros((k.a.shape[0], p.b.shape[1]))])
    q = sn**2 * b_n @ b_n.T + sa**2 * b_d @ b_d.T
    cov = scipy.linalg.solve_discrete_lyapunov(a, q)
    c = np.hstack([p.c, np.zeros((p.c.shape[0], k.a.shape[0]))])
    exact = np.sqrt(np.diag(c @ cov @ c.T))
    assert np_ > 0 and np.allclose(ours, exact, rtol=1e-5)
