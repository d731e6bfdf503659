"""The measurement's rotation helpers against scipy's ``Rotation`` (an independent implementation)."""

import numpy as np
from scipy.spatial.transform import Rotation

from activemirror.exudyn_model.bodies import rotation_from_euler_parameters
from activemirror.exudyn_model.system import rotation_vector


def _rotation_vectors(rng, n=500):
    """Random axes, angles up to 3 rad, scaled down to 1e-3 and 1e-8 rad (attitude and LOS magnitudes)."""
    axes = rng.standard_normal((n, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    return axes * (rng.uniform(0.0, 3.0, n) * rng.choice([1.0, 1e-3, 1e-8], n))[:, None]


def test_rotation_vector_inverts_the_rotation_matrix(rng):
    for v in _rotation_vectors(rng):
        np.testing.assert_allclose(rotation_vector(Rotation.from_rotvec(v).as_matrix()), v, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(rotation_vector(np.eye(3)), np.zeros(3))


def test_euler_parameters_give_scipys_matrix_normalised(rng):
    for v in _rotation_vectors(rng):
        r = Rotation.from_rotvec(v)
        x, y, z, w = r.as_quat()
        ep = np.array([w, x, y, z]) * rng.uniform(0.5, 2.0)      # not unit: normalised by the function
        np.testing.assert_allclose(rotation_from_euler_parameters(ep), r.as_matrix(), rtol=0, atol=1e-14)
