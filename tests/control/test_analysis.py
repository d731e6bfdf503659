"""Closed-loop analysis functions: known spectra, error paths, protocol conformance."""

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.optimize

from activemirror.control import (
    AttitudeController,
    Controller,
    HeldController,
    MirrorController,
    ModalPlant,
    closed_loop,
    closed_loop_eigenvalues,
    lowest_stable_control_frequency,
    stability_margin,
    table1,
    table2,
)
from activemirror.control.config import PD2Gains
from activemirror.errors import ConfigError, UnstableLoopError

DT = 1.0 / 4000.0


def _random_plant(seed, n_a=4, n_m=6, rigid=True):
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * np.sort(rng.uniform(5.0, 800.0, n_m))
    if rigid:
        w[0] = 0.0  # a free rotation kept in the modal base (§3)
    return ModalPlant(w, rng.uniform(0.0, 0.05, n_m), rng.standard_normal((n_a, n_m)))


def test_zero_gains_give_the_open_loop_spectrum():
    # with no feedback the loop is open: plant poles exp(s_i dt), s_i = -ξω ± iω sqrt(1 - ξ²) (rigid mode: a
    # double pole at 1), the actuator filter pole exp(-ω_a dt) once per actuator, and zeros for the memory
    plant = _random_plant(0)
    cfg = table2(4000).config
    cfg = replace(cfg, pd2=PD2Gains(0.0, 0.0, 0.0, 500.0))
    z = closed_loop_eigenvalues(plant, cfg, DT)
    w, xi = plant.omega_rad_s, plant.damping_ratio
    s = np.concatenate([-xi * w + 1j * w * np.sqrt(1 - xi**2), -xi * w - 1j * w * np.sqrt(1 - xi**2)])
    expected = np.concatenate([np.exp(s * DT), np.full(plant.n_actuators, math.exp(-2 * np.pi * 500.0 * DT))])
    nonzero = z[np.abs(z) > 1e-12]
    assert nonzero.size == expected.size
    # pair up (the rigid double pole at 1 is defective: its computed pair sits ~sqrt(eps) apart)
    cost = np.abs(nonzero[:, None] - expected[None, :])
    r, c = scipy.optimize.linear_sum_assignment(cost)
    assert cost[r, c].max() < 1e-7
    assert stability_margin(z) == pytest.approx(0.0, abs=1e-7)  # the rigid mode is not controlled


def test_closed_loop_dimensions_and_pruning():
    plant = _random_plant(1, rigid=False)
    cl = closed_loop(plant, table2(4000).config, DT)
    # full chain: all seven controller states per actuator are read
    assert cl.controller_states == tuple(range(7))
    assert cl.a.shape == (2 * plant.n_modes + 7 * plant.n_actuators,) * 2


def test_frequency_search_errors_and_stable_range():
    plant = ModalPlant(np.array([2 * np.pi * 10.0]), np.array([0.01]), np.array([[1 / math.sqrt(0.12)]]))
    cfg = table2(4000).config
    with pytest.raises(ConfigError):
        lowest_stable_control_frequency(plant, cfg, 100.0, 50.0)
    # a loop that is stable everywhere on the grid returns the lower end
    assert lowest_stable_control_frequency(plant, cfg, 2000.0, 8000.0, n_grid=3) == 2000.0
    # a 100x larger damping gain (1200 N·s/m on 0.12 kg): K_Da dt/m >> 2, unstable at these sampling rates
    bad = replace(cfg, pd2=PD2Gains(1000.0, 1200.0, 0.0, 500.0))
    with pytest.raises(UnstableLoopError):
        lowest_stable_control_frequency(plant, bad, 100.0, 400.0, n_grid=3)


def test_modal_plant_validation():
    with pytest.raises(ConfigError):
        ModalPlant(np.array([1.0, 2.0]), np.array([0.0, 0.0]), np.ones((3, 3)))
    with pytest.raises(ConfigError):
        ModalPlant(np.array([1.0]), np.array([0.0]), np.ones((2, 1)), np.ones((3, 3)))


