"""Commands: uniform random ones and the optimized commands of eq. (104)–(107) with the rigid shift.

Reference model: three mirrors of five actuators whose elastic stiffness has the piston ``r_g`` in its null
space plus 1 N/m bearings, so ``K̄ r_g = k_b r_g`` exactly and, with a uniform ``K_P = k_p I``, a shift ``c`` of
group ``g`` changes the steady forces of that group by exactly ``c k_b k_p / (k_p + k_b)`` and no other
(from ``ΔF = K_P (K_P + K̄)⁻¹ K̄ Δp_req``, derived in the module Notes; here evaluated in closed form).
"""

import numpy as np
import pytest

from activemirror.errors import ConfigError
from activemirror.identification import (
    StaticPlant,
    identify_ldl,
    optimized_commands,
    random_commands,
    steady_response,
)

KP, KB, STROKE = 1000.0, 1.0, 5e-4  # N/m (Table 2), N/m (bearings), m (Table 3)


def _plant(k, f0=None):
    n = k.shape[0]
    return StaticPlant(np.full(n, KP), np.linalg.inv(k), np.zeros(n) if f0 is None else f0)


def test_random_commands_are_seeded_and_in_range():
    a = random_commands(np.random.default_rng(1), 500, 4, 2e-5)
    b = random_commands(np.random.default_rng(1), 500, 4, 2e-5)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a).max() <= 2e-5 and np.abs(a).max() > 1.9e-5
    with pytest.raises(ConfigError):
        random_commands(np.random.default_rng(1), 0, 4, 2e-5)


def test_rigid_shift_changes_the_forces_by_the_bearing_term(piston_model):
    """A 0.3 mm shift of mirror 1: ΔF = c k_b k_p/(k_p + k_b) on its actuators, 0 elsewhere (module docstring)."""
    k, groups = piston_model
    plant = _plant(k)
    p_req = random_commands(np.random.default_rng(2), 1, 15, 1e-5)
    c = 3e-4
    base = steady_response(plant, p_req)
    moved = steady_response(plant, p_req + c * (groups == 1))
    expected = np.where(groups == 1, c * KB * KP / (KP + KB), 0.0)
    # round-off of the LU solve: u κ(I + G K_P) k_p |p_req|, κ ≈ 1 + k_p/k_b along the piston
    kappa = np.linalg.cond(np.eye(15) + plant.flexibility_m_per_n * KP)
    atol = 10 * np.finfo(float).eps * kappa * KP * c
    np.testing.assert_allclose((moved.f_bar_n - base.f_bar_n)[0], expected, rtol=0, atol=atol)
    # and the mirror moved rigidly by c minus K_P⁻¹ ΔF
    np.testing.assert_allclose((moved.p_bar_m - base.p_bar_m)[0], (groups == 1) * c - expected / KP, atol=1e-15)


@pytest.mark.parametrize("shift", ["random", "center"])
def test_optimized_commands_keep_forces_and_positions_in_range(piston_model, shift):
    """|F| ≤ 0.2 N (Table 3 range) with targets up to 0.18 N; commands and steady positions within ±0.5 mm.

    The forces differ from the (equilibrated) targets only by the bearing term of the shift, so they exceed
    0.18 N by at most k_b × 0.5 mm ≈ 5e-4 N.  Force-to-noise: the RMS force is at least half the lowest
    target magnitude 0.1 N (the zero-resultant projection lowers some magnitudes).
    """
    k, groups = piston_model
    f0 = np.random.default_rng(3).uniform(-2e-2, 0.0, 15)  # a weight-like offset with a resultant
    oc = optimized_commands(np.random.default_rng(4), _plant(k, f0), 400, 0.1, 0.18, groups, STROKE, shift)
    s = oc.steady
    assert np.abs(s.f_bar_n).max() <= 0.18 + KB * STROKE
    assert np.abs(s.f_bar_n).max() <= 0.2
    assert np.abs(s.p_req_m).max() <= STROKE and np.abs(s.p_bar_m).max() <= STROKE
    assert np.sqrt(np.mean(s.f_bar_n**2)) >= 0.05
    member = groups[:, None] == np.arange(3)
    np.testing.assert_allclose(s.f_bar_n - oc.target_force_n, (oc.shift_m @ member.T) * KB * KP / (KP + KB),
                               rtol=0, atol=1e-9 * 0.18)
    if shift == "random":  # the random shift uses the stroke: pistons excited over most of it
        assert np.abs(s.p_req_m).max() > 0.9 * STROKE


