r"""The system-level modal damper of a structure (:attr:`~.structure.Structure.modal_damping`) in Exudyn.

One massless ``ObjectGenericODE2`` on the rigid and modal nodes of every body carries the generalized force
:math:`f = -T^TU\,\mathrm{diag}(c)\,U^TT\dot q`, T mapping the object's coordinate rates to those of
:func:`~.structure.linearized_matrices` turned back with the satellite: frame translation and global rotation
rate :math:`G(p)\dot p` of every body, both rotated by :math:`Q = A_{bus}(p_0)A_{bus}(p)^T` (modal rates
unchanged), so that a rigid rotation of any size stays undamped; in a ``forceUserFunction``: two products with
U, or one with the whole matrix where the modes below the cut-off are nearly as many as the coordinates. Its Jacobian
(``jacobianUserFunction``) is the whole damping matrix :math:`T^TU\,\mathrm{diag}(c)\,U^TT` where only the velocity
Jacobian is asked for (a stiffness factor of zero: :func:`~.plant.linearized_damping`, Exudyn's linearization),
both at rest, and only its blocks within each body in the implicit integrator's iteration matrix: the coupling
between the bodies then stays as sparse as the joints make it, and modified Newton converges on the rest (light damping:
a small fraction of the mass term). ``docs/design/system-damping.md``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from activemirror.exudyn_model._exudyn import ObjectGenericODE2, VObjectGenericODE2
from activemirror.exudyn_model.actuation import local_g_matrix
from activemirror.exudyn_model.bodies import frame_rotation, skew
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
        if STATE_VIEWS:
            return d.force(sd.GetODE2Coordinates(copy=False)[d.ltg], sd.GetODE2Coordinates_t(copy=False)[d.ltg])
        return d.force(np.asarray(q), np.asarray(q_t))

    def jacobian(mbs_, t, item, q, q_t, f_ode2, f_ode2_t):
        return holder["damper"].jacobian(f_ode2, f_ode2_t)

    obj = mbs.AddObject(ObjectGenericODE2(nodeNumbers=nodes, massMatrix=empty, forceUserFunction=force,
                                          jacobianUserFunction=jacobian, visualization=VObjectGenericODE2(show=False)))
    return obj, holder


class ModalDamper:
    """The assembled damper (module docstring): U, c, the object's coordinates and its Jacobians."""

    def __init__(self, exu, mbs, structure, handles, obj: int, holder: dict):
        self.exu = exu
        sd = mbs.systemData
        self.ltg = np.asarray(sd.GetObjectLTGODE2(obj), dtype=np.int64)
        q_ref = np.asarray(sd.GetODE2Coordinates(configuration=exu.ConfigurationType.Reference))
        u, c = structure.modal_damping
        u = np.asarray(u, float)
        parts, start, sizes, obj_start = [], 0, [], 0
        trans, rot, p_ref, pre, modal_obj, modal_lin = [], [], [], [], [], []
        for h, data in zip(handles, structure.bodies, strict=True):
            rc = np.asarray(sd.GetNodeLTGODE2(h.node_rigid), dtype=np.int64)
            m = data.n_modes if h.flexible else 0
            t = np.zeros((6 + m, rc.size + m))
            t[:3, :3] = np.eye(3)
            t[3:6, 3:rc.size] = np.asarray(data.rotation, float) @ local_g_matrix(q_ref[rc[3:]])
            t[6:, rc.size:] = np.eye(m)
            parts.append(t.T @ u[start:start + 6 + m])
            trans.append(obj_start + np.arange(3))
            rot.append(obj_start + np.arange(3, rc.size))
            p_ref.append(q_ref[rc[3:]])
            # the reference rotation rate is data.rotation Ḡ(p0) ṗ = data.rotation A(p0)ᵀ G(p0) ṗ
            pre.append(np.asarray(data.rotation, float) @ frame_rotation(q_ref[rc[3:]]).T)
            modal_obj.append(obj_start + rc.size + np.arange(m))
            modal_lin.append(start + 6 + np.arange(m))
            sizes.append(rc.size + m)
            start += 6 + m
            obj_start += rc.size + m
        self.w = np.ascontiguousarray(np.vstack(parts))          # (n_object, r) = Tᵀ U at rest
        self.c = np.asarray(c, float)
        full = (self.w * self.c) @ self.w.T
        self.full = sp.csr_matrix(full)
        body = np.repeat(np.arange(len(sizes)), sizes)
        self.blocks = sp.csr_matrix(np.where(body[:, None] == body[None, :], full, 0.0))
        self._jacobian = None                                     # kept alive while Exudyn uses it
        self.n = int(obj_start)
        # the rotated map T(q) (module docstring): indices into the object's coordinates and those of U
        self.u = np.ascontiguousarray(u)
        self.ut = np.ascontiguousarray(u.T)
        self._n_lin = start
        self._trans, self._rot = np.array(trans), np.array(rot)
        self._p_ref, self._pre = np.array(p_ref), np.array(pre)
        self._pre_is_identity = bool(np.allclose(self._pre, np.eye(3), rtol=0.0, atol=1e-12))
        self._modal_obj = np.concatenate(modal_obj).astype(np.int64) if modal_obj else np.zeros(0, np.int64)
        self._modal_lin = np.concatenate(modal_lin).astype(np.int64) if modal_lin else np.zeros(0, np.int64)
        sizes_lin = [6 + (d.n_modes if h.flexible else 0) for h, d in zip(handles, structure.bodies, strict=True)]
        starts_lin = np.concatenate([[0], np.cumsum(sizes_lin)[:-1]]).astype(np.int64)
        self._trans_lin = starts_lin[:, None] + np.arange(3)
        self._rot_lin = starts_lin[:, None] + np.arange(3, 6)
        # a held body (or none free to turn) keeps Q = I; else the bus body's rotation turns the map back
        self._bus = None if len(structure.ground) else int(structure.bus)
        self._bus_ref_t = frame_rotation(self._p_ref[self._bus]) if self._bus is not None else None
        # one product with the whole matrix where that is cheaper than two with U (r close to the coordinates)
        self._c_lin = (u * self.c) @ u.T if start * start < 2 * u.size else None
        holder["damper"] = self

    def _rates(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Q (3, 3) and per body G(p) (k, 3, n_rot): global rotation rate per rotation-parameter rate."""
        p = self._p_ref + q[self._rot]
        if p.shape[1] == 4:
            e0, e = p[:, 0], p[:, 1:]
            g = np.empty((p.shape[0], 3, 4))
            g[:, :, 0] = -2.0 * e
            g[:, :, 1:] = 2.0 * (e0[:, None, None] * np.eye(3) + skew(e))
        else:
            g = np.array([frame_rotation(x) @ local_g_matrix(x) for x in p])
        if self._bus is None:
            return np.eye(3), g
        return self._bus_ref_t @ frame_rotation(p[self._bus]).T, g

    def force(self, q: np.ndarray, q_t: np.ndarray) -> np.ndarray:
        """Generalized damping force −T(q)ᵀ U diag(c) Uᵀ T(q) q̇ on the object's coordinates (module docstring)."""
        rot_q, g = self._rates(q)
        qm = rot_q if self._pre_is_identity else None
        v = np.empty(self._n_lin)
        v[self._trans_lin] = q_t[self._trans] @ rot_q.T
        omega = np.einsum("kij,kj->ki", g, q_t[self._rot]) @ rot_q.T
        v[self._rot_lin] = omega if qm is not None else np.einsum("kij,kj->ki", self._pre, omega)
        v[self._modal_lin] = q_t[self._modal_obj]
        y = self._c_lin @ v if self._c_lin is not None else self.u @ (self.c * (self.ut @ v))
        f = np.empty(self.n)
        f[self._trans] = -(y[self._trans_lin] @ rot_q)
        y_rot = y[self._rot_lin] if qm is not None else np.einsum("kji,kj->ki", self._pre, y[self._rot_lin])
        f[self._rot] = -np.einsum("kji,kj->ki", g, y_rot @ rot_q)
        f[self._modal_obj] = -y[self._modal_lin]
        return f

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
