"""System modal damping of the FFRF structure (:mod:`activemirror.exudyn_model.damping`).

Reference: the definition — every elastic undamped mode below the cut-off has the damping ratio ζ — checked on
Exudyn's own linearization of the built system (its numerical mass, stiffness and damping Jacobians, the
Euler-parameter constraints projected out, complex eigenvalues: :func:`~activemirror.exudyn_model.plant.damped_modes`),
which is another code path than the numpy matrices the damping is formed from. The toy satellite is the
Exudyn tests' synthetic model; the coarse reference model runs MYSTRAN.
"""

import numpy as np
import pytest
import scipy.linalg as sla

from activemirror.errors import ConfigError
from activemirror.exudyn_model.damping import system_damping, undamped_modes
from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.plant import ExudynPlant, damped_modes, linearized_damping, linearized_system
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.exudyn_model.structure import joint_motion, linearized_matrices

ZETA = 0.005            # study §3
TOY_CUTOFF_HZ = 300.0   # the toy's modes reach 1.8 kHz


def _linearized(structure):
    plant = ExudynPlant(structure, SolverSettings(step_s=1e-3))
    s = plant.stepper.simulation_settings
    m, k, g = linearized_system(plant.exu, plant.mbs, s)
    return m, k, linearized_damping(plant.exu, plant.mbs, s), g


@pytest.fixture(scope="module")
def toy_structure(toy, toy_parts):
    split, comps, _ = toy_parts
    return structure_from_components(toy.fe, split, comps, los_grids=toy.los_grids, zeta=ZETA)


def test_bodies_damped_on_their_own_modes_leave_system_modes_off_the_target(toy_structure):
    # the problem the system damping solves: the toy's lowest elastic mode (13.86 Hz, the mirror on its
    # actuators) has ζ = 5.8e-4 with the bodies' modal damping alone
    f, z = damped_modes(*_linearized(toy_structure))
    elastic = f > 1.0
    assert np.min(z[elastic & (f < TOY_CUTOFF_HZ)]) < 0.2 * ZETA


def test_every_elastic_mode_below_the_cutoff_gets_the_target_ratio(toy_structure):
    damped = system_damping(toy_structure, ZETA, cutoff_hz=TOY_CUTOFF_HZ)
    m, k, c, g = _linearized(damped)
    f, z = damped_modes(m, k, c, g)
    elastic = f > 1.0
    below = elastic & (f < TOY_CUTOFF_HZ)
    mn, kn, _ = linearized_matrices(toy_structure)
    w2 = sla.eigh(kn, mn, eigvals_only=True)       # scipy on the numpy M, K: the same number of modes below
    assert below.sum() == np.count_nonzero((w2 > (2 * np.pi) ** 2) & (w2 < (2 * np.pi * TOY_CUTOFF_HZ) ** 2)) > 20
    np.testing.assert_allclose(z[below], ZETA, rtol=1e-3)   # measured max deviation 1e-5 (finite differences)
    # above: the stiffness-proportional tail ζ f / f_c, at least the target
    above = elastic & ~below
    np.testing.assert_allclose(z[above], ZETA * f[above] / TOY_CUTOFF_HZ, rtol=2e-2)
    # the six rigid-body modes stay undamped: the damping Jacobian does not act on them
    basis = sla.null_space(g)
    w2, v = sla.eigh(basis.T @ k @ basis, basis.T @ m @ basis)
    rigid = basis @ v[:, :6]
    assert np.all(np.abs(w2[:6]) < 1e-3 * w2[6])
    # mass-normalised modes: the damping force of the rigid ones, measured 1e-5 of the first elastic mode's
    # (the numerical Jacobian's round-off), where that mode's is 2ζω φᵀM = its whole damping
    assert np.linalg.norm(c @ rigid) < 1e-4 * np.linalg.norm(c @ (basis @ v[:, 6]))


def test_the_modes_are_those_of_the_numpy_linearization(toy_structure):
    # scipy eigh of the same M, K (structure.linearized_matrices) against the shifted pencil of undamped_modes
    m, k, _ = linearized_matrices(toy_structure)
    w, phi = undamped_modes(m, k, TOY_CUTOFF_HZ)
    w2 = sla.eigh(k, m, eigvals_only=True)
    ref = np.sqrt(w2[(w2 > (2 * np.pi * 0.05) ** 2) & (w2 < (2 * np.pi * TOY_CUTOFF_HZ) ** 2)])
    np.testing.assert_allclose(w, ref, rtol=1e-9)
    np.testing.assert_allclose(phi.T @ m @ phi, np.eye(w.size), atol=1e-9)


