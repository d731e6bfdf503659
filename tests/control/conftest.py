"""Shared closed forms of the control tests."""

import math
from dataclasses import replace
from types import SimpleNamespace

import pytest

from activemirror.control import table2
from activemirror.control.config import ActuatorConfig, DelayConfig, SensorConfig


def _sampled_single_mode(f_hz: float, xi: float, x: float, rate_hz: float) -> SimpleNamespace:
    r"""q̈ + 2ξωq̇ + ω²q = x F, S = x q, F_k = -K S_k held over h = 1/rate (unit modal mass, zero-order hold).

    Φ11 = e^{-σh}(cos ω_d h + σ/ω_d sin ω_d h), Φ12 = e^{-σh} sin(ω_d h)/ω_d, Φ22 = e^{-σh}(cos ω_d h - σ/ω_d
    sin ω_d h), Γ1 = (1 - Φ11)/ω², Γ2 = Φ12; the closed loop Φ - K x² Γ e1ᵀ has trace Φ11 + Φ22 - K x² Γ1 and
    det e^{-2σh} - K x² (Φ22 Γ1 - Φ12 Γ2), both linear in K; its complex pair reaches |z| = 1 where det = 1, at
    ``k_crit``.  Returns ``h``, ``omega`` [rad/s], ``trace_det(K)`` and ``k_crit`` [N/m]."""
    w, h = 2 * math.pi * f_hz, 1.0 / rate_hz
    s, wd = xi * w, w * math.sqrt(1 - xi**2)
    e = math.exp(-s * h)
    p11 = e * (math.cos(wd * h) + s / wd * math.sin(wd * h))
    p12 = e * math.sin(wd * h) / wd
    p22 = e * (math.cos(wd * h) - s / wd * math.sin(wd * h))
    g1, g2 = (1 - p11) / w**2, p12

    def trace_det(k):
        return p11 + p22 - k * x * x * g1, e * e - k * x * x * (p22 * g1 - p12 * g2)

    return SimpleNamespace(h=h, omega=w, trace_det=trace_det, k_crit=(e * e - 1.0) / (x * x * (p22 * g1 - p12 * g2)))


@pytest.fixture
def sampled_single_mode():
    """The closed form of a sampled single mode under proportional feedback (:func:`_sampled_single_mode`)."""
    return _sampled_single_mode


def _ideal_p(kp=None):
    cfg = table2(4000).config
    cfg = replace(cfg, sensor=SensorConfig(filter_hz=None), actuator=ActuatorConfig(filter_hz=None),
                  delay=DelayConfig(0.0, extrapolation=False))
    if kp is None:
        return cfg
    return replace(cfg, pd2=replace(cfg.pd2, kp_n_per_m=kp, kda_n_s_per_m=0.0, kd2a_n_s2_per_m=0.0))


@pytest.fixture
def ideal_p_config():
    """Table 2 at 4 kHz without filters and delay; with ``kp`` [N/m] also pure proportional feedback."""
    return _ideal_p
