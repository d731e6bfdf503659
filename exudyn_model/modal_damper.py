r"""The system-level modal damper of a structure (:attr:`~.structure.Structure.modal_damping`) in Exudyn.

One massless ``ObjectGenericODE2`` on the rigid and modal nodes of every body carries the generalized force
:math:`f = -T^TU\,\mathrm{diag}(c)\,U^TT\dot q`, T mapping the object's coordinate rates to those of
:func:`~.structure.linearized_matrices` turned back with the satellite: frame translation and global rotation
rate :math:`G(p)\dot p` of every body, both rotated by :math:`Q = A_{bus}(p_0)A_{bus}(p)^T` (modal rates
unchanged), so that a rigid rotation of any size stays undamped; in a ``forceUserFunction``: two products with
U, or one with the whole symmetric matrix in packed storage (its upper triangle, half the memory a dense product
reads per call) where the modes below the cut-off are nearly as many as the coordinates. Its Jacobian
(``jacobianUserFunction``) is the whole damping matrix :math:`T^TU\,\mathrm{diag}(c)\,U^TT` where only the velocity
Jacobian is asked for (a stiffness factor of zero: :func:`~.plant.linearized_damping`, Exudyn's linearization),
both at rest, and only its blocks within each body in the implicit integrator's iteration matrix: the coupling
between the bodies then stays as sparse as the joints make it, and modified Newton converges on the rest (light damping:
a small fraction of the mass term). ``docs/design/system-damping.md``.
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.linalg.blas as blas
import scipy.sparse as sp

from activemirror.exudyn_model._exudyn import ObjectGenericODE2, VObjectGenericODE2
from activemirror.exudyn_model.actuation import local_g_matrix
from activemirror.exudyn_model.bodies import frame_rotation
from activemirror.exudyn_model.paths import STATE_VIEWS

__all__ = ["add_modal_damper", "ModalDamper"]


@numba.njit(cache=True)
def _rotation(p, a):
    """A (3, 3) of Euler parameters (normalised) or Tait–Bryan xyz angles (A = AxAyAz), as bodies.frame_rotation."""
    if p.size == 4:
        n = np.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3])
        e0, e1, e2, e3 = p[0] / n, p[1] / n, p[2] / n, p[3] / n
        a[0, 0], a[0, 1], a[0, 2] = e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3, 2 * (e1 * e2 - e0 * e3), 2 * (e1 * e3 + e0 * e2)
        a[1, 0], a[1, 1], a[1, 2] = 2 * (e1 * e2 + e0 * e3), e0 * e0 - e1 * e1 + e2 * e2 - e3 * e3, 2 * (e2 * e3 - e0 * e1)
        a[2, 0], a[2, 1], a[2, 2] = 2 * (e1 * e3 - e0 * e2), 2 * (e2 * e3 + e0 * e1), e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3
        return
    cx, cy, cz = np.cos(p[0]), np.cos(p[1]), np.cos(p[2])
    sx, sy, sz = np.sin(p[0]), np.sin(p[1]), np.sin(p[2])
    a[0, 0], a[0, 1], a[0, 2] = cy * cz, -cy * sz, sy
    a[1, 0], a[1, 1], a[1, 2] = cx * sz + sx * sy * cz, cx * cz - sx * sy * sz, -sx * cy
    a[2, 0], a[2, 1], a[2, 2] = sx * sz - cx * sy * cz, sx * cz + cx * sy * sz, cx * cy


@numba.njit(cache=True)
def _global_g(p, g):
    """G (3, n_rot) with ω_global = G ṗ: 2[−e, e0 I + S(e)] (Euler parameters) or [e_x, A_x e_y, A_xA_y e_z]."""
    if p.size == 4:
        e0, e1, e2, e3 = 2 * p[0], 2 * p[1], 2 * p[2], 2 * p[3]
        g[0, 0], g[0, 1], g[0, 2], g[0, 3] = -e1, e0, -e3, e2
        g[1, 0], g[1, 1], g[1, 2], g[1, 3] = -e2, e3, e0, -e1
        g[2, 0], g[2, 1], g[2, 2], g[2, 3] = -e3, -e2, e1, e0
        return
    cx, cy, sx, sy = np.cos(p[0]), np.cos(p[1]), np.sin(p[0]), np.sin(p[1])
    g[0, 0], g[0, 1], g[0, 2] = 1.0, 0.0, sy
    g[1, 0], g[1, 1], g[1, 2] = 0.0, cx, -sx * cy
    g[2, 0], g[2, 1], g[2, 2] = 0.0, sx, cx * cy


@numba.njit(cache=True)
def _to_lin(q, q_t, p_ref, pre, trans, rot, modal_obj, trans_lin, rot_lin, modal_lin, bus, bus_ref_t, n_lin,
            qm, g):
    """v = T(q) q̇ (module docstring); fills Q (3, 3) and G (k, 3, n_rot) for :func:`_from_lin`."""
    k, nr = p_ref.shape
    p = np.empty(nr)
    a = np.empty((3, 3))
    if bus >= 0:
        for j in range(nr):
            p[j] = p_ref[bus, j] + q[rot[bus, j]]
        _rotation(p, a)
        for i in range(3):
            for j in range(3):
                qm[i, j] = bus_ref_t[i, 0] * a[j, 0] + bus_ref_t[i, 1] * a[j, 1] + bus_ref_t[i, 2] * a[j, 2]
    else:
        qm[:, :] = 0.0
        for i in range(3):
            qm[i, i] = 1.0
    v = np.empty(n_lin)
    w = np.empty(3)
    for b in range(k):
        for j in range(nr):
            p[j] = p_ref[b, j] + q[rot[b, j]]
        _global_g(p, g[b])
        for i in range(3):
            s = 0.0
            for j in range(nr):
                s += g[b, i, j] * q_t[rot[b, j]]
            w[i] = s
        for i in range(3):
            v[trans_lin[b, i]] = qm[i, 0] * q_t[trans[b, 0]] + qm[i, 1] * q_t[trans[b, 1]] + qm[i, 2] * q_t[trans[b, 2]]
            a[0, i] = qm[i, 0] * w[0] + qm[i, 1] * w[1] + qm[i, 2] * w[2]
        for i in range(3):
            v[rot_lin[b, i]] = pre[b, i, 0] * a[0, 0] + pre[b, i, 1] * a[0, 1] + pre[b, i, 2] * a[0, 2]
    for i in range(modal_obj.size):
        v[modal_lin[i]] = q_t[modal_obj[i]]
    return v


@numba.njit(cache=True)
def _from_lin(y, qm, g, pre, trans, rot, modal_obj, trans_lin, rot_lin, modal_lin, n):
    """f = −T(q)ᵀ y on the object's coordinates."""
    k, _, nr = g.shape
    f = np.empty(n)
    z = np.empty(3)
    r = np.empty(3)
    for b in range(k):
        for i in range(3):
            f[trans[b, i]] = -(qm[0, i] * y[trans_lin[b, 0]] + qm[1, i] * y[trans_lin[b, 1]]
                               + qm[2, i] * y[trans_lin[b, 2]])
            r[i] = pre[b, 0, i] * y[rot_lin[b, 0]] + pre[b, 1, i] * y[rot_lin[b, 1]] + pre[b, 2, i] * y[rot_lin[b, 2]]
        for i in range(3):
            z[i] = qm[0, i] * r[0] + qm[1, i] * r[1] + qm[2, i] * r[2]
        for j in range(nr):
            f[rot[b, j]] = -(g[b, 0, j] * z[0] + g[b, 1, j] * z[1] + g[b, 2, j] * z[2])
    for i in range(modal_obj.size):
        f[modal_obj[i]] = -y[modal_lin[i]]
    return f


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
        self._trans, self._rot = np.array(trans, np.int64), np.array(rot, np.int64)
        self._p_ref, self._pre = np.array(p_ref), np.array(pre)
        self._modal_obj = np.concatenate(modal_obj).astype(np.int64)
        self._modal_lin = np.concatenate(modal_lin).astype(np.int64)
        sizes_lin = [6 + (d.n_modes if h.flexible else 0) for h, d in zip(handles, structure.bodies, strict=True)]
        starts_lin = np.concatenate([[0], np.cumsum(sizes_lin)[:-1]]).astype(np.int64)
        self._trans_lin = starts_lin[:, None] + np.arange(3)
        self._rot_lin = starts_lin[:, None] + np.arange(3, 6)
        # a held body (or none free to turn) keeps Q = I; else the bus body's rotation turns the map back
        self._bus = -1 if len(structure.ground) else int(structure.bus)
        self._bus_ref_t = frame_rotation(self._p_ref[self._bus]) if self._bus >= 0 else np.eye(3)
        self._qm, self._g = np.eye(3), np.zeros((len(sizes), 3, self._p_ref.shape[1]))
        # one product with the whole matrix, its upper triangle packed column by column (BLAS dspmv), where that
        # is cheaper than two with U (r close to the coordinates); the packed half is what each call reads
        if start * (start + 1) < 4 * u.size:
            c_lin = (u * self.c) @ u.T
            # row by row of the lower triangle = column by column of the upper one (the matrix is symmetric)
            self._c_packed = np.ascontiguousarray(c_lin[np.tril_indices(start)])
        else:
            self._c_packed = None
        holder["damper"] = self

    def force(self, q: np.ndarray, q_t: np.ndarray) -> np.ndarray:
        """Generalized damping force −T(q)ᵀ U diag(c) Uᵀ T(q) q̇ on the object's coordinates (module docstring)."""
        ix = (self._trans, self._rot, self._modal_obj, self._trans_lin, self._rot_lin, self._modal_lin)
        v = _to_lin(q, q_t, self._p_ref, self._pre, *ix, self._bus, self._bus_ref_t, self._n_lin, self._qm, self._g)
        if self._c_packed is not None:
            y = blas.dspmv(self._n_lin, 1.0, self._c_packed, v, lower=0)
        else:
            y = self.u @ (self.c * (self.ut @ v))
        return _from_lin(y, self._qm, self._g, self._pre, *ix, self.n)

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
