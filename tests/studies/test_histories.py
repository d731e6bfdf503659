"""The §11 command histories have the shapes and bounds the study describes."""

import numpy as np
import pytest

from activemirror.errors import ConfigError
from activemirror.studies.engine import histories

GROUPS = np.repeat([0, 1, 2], 4)
XYZ = np.c_[np.tile([0.0, 0.1, 0.0, 0.1], 3) + np.repeat([0, 1, 2], 4), np.tile([0.0, 0.0, 0.1, 0.1], 3), np.zeros(12)]


def test_random_shapes_stay_within_the_amplitude_and_are_seeded():
    a = histories.random_shapes(np.random.default_rng(4), 12, 2e-6, 50)
    b = histories.random_shapes(np.random.default_rng(4), 12, 2e-6, 50)
    np.testing.assert_array_equal(a.positions_m, b.positions_m)
    assert np.abs(a.positions_m).max() <= 2e-6 and a.positions_m.std() > 0.5e-6  # uniform: σ = A/√3
    assert a.duration_s == pytest.approx(25.0)


def test_rigid_motions_are_one_piston_per_mirror():
    h = histories.rigid_motions(np.random.default_rng(0), GROUPS, XYZ, 5e-4, 6)
    for g in range(3):
        block = h.positions_m[:, GROUPS == g]
        assert np.all(block == block[:, :1])
    assert np.abs(h.positions_m).max() <= 5e-4


def test_tip_tilt_is_planar_over_each_mirror_and_within_range():
    h = histories.rigid_motions(np.random.default_rng(1), GROUPS, XYZ, 1e-4, 5, tip_tilt=True)
    for g in range(3):
        sel = GROUPS == g
        design = np.c_[np.ones(sel.sum()), XYZ[sel, :2]]
        coef, res, *_ = np.linalg.lstsq(design, h.positions_m[:, sel].T, rcond=None)
        np.testing.assert_allclose(design @ coef, h.positions_m[:, sel].T, atol=1e-15)
    assert np.abs(h.positions_m).max() <= 1e-4


def test_chess_square_alternates_on_one_mirror_only():
    h = histories.chess_square(GROUPS, XYZ, 1, 2.5e-6, cell_m=0.1)
    row = h.positions_m[0]
    assert np.all(row[GROUPS != 1] == 0)
    # on a 2×2 block of cells the diagonal neighbours agree and the side neighbours alternate
    np.testing.assert_allclose(row[GROUPS == 1], 2.5e-6 * np.array([1, -1, -1, 1]))
    np.testing.assert_allclose(h.positions_m[1], -row)


def test_mode_shapes_are_scaled_to_the_amplitude_and_bad_input_is_named():
    shapes = np.random.default_rng(2).normal(size=(3, 12))
    h = histories.mode_shapes(shapes, 5e-5)
    np.testing.assert_allclose(np.abs(h.positions_m).max(axis=1), 5e-5)
    with pytest.raises(ConfigError, match="amplitude = 0.001 m must be in"):
        histories.single_step(12, 1e-3)
    with pytest.raises(ConfigError, match="group 7 has no actuators"):
        histories.chess_square(GROUPS, XYZ, 7, 1e-6, cell_m=0.1)


def test_with_attitude_broadcasts_the_angles():
    h = histories.with_attitude(histories.single_step(12, 1e-6, n_steps=3), [1e-3, 0.0, -2e-3])
    assert h.attitude_rad.shape == (3, 3) and np.all(h.attitude_rad[:, 2] == -2e-3)


@pytest.mark.parametrize("fraction", [0.05, 0.3])
def test_rigid_plus_deformation_splits_the_amplitude(fraction):
    """Simulation 5 (§11): a rigid piston per mirror plus a deformation, together within ±amplitude; the spread
    of one mirror's positions around its piston is the deformation, at most ±fraction·amplitude."""
    a = 2.5e-4
    h = histories.rigid_plus_deformation(np.random.default_rng(2), GROUPS, XYZ, a, 40, deformation_fraction=fraction)
    assert np.abs(h.positions_m).max() <= a
    for g in range(3):
        block = h.positions_m[:, GROUPS == g]
        spread = block.max(axis=1) - block.min(axis=1)
        assert spread.max() <= 2 * fraction * a
        assert spread.max() > 0.5 * fraction * a  # the deformation is there (uniform over ±fraction·a)


def test_step_of_puts_boundary_samples_in_the_step_before():
    """Samples recorded every dt after each advance: the sample at t = k·step ends step k − 1 (counted by hand:
    0.5 s steps at 4 kHz, 2000 samples per step), the times summed in floating point as a runner's are."""
    dt, step_s = 2.5e-4, 0.5
    t = np.cumsum(np.full(4000, dt))          # 2.5e-4 … 1.0 s, round-off of the sum included
    k = histories.step_of(t, step_s, 2)
    assert k[:2000].tolist() == [0] * 2000 and k[2000:].tolist() == [1] * 2000
    assert histories.step_of([1.5, 0.25], step_s, 2).tolist() == [1, 0]   # beyond the last step: the last
