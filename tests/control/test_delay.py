"""Delay compensation eq. (63): exact for quadratic force histories; the actuator two-piece update."""

import math

import numpy as np
import pytest
import scipy.integrate

from activemirror.control.actuator import lag_matrix
from activemirror.control.delay import ExtrapolationCoefficients, ParabolicExtrapolator

DT = 1.0 / 4000.0


@pytest.mark.parametrize("s", [0.0, 0.25, 0.5, 0.9])
def test_parabolic_extrapolation_exact_for_quadratic_history(s):
    # a quadratic history q(t) sampled at t_k: the parabola through three samples is q itself, so the
    # extrapolated force equals q at the application instant t_k + s dt
    c = ExtrapolationCoefficients.from_delay(s)
    rng = np.random.default_rng(0)
    a0, a1, a2 = rng.standard_normal((3, 4))
    q = lambda t: a0 + a1 * t / DT + a2 * (t / DT) ** 2  # noqa: E731
    ex = ParabolicExtrapolator(c, 4)
    for k in range(10):
        out = ex.step(q(k * DT))
        if k >= 2:  # once three real samples are in the history
            np.testing.assert_allclose(out, q((k + s) * DT), rtol=1e-12, atol=1e-12)


def test_coefficients_pass_constants_and_half_sample_values():
    for s in np.linspace(0, 0.99, 7):
        c = ExtrapolationCoefficients.from_delay(s)
        assert math.isclose(c.epsilon + c.zeta + c.eta + c.delta, 1.0)  # constants unchanged
        # Lagrange weights of nodes 0, -1, -2 evaluated at s (independent formula: numpy polyfit/polyval)
        for node, w in ((0, c.epsilon), (-1, c.zeta), (-2, c.eta)):
            y = np.array([1.0 if x == node else 0.0 for x in (-2, -1, 0)])
            assert math.isclose(np.polyval(np.polyfit([-2, -1, 0], y, 2), s), w, abs_tol=1e-12)
    assert ExtrapolationCoefficients.from_delay(0.5) == ExtrapolationCoefficients(0.0, 15 / 8, -5 / 4, 3 / 8)


def test_recursive_delta_term():
    # eq. (63) with δ != 0: F^app_k = δ F^app_{k-1} + F^C_k (ε = 1) is a first-order recursion
    c = ExtrapolationCoefficients(delta=0.5, epsilon=1.0, zeta=0.0, eta=0.0)
    ex = ParabolicExtrapolator(c, 1)
    ex.step(np.array([0.0]))
    outs = [ex.step(np.array([1.0]))[0] for _ in range(5)]
    np.testing.assert_allclose(outs, [1.0, 1.5, 1.75, 1.875, 1.9375])  # geometric series Σ 0.5^j


@pytest.mark.parametrize("s", [0.0, 0.5, 0.8])
def test_actuator_piece_means_are_exact_integrals(s):
    # reference: quadrature of the continuous first-order actuator y' = ω (u(t) - y), u = u_prev then u_new
    w = 2 * math.pi * 500.0
    lag = lag_matrix(500.0, DT, s)
    u_prev, y0, u = 0.3, -0.1, 0.05
    tau = s * DT

    def y(t):
        if t <= tau:
            return u_prev + (y0 - u_prev) * math.exp(-w * t)
        y_tau = u_prev + (y0 - u_prev) * math.exp(-w * tau)
        return u + (y_tau - u) * math.exp(-w * (t - tau))

    held, new, y_next = lag @ np.array([u_prev, y0, u])
    if s > 0:
        assert math.isclose(held, scipy.integrate.quad(y, 0, tau)[0] / tau, rel_tol=1e-10)
    assert math.isclose(new, scipy.integrate.quad(y, tau, DT)[0] / (DT - tau), rel_tol=1e-10)
    assert math.isclose(y_next, y(DT), rel_tol=1e-12)
    # ideal actuator: the pieces are the previous and the new commands
    np.testing.assert_array_equal(lag_matrix(None, DT, s) @ np.array([u_prev, y0, u]), [u_prev, u, u])
