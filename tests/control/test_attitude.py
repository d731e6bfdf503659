"""Attitude PD law eq. (48) (Table 1), saturation, noise, and the multi-rate hold against the mirror loop."""

import math

import numpy as np
import pytest
import scipy.optimize

from activemirror.control import AttitudeController, HeldController, rate_ratio, table1
from activemirror.control.config import AttitudeConfig
from activemirror.errors import ConfigError

H = 0.25  # s, Table 1: 4 Hz
INERTIA = 2000.0  # kg m², an assumed satellite inertia about one principal axis


def _quiet():
    return AttitudeConfig(angle_noise_std_rad=0.0, torque_noise_std_nm=0.0, saturation_nm=None)


def test_table1_preset():
    p = table1()
    assert (p.control_hz, p.config.kp_nm_per_rad, p.config.kd_nm_s_per_rad, p.config.saturation_nm) == (
        4.0, 50.0, 700.0, 0.1)
    assert p.dt_s == 0.25


def test_pd_law_values():
    c = AttitudeController(_quiet(), H, np.random.default_rng(0))
    c.command(0.0, np.array([1e-3, -2e-3, 0.0]))
    t0 = c.step(0.0, np.zeros(3)).torque_nm
    np.testing.assert_allclose(t0, 50.0 * np.array([1e-3, -2e-3, 0.0]))  # no rate at the first sample
    theta = np.array([1e-4, 0.0, -1e-4])
    t1 = c.step(H, theta).torque_nm
    np.testing.assert_allclose(t1, 50.0 * (np.array([1e-3, -2e-3, 0.0]) - theta) - 700.0 * theta / H)


def test_saturation_limit():
    c = AttitudeController(AttitudeConfig(angle_noise_std_rad=0.0, torque_noise_std_nm=1e-4), H,
                           np.random.default_rng(0))
    c.command(0.0, np.array([1.0, -1.0, 1e-5]))
    for k in range(20):
        r = c.step(k * H, np.zeros(3))
        assert np.abs(r.torque_nm).max() <= 0.1
    np.testing.assert_array_equal(r.saturated, [True, True, False])


def _rigid_axis_closed_loop(n):
    """Exact ZOH rigid-body rotation I θ̈ = T under the attitude controller, from an initial angle."""
    c = AttitudeController(_quiet(), H, np.random.default_rng(0), n_axes=1)
    theta, omega = 1e-3, 0.0
    out = []
    for k in range(n):
        tq = c.step(k * H, np.array([theta])).torque_nm[0]
        out.append(theta)
        theta, omega = theta + omega * H + tq * H * H / (2 * INERTIA), omega + tq * H / INERTIA
    return np.array(out)


def test_closed_loop_poles_on_a_rigid_axis():
    # analytical: plant ZOH of 1/(I s²) is H²(z + 1)/(2 I (z - 1)²); controller T = -K_P θ - K_D (1 - z⁻¹)/H θ;
    # characteristic polynomial 2 I z (z - 1)² + H² (z + 1)(K_P z + K_D (z - 1)/H)
    kp, kd = 50.0, 700.0
    poly = np.polyadd(2 * INERTIA * np.polymul([1, 0], [1, -2, 1]),
                      H * H * np.polymul([1, 1], [kp + kd / H, -kd / H]))
    expected = np.roots(poly)
    y = _rigid_axis_closed_loop(12)
    rows = np.array([y[k: k + 3] for k in range(len(y) - 3)])
    coef = np.linalg.lstsq(rows, -y[3:], rcond=None)[0]
    got = np.roots(np.concatenate([[1.0], coef[::-1]]))
    cost = np.abs(got[:, None] - expected[None, :])
    r, cidx = scipy.optimize.linear_sum_assignment(cost)
    assert cost[r, cidx].max() < 1e-7
    assert np.abs(expected).max() < 1  # Table 1 gains are stable on this axis at 4 Hz


def test_noise_statistics_of_measured_angles():
    sigma = 1e-6
    c = AttitudeController(AttitudeConfig(angle_noise_std_rad=sigma), H, np.random.default_rng(1))
    e = np.array([c.step(k * H, np.zeros(3)).measured_rad for k in range(3000)]).ravel()
    assert abs(e.mean()) < 3 * sigma / math.sqrt(e.size)
    assert abs(e.var(ddof=1) - sigma**2) < 3 * sigma**2 * math.sqrt(2 / (e.size - 1))


def test_multirate_hold_and_reset():
    fast = 1 / 4000
    assert rate_ratio(fast, H) == 1000
    with pytest.raises(ConfigError):
        rate_ratio(fast, 0.2501)
    inner = AttitudeController(AttitudeConfig(), H, np.random.default_rng(2))
    held = HeldController(inner, fast)
    outs = [held.step(k * fast, np.full(3, 1e-5)) for k in range(2500)]
    distinct = [outs[0]]
    for o in outs[1:]:
        if o is not distinct[-1]:
            distinct.append(o)
    assert len(distinct) == 3  # inner steps at fast samples 0, 1000, 2000
    assert all(outs[k] is outs[1000 * (k // 1000)] for k in range(2500))
    held.reset()
    again = [held.step(k * fast, np.full(3, 1e-5)) for k in range(1001)]
    np.testing.assert_array_equal(again[1000].torque_nm, outs[1000].torque_nm)  # noise replayed exactly
