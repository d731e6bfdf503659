"""Pencils with a direction that neither K nor M touches (a shell drilling rotation that MYSTRAN's AUTOSPC skips
at an MPC grid, as in the free-spacecraft sample deck): the dense eigen-solutions leave it out.

Reference: by hand, K = [[2, −1, 0], [−1, 1, 0], [0, 0, 0]], M = diag(1, 0, 0): the massless DOF 2 follows DOF 1
statically (u₂ = u₁), so K_c = 2 − 1 = 1 and the one finite ω² is 1; DOF 3 carries no energy.
"""

import numpy as np

from activemirror.fem_import.reduction.craig_bampton import dense_modes
from activemirror.fem_import.reduction.linalg import generalized_eigh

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
