r"""All actuator forces through one vectorized Exudyn call per update (connector actuator paths).

The controlled force u_i of actuator i acts along the back-plane's body-fixed axis a_i, +u_i on the mirror
point and −u_i on the reaction node, as the SPOINT MPC loads them (study §2). The generalized forces of all pairs are
formed in numpy from the current configuration and written into the ``forceVector`` of one massless
``ObjectGenericODE2`` spanning the bodies concerned (``docs/design/exudyn.md`` §5, "one-call load APIs"),
instead of one connector-offset update per actuator.

For a body with frame (R, A), rotation parameters θ with :math:`\omega_{local} = \bar G(\theta)\dot\theta`
and a point at body-frame position :math:`x + \Psi\zeta` loaded by the global force F, the virtual work
:math:`\delta W = F^T\delta p` with :math:`p = R + A(x + \Psi\zeta)` gives

.. math:: Q_R = F, \qquad Q_\theta = \bar G^T \big((x + \Psi\zeta) \times A^T F\big), \qquad
          Q_\zeta = \Psi^T A^T F,

with :math:`F = A_b a_i u_i` on the mirror point and −F on the back-plane point: the axis is body-fixed. The
forces are evaluated at the configuration of the update and held (zero-order hold) until the next one; over
a control sample attitude and lever arms change by about ω·T relative, far below the force resolution.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp

from activemirror.exudyn_model._exudyn import ObjectGenericODE2, VObjectGenericODE2

try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency
    numba = None

__all__ = ["ActuatorLoads", "local_g_matrix"]

logger = logging.getLogger(__name__)


def local_g_matrix(params: np.ndarray) -> np.ndarray:
    r"""Ḡ with :math:`\omega_{local} = \bar G\dot\theta`: Euler parameters (3 × 4) or Rxyz angles (3 × 3).

    Euler parameters (e0, e1, e2, e3): :math:`\bar G = 2[-e,\; e_0 I - S(e)]`, e = (e1, e2, e3) (Shabana,
    *Dynamics of Multibody Systems*, eq. 2.112; Exudyn's ``EP2Glocal``). Tait–Bryan xyz angles with
    :math:`A = A_x A_y A_z`: :math:`\omega = e_x\dot\theta_x + A_x e_y\dot\theta_y + A_xA_y e_z\dot\theta_z`
    in the global frame, :math:`\bar G = A^T G`.
    """
    p = np.asarray(params, float)
    if p.size == 4:
        e0, e1, e2, e3 = (2.0 * p).tolist()
        return np.array([[-e1, e0, e3, -e2], [-e2, -e3, e0, e1], [-e3, e2, -e1, e0]])
    cx, cy, cz = np.cos(p)
    sx, sy, sz = np.sin(p)
    ax = np.array([[1.0, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ay = np.array([[cy, 0, sy], [0, 1.0, 0], [-sy, 0, cy]])
    az = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1.0]])
    g = np.column_stack([[1.0, 0, 0], ax[:, 1], (ax @ ay)[:, 2]])
    return (ax @ ay @ az).T @ g


def add_load_object(exu, mbs, structure, handles, n_rotation: int):
    """Add the force-carrying ``ObjectGenericODE2`` (before ``Assemble``); return it, or None without actuators.

    It spans the rigid-body node (``n_rotation`` + 3 coordinates) and the modal node of every body an
    actuator acts on, with an empty (sparse, all-zero) mass matrix and no stiffness or damping.
    """
    acts = structure.actuators
    if acts.n == 0:
        return None
    nodes, n = [], 0
    for b in sorted(set(np.r_[acts.mirror_body, acts.base_body].astype(int).tolist())):
        h = handles[b]
        nodes.append(h.node_rigid)
        n += 3 + n_rotation
        if h.flexible:
            nodes.append(h.node_modal)
            n += structure.bodies[b].n_modes
    empty = exu.MatrixContainer()
    empty.SetWithSparseMatrix(sp.csr_matrix((n, n)), useDenseMatrix=False)
    return mbs.AddObject(ObjectGenericODE2(nodeNumbers=nodes, massMatrix=empty, forceVector=[0.0] * n,
                                           visualization=VObjectGenericODE2(show=False)))


def _rotations(p: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices of n Euler-parameter rows (normalised here) or Rxyz-angle rows (A = AxAyAz)."""
    n = p.shape[0]
    if p.shape[1] == 4:
        e0, e1, e2, e3 = (p / np.sqrt(np.einsum("ij,ij->i", p, p))[:, None]).T
        a = [e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3, 2 * (e1 * e2 - e0 * e3), 2 * (e1 * e3 + e0 * e2),
             2 * (e1 * e2 + e0 * e3), e0 * e0 - e1 * e1 + e2 * e2 - e3 * e3, 2 * (e2 * e3 - e0 * e1),
             2 * (e1 * e3 - e0 * e2), 2 * (e2 * e3 + e0 * e1), e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3]
    else:
        (cx, cy, cz), (sx, sy, sz) = np.cos(p).T, np.sin(p).T
        a = [cy * cz, -cy * sz, sy, sx * sy * cz + cx * sz, cx * cz - sx * sy * sz, -sx * cy,
             sx * sz - cx * sy * cz, cx * sy * sz + sx * cz, cx * cy]
    return np.stack(a, axis=1).reshape(n, 3, 3)


def _g_matrices(p: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(n, 3, n_rot) Ḡ of :func:`local_g_matrix` for n rows of rotation parameters (``a``: their rotations)."""
    n = p.shape[0]
    if p.shape[1] == 4:
        e0, e1, e2, e3 = (2.0 * p).T
        g = [-e1, e0, e3, -e2, -e2, -e3, e0, e1, -e3, e2, -e1, e0]
        return np.stack(g, axis=1).reshape(n, 3, 4)
    (cx, cy, _), (sx, sy, _) = np.cos(p).T, np.sin(p).T
    zero, one = np.zeros(n), np.ones(n)
    g = np.stack([one, zero, zero, zero, cx, sx, sy, -sx * cy, cx * cy], axis=1).reshape(n, 3, 3)
    g = np.transpose(g, (0, 2, 1))        # columns e_x, A_x e_y, A_x A_y e_z (global ω per angle rate)
    return np.einsum("nji,njk->nik", a, g)


def _kernel_source(q, force, body, slots, x0, axis, psi, out):  # pragma: no cover - compiled by numba
    """Compiled :meth:`ActuatorLoads.generalized_force` (same formulas, loops instead of array operations)."""
    n_u = body.shape[0]
    n_a = force.shape[0]
    rot = np.zeros((n_u, 3, 3))
    gmat = np.zeros((n_u, 3, 4))
    for j in range(n_u):
        r0, n_rot = body[j, 0], body[j, 1]
        if n_rot == 4:
            e0, e1, e2, e3 = q[r0 + 3], q[r0 + 4], q[r0 + 5], q[r0 + 6]
            s = 1.0 / np.sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
            g = ((-e1, e0, e3, -e2), (-e2, -e3, e0, e1), (-e3, e2, -e1, e0))
            for r in range(3):
                for c in range(4):
                    gmat[j, r, c] = 2.0 * g[r][c]
            e0, e1, e2, e3 = e0 * s, e1 * s, e2 * s, e3 * s
            rot[j, 0, 0] = e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3
            rot[j, 0, 1] = 2 * (e1 * e2 - e0 * e3)
            rot[j, 0, 2] = 2 * (e1 * e3 + e0 * e2)
            rot[j, 1, 0] = 2 * (e1 * e2 + e0 * e3)
            rot[j, 1, 1] = e0 * e0 - e1 * e1 + e2 * e2 - e3 * e3
            rot[j, 1, 2] = 2 * (e2 * e3 - e0 * e1)
            rot[j, 2, 0] = 2 * (e1 * e3 - e0 * e2)
            rot[j, 2, 1] = 2 * (e2 * e3 + e0 * e1)
            rot[j, 2, 2] = e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3
        else:
            cx, cy, cz = np.cos(q[r0 + 3]), np.cos(q[r0 + 4]), np.cos(q[r0 + 5])
            sx, sy, sz = np.sin(q[r0 + 3]), np.sin(q[r0 + 4]), np.sin(q[r0 + 5])
            a = ((cy * cz, -cy * sz, sy), (sx * sy * cz + cx * sz, cx * cz - sx * sy * sz, -sx * cy),
                 (sx * sz - cx * sy * cz, cx * sy * sz + sx * cz, cx * cy))
            gg = ((1.0, 0.0, sy), (0.0, cx, -sx * cy), (0.0, sx, cx * cy))  # columns e_x, A_x e_y, A_x A_y e_z
            for r in range(3):
                for c in range(3):
                    rot[j, r, c] = a[r][c]
            for r in range(3):
                for c in range(3):
                    v = 0.0
                    for k in range(3):
                        v += rot[j, k, r] * gg[k][c]
                    gmat[j, r, c] = v
    fsum = np.zeros((n_u, 3))
    torque = np.zeros((n_u, 3))
    fb = np.zeros(3)
    fg = np.zeros(3)
    fl = np.zeros(3)
    x = np.zeros(3)
    for i in range(n_a):
        u = force[i]
        if u == 0.0:
            continue
        jb = slots[1, i]
        for r in range(3):
            fb[r] = axis[i, r] * u
        for r in range(3):
            fg[r] = rot[jb, r, 0] * fb[0] + rot[jb, r, 1] * fb[1] + rot[jb, r, 2] * fb[2]
        for side in range(2):
            j = slots[side, i]
            sign = 1.0 if side == 0 else -1.0
            for r in range(3):   # the force on this side's point, in its body frame
                fl[r] = sign * (rot[j, 0, r] * fg[0] + rot[j, 1, r] * fg[1] + rot[j, 2, r] * fg[2])
                fsum[j, r] += sign * fg[r]
            m, q0, o0 = body[j, 3], body[j, 2], body[j, 5]
            for r in range(3):
                v = x0[side, i, r]
                for k in range(m):
                    v += psi[side, i, r, k] * q[q0 + k]
                x[r] = v
            for k in range(m):
                out[o0 + k] += psi[side, i, 0, k] * fl[0] + psi[side, i, 1, k] * fl[1] + psi[side, i, 2, k] * fl[2]
            torque[j, 0] += x[1] * fl[2] - x[2] * fl[1]
            torque[j, 1] += x[2] * fl[0] - x[0] * fl[2]
            torque[j, 2] += x[0] * fl[1] - x[1] * fl[0]
    for j in range(n_u):
        lt, n_rot = body[j, 4], body[j, 1]
        for r in range(3):
            out[lt + r] += fsum[j, r]
        for c in range(n_rot):
            out[lt + 3 + c] += gmat[j, 0, c] * torque[j, 0] + gmat[j, 1, c] * torque[j, 1] + gmat[j, 2, c] * torque[j, 2]


_KERNEL = []


def _compiled():
    """The numba-compiled kernel (compiled at first use, cached on disk), or None without numba."""
    if not _KERNEL:
        _KERNEL.append(None if numba is None else numba.njit(cache=True)(_kernel_source))
    return _KERNEL[0]


def _cross(x: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Row-wise x_i × f_i of two (k, 3) arrays."""
    return np.column_stack([x[:, 1] * f[:, 2] - x[:, 2] * f[:, 1], x[:, 2] * f[:, 0] - x[:, 0] * f[:, 2],
                            x[:, 0] * f[:, 1] - x[:, 1] * f[:, 0]])


class ActuatorLoads:
    """Generalized forces of all actuator force pairs, written with one ``SetObjectParameter`` call.

    All actuators are handled at once (no loop over bodies or actuators): the point rows of every mirror and
    back-plane point form one sparse (n_obj × 6 n_a) matrix Ψ, so that the deformations Ψᵀq and the modal
    forces Ψ[f_m; −f_b] are one product each, and per-body sums are small dense products.

    Parameters
    ----------
    system : ExudynSystem
        Assembled, with the load object (:func:`add_load_object`) and the output point sets.
    """

    def __init__(self, system):
        self.system = system
        self.obj = system.load_object
        acts = system.structure.actuators
        n_a = acts.n
        self.n_actuators = n_a
        ltg = np.asarray(system.mbs.systemData.GetObjectLTGODE2(self.obj), dtype=np.int64)
        self._ltg = ltg
        self.n_coordinates = ltg.size
        position = np.full(int(ltg.max()) + 1, -1, dtype=np.int64)
        position[ltg] = np.arange(ltg.size)
        used = sorted(set(np.r_[acts.mirror_body, acts.base_body].astype(int).tolist()))
        slot = {b: k for k, b in enumerate(used)}
        rigid = np.array([np.asarray(system.bodies[b].rigid_coords) for b in used])
        self._rot_global = rigid[:, 3:]                   # (n_u, n_rot) in the total coordinates
        self._t_local = position[rigid[:, :3]]            # (n_u, 3) in the object's coordinates
        self._r_local = position[rigid[:, 3:]]
        self._mirror = np.array([slot[int(b)] for b in acts.mirror_body])
        self._base = np.array([slot[int(b)] for b in acts.base_body])
        self._x = np.zeros((2, n_a, 3))                   # reference body-frame points: mirror, base
        self._axis = np.zeros((n_a, 3))                   # actuator axis in the base frame
        rows, cols, vals = [], [], []
        for (mb, bb), (idx, axis_local) in system._out["act_groups"].items():
            self._axis[idx] = axis_local
            for side, key, body in ((0, f"act_m{mb}_{bb}", mb), (1, f"act_n{mb}_{bb}", bb)):
                _, x, psi = system._out[key]
                self._x[side, idx] = x
                if psi is None:
                    continue
                modal = position[np.asarray(system.bodies[body].modal_coords)]
                c = (3 * (side * n_a + idx))[:, None] + np.arange(3)       # columns of the points' xyz
                r, k = np.meshgrid(np.arange(psi.shape[0]), modal, indexing="ij")
                rows.append(k.ravel())
                cols.append(np.repeat(c.ravel(), modal.size))
                vals.append(psi.ravel())
        self._psi = sp.csr_matrix((np.concatenate(vals) if vals else np.zeros(0),
                                   (np.concatenate(rows) if rows else np.zeros(0, int),
                                    np.concatenate(cols) if cols else np.zeros(0, int))),
                                  shape=(ltg.size, 6 * n_a))
        self._psi_t = self._psi.T.tocsr()
        n_u = len(used)
        self._sum_m = sp.csr_matrix((np.ones(n_a), (self._mirror, np.arange(n_a))), shape=(n_u, n_a))
        self._sum_b = sp.csr_matrix((np.ones(n_a), (self._base, np.arange(n_a))), shape=(n_u, n_a))
        self._kernel_data = self._pack(system, used, position)

    def _pack(self, system, used, position) -> tuple:
        """Flat arrays of the compiled kernel: per body frame/modal indices, per actuator side points and rows."""
        n_a = self.n_actuators
        n_u = len(used)
        handles = [system.bodies[b] for b in used]
        m_max = max([h.modal_coords.size for h in handles] + [1])
        body = np.zeros((n_u, 6), dtype=np.int64)   # rigid start, n_rot, modal start, m, local rigid, local modal
        for j, h in enumerate(handles):
            rc = np.asarray(h.rigid_coords)
            mc = np.asarray(h.modal_coords)
            body[j] = [rc[0], rc.size - 3, mc[0] if mc.size else 0, mc.size, position[rc[0]],
                       position[mc[0]] if mc.size else 0]
        psi = np.zeros((2, n_a, 3, m_max))
        for (mb, bb), (idx, _) in system._out["act_groups"].items():
            for side, key in ((0, f"act_m{mb}_{bb}"), (1, f"act_n{mb}_{bb}")):
                rows = system._out[key][2]
                if rows is not None:
                    psi[side, idx, :, :rows.shape[1]] = rows.reshape(idx.size, 3, -1)
        slots = np.stack([self._mirror, self._base]).astype(np.int64)
        return body, slots, np.ascontiguousarray(self._x), np.ascontiguousarray(self._axis), psi

    def generalized_force(self, q_total: np.ndarray, force: np.ndarray) -> np.ndarray:
        """(n_coordinates,) generalized forces of the axial forces ``force`` [N] (+ on the mirror) at ``q_total``.

        Compiled (:func:`_kernel_source`, numba) when numba is available, else :meth:`generalized_force_numpy`.
        """
        kernel = _compiled()
        if kernel is None:
            return self.generalized_force_numpy(q_total, force)
        out = np.zeros(self.n_coordinates)
        kernel(np.ascontiguousarray(q_total, dtype=np.float64), np.ascontiguousarray(force, dtype=np.float64),
               *self._kernel_data, out)
        return out

    def generalized_force_numpy(self, q_total: np.ndarray, force: np.ndarray) -> np.ndarray:
        """The same as :meth:`generalized_force` with numpy array operations only."""
        params = q_total[self._rot_global]
        a = _rotations(params)
        x = self._x + (self._psi_t @ q_total[self._ltg]).reshape(2, -1, 3)      # deformed points, body frames
        f_b = self._axis * force[:, None]                                   # on the mirror, base frame
        a_b = a[self._base]
        f_glob = np.einsum("kij,kj->ki", a_b, f_b)
        f_m = np.einsum("kji,kj->ki", a[self._mirror], f_glob)                # the same forces, mirror frame
        out = self._psi @ np.concatenate([f_m.ravel(), -f_b.ravel()])
        out[self._t_local] += self._sum_m @ f_glob - self._sum_b @ f_glob
        torque = self._sum_m @ _cross(x[0], f_m) - self._sum_b @ _cross(x[1], f_b)
        out[self._r_local] += np.einsum("nri,nr->ni", _g_matrices(params, a), torque)
        return out

    def apply(self, force: np.ndarray, q_total: np.ndarray | None = None) -> None:
        """Write the generalized forces of ``force`` [N] at ``q_total`` (default: the current state)."""
        qt = self.system.q_total() if q_total is None else q_total
        self.system.mbs.SetObjectParameter(self.obj, "forceVector", self.generalized_force(qt, np.asarray(force, float)))
