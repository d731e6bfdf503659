"""The modal engine against continuous-time references (closed-form oscillator response, scipy lsim)."""

import numpy as np
import pytest
import scipy.signal

from activemirror.fem_import.reduction.modal import ModalModel
from activemirror.fem_import.reduction.signals import Signals
from activemirror.studies.engine.modal_engine import ModalEngine, dense_discrete_state_space, dense_from_modal


def random_modal_model(n_modes=12, n_act=5, n_los=4, seed=0, rigid=3):
    rng = np.random.default_rng(seed)
    omega = np.concatenate([np.zeros(rigid), np.sort(rng.uniform(2 * np.pi * 5, 2 * np.pi * 900, n_modes - rigid))])
    zeta = np.full(n_modes, 0.005)
    x = rng.normal(scale=0.3, size=(n_act, n_modes))
    x[:, :rigid] = 0.0  # actuator pairs do no work on the rigid rotations
    torque = np.zeros((n_modes, 3))
    torque[:rigid] = np.eye(rigid, 3) * 0.03  # rotations driven by the torques: θ̈ = J⁻¹ T with J ≈ 1100 kg m²
    b = np.hstack([x.T, torque])
    c = np.vstack([x, np.eye(3, n_modes) * 0.03, rng.normal(scale=1e-3, size=(6 * n_los, n_modes))])
    d = np.zeros((c.shape[0], b.shape[1]))
    resid = rng.normal(scale=1e-6, size=(n_act, n_act))
    d[:n_act, :n_act] = resid @ resid.T
    return ModalModel(omega=omega, zeta=zeta, B=b, C_q=c, D=d,
                      inputs=Signals(("actuator_force", "attitude_torque"), (n_act, 3)),
                      outputs=Signals(("actuator_displacement", "attitude", "los_points"), (n_act, 3, 6 * n_los)),
                      mode_numbers=np.arange(n_modes), rigid=omega == 0, cutoff_hz=1000.0, residualized=True)


def test_step_response_of_each_mode_equals_the_damped_oscillator_closed_form():
    model = random_modal_model(rigid=0)
    engine = ModalEngine(model)
    force = np.array([1.0, -0.5, 0.2, 0.0, 0.3])
    dt, n = 1 / 4000, 800
    for _ in range(n):
        engine.step(force, np.zeros(3), dt)
    t = n * dt
    f = model.B[:, :5] @ force
    w, z = model.omega, model.zeta
    wd = w * np.sqrt(1 - z**2)
    # q(t) = f/ω² [1 − e^{−ζωt}(cos ω_d t + ζω/ω_d sin ω_d t)]  (unit-mass oscillator under a step force)
    q_exact = f / w**2 * (1 - np.exp(-z * w * t) * (np.cos(wd * t) + z * w / wd * np.sin(wd * t)))
    np.testing.assert_allclose(engine.q, q_exact, rtol=1e-9, atol=1e-12 * np.abs(q_exact).max())


def test_piecewise_constant_input_matches_scipy_lsim_and_rigid_rotation_is_parabolic():
    model = random_modal_model()
    engine = ModalEngine(model)
    rng = np.random.default_rng(3)
    dt, n = 1 / 4000, 400
    u = rng.normal(size=(n, 8)) * np.r_[np.full(5, 0.05), np.full(3, 0.1)]
    y_engine = []
    for k in range(n):
        m = engine.advance(u[k, :5], u[k, 5:], dt)
        y_engine.append(np.r_[m.actuator_displacement, m.attitude])
    nm = model.omega.size
    a = np.block([[np.zeros((nm, nm)), np.eye(nm)], [-np.diag(model.omega**2), -np.diag(2 * model.zeta * model.omega)]])
    b = np.vstack([np.zeros((nm, 8)), model.B])
    c = np.hstack([model.C_q[:8], np.zeros((8, nm))])
    # lsim with ZOH-like input: sample u at the start of each interval, evaluate at the interval ends
    t = np.arange(n + 1) * dt
    u_held = np.vstack([u, u[-1]])
    _, y_ref, _ = scipy.signal.lsim((a, b, c, np.zeros((8, 8))), u_held, t, interp=False)
    y_ref = y_ref[1:] + np.hstack([u @ model.D[:8].T])
    y_engine = np.array(y_engine)
    scale = np.abs(y_ref).max(axis=0)
    np.testing.assert_allclose(y_engine / scale, y_ref / scale, rtol=0, atol=1e-9)