def test_controllers_satisfy_the_protocol():
    p = table2(4000)
    m = MirrorController(p.config, p.dt_s, np.random.default_rng(0), np.zeros(3, int), stiffness_n_per_m=np.eye(3))
    a = AttitudeController(table1().config, table1().dt_s, np.random.default_rng(0))
    for c in (m, a, HeldController(a, p.dt_s)):
        assert isinstance(c, Controller)


@pytest.mark.parametrize(("f_hz", "xi", "x", "rate_hz"), [(20.0, 0.01, 1.0, 1000.0), (120.0, 0.005, 2.5, 4000.0),
                                                           (3.0, 0.05, 0.4, 400.0)])
def test_ultimate_gain_equals_the_closed_form_of_a_sampled_single_mode(f_hz, xi, x, rate_hz, sampled_single_mode,
                                                                      ideal_p_config):
    """Ziegler–Nichols ultimate point of q̈ + 2ξωq̇ + ω²q = x F, S = x q, F_k = -K S_k held over a sample h,
    against the closed form of the sampled loop (conftest ``sampled_single_mode``: the complex pair reaches
    |z| = 1 where det = 1)."""
    from activemirror.control.analysis import ultimate_gain

    mode = sampled_single_mode(f_hz, xi, x, rate_hz)
    h, k_closed = mode.h, mode.k_crit
    u = ultimate_gain(ModalPlant(np.array([mode.omega]), np.array([xi]), np.array([[x]])), ideal_p_config(), h,
                      kp_max_n_per_m=1e8, rel_tol=1e-7)
    assert u.kp_n_per_m == pytest.approx(k_closed, rel=1e-6)
    # the critical pair: trace = Φ11 + Φ22 - K x² Γ1 = 2 cos θ on the unit circle, T_u = 2π h / θ
    theta = math.acos(mode.trace_det(k_closed)[0] / 2.0)
    assert abs(u.pole) == pytest.approx(1.0, abs=1e-5)
    assert u.period_s == pytest.approx(2 * np.pi * h / theta, rel=1e-4)


def test_ultimate_gain_errors(ideal_p_config):
    from activemirror.control.analysis import ultimate_gain

    rigid = ModalPlant(np.array([0.0]), np.array([0.0]), np.array([[0.0]]))  # uncontrolled: |z| = 1 at any gain
    with pytest.raises(UnstableLoopError, match="not stable at K_P"):
        ultimate_gain(rigid, ideal_p_config(), DT)
    stiff = ModalPlant(np.array([2 * np.pi * 20.0]), np.array([0.3]), np.array([[1.0]]))
    with pytest.raises(UnstableLoopError, match="still stable"):
        ultimate_gain(stiff, ideal_p_config(), DT, kp_max_n_per_m=1.0)


def test_lowest_stable_frequency_with_a_frequency_dependent_controller():
    """``config`` as a function of the trial frequency: a constant function gives the fixed-config answer, and the
    mirror_preset schedule (gains ∝ f_c below 1600 Hz) is checked against the eigenvalues on both sides."""
    from activemirror.control.presets import mirror_preset

    plant = _random_plant(3, n_a=3, n_m=5, rigid=False)
    cfg = table2(1600).config
    fixed = lowest_stable_control_frequency(plant, cfg, 100.0, 4000.0, tol_hz=0.5)
    assert lowest_stable_control_frequency(plant, lambda f: cfg, 100.0, 4000.0, tol_hz=0.5) == fixed

    def sched(f):
        return mirror_preset(f).config

    # a 10 Hz mode of 0.12 kg seen by one actuator (about the reference central mirror's mass per actuator):
    # with the scheduled gains the loop loses stability at ~184 Hz (with fixed 1600 Hz gains below 100 Hz)
    light = ModalPlant(np.array([2 * np.pi * 10.0]), np.array([0.01]), np.array([[1 / math.sqrt(0.12)]]))
    f = lowest_stable_control_frequency(light, sched, 100.0, 4000.0, tol_hz=0.5)
    assert 100.0 < f < 4000.0
    assert stability_margin(closed_loop_eigenvalues(light, sched(f), 1.0 / f)) > 0
    assert stability_margin(closed_loop_eigenvalues(light, sched(f - 0.6), 1.0 / (f - 0.6))) <= 0