def test_a_joint_damper_of_a_whatif_adds_on_top(toy_structure):
    # a damper on the first interface joint: the damped ratio of each mode below the cut-off rises by the
    # damper's modal share φᵀC_jφ/2ω, C_j = Gᵀ D G on the joint's relative motion G (light damping, first order)
    j = toy_structure.joints[0]
    d = 1e-4 * np.asarray(j.stiffness, float)
    damped = system_damping(toy_structure.with_joint(j.name, damping=d), ZETA, cutoff_hz=TOY_CUTOFF_HZ)
    f, z = damped_modes(*_linearized(damped))
    m, k, blocks = linearized_matrices(toy_structure)
    w, phi = undamped_modes(m, k, TOY_CUTOFF_HZ)
    g = joint_motion(toy_structure, j, blocks) @ phi
    share = np.einsum("ij,ik,kj->j", g, d, g) / (2 * w)
    below = (f > 1.0) & (f < TOY_CUTOFF_HZ)
    assert share.max() > 0.1 * ZETA      # the damper matters for some modes (measured 0.11 ζ)
    np.testing.assert_allclose(z[below], ZETA + share, rtol=0.02, atol=2e-5)


def test_bad_inputs_are_refused(toy_structure):
    with pytest.raises(ConfigError, match="zeta"):
        system_damping(toy_structure, -0.1)
    with pytest.raises(ConfigError, match="cutoff_hz"):
        system_damping(toy_structure, ZETA, cutoff_hz=0.0)


def test_a_rotated_structure_keeps_its_modal_damping(toy_structure):
    # Structure.rotated turns the damper's frame rows with the satellite: the damped modes of the rotated plant
    # (another attitude of the same satellite) are those of the unrotated one
    from scipy.spatial.transform import Rotation

    damped = system_damping(toy_structure, ZETA, cutoff_hz=TOY_CUTOFF_HZ)
    r = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    f0, z0 = damped_modes(*_linearized(damped))
    f1, z1 = damped_modes(*_linearized(damped.rotated(r)))
    b0, b1 = (f0 > 1.0) & (f0 < TOY_CUTOFF_HZ), (f1 > 1.0) & (f1 < TOY_CUTOFF_HZ)   # elastic, below the cut-off
    np.testing.assert_allclose(f1[b1], f0[b0], rtol=1e-6)
    np.testing.assert_allclose(z1[b1], z0[b0], rtol=1e-3)


def test_tait_bryan_frames_carry_the_same_damper(toy_structure):
    # the damper's map of the frame rates (A₀Ḡṗ) for Rxyz angles instead of Euler parameters: the same ratios
    damped = system_damping(toy_structure, ZETA, cutoff_hz=TOY_CUTOFF_HZ)
    plant = ExudynPlant(damped, SolverSettings(step_s=1e-3, rotation_parameters="Rxyz"))
    s = plant.stepper.simulation_settings
    m, k, g = linearized_system(plant.exu, plant.mbs, s)
    f, z = damped_modes(m, k, linearized_damping(plant.exu, plant.mbs, s), g)
    below = (f > 1.0) & (f < TOY_CUTOFF_HZ)
    np.testing.assert_allclose(z[below], ZETA, rtol=1e-3)


@pytest.mark.parametrize("packed", [True, False])
def test_the_damper_force_at_rest_is_its_matrix_times_the_velocities(toy_structure, packed):
    # the force of each call, one product with the packed upper triangle of the whole matrix or two with U,
    # against the dense W diag(c) Wᵀ the damper's Jacobian hands Exudyn, at rest (Q = I, G at p0)
    damped = system_damping(toy_structure, ZETA, cutoff_hz=TOY_CUTOFF_HZ)
    damper = ExudynPlant(damped, SolverSettings(step_s=1e-3)).system.modal_damper
    assert damper._c_packed is not None      # the toy's modes below the cut-off are most of its coordinates
    if not packed:
        damper._c_packed = None
    q = np.zeros(damper.n)
    v = np.random.default_rng(3).normal(0.0, 1e-3, damper.n)
    f = damper.force(q, v)
    ref = -(damper.w * damper.c) @ (damper.w.T @ v)
    np.testing.assert_allclose(f, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
