"""Output-frame rotations (``activemirror.fem_import.frames``) against the coordinate maps of pyNastran's own
CORD2R/C/S cards: at a point, the local unit vectors of a curvilinear frame are the normalised derivatives of
the map from frame coordinates to basic (central differences), and frame_coordinates inverts that map."""

from __future__ import annotations

import numpy as np
import pytest

from activemirror.fem_import._pynastran import new_bdf
from activemirror.fem_import.frames import (
    below_spherical_equator,
    coord_rotation,
    frame_coordinates,
    frame_rotation,
)


@pytest.fixture(scope="module")
def coords():
    bulk = new_bdf()
    origin, z, x = [0.3, -0.2, 0.5], [0.5, 0.4, 1.3], [1.1, -0.6, 0.9]
    bulk.add_cord2r(1, origin, z, x)
    bulk.add_cord2c(2, origin, z, x)
    bulk.add_cord2s(3, origin, z, x)
    bulk.cross_reference()
    return bulk.coords


@pytest.mark.parametrize("cid", [1, 2, 3])
def test_rotation_is_the_normalised_derivative_of_the_coordinate_map(coords, cid):
    coord = coords[cid]
    rng = np.random.default_rng(cid)
    for _ in range(5):
        xyz = np.asarray(coord.origin) + rng.normal(size=3)
        t = coord_rotation(coord, xyz)
        local = np.array(frame_coordinates(coord.Type, np.asarray(coord.beta()).T, np.asarray(coord.origin), xyz))
        assert np.abs(coord.transform_node_to_global(local) - xyz).max() < 1e-12  # coordinates invert the map
        steps = (1e-6, 1e-4, 1e-4) if coord.Type != "R" else (1e-6,) * 3  # m, deg, deg (or m)
        for k in range(3):
            d = np.zeros(3)
            d[k] = steps[k]
            tangent = (coord.transform_node_to_global(local + d) - coord.transform_node_to_global(local - d))
            tangent /= np.linalg.norm(tangent)
            assert np.abs(t[:, k] - tangent).max() < 1e-7
        assert np.abs(t.T @ t - np.eye(3)).max() < 1e-12 and np.linalg.det(t) == pytest.approx(1.0)


def test_points_on_an_axis_are_refused():
    with pytest.raises(ValueError, match="on the axis of a cylindrical frame"):
        frame_rotation("C", np.eye(3), np.zeros(3), [0.0, 0.0, 2.0])
    with pytest.raises(ValueError, match="on the polar axis of a spherical frame"):
        frame_rotation("S", np.eye(3), np.zeros(3), [0.0, 0.0, -1.0])


def test_spherical_cd_grids_below_the_frame_plane_are_named(caplog):
    bulk = new_bdf()
    bulk.add_cord2s(3, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    bulk.add_grid(1, [1.0, 0.5, 0.4], cd=3)
    bulk.add_grid(2, [1.0, 0.5, -0.4], cd=3)
    bulk.add_grid(3, [1.0, 0.5, -0.4])
    bulk.cross_reference()
    with caplog.at_level("WARNING", logger="activemirror.fem_import.frames"):
        assert below_spherical_equator(bulk) == [2]
    assert "grids [2] have a spherical CD frame and lie below its xy plane" in caplog.text
