"""Actuators whose grids lie apart across their axis (exudyn_model.from_map.off_axis_actuators).

Reference: the geometry by hand. The MPC S = n·(u_mirror − u_body) (study §2) takes the reaction grid's translation
alone; the FFRF plant carries the rest offset r in the reaction body's frame: they differ by n·(θ × r) for a turn θ
of that frame, which is zero for an offset r along n and for a held reaction body, and otherwise grows with the
offset across n.
"""

import numpy as np

from activemirror.exudyn_model.from_map import OFF_AXIS_TOL_M, off_axis_actuators


def test_only_an_offset_across_the_axis_at_a_free_reaction_grid_is_named():
    axes = np.array([[0.0, 0.0, 1.0]] * 4)
    base = np.zeros((4, 3))
    mirror = np.array([[0.0, 0.0, 0.0],        # coincident grids
                       [0.0, 0.0, 0.05],       # 5 cm along the axis: n·(θ × r) = 0
                       [3e-3, 4e-3, 0.05],     # 5 mm across the axis (a 3-4-5 triangle)
                       [0.0, 2e-3, 0.0]])      # 2 mm across, but the reaction body is held
    index, across = off_axis_actuators(mirror, base, axes, [False, False, False, True])
    assert index.tolist() == [2]
    np.testing.assert_allclose(across, [5e-3], rtol=1e-12)


def test_an_inclined_axis_measures_the_offset_across_it():
    n = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    along = 0.1 * n
    across = 2.0 * OFF_AXIS_TOL_M * np.array([0.0, 0.0, 1.0])
    index, dist = off_axis_actuators([along, along + across], np.zeros((2, 3)), [n, n], [False, False])
    assert index.tolist() == [1]
    np.testing.assert_allclose(dist, [2.0 * OFF_AXIS_TOL_M], rtol=1e-9)
