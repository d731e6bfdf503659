"""Line-of-sight geometry (study §10) on hand-made rigid motions with exact answers."""

import numpy as np
import pytest

from activemirror.studies.engine.los import LineOfSight, enclosing_radius

L = 3.0  # secondary mirror 3 m above the sensor (study §10)
TRIANGLE = np.array([[0.1, 0.0, L], [-0.05, 0.0866, L], [-0.05, -0.0866, L]])
SENSOR = np.zeros(3)


def motion(triangle_translation, sensor_translation=(0, 0, 0)):
    points = np.zeros((4, 6))
    points[:3, :3] = triangle_translation
    points[3, :3] = sensor_translation
    return points


def rotation_x(phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def test_undeformed_and_common_translation_give_no_error():
    los = LineOfSight(TRIANGLE, SENSOR)
    assert np.allclose(los.error(np.zeros((4, 6))), 0.0)
    shift = np.array([1e-4, -2e-4, 3e-5])
    assert np.allclose(los.error(motion(np.tile(shift, (3, 1)), shift)), 0.0, atol=1e-16)


def test_in_plane_translation_of_the_secondary_moves_the_projection_by_as_much():
    los = LineOfSight(TRIANGLE, SENSOR)
    d = np.array([2e-6, -1e-6, 0.0])
    err = los.error(motion(np.tile(d, (3, 1))))
    assert np.linalg.norm(err) == pytest.approx(np.linalg.norm(d), rel=1e-9)
    assert los.mirror_centre_displacement(motion(np.tile(d, (3, 1)))) == pytest.approx(d)


@pytest.mark.parametrize("phi", [1e-6, 1e-3, 0.05])
def test_tilt_of_the_secondary_moves_the_projection_by_L_tan_phi(phi):
    """Rotating the triangle by φ about an x-axis through its centroid tilts the normal by φ: the line from
    the centroid meets the sensor plane at L·tan(φ) from the sensor."""
    los = LineOfSight(TRIANGLE, SENSOR)
    centroid = TRIANGLE.mean(axis=0)
    moved = (TRIANGLE - centroid) @ rotation_x(phi).T + centroid
    err = los.error(motion(moved - TRIANGLE))
    assert np.linalg.norm(err) == pytest.approx(L * np.tan(phi), rel=1e-9)


def test_sensor_translation_and_time_histories_vectorize():
    los = LineOfSight(TRIANGLE, SENSOR)
    history = np.stack([motion(np.zeros((3, 3)), (k * 1e-7, 0.0, 0.0)) for k in range(5)])
    err = los.error(history)
    assert err.shape == (5, 2)
    np.testing.assert_allclose(np.linalg.norm(err, axis=1), np.arange(5) * 1e-7, rtol=1e-9, atol=1e-18)
    assert enclosing_radius(err) == pytest.approx(4e-7, rel=1e-9)
