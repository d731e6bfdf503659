"""Shaping profiles (Fig. 5): end values, end derivatives, analytic derivatives against finite differences."""

import math

import numpy as np
import pytest
import scipy.signal

from activemirror.control.config import ShapingConfig
from activemirror.control.shaping import Shaper, profile

F = 4.0  # Hz, the study's shaping frequency
FINITE = ["polynomial", "one_minus_cos"]


@pytest.mark.parametrize("kind", FINITE)
def test_algebraic_profiles_start_and_end(kind):
    cfg = ShapingConfig(kind, F)
    phi0, d10, d20, done0 = profile(cfg, 0.0)
    phi1, d11, d21, done1 = profile(cfg, 1.0 / F)
    assert (phi0, d10) == (0.0, 0.0) and not done0
    assert phi1 == 1.0 and d11 == 0.0 and d21 == 0.0 and done1
    # just before the end the profile approaches 1 with zero slope
    phi, d1, _, _ = profile(cfg, 1.0 / F - 1e-9)
    assert abs(phi - 1.0) < 1e-12 and abs(d1) < 1e-6
    if kind == "polynomial":  # zero acceleration at both ends (the six end conditions)
        assert d20 == 0.0 and abs(profile(cfg, 1.0 / F - 1e-12)[2]) < 1e-6
    else:  # (1 - cos): acceleration (π f)²/2 at the start, -(π f)²/2 just before the end
        assert math.isclose(d20, 0.5 * (math.pi * F) ** 2)
        assert math.isclose(profile(cfg, 1.0 / F - 1e-12)[2], -0.5 * (math.pi * F) ** 2, rel_tol=1e-6)


@pytest.mark.parametrize("kind", FINITE + ["second_order"])
def test_analytic_derivatives_against_central_differences(kind):
    cfg = ShapingConfig(kind, F, damping_ratio=1.0)
    h = 1e-6
    for t in np.linspace(0.01, 0.24, 12):
        p_m, d1_m, _, _ = profile(cfg, t - h)
        p_0, d1, d2, _ = profile(cfg, t)
        p_p, d1_p, _, _ = profile(cfg, t + h)
        # central difference error O(h²) times the third derivative (≤ (2π f)³ scale) plus rounding eps/h
        assert abs((p_p - p_m) / (2 * h) - d1) < 1e-5 * (2 * math.pi * F)
        assert abs((d1_p - d1_m) / (2 * h) - d2) < 1e-5 * (2 * math.pi * F) ** 2


@pytest.mark.parametrize("zeta", [0.5, 1.0, 2.0])
def test_second_order_is_the_filter_step_response(zeta):
    # reference: scipy.signal.step of ω²/(s² + 2ζωs + ω²), and the impulse response for the first derivative
    w = 2 * math.pi * F
    cfg = ShapingConfig("second_order", F, damping_ratio=zeta)
    t = np.linspace(0, 1.0, 201)
    _, y = scipy.signal.step(([w * w], [1, 2 * zeta * w, w * w]), T=t)
    _, dy = scipy.signal.impulse(([w * w], [1, 2 * zeta * w, w * w]), T=t)
    ours = np.array([profile(cfg, tk)[:2] for tk in t])
    np.testing.assert_allclose(ours[:, 0], y, atol=1e-9)
    np.testing.assert_allclose(ours[:, 1], dy, atol=1e-9 * w)
    assert profile(cfg, 0.0)[2] == pytest.approx(w * w)  # the acceleration jumps to ω² at the start


def test_superposed_steps_keep_value_and_rate_continuous():
    cfg = ShapingConfig("polynomial", F)
    s = Shaper(cfg, np.zeros(2))
    s.restart(0.0, np.array([1.0, -1.0]))
    before = s.evaluate(0.1)
    s.restart(0.1, np.array([3.0, 0.0]))  # a new step while the first is still rising
    after = s.evaluate(0.1)
    np.testing.assert_allclose(after, before)  # position, velocity and acceleration unchanged at the switch
    end = s.evaluate(0.1 + 1.0 / F)
    np.testing.assert_allclose(end, [[3.0, 0.0], [0.0, 0.0], [0.0, 0.0]], atol=1e-12)  # t = 0.1 + 0.25 rounds
    # the same value as the sum of two separately shaped steps (linearity of the superposition)
    ref = np.array([1.0, -1.0]) * profile(cfg, 0.2)[0] + np.array([2.0, 1.0]) * profile(cfg, 0.1)[0]
    s2 = Shaper(cfg, np.zeros(2))
    s2.restart(0.0, np.array([1.0, -1.0]))
    s2.restart(0.1, np.array([3.0, 0.0]))
    np.testing.assert_allclose(s2.evaluate(0.2)[0], ref, rtol=1e-14)


def test_step_kind_and_reset():
    s = Shaper(ShapingConfig("step", F), np.array([0.5]))
    np.testing.assert_array_equal(s.evaluate(0.0), [[0.5], [0.0], [0.0]])
    s.restart(1.0, np.array([2.0]))
    np.testing.assert_array_equal(s.evaluate(1.0), [[2.0], [0.0], [0.0]])
    s.reset()
    np.testing.assert_array_equal(s.evaluate(2.0), [[0.5], [0.0], [0.0]])
