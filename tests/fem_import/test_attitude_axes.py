"""The attitude convention: fem_import.model.attitude_axes and the bus patch of fem_import.reduction.attitude.

References: the eigen-decomposition of the inertia tensor (each axis is an eigenvector, I a = m a; the axes are
orthonormal and right-handed), a rotation of a diagonal tensor by a known small rotation (the axes are its
columns, in order), and the rigid-body kinematics of a patch (a rigid rotation θ of the grids reads exactly
Aᵀθ, a translation reads zero; the transposed load has no net force and the moment Aτ).
"""

import numpy as np
import pytest
import scipy.spatial.transform as tf
from hypothesis import given, settings
from hypothesis import strategies as st

from activemirror.fem_import.model import EQUAL_MOMENTS_RTOL, MassProperties, attitude_axes
from activemirror.fem_import.reduction.attitude import attitude_patch
from activemirror.fem_import.reduction.examples import toy_satellite


def _rotation(seed: int, angle: float) -> np.ndarray:
    axis = np.random.default_rng(seed).normal(size=3)
    return tf.Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)).as_matrix()


@settings(deadline=None, max_examples=60, derandomize=True)
@given(seed=st.integers(0, 10_000), angle=st.floats(0.0, 0.5),
       moments=st.lists(st.floats(1.0, 1e4), min_size=3, max_size=3, unique=True))
def test_axes_are_the_rotated_basic_axes_in_order(seed, angle, moments):
    """I = R diag(m) Rᵀ with R a rotation within 0.5 rad of the identity: the attitude axes are the columns of R
    and the moments m, in basic order (not sorted), whatever the moments' order."""
    m = np.asarray(moments)
    if np.min(np.abs(np.subtract.outer(m, m))[~np.eye(3, dtype=bool)]) < 2.0 * EQUAL_MOMENTS_RTOL * m.max():
        return
    r = _rotation(seed, angle)
    got_m, axes = attitude_axes(r @ np.diag(m) @ r.T)
    assert np.allclose(axes, r, atol=1e-9)
    assert np.allclose(got_m, m, rtol=1e-10)


@settings(deadline=None, max_examples=60, derandomize=True)
@given(seed=st.integers(0, 10_000), angle=st.floats(0.0, np.pi))
def test_axes_are_orthonormal_right_handed_eigenvectors(seed, angle):
    """Any rotation: orthonormal, det +1, I aₖ = mₖ aₖ, and axes 0 and 1 point to positive basic x and y."""
    inertia = _rotation(seed, angle) @ np.diag([1200.0, 1500.0, 1700.0]) @ _rotation(seed, angle).T
    m, a = attitude_axes(inertia)
    assert np.allclose(a.T @ a, np.eye(3), atol=1e-12)
    assert np.linalg.det(a) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(inertia @ a, a * m, atol=1e-9 * 1700.0)
    assert a[0, 0] >= 0.0 and a[1, 1] >= 0.0


def test_equal_moments_take_the_basic_axes():
    """A sphere's and an axisymmetric body's inertia: any axes in the equal-moment space are principal; the
    convention takes the basic ones (orthogonal Procrustes onto x, y, z). Nearly equal moments (within
    EQUAL_MOMENTS_RTOL) with a small product of inertia keep the basic axes in their plane too, the others
    exact."""
    for inertia in (np.eye(3) * 7.0, np.diag([5.0, 5.0, 2.0]), np.diag([4.0, 9.0, 4.0])):
        m, a = attitude_axes(inertia)
        assert np.allclose(a, np.eye(3), atol=1e-12)
        assert np.allclose(m, np.diag(inertia))
    near = np.array([[91.6567, -2.87e-3, 0.0], [-2.87e-3, 91.6617, 0.0], [0.0, 0.0, 61.66]])
    m, a = attitude_axes(near)
    assert np.allclose(a, np.eye(3), atol=1e-12)  # the exact principal axes would turn ~25° about z


def test_property_and_function_agree():
    inertia = np.array([[1694.5, 0.18, -31.9], [0.18, 1451.1, 9.46], [-31.9, 9.46, 1114.5]])
    props = MassProperties(mass=850.0, center_of_mass=np.zeros(3), inertia=inertia, source="test")
    for x, y in zip(props.attitude_axes, attitude_axes(inertia), strict=True):
        assert np.array_equal(x, y)
    # this tensor (the coarse reference satellite's, rounded): axis 0 ≈ +x, axis 2 ≈ +z (optical axis)
    _, a = attitude_axes(inertia)
    assert a[0, 0] > 0.99 and a[1, 1] > 0.99 and a[2, 2] > 0.99


@pytest.mark.parametrize("patch_size", [1, 11])
def test_patch_reads_rigid_rotation_and_spreads_a_pure_moment(patch_size):
    """θ = Aᵀθ₀ for a rigid rotation θ₀ of the patch, 0 for a translation; the transposed map gives forces
    with zero sum and the moment A τ about any point. The toy satellite's bus has two grids on a line (the
    patch falls back to the bus grid's rotations); with the back-plane's grids in the bus component it is a
    patch of 11 grids."""
    toy = toy_satellite(3)
    fe = toy.fe
    if patch_size > 1:
        fe = fe.with_(grid_component=np.where(fe.grid_component == 1, 3, fe.grid_component))
    inertia = _rotation(3, 0.2) @ np.diag([10.0, 20.0, 30.0]) @ _rotation(3, 0.2).T
    patch = attitude_patch(fe, toy.bus_grid, inertia)
    assert patch.grid_ids.size == patch_size
    x = fe.grid_xyz[fe.grid_index(patch.grid_ids)]
    theta0, t0 = np.array([1e-3, -2e-3, 3e-3]), np.array([0.1, 0.2, -0.3])
    u = np.zeros((x.shape[0], 6))
    u[:, :3] = np.cross(theta0, x - np.array([0.3, -0.1, 0.7])) + t0
    u[:, 3:] = theta0
    assert np.allclose(patch.gain @ u.ravel(), patch.axes.T @ theta0, atol=1e-15)
    tau = np.array([0.1, -0.2, 0.05])
    load = (patch.gain.T @ tau).reshape(-1, 6)
    if patch.grid_ids.size > 1:
        assert np.allclose(load[:, 3:], 0.0)
        assert np.allclose(load[:, :3].sum(axis=0), 0.0, atol=1e-14)
    moment = np.cross(x - np.array([5.0, 1.0, -2.0]), load[:, :3]).sum(axis=0) + load[:, 3:].sum(axis=0)
    assert np.allclose(moment, patch.axes @ tau, atol=1e-14)
