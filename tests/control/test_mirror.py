"""The composed mirror controller: reset, linearity, decentralization, diagnostics, and the closed-loop model."""

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from activemirror.control import (
    MirrorController,
    ModalPlant,
    closed_loop,
    reference_groups,
    table2,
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
from activemirror.control.shaping import profile
from activemirror.errors import ConfigError

DT = 1.0 / 4000.0


def _linear_config(**over):
    """Every linear element of the chain on; noise, quantization and saturation off."""
    base = dict(
        sensor=SensorConfig(500.0, 0.0, None),
        actuator=ActuatorConfig(500.0, 0.0, None, saturation_n=None),
        pd2=PD2Gains(1000.0, 12.0, 0.0008, 500.0),
        command_shaping=ShapingConfig("polynomial", 40.0),
        force_shaping=ShapingConfig("one_minus_cos", 60.0),
        static_feedforward=StaticFeedforwardConfig("incremental", command_period_s=20 * DT, substeps=2),
        dynamic_feedforward=DynamicFeedforwardConfig("constant", (12.0, 5.0), (0.2, 0.12)),
        delay=DelayConfig(0.5, True),
    )
    base.update(over)
    return MirrorConfig(**base)


def _spd(n, seed):
    a = np.random.default_rng(seed).standard_normal((n, n))
    return a @ a.T + n * np.eye(n)


def _run(controller, measurements, commands):
    """Drive the controller with a measurement sequence and {sample: p_req} commands; stack all outputs."""
    out = []
    for k, s in enumerate(measurements):
        if k in commands:
            controller.command(k * DT, commands[k])
        r = controller.step(k * DT, s)
        out.append(np.concatenate([r.force_held_n, r.force_n, r.pd2_n, r.static_n, r.dynamic_n]))
    return np.array(out)


def test_reset_restores_the_initial_state_exactly():
    preset = table2(4000)  # full chain: noise, quantization, saturation, delay, filters
    g = reference_groups()
    n = g.size
    c = MirrorController(preset.config, preset.dt_s, np.random.default_rng(11), g, stiffness_n_per_m=_spd(n, 1))
    rng = np.random.default_rng(12)
    meas = rng.uniform(-1e-6, 1e-6, (300, n))
    cmds = {0: rng.uniform(-1e-6, 1e-6, n), 150: rng.uniform(-1e-6, 1e-6, n)}
    first = _run(c, meas, cmds)
    c.reset()
    second = _run(c, meas, cmds)
    np.testing.assert_array_equal(first, second)
    # a second controller from an identically seeded parent generator gives the same run too
    c2 = MirrorController(preset.config, preset.dt_s, np.random.default_rng(11), g, stiffness_n_per_m=_spd(n, 1))
    np.testing.assert_array_equal(_run(c2, meas, cmds), first)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(a=st.floats(-3, 3), b=st.floats(-3, 3), seed=st.integers(0, 2**16), gamma=st.sampled_from([0.0, 0.7]))
def test_linear_pd2_controller_is_linear(a, b, seed, gamma):
    n, steps = 5, 50
    rng = np.random.default_rng(seed)
    k = _spd(n, seed)
    cfg = _linear_config(pd2=PD2Gains(1000.0, 12.0, 0.0008, 500.0, gamma=gamma))
    groups = np.array([0, 0, 1, 1, 2])

    def response(meas, cmds):
        c = MirrorController(cfg, DT, np.random.default_rng(0), groups, stiffness_n_per_m=k)
        return _run(c, meas, cmds)

    m1, m2 = rng.standard_normal((2, steps, n)) * 1e-6
    c1 = {0: rng.standard_normal(n) * 1e-6, 25: rng.standard_normal(n) * 1e-6}
    c2 = {0: rng.standard_normal(n) * 1e-6, 25: rng.standard_normal(n) * 1e-6}
    combo = response(a * m1 + b * m2, {j: a * c1[j] + b * c2[j] for j in c1})
    ref = a * response(m1, c1) + b * response(m2, c2)
    scale = np.abs(response(m1, c1)).max() + np.abs(response(m2, c2)).max()
    np.testing.assert_allclose(combo, ref, rtol=0, atol=1e-12 * scale * (abs(a) + abs(b) + 1))


def test_feedback_is_decentralized():
    # with the static feedforward off, actuator j's force depends on actuator j's measurement only
    n = 6
    cfg = _linear_config(static_feedforward=StaticFeedforwardConfig("off"))
    meas = np.random.default_rng(3).standard_normal((30, n)) * 1e-6
    base = _run(MirrorController(cfg, DT, np.random.default_rng(0), np.zeros(n, int)), meas, {})
    bumped = meas.copy()
    bumped[:, 2] += 1e-6
    other = _run(MirrorController(cfg, DT, np.random.default_rng(0), np.zeros(n, int)), bumped, {})
    changed = np.abs(other - base).reshape(30, 5, n).max(axis=(0, 1)) > 0
    np.testing.assert_array_equal(changed, [False, False, True, False, False, False])


def test_dynamic_feedforward_uses_the_analytic_shaped_derivatives_per_group():
    groups = np.array([0, 1, 1])
    cfg = _linear_config(static_feedforward=StaticFeedforwardConfig("off"))
    c = MirrorController(cfg, DT, np.random.default_rng(0), groups)
    p = np.array([1e-6, -2e-6, 3e-6])
    c.command(0.0, p)
    for k in range(30):
        t = k * DT
        r = c.step(t, np.zeros(3))
        phi, d1, d2, _ = profile(cfg.command_shaping, t)
        np.testing.assert_allclose(r.requested_m, p * phi, rtol=1e-13, atol=1e-25)
        # eq. (59): central K_Db = 12, K_D2b = 0.2; petals 5, 0.12 (Table 2)
        expected = np.array([12.0, 5.0, 5.0]) * p * d1 + np.array([0.2, 0.12, 0.12]) * p * d2
        np.testing.assert_allclose(r.dynamic_n, expected, rtol=1e-12, atol=1e-20)


VARIANTS = {
    "table2-like": dict(),
    "gamma-scaled, ideal sensor and actuator, no extrapolation, 30 % delay": dict(
        pd2=PD2Gains(800.0, 9.0, 0.0, 300.0, gamma=0.7),
        sensor=SensorConfig(None, 0.0, None),
        actuator=ActuatorConfig(None, 0.0, None, saturation_n=None),
        delay=DelayConfig(0.3, False)),
    "parabolic extrapolation with 80 % delay": dict(delay=DelayConfig(0.8, True)),
}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_closed_loop_matrix_reproduces_a_simulation_of_the_controller(variant):
    """The analysis' closed loop against MirrorController.step on an exactly integrated modal plant.

    The plant is integrated with one matrix exponential of the full modal system per force piece (not the
    per-mode discretization of the analysis); S_k = X q_k + D F_new,k-1 (residual flexibility eq. (26)).
    """
    rng = np.random.default_rng(1)
    n_a, n_m = 3, 4
    w = 2 * np.pi * np.array([15.0, 80.0, 300.0, 900.0])
    xi = np.full(n_m, 0.005)
    x_shapes = rng.standard_normal((n_a, n_m)) * 0.5
    d = 1e-4 * np.eye(n_a) + 2e-5
    plant = ModalPlant(w, xi, x_shapes, d)
    cfg = _linear_config(static_feedforward=StaticFeedforwardConfig("off"), **VARIANTS[variant])
    stiff = np.linalg.inv(x_shapes @ np.diag(w**-2) @ x_shapes.T + d)  # K̄ of eq. (22) + residual, for γ
    cl = closed_loop(plant, cfg, DT, stiffness_n_per_m=stiff)
    tau = cfg.delay.fraction * DT
    a = np.zeros((2 * n_m, 2 * n_m))
    b = np.zeros((2 * n_m, n_a))
    for i in range(n_m):
        a[2 * i, 2 * i + 1] = 1.0
        a[2 * i + 1, 2 * i] = -w[i] ** 2
        a[2 * i + 1, 2 * i + 1] = -2 * xi[i] * w[i]
        b[2 * i + 1] = x_shapes[:, i]
    big = np.zeros((2 * n_m + n_a,) * 2)
    big[: 2 * n_m, : 2 * n_m], big[: 2 * n_m, 2 * n_m:] = a, b
    e1, e2 = scipy.linalg.expm(big * tau), scipy.linalg.expm(big * (DT - tau))  # the two force pieces
    phi1, gam1 = e1[: 2 * n_m, : 2 * n_m], e1[: 2 * n_m, 2 * n_m:]
    phi2, gam2 = e2[: 2 * n_m, : 2 * n_m], e2[: 2 * n_m, 2 * n_m:]
    state = np.zeros(2 * n_m)
    state[1::2] = rng.standard_normal(n_m) * 1e-4  # initial modal velocities, S_0 = 0
    c = MirrorController(cfg, DT, np.random.default_rng(0), np.zeros(n_a, int), stiffness_n_per_m=stiff)
    z = np.zeros(cl.a.shape[0])
    z[: 2 * n_m] = state
    f_last = np.zeros(n_a)
    worst = 0.0
    for k in range(400):
        s = x_shapes @ state[0::2] + d @ f_last
        np.testing.assert_allclose(cl.c_s @ z, s, rtol=0, atol=1e-10 * max(np.abs(s).max(), 1e-12))
        worst = max(worst, np.abs(s).max())
        r = c.step(k * DT, s)
        state = phi2 @ (phi1 @ state + gam1 @ r.force_held_n) + gam2 @ r.force_n
        f_last = r.force_n
        z = cl.a @ z
    assert worst > 1e-7  # the comparison saw a real response


def test_mean_force_and_delay_fields():
    cfg = _linear_config(static_feedforward=StaticFeedforwardConfig("off"))
    c = MirrorController(cfg, DT, np.random.default_rng(0), np.zeros(2, int))
    c.step(0.0, np.zeros(2))
    r = c.step(DT, np.array([1e-6, -1e-6]))
    assert r.delay_s == pytest.approx(0.5 * DT) and r.delay_fraction == 0.5
    np.testing.assert_allclose(r.mean_force_n, 0.5 * r.force_held_n + 0.5 * r.force_n)


def test_bad_inputs_are_rejected():
    cfg = _linear_config()
    with pytest.raises(ConfigError, match="stiffness"):
        MirrorController(cfg, DT, np.random.default_rng(0), np.zeros(3, int))
    c = MirrorController(cfg, DT, np.random.default_rng(0), np.zeros(3, int), stiffness_n_per_m=np.eye(3))
    with pytest.raises(ValueError, match="shape"):
        c.step(0.0, np.zeros(4))
    with pytest.raises(ValueError, match="shape"):
        c.command(0.0, np.zeros(2))
    with pytest.raises(ConfigError, match="dt"):
        MirrorController(cfg, -1.0, np.random.default_rng(0), np.zeros(3, int), stiffness_n_per_m=np.eye(3))
    with pytest.raises(ConfigError, match="shorter than one sample"):
        MirrorController(_linear_config(static_feedforward=StaticFeedforwardConfig(command_period_s=1e-5)), DT,
                         np.random.default_rng(0), np.zeros(3, int), stiffness_n_per_m=np.eye(3))


def test_coulomb_friction_opposes_the_velocity():
    cfg = _linear_config(static_feedforward=StaticFeedforwardConfig("off"),
                         actuator=ActuatorConfig(None, 0.0, None, saturation_n=None, coulomb_friction_n=0.01))
    ref_cfg = _linear_config(static_feedforward=StaticFeedforwardConfig("off"),
                             actuator=ActuatorConfig(None, 0.0, None, saturation_n=None))
    s = np.array([[0.0, 0.0], [1e-6, -1e-6], [1e-6, 0.0]])
    with_f = MirrorController(cfg, DT, np.random.default_rng(0), np.zeros(2, int))
    without = MirrorController(ref_cfg, DT, np.random.default_rng(0), np.zeros(2, int))
    diffs = [with_f.step(k * DT, s[k]).force_n - without.step(k * DT, s[k]).force_n for k in range(3)]
    # velocities (S_k - S_{k-1})/dt: (0, 0), (+, -), (0, +) -> friction -F_c sign(v)
    np.testing.assert_allclose(diffs, [[0.0, 0.0], [-0.01, 0.01], [0.0, -0.01]], atol=1e-15)


def test_first_step_has_no_startup_transient():
    # a controller started on a plant at rest at S0 with p_req = S0 applies zero feedback (steady priming)
    cfg = _linear_config(static_feedforward=StaticFeedforwardConfig("off"))
    s0 = np.array([1e-5, -2e-5])
    c = MirrorController(cfg, DT, np.random.default_rng(0), np.zeros(2, int), initial_request_m=s0)
    for k in range(5):
        r = c.step(k * DT, s0)
        np.testing.assert_allclose(r.force_n, 0.0, atol=1e-12 * 1000 * 2e-5)
    assert math.isclose(r.measured_m[0], s0[0], rel_tol=1e-13)


def test_nonlinear_exponents_use_sign_preserving_powers():
    # eq. (49) with α = 0.5: at the first sample the filtered derivatives are zero (priming), so
    # F1 = K_P sign(e) |e|^α exactly
    cfg = _linear_config(static_feedforward=StaticFeedforwardConfig("off"),
                         command_shaping=ShapingConfig("step"),
                         pd2=PD2Gains(1000.0, 12.0, 0.0, 500.0, alpha=0.5, beta=0.7))
    c = MirrorController(cfg, DT, np.random.default_rng(0), np.zeros(2, int))
    c.command(0.0, np.array([4e-6, -9e-6]))
    r = c.step(0.0, np.zeros(2))
    np.testing.assert_allclose(r.pd2_n, 1000.0 * np.array([2e-3, -3e-3]), rtol=1e-12)
