"""The gain-scale search of the Fig. 40 operating loop (control.analysis.stable_gain_scale) on a sampled single mode
whose stability boundary has a closed form, checked by a second method (Jury's test on the 2×2 closed loop)."""

import math

import numpy as np
import pytest

from activemirror.control import ModalPlant, table2
from activemirror.control.analysis import (
    gain_scale_grid,
    scale_pd2,
    spectral_radius,
    stable_gain_scale,
)
from activemirror.errors import ConfigError

F_HZ, XI, X, RATE_HZ = 120.0, 0.005, 2.5, 4000.0


def _single_mode(sampled_single_mode):
    """q̈ + 2ξωq̇ + ω²q = x F, S = x q, F_k = -K S_k held over h (ideal sensor and actuator, no delay), with the
    closed form of its sampled loop (conftest ``sampled_single_mode``: trace and det linear in K, |z| = 1 where
    det = 1, as in test_analysis's ultimate-gain test)."""
    mode = sampled_single_mode(F_HZ, XI, X, RATE_HZ)
    plant = ModalPlant(np.array([mode.omega]), np.array([XI]), np.array([[X]]))
    return plant, mode.h, mode.trace_det, mode.k_crit


def _jury_stable(trace, det):
    """Jury's test for z² - trace z + det: |det| < 1, 1 - trace + det > 0, 1 + trace + det > 0."""
    return abs(det) < 1.0 and 1.0 - trace + det > 0.0 and 1.0 + trace + det > 0.0


@pytest.mark.parametrize(("ratio", "expected"), [(2.1, 1.6), (2.6, 2.0), (3.2, 2.5), (1.3, 1.0)])
def test_search_picks_the_largest_scale_stable_with_the_margin(ratio, expected, sampled_single_mode, ideal_p_config):
    """Base gain K0 = K_crit / ratio; the grid 2.5, 2, 1.6, 1.28, 1 and a ×1.25 margin: the answer is the largest s
    with s K0 and 1.25 s K0 below K_crit (e.g. ratio 2.1: 1.6, since 2 × 1.25 = 2.5 > 2.1)."""
    plant, h, trace_det, k_crit = _single_mode(sampled_single_mode)
    k0 = k_crit / ratio
    base = ideal_p_config(k0)

    def radius(s):
        return spectral_radius(plant, scale_pd2(base, s), h)

    choice = stable_gain_scale(radius, gain_scale_grid(2.5, 1.25), 1.25)
    assert choice.scale == pytest.approx(expected) and choice.stable and choice.margin_met
    # second method: Jury's test on the closed-form 2×2 loop gives the same verdict at every scale computed
    for s, r, _ in choice.tried:
        assert (r < 1.0) == _jury_stable(*trace_det(s * k0))
    # the spectral radius and the pole frequency of the closed form (complex pair: |z|² = det, cos θ = tr / 2|z|)
    trace, det = trace_det(expected * k0)
    assert choice.spectral_radius == pytest.approx(math.sqrt(det), rel=1e-9)
    assert choice.pole_hz == pytest.approx(math.acos(trace / (2 * math.sqrt(det))) / (2 * math.pi * h), rel=1e-7)
    assert choice.margin_radius == pytest.approx(math.sqrt(trace_det(1.25 * expected * k0)[1]), rel=1e-9)


def test_scales_whose_margin_point_is_known_unstable_are_not_computed(sampled_single_mode, ideal_p_config):
    plant, h, _, k_crit = _single_mode(sampled_single_mode)
    base = ideal_p_config(k_crit / 2.1)
    calls = []

    def radius(s):
        calls.append(s)
        return spectral_radius(plant, scale_pd2(base, s), h)

    choice = stable_gain_scale(radius, gain_scale_grid(2.5, 1.25), 1.25)
    # 2.5 unstable, so 2.0 (whose margin point is 2.5) is skipped; 1.6 and its margin point 2.0 are computed
    assert calls == pytest.approx([2.5, 1.6, 2.0]) and [t[0] for t in choice.tried] == pytest.approx(calls)


def test_without_a_margin_or_without_a_stable_scale_the_smallest_is_returned_and_flagged(sampled_single_mode, ideal_p_config):
    plant, h, trace_det, k_crit = _single_mode(sampled_single_mode)
    # K_crit = 1.1 K0: s = 1 is stable, but not at 1.25 × : no margin
    base = ideal_p_config(k_crit / 1.1)
    choice = stable_gain_scale(lambda s: spectral_radius(plant, scale_pd2(base, s), h), (2.0, 1.0), 1.25)
    assert choice.scale == 1.0 and choice.stable and not choice.margin_met and choice.margin_radius > 1.0
    # K_crit = 0.9 K0: unstable even at s = 1 (its pole radius is the closed form's sqrt(det) > 1)
    base = ideal_p_config(k_crit / 0.9)
    choice = stable_gain_scale(lambda s: spectral_radius(plant, scale_pd2(base, s), h), (2.0, 1.0), 1.25)
    assert choice.scale == 1.0 and not choice.stable and not choice.margin_met and math.isnan(choice.margin_radius)
    assert choice.spectral_radius == pytest.approx(math.sqrt(trace_det(k_crit / 0.9)[1]), rel=1e-9)


def test_scale_pd2_scales_only_the_feedback_gains():
    cfg = table2(4000).config
    out = scale_pd2(cfg, 2.5)
    assert (out.pd2.kp_n_per_m, out.pd2.kda_n_s_per_m, out.pd2.kd2a_n_s2_per_m) == (2500.0, 30.0, 0.0008 * 2.5)
    assert out.dynamic_feedforward == cfg.dynamic_feedforward and out.sensor == cfg.sensor
    assert out.pd2.derivative_filter_hz == cfg.pd2.derivative_filter_hz


def test_bad_grid_and_margin_are_refused():
    with pytest.raises(ConfigError, match="top >= 1"):
        gain_scale_grid(0.5, 1.25)
    with pytest.raises(ConfigError, match="ratio"):
        gain_scale_grid(2.5, 1.0)
    with pytest.raises(ConfigError, match="margin = 0.9"):
        stable_gain_scale(lambda s: (0.5, 0.0), (1.0,), 0.9)
    with pytest.raises(ConfigError, match="positive"):
        stable_gain_scale(lambda s: (0.5, 0.0), (), 1.25)
