"""Damped eigenvectors (exudyn_model.modes.damped_mode_shapes) and joint mode shapes (joint_mode_shapes).

References: the quadratic eigenproblem itself, (λ²M + λC + K)φ = 0 to round-off on the constraints' null space;
the frequencies and damping ratios of exudyn_model.plant.damped_modes on the same pencil; a single-DOF
oscillator, λ = −ζω + iω√(1−ζ²); and for the joints of the toy FFRF satellite, the linearity of the exact
joint outputs (the joint motion of a combination of modes is the combination of their joint motions).
"""

import numpy as np
import pytest
import scipy.linalg as sla

from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.joint_motion import joint_motion
from activemirror.exudyn_model.modes import damped_mode_shapes, joint_mode_shapes
from activemirror.exudyn_model.plant import ExudynPlant, damped_modes
from activemirror.exudyn_model.settings import SolverSettings


def _system(n, seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, n))
    m = a @ a.T + n * np.eye(n)
    b = rng.normal(size=(n, n))
    k = 1e4 * (b @ b.T + np.eye(n))
    c = 1e-2 * k + 0.5 * m + 0.3 * np.diag(rng.uniform(size=n))  # not proportional: complex shapes
    return m, c, k


@pytest.mark.parametrize("n_constraints", [0, 2])
def test_eigenvectors_solve_the_quadratic_pencil(n_constraints):
    m, c, k = _system(12, 3)
    g = np.random.default_rng(4).normal(size=(n_constraints, 12))
    modes = damped_mode_shapes(m, k, c, g, f_min_hz=0.0)
    n_basis = sla.null_space(g) if n_constraints else np.eye(12)
    assert modes.shapes.shape == (12, 12 - n_constraints)
    worst = 0.0
    for lam, phi in zip(modes.eigenvalues, modes.shapes.T, strict=True):
        residual = n_basis.T @ ((lam**2) * m + lam * c + k) @ phi
        # backward error of the quadratic eigenpair (Tisseur 2000), relative to the pencil's norms
        scale = abs(lam) ** 2 * np.linalg.norm(m, 2) + abs(lam) * np.linalg.norm(c, 2) + np.linalg.norm(k, 2)
        worst = max(worst, np.linalg.norm(residual) / scale)
        assert np.allclose(g @ phi, 0.0, atol=1e-12)               # the shape meets the constraints
        assert np.linalg.norm(phi) == pytest.approx(1.0, rel=1e-12)
    assert worst < 1e-14   # round-off: the scaled companion form is backward stable (Fan, Lin, Van Dooren 2004)
    hz, zeta = damped_modes(m, k, c, g, f_min_hz=0.0)
    assert np.allclose(modes.frequencies_hz, hz, rtol=1e-12)
    assert np.allclose(modes.damping_ratios, zeta, rtol=1e-10)
    assert np.iscomplexobj(modes.shapes) and np.abs(modes.shapes.imag).max() > 1e-6   # non-proportional


def test_single_dof_oscillator():
    w, z = 2 * np.pi * 7.0, 0.05
    modes = damped_mode_shapes(np.eye(1), np.eye(1) * w**2, np.eye(1) * 2 * z * w, np.zeros((0, 1)))
    assert modes.eigenvalues[0] == pytest.approx(complex(-z * w, w * np.sqrt(1 - z**2)), rel=1e-13)
    assert modes.frequencies_hz[0] == pytest.approx(7.0, rel=1e-13)
    assert modes.damping_ratios[0] == pytest.approx(z, rel=1e-12)
    assert modes.shapes[0, 0] == pytest.approx(1.0)


def test_joint_mode_shapes_are_linear_in_the_shape(toy, toy_parts):
    split, comps, _ = toy_parts
    st = structure_from_components(toy.fe, split, comps, los_grids=toy.los_grids)
    plant = ExudynPlant(st, SolverSettings(step_s=1e-3), measure_joints=True)
    assert plant.joint_names == tuple(j.name for j in st.joints) and len(st.joints) > 0
    _, vec = plant.eigenfrequencies_hz(12)
    phi = np.real(vec[:, 6:10])
    shapes = joint_mode_shapes(plant, phi)
    assert shapes.shape == (4, len(st.joints), 6)
    combo = joint_mode_shapes(plant, phi @ np.array([[0.3], [-1.2], [0.7], [2.0]]))[0]
    assert np.allclose(combo, np.tensordot([0.3, -1.2, 0.7, 2.0], shapes, axes=1),
                       atol=1e-5 * np.abs(shapes).max())
    at_rest = joint_motion(plant.system, plant.system.q_total())
    assert np.abs(at_rest).max() < 1e-12 and np.array_equal(plant.measure().joint_motion, at_rest)
    assert np.abs(shapes).max() > 0.0
