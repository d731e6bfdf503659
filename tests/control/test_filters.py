"""Discretized filters against scipy's exact discretizations and continuous-time simulations."""

import math

import numpy as np
import pytest
import scipy.signal

from activemirror.control.filters import (
    VectorFilter,
    derivative_cascade,
    discretize,
    foh_derivative_tf,
    lowpass,
)

DT = 1.0 / 4000.0
W = 2 * math.pi * 500.0


def _piecewise_linear_input(n, seed=0):
    """A random walk starting at 0, so that a filter at rest (zero state) and lsim's x0 = 0 agree."""
    rng = np.random.default_rng(seed)
    return np.concatenate([[0.0], np.cumsum(rng.standard_normal(n - 1))]) * 1e-6


@pytest.mark.parametrize("method", ["foh", "zoh"])
@pytest.mark.parametrize("system", [lowpass, derivative_cascade], ids=["lowpass", "derivative"])
def test_matrices_equal_scipy_cont2discrete(system, method):
    # reference: scipy.signal.cont2discrete (independent implementation of the same holds)
    a, b, c, d = (np.asarray(m, float) for m in system(W))
    ref = scipy.signal.cont2discrete((a, b[:, None], c, d[:, None]), DT, method=method)
    ss = discretize(a, b, c, d, DT, method)
    np.testing.assert_allclose(ss.a, ref[0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ss.b, ref[1][:, 0], rtol=1e-12, atol=1e-14 * np.abs(ref[1]).max())
    np.testing.assert_allclose(ss.c, ref[2], rtol=1e-12, atol=1e-14 * np.abs(ref[2]).max())
    np.testing.assert_allclose(ss.d, ref[3][:, 0], rtol=1e-12, atol=1e-14 * np.abs(ref[3]).max())


def test_sensor_lowpass_equals_lsim_for_piecewise_linear_input():
    # reference: scipy.signal.lsim interpolates the input linearly between samples, i.e. it integrates the
    # continuous filter of eq. (17) exactly for the same (FOH) input
    u = _piecewise_linear_input(400)
    t = np.arange(u.size) * DT
    _, y_ref, _ = scipy.signal.lsim((*lowpass(W),), u, t)
    f = VectorFilter(discretize(*lowpass(W), DT, "foh"), 1)
    y = np.array([f.step(np.array([uk]))[0, 0] for uk in u])
    np.testing.assert_allclose(y, y_ref, rtol=0, atol=1e-9 * np.abs(y_ref).max())


def test_derivative_cascade_equals_lsim_of_eq53_54():
    # reference: continuous cascade ω s/(s+ω) · ω s/(s+ω) simulated by lsim (transfer functions written
    # independently of derivative_cascade's state space)
    u = _piecewise_linear_input(400, seed=1)
    t = np.arange(u.size) * DT
    _, v_ref, _ = scipy.signal.lsim(([W, 0.0], [1.0, W]), u, t)
    _, a_ref, _ = scipy.signal.lsim(([W * W, 0.0, 0.0], [1.0, 2 * W, W * W]), u, t)
    f = VectorFilter(discretize(*derivative_cascade(W), DT, "foh"), 1)
    out = np.array([f.step(np.array([uk]))[:, 0] for uk in u])
    np.testing.assert_allclose(out[:, 0], v_ref, rtol=0, atol=1e-8 * np.abs(v_ref).max())
    np.testing.assert_allclose(out[:, 1], a_ref, rtol=0, atol=1e-8 * np.abs(a_ref).max())


def test_zoh_lowpass_equals_dlsim_of_cont2discrete():
    # reference: cont2discrete('zoh') of the state space ẋ = -ω x + ω u, y = x, simulated by dlsim
    u = _piecewise_linear_input(200, seed=2)
    sysd = scipy.signal.cont2discrete(tuple(np.array(m) for m in ([[-W]], [[W]], [[1.0]], [[0.0]])), DT, method="zoh")
    _, y_ref, _ = scipy.signal.dlsim(sysd, u)
    f = VectorFilter(discretize(*lowpass(W), DT, "zoh"), 1)
    y = np.array([f.step(np.array([uk]))[0, 0] for uk in u])
    np.testing.assert_allclose(y, y_ref[:, 0], rtol=0, atol=1e-12 * np.abs(y_ref).max())


def test_foh_derivative_closed_form_matches_scipy():
    # reference: cont2discrete('foh') of ω s/(s+ω), turned into a transfer function by ss2tf
    num, den = foh_derivative_tf(W, DT)
    ref = scipy.signal.cont2discrete(([W, 0.0], [1.0, W]), DT, method="foh")
    rnum, rden = np.ravel(ref[0]), np.ravel(ref[1])
    np.testing.assert_allclose(np.asarray(num) / den[0], rnum / rden[0], rtol=1e-10)
    np.testing.assert_allclose(np.asarray(den) / den[0], rden / rden[0], rtol=1e-12)


def test_vector_filter_channels_are_independent_and_priming_is_steady():
    u = np.vstack([_piecewise_linear_input(100, seed=s) for s in range(5)]).T  # (100, 5)
    f = VectorFilter(discretize(*derivative_cascade(W), DT, "foh"), 5)
    outs = np.array([f.step(row) for row in u])
    for j in range(5):  # each channel alone gives the same numbers (to the rounding of another BLAS path)
        g = VectorFilter(discretize(*derivative_cascade(W), DT, "foh"), 1)
        single = np.array([g.step(row[j: j + 1])[:, 0] for row in u])
        np.testing.assert_allclose(outs[:, :, j], single, rtol=1e-12, atol=1e-12 * np.abs(single).max())
    # primed with a constant input, a derivative filter reads exactly zero rate (steady state (I - A)^{-1} B)
    f.reset()
    c = np.linspace(-1e-4, 1e-4, 5)
    f.prime(c)
    for _ in range(3):  # zero to rounding: the outputs are differences of terms of size ω|c| and ω²|c|
        y = f.step(c)
        np.testing.assert_allclose(y[0], 0.0, atol=1e-13 * W * np.abs(c).max())
        np.testing.assert_allclose(y[1], 0.0, atol=1e-13 * W * W * np.abs(c).max())
    lp = VectorFilter(discretize(*lowpass(W), DT, "foh"), 5)
    lp.prime(c)
    np.testing.assert_allclose(lp.step(c)[0], c, rtol=1e-14)
