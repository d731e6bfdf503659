"""PD² on a one-mass spring plant: simulated and assembled closed-loop poles against the analytical ones."""

import math

import numpy as np
import pytest
import scipy.optimize

from activemirror.control import (
    MirrorController,
    ModalPlant,
    closed_loop_eigenvalues,
    lowest_stable_control_frequency,
    stability_margin,
)
from activemirror.control.config import (
    ActuatorConfig,
    DelayConfig,
    DynamicFeedforwardConfig,
    MirrorConfig,
    PD2Gains,
    SensorConfig,
    StaticFeedforwardConfig,
)

M, K = 0.12, 50.0  # kg (a petal's lumped mass), N/m
KP, KDA, KD2A = 1000.0, 12.0, 0.0008  # Table 2, 4000 Hz column
WV = 2 * math.pi * 500.0


def _config(kp=KP, kda=KDA, kd2a=KD2A):
    """Linear PD² only: ideal sensor and actuator, no delay, no noise, no feedforward."""
    return MirrorConfig(
        sensor=SensorConfig(None, 0.0, None),
        actuator=ActuatorConfig(None, 0.0, None, saturation_n=None),
        pd2=PD2Gains(kp, kda, kd2a, WV / (2 * math.pi)),
        static_feedforward=StaticFeedforwardConfig("off"),
        dynamic_feedforward=DynamicFeedforwardConfig("constant", (0.0,), (0.0,)),
        delay=DelayConfig(0.0, False),
    )


def analytical_characteristic_polynomial(h, kp=KP, kda=KDA, kd2a=KD2A):
    """Closed-loop characteristic polynomial of the sampled one-mass loop (descending powers of z).

    Plant: ZOH equivalent of 1/(m s² + k), G(z) = (1 - cos θ)(z + 1) / (k (z² - 2 z cos θ + 1)), θ = ω₀ h
    (G(z) = (1 - z⁻¹) Z{G(s)/s}, textbook ZOH-equivalent table).  Filters: FOH equivalents
    H(z) = (z - 1)²/(z h) Z{H(s)/s²}: ω s/(s + ω) → ((1 - a)/h)(z - 1)/(z - a), (ω s/(s + ω))² →
    ω² a (z - 1)²/(z - a)², a = e^{-ω h}.  Loop F = C(z) S, char. poly D_G D_C - N_G N_C.
    """
    th = math.sqrt(K / M) * h
    c, a = math.cos(th), math.exp(-WV * h)
    g = (1 - a) / h
    ng, dg = np.array([1 - c, 1 - c]) / K, np.array([1.0, -2 * c, 1.0])
    za, z1 = np.array([1.0, -a]), np.array([1.0, -1.0])
    dc = np.polymul(za, za)
    nc = -kp * dc - kda * g * np.polymul(z1, za) - kd2a * WV * WV * a * np.polymul(z1, z1)
    return np.polysub(np.polymul(dg, dc), np.polymul(ng, nc))


def _simulate(h, n):
    """MirrorController.step on the exact one-mass plant, from an initial velocity; returns S and F."""
    w0 = math.sqrt(K / M)
    phi = np.array([[math.cos(w0 * h), math.sin(w0 * h) / w0], [-w0 * math.sin(w0 * h), math.cos(w0 * h)]])
    gam = np.array([(1 - math.cos(w0 * h)) / K, math.sin(w0 * h) / (M * w0)])  # ZOH force response
    c = MirrorController(_config(), h, np.random.default_rng(0), np.zeros(1, int))
    x = np.array([0.0, 1e-4])
    s_hist, f_hist = [], []
    for k in range(n):
        out = c.step(k * h, x[:1].copy())
        s_hist.append(x[0])
        f_hist.append(out.force_n[0])
        x = phi @ x + gam * out.force_n[0]
    return np.array(s_hist), np.array(f_hist)


def _recurrence_poles(signals, order):
    """Roots of the order-n linear recurrence satisfied by all the given sequences (least squares)."""
    rows, rhs = [], []
    for y in signals:
        y = y / np.abs(y).max()
        for k in range(len(y) - order):
            rows.append(y[k: k + order])
            rhs.append(-y[k + order])
    coef = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
    return np.roots(np.concatenate([[1.0], coef[::-1]]))


def _match(a, b):
    """Max distance between two pole sets after optimal pairing."""
    cost = np.abs(a[:, None] - b[None, :])
    r, c = scipy.optimize.linear_sum_assignment(cost)
    return cost[r, c].max()


@pytest.mark.parametrize("f_hz", [4000.0, 1600.0])
def test_simulated_poles_equal_analytical(f_hz):
    h = 1.0 / f_hz
    expected = np.roots(analytical_characteristic_polynomial(h))
    s, f = _simulate(h, 16)  # short: the derivative-filter poles (~0.46) die out fast
    got = _recurrence_poles([s, f], 4)
    assert _match(got, expected) < 1e-6


@pytest.mark.parametrize("f_hz", [4000.0, 1600.0, 400.0])
def test_assembled_closed_loop_eigenvalues_equal_analytical(f_hz):
    h = 1.0 / f_hz
    plant = ModalPlant(np.array([math.sqrt(K / M)]), np.array([0.0]), np.array([[1 / math.sqrt(M)]]))
    z = closed_loop_eigenvalues(plant, _config(), h)
    # the analytical poles, plus one structural 0: the held previous force acts for τ = 0 here
    expected = np.concatenate([np.roots(analytical_characteristic_polynomial(h)), [0.0]])
    assert z.size == expected.size
    assert _match(z, expected) < 1e-9
    assert stability_margin(z) == pytest.approx(1 - np.abs(expected).max(), abs=1e-9)


def test_lowest_stable_control_frequency_matches_analytical_boundary():
    plant = ModalPlant(np.array([math.sqrt(K / M)]), np.array([0.0]), np.array([[1 / math.sqrt(M)]]))

    def margin(f):  # from the analytical polynomial only
        return 1 - np.abs(np.roots(analytical_characteristic_polynomial(1.0 / f))).max()

    f_ref = scipy.optimize.brentq(margin, 100.0, 200.0, xtol=1e-6)  # bracket: margin(100) < 0 < margin(200)
    f = lowest_stable_control_frequency(plant, _config(), 50.0, 4000.0, tol_hz=0.01)
    assert abs(f - f_ref) <= 0.011
    assert margin(f) > 0 > margin(f - 0.02)
