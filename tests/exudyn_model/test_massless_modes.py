"""The massless directions of a linearized pencil follow statically (``activemirror.exudyn_model.plant.massive_basis``).

Reference: a two-mass chain whose middle DOF carries no mass (static condensation by hand: the two springs
in series) plus a direction with neither mass nor stiffness, which a plain shift-invert or a dense ``eigh`` of
the projected pencil cannot take.
"""

import numpy as np
import scipy.linalg as sla

from activemirror.exudyn_model.plant import massive_basis


def test_massless_dofs_follow_statically_and_null_directions_drop_out():
    k1, k2, k3, m1, m3 = 3.0e4, 5.0e4, 2.0e4, 2.0, 0.5
    # DOFs: x1 (m1, spring k1 to ground), x2 (massless, springs k2 to x1 and k3 to x3), x3 (m3), x4 (nothing)
    k = np.zeros((4, 4))
    k[:3, :3] = [[k1 + k2, -k2, 0.0], [-k2, k2 + k3, -k3], [0.0, -k3, k3]]
    m = np.diag([m1, 0.0, m3, 0.0])
    rot = sla.qr(np.random.default_rng(3).standard_normal((4, 4)))[0]      # mix the coordinates
    k, m = rot.T @ k @ rot, rot.T @ m @ rot
    t = massive_basis(m, k)
    assert t.shape == (4, 2)
    w2 = sla.eigh(t.T @ k @ t, t.T @ m @ t, eigvals_only=True)
    ks = k2 * k3 / (k2 + k3)                                                 # k2 and k3 in series
    ref = sla.eigh([[k1 + ks, -ks], [-ks, ks]], np.diag([m1, m3]), eigvals_only=True)
    np.testing.assert_allclose(w2, ref, rtol=1e-10)


def test_a_definite_mass_is_left_alone():
    m = np.diag([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(massive_basis(m, np.eye(3)), np.eye(3))
