r"""The system-level modal damper of a structure (:attr:`~.structure.Structure.modal_damping`) in Exudyn.

One massless ``ObjectGenericODE2`` on the rigid and modal nodes of every body carries the generalized force
:math:`f = -W\,\mathrm{diag}(c)\,W^T\dot q` with :math:`W = T^TU`, T mapping the object's coordinate rates to those
of :func:`~.structure.linearized_matrices` (frame translation, global rotation rate :math:`A_0\bar G\dot p` of
the rotation parameters p at the reference, modal rates), in a ``forceUserFunction``: two products with W, or
one with the whole matrix where the modes below the cut-off are nearly as many as the coordinates. Its Jacobian
(``jacobianUserFunction``) is the whole damping matrix :math:`W\,\mathrm{diag}(c)\,W^T` where only the velocity
Jacobian is asked for (a stiffness factor of zero: :func:`~.plant.linearized_damping`, Exudyn's linearization),
and only its blocks within each body in the implicit integrator's iteration matrix: the coupling between the
bodies then stays as sparse as the joints make it, and modified Newton converges on the rest (light damping:
a small fraction of the mass term). ``docs/design/system-damping.md``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from activemirror.exudyn_model._exudyn import ObjectGenericODE2, VObjectGenericODE2
from activemirror.exudyn_model.actuation import local_g_matrix
from activemirror.exudyn_model.paths import STATE_VIEWS

__all__ = ["add_modal_damper", "ModalDamper"]


def add_modal_damper(exu, mbs, structure, handles, n_rotation: int):
    """Add the damper object (before ``Assemble``): (object, holder) or None without ``modal_damping``;
    :class:`ModalDamper` fills the holder after ``Assemble``."""
    if not structure.modal_damping:
        return None
    nodes, n = [], 0
    for h, data in zip(handles, structure.bodies, strict=True):
        nodes.append(h.node_rigid)
        n += 3 + n_rotation
        if h.flexible:
            nodes.append(h.node_modal)
            n += data.n_modes
    empty = exu.MatrixContainer()
    empty.SetWithSparseMatrix(sp.csr_matrix((n, n)), useDenseMatrix=False)
    holder: dict = {}
    sd = mbs.systemData

    def force(mbs_, t, item, q, q_t):
        d = holder["damper"]
        return d.force(sd.GetODE2Coordinates_t(copy=False)[d.ltg] if STATE_VIEWS else np.asarray(q_t))

    def jacobian(mbs_, t, item, q, q_t, f_ode2, f_ode2_t):
        return holder["damper"].jacobian(f_ode2, f_ode2_t)

    obj = mbs.AddObject(ObjectGenericODE2(nodeNumbers=nodes, massMatrix=empty, forceUserFunction=force,
                                          jacobianUserFunction=jacobian, visualization=VObjectGenericODE2(show=False)))
    return obj, holder


class ModalDamper:
    """The assembled damper (module docstring): W, c, the object's coordinates and its Jacobians."""

    def __init__(self, exu, mbs, structure, handles, obj: int, holder: dict):
        self.exu = exu
        self.ltg = np.asarray(mbs.systemData.GetObjectLTGODE2(obj), dtype=np.int64)
        q_ref = np.asarray(mbs.systemData.GetODE2Coordinates(configuration=exu.ConfigurationType.Reference))
        u, c = structure.modal_damping
        u = np.asarray(u, float)
        parts, start, sizes = [], 0, []
        for h, data in zip(handles, structure.bodies, strict=True):
            rc = np.asarray(mbs.systemData.GetNodeLTGODE2(h.node_rigid), dtype=np.int64)
            m = data.n_modes if h.flexible else 0
            t = np.zeros((6 + m, rc.size + m))
            t[:3, :3] = np.eye(3)
            t[3:6, 3:rc.size] = np.asarray(data.rotation, float) @ local_g_matrix(q_ref[rc[3:]])
            t[6:, rc.size:] = np.eye(m)
            parts.append(t.T @ u[start:start + 6 + m])
            sizes.append(rc.size + m)
            start += 6 + m
        self.w = np.ascontiguousarray(np.vstack(parts))          # (n_object, r) = Tᵀ U
        self.wt = np.ascontiguousarray(self.w.T)
        self.c = np.asarray(c, float)
        full = (self.w * self.c) @ self.w.T
        self.full = sp.csr_matrix(full)
        ends = np.cumsum(sizes)
        body = np.repeat(np.arange(len(sizes)), sizes)
        self.blocks = sp.csr_matrix(np.where(body[:, None] == body[None, :], full, 0.0))
        self._jacobian = None                                     # kept alive while Exudyn uses it
        self.n = int(ends[-1]) if sizes else 0
        # one product with the whole matrix where that is cheaper than two with W (r close to the coordinates)
        self._minus_full = -full if self.n * self.n < 2 * self.w.size else None
        holder["damper"] = self

    def force(self, q_t: np.ndarray) -> np.ndarray:
        """Generalized damping force −W diag(c) Wᵀ q̇ on the object's coordinates."""
        if self._minus_full is not None:
            return self._minus_full @ q_t
        return -(self.w @ (self.c * (self.wt @ q_t)))

    def jacobian(self, f_ode2: float, f_ode2_t: float):
        """∂(−f)/∂q̇ · f_ode2_t: the whole matrix for a velocity Jacobian alone (f_ode2 = 0), the body blocks in the
        integrator's iteration matrix (f_ode2 > 0)."""
        m = self.exu.MatrixContainer()
        m.SetWithSparseMatrix((self.full if f_ode2 == 0.0 else self.blocks) * float(f_ode2_t), useDenseMatrix=False)
        self._jacobian = m
        return m

    def damping_matrix(self) -> np.ndarray:
        """(n_object, n_object) W diag(c) Wᵀ [N·s/m …]."""
        return self.full.toarray()