def test_targets_with_a_resultant_cannot_be_kept(piston_model):
    """Without the projection a target resultant would push a piston by metres; the shift removes it, so the
    forces then differ from the targets by about the group mean (equal on every actuator of the group)."""
    k, groups = piston_model
    oc = optimized_commands(np.random.default_rng(5), _plant(k), 50, 0.1, 0.18, groups, STROKE,
                            equilibrate=False)
    dev = oc.steady.f_bar_n - oc.target_force_n
    member = groups[:, None] == np.arange(3)
    group_mean = (oc.target_force_n @ member) / member.sum(axis=0)
    # ΔF ≈ -mean + k_b c-order terms: within 2 k_b × stroke of minus the group mean of the targets
    np.testing.assert_allclose(dev, -(group_mean @ member.T), rtol=0, atol=2 * KB * STROKE)
    assert np.abs(group_mean).max() > 0.01  # the test is not vacuous


def test_noise_free_identification_from_optimized_commands(piston_model):
    """The shifted commands are exact equilibria: K̄ (incl. the 1 N/m pistons) back to 1e-9 relative."""
    k, groups = piston_model
    f0 = np.random.default_rng(6).uniform(-2e-2, 0.0, 15)
    oc = optimized_commands(np.random.default_rng(7), _plant(k, f0), 100, 0.1, 0.18, groups, STROKE)
    est = identify_ldl(oc.steady.p_bar_m, oc.steady.f_bar_n)
    assert np.linalg.norm(est.stiffness_n_per_m - k) / np.linalg.norm(k) < 1e-9
    # the piston stiffness itself, k_b = 1 N/m, 4 orders below the diagonal: an absolute error of
    # 1e-9 ‖K̄‖_F ≈ 3e-5 N/m allows 1e-5 relative on it
    r = (groups == 0).astype(float)
    assert r @ est.stiffness_n_per_m @ r / r.sum() == pytest.approx(KB, rel=1e-5)


def test_commands_too_wide_for_the_stroke_are_scaled_down(piston_model):
    """Stroke ±0.1 mm: 0.18 N / K_P alone spans 0.36 mm; each command's forces shrink about their group means
    until the group spans at most 0.97 × 0.2 mm, and then every position is within the stroke."""
    k, groups = piston_model
    stroke = 1e-4
    oc = optimized_commands(np.random.default_rng(9), _plant(k), 50, 0.1, 0.18, groups, stroke)
    s = oc.steady
    assert np.abs(s.p_req_m).max() <= stroke and np.abs(s.p_bar_m).max() <= stroke
    assert np.abs(oc.target_force_n).max() < 0.97 * 0.18  # scaled: the 0.18 N targets did not fit
    for g in range(3):
        sel = groups == g
        both = np.c_[s.p_req_m[:, sel], s.p_bar_m[:, sel]]
        assert np.all(both.max(axis=1) - both.min(axis=1) <= 0.97 * 2 * stroke * (1 + 1e-6))


def test_impossible_stroke_is_a_clear_error(piston_model):
    k, groups = piston_model
    with pytest.raises(ConfigError, match="no rigid shift of group"):
        optimized_commands(np.random.default_rng(8), _plant(k), 10, 0.1, 0.18, groups, 1e-5, fit="raise")
    with pytest.raises(ConfigError, match="fit"):
        optimized_commands(np.random.default_rng(8), _plant(k), 10, 0.1, 0.18, groups, STROKE, fit="clip")
    with pytest.raises(ConfigError, match="shift"):
        optimized_commands(np.random.default_rng(8), _plant(k), 10, 0.1, 0.18, groups, STROKE, "sideways")
    with pytest.raises(ConfigError, match="force range"):
        optimized_commands(np.random.default_rng(8), _plant(k), 10, 0.2, 0.1, groups, STROKE)
