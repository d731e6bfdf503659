"""Pencils with a direction that neither K nor M touches (a shell drilling rotation that MYSTRAN's AUTOSPC skips
at an MPC grid, as in the free-spacecraft sample deck): the dense eigen-solutions leave it out, and a DOF whose
K row is round-off and which carries no mass is dropped from the A-set matrices like an exactly zero one.

Reference: by hand, K = [[2, −1, 0], [−1, 1, 0], [0, 0, 0]], M = diag(1, 0, 0): the massless DOF 2 follows DOF 1
statically (u₂ = u₁), so K_c = 2 − 1 = 1 and the one finite ω² is 1; DOF 3 carries no energy.
"""

import numpy as np
import scipy.sparse as sp

from activemirror.fem_import.reduction.craig_bampton import dense_modes
from activemirror.fem_import.reduction.linalg import generalized_eigh
from activemirror.fem_import.reduction.matrices import FEMatrices

K = np.array([[2.0, -1.0, 0.0], [-1.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
M = np.diag([1.0, 0.0, 0.0])


def test_generalized_eigh_leaves_an_untouched_direction_out():
    w2, phi = generalized_eigh(K, M)
    finite = np.isfinite(w2)
    assert finite.sum() == 1
    assert abs(w2[finite][0] - 1.0) < 1e-12
    shape = phi[:, finite][:, 0]
    assert abs(abs(shape[0]) - 1.0) < 1e-12 and abs(shape[1] - shape[0]) < 1e-12 and shape[2] == 0.0


def test_dense_modes_leaves_an_untouched_direction_out():
    w2, phi = dense_modes(K, M, rtol=1e-12)
    assert w2.shape == (1,)
    assert abs(w2[0] - 1.0) < 1e-12
    assert abs(phi[:, 0] @ M @ phi[:, 0] - 1.0) < 1e-12  # mass-normalised
    assert np.abs(K @ phi[:, 0] - w2[0] * M @ phi[:, 0]).max() < 1e-12


def test_a_dof_with_round_off_stiffness_and_no_mass_is_dropped():
    """A drilling rotation as MYSTRAN prints it at an MPC grid: a K row of 1e-15 of the largest rotational term,
    no mass; it is dropped like an exactly zero row, while a soft hinge rotation (1e-8 of it) stays."""
    k = sp.csr_matrix(np.diag([1.0e6, 2.0e9, 20.0, 2.0e9 * 1e-15]))
    m = sp.csr_matrix(np.diag([1.0, 0.0, 0.0, 0.0]))
    dofs = np.array([[10, 1], [10, 4], [11, 4], [11, 6]])
    kept = FEMatrices(stiffness=k, mass=m, dofs=dofs, set_name="A").without_null_dofs()
    assert kept.dofs.tolist() == [[10, 1], [10, 4], [11, 4]]
    assert kept.stiffness.shape == (3, 3) and kept.stiffness[2, 2] == 20.0