def test_split_interval_equals_one_interval():
    """Advancing δ·h then (1−δ)·h with the same input equals advancing h (semigroup property of exp)."""
    model = random_modal_model(seed=5)
    one, two = ModalEngine(model), ModalEngine(model)
    force, torque = np.linspace(-0.1, 0.1, 5), np.array([0.01, 0.0, -0.02])
    h = 1 / 4000
    for _ in range(50):
        one.step(force, torque, h)
        two.step(force, torque, 0.5 * h)
        two.step(force, torque, 0.5 * h)
    np.testing.assert_allclose(two.q, one.q, rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(two.v, one.v, rtol=1e-10, atol=1e-15)


def test_engine_equals_the_naive_dense_state_space_loop():
    model = random_modal_model(seed=7)
    engine = ModalEngine(model)
    a_d, b_d = dense_discrete_state_space(model, 1 / 4000)
    x = np.zeros(2 * model.omega.size)
    u = np.r_[np.full(5, 0.02), 0.01, 0.0, 0.0]
    for _ in range(200):
        engine.step(u[:5], u[5:], 1 / 4000)
        x = a_d @ x + b_d @ u
    nm = model.omega.size
    np.testing.assert_allclose(engine.q, x[:nm], rtol=1e-9, atol=1e-14)


def test_reset_returns_to_rest():
    model = random_modal_model()
    engine = ModalEngine(model)
    engine.advance(np.ones(5), np.ones(3), 1e-3)
    engine.reset()
    m = engine.advance(np.zeros(5), np.zeros(3), 1e-3)
    assert np.all(m.actuator_displacement == 0) and np.all(engine.q == 0) and np.all(engine.v == 0)
    assert m.los_points.shape == (4, 6)


@pytest.mark.parametrize("seed", [11])
def test_attitude_rotation_under_constant_torque_is_parabolic(seed):
    model = random_modal_model(seed=seed)
    engine = ModalEngine(model)
    torque = np.array([0.1, 0.0, 0.0])
    h, n = 1 / 4, 40
    for _ in range(n):
        m = engine.advance(np.zeros(5), torque, h)
    t = n * h
    # rigid rotation mode 0: q̈ = 0.03·T → q = 0.03·T·t²/2; attitude = 0.03·q
    assert m.attitude[0] == pytest.approx(0.03 * 0.03 * 0.1 * t**2 / 2, rel=1e-12)


def test_split_sample_with_two_inputs_equals_two_steps():
    """step_split(u1 for τ, u2 for dt − τ) = step(u1, τ) then step(u2, dt − τ) (Fig. 4a delay model)."""
    model = random_modal_model(seed=9)
    fused, plain = ModalEngine(model), ModalEngine(model)
    rng = np.random.default_rng(2)
    dt, tau = 1 / 4000, 0.5 / 4000
    for _ in range(30):
        u1, u2, tq = rng.normal(size=5) * 0.01, rng.normal(size=5) * 0.01, rng.normal(size=3) * 0.01
        fused.step_split(u1, u2, tq, tau, dt)
        plain.step(u1, tq, tau)
        plain.step(u2, tq, dt - tau)
    np.testing.assert_allclose(fused.q, plain.q, rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(fused.v, plain.v, rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(fused.measure().actuator_displacement, plain.measure().actuator_displacement,
                               rtol=1e-10, atol=1e-18)


def test_dense_matrices_from_the_mode_coefficients_equal_the_expm_of_the_whole_system():
    """The benchmark's naive dense loop at the full mode count is assembled from the 2×2 blocks: same A_d, B_d."""
    model = random_modal_model(seed=2)
    for h in (1 / 8000, 1 / 4000):
        a_ref, b_ref = dense_discrete_state_space(model, h)
        a, b = dense_from_modal(ModalEngine(model), h)
        np.testing.assert_allclose(a, a_ref, rtol=0, atol=1e-12 * np.abs(a_ref).max())
        np.testing.assert_allclose(b, b_ref, rtol=0, atol=1e-12 * np.abs(b_ref).max())
