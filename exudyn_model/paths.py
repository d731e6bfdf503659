r"""Actuator paths and forces of a mirror/back-plane group in one compiled Exudyn user function.

All paths between the bodies of one connected mirror/back-plane group are a single ``ObjectGenericODE2``
(no mass, stiffness or damping of its own) whose ``forceUserFunction`` evaluates in one numba kernel, for
every actuator i with path frame E_i (body-fixed: :math:`E_i = A_b F_i`; "cartesian": fixed globally), the
spring :math:`f_i = -K d_i - C\dot d_i` (K = diag(k_t, k_t, k_a), C = diag(c_t, c_t, c_a)) and the force u_i:

.. math:: d_i = E_i^T (p_{m,i} - p_{b,i}), \qquad s_i = a_i^T\big(A_b^T(p_{m,i} - p_{n,i}) - r_{0,i}\big)

at the points :math:`p = R + A(x + \Psi\zeta)`: p_m the mirror node, p_b the spring's base point (coincident
with p_m, rigid with the base node: the element's kinematics), p_n the base node and r_0 its rest offset to the
mirror node in the base frame (the MPC takes the reaction's translation alone: s is the measured SPOINT).
E_i f_i acts on p_m and its opposite on p_b; E_i e_3 u_i on p_m and its opposite on p_n, so that grids apart
across the axis give the pair the MPC's moment. Generalized forces by virtual work (:mod:`.actuation`), plus
for body-fixed frames the torque :math:`y \times F_iKd_i` (:math:`y = A_b^T(p_m - p_b)`), so the spring derives
from :math:`\tfrac12\sum d_i^TKd_i`. Grids on the axis: :math:`p_n + A_b r_0 = p_b`, one point. The forces u
are a plain array the kernel reads; Exudyn differentiates the user force numerically for its Jacobian. Why
this formulation: ``docs/design/exudyn.md`` §9.4.
"""

from __future__ import annotations

import logging

import numba
import numpy as np
import scipy.sparse as sp

from activemirror.exudyn_model._exudyn import ObjectGenericODE2, VObjectGenericODE2
from activemirror.exudyn_model.structure import actuator_frame

__all__ = ["ActuatorPaths", "add_path_objects"]

logger = logging.getLogger(__name__)


def _frame_rotation_source(q, r0, n_rot, rot, gmat):  # pragma: no cover - compiled by numba
    """Rotation matrix ``rot`` (3, 3) and Ḡ ``gmat`` (3, n_rot) of the body frame whose rotation parameters start
    at ``q[r0 + 3]``: Euler parameters (normalised for A) or Tait–Bryan xyz angles (:func:`.actuation.local_g_matrix`)."""
    if n_rot == 4:
        e0, e1, e2, e3 = q[r0 + 3], q[r0 + 4], q[r0 + 5], q[r0 + 6]
        g = ((-e1, e0, e3, -e2), (-e2, -e3, e0, e1), (-e3, e2, -e1, e0))
        for r in range(3):
            for c in range(4):
                gmat[r, c] = 2.0 * g[r][c]
        s = 1.0 / np.sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
        e0, e1, e2, e3 = e0 * s, e1 * s, e2 * s, e3 * s
        rot[0, 0] = e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3
        rot[0, 1] = 2 * (e1 * e2 - e0 * e3)
        rot[0, 2] = 2 * (e1 * e3 + e0 * e2)
        rot[1, 0] = 2 * (e1 * e2 + e0 * e3)
        rot[1, 1] = e0 * e0 - e1 * e1 + e2 * e2 - e3 * e3
        rot[1, 2] = 2 * (e2 * e3 - e0 * e1)
        rot[2, 0] = 2 * (e1 * e3 - e0 * e2)
        rot[2, 1] = 2 * (e2 * e3 + e0 * e1)
        rot[2, 2] = e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3
    else:
        cx, cy, cz = np.cos(q[r0 + 3]), np.cos(q[r0 + 4]), np.cos(q[r0 + 5])
        sx, sy, sz = np.sin(q[r0 + 3]), np.sin(q[r0 + 4]), np.sin(q[r0 + 5])
        a = ((cy * cz, -cy * sz, sy), (sx * sy * cz + cx * sz, cx * cz - sx * sy * sz, -sx * cy),
             (sx * sz - cx * sy * cz, cx * sy * sz + sx * cz, cx * cy))
        gg = ((1.0, 0.0, sy), (0.0, cx, -sx * cy), (0.0, sx, cx * cy))
        for r in range(3):
            for c in range(3):
                rot[r, c] = a[r][c]
        for r in range(3):
            for c in range(3):
                val = 0.0
                for k in range(3):
                    val += a[k][r] * gg[k][c]
                gmat[r, c] = val


_frame_rotation = _frame_rotation_source     # replaced by its compiled version in _compiled()


def _body_frames_source(q, v, body, rot, gmat, omega):  # pragma: no cover - compiled by numba
    """Per body j of ``body`` (rows: rigid start, rotation parameters, ...): its rotation ``rot[j]``, the
    matrix ``gmat[j]`` (ω = G θ̇, body frame) of :func:`_frame_rotation_source`, and ``omega[j]`` = G θ̇ at the
    velocities ``v`` (shared by the path and joint kernels)."""
    for j in range(body.shape[0]):
        r0, n_rot = body[j, 0], body[j, 1]
        _frame_rotation(q, r0, n_rot, rot[j], gmat[j])
        for r in range(3):
            val = 0.0
            for c in range(n_rot):
                val += gmat[j, r, c] * v[r0 + 3 + c]
            omega[j, r] = val


_body_frames = _body_frames_source           # replaced by its compiled version in _kernels()


def _point_source(q, x0, psi, side, i, q0, m, out):  # pragma: no cover - compiled by numba
    """Body-frame point x0 + Ψζ of actuator ``i``'s ``side`` into ``out`` (3,), the three sums side by side."""
    a0, a1, a2 = x0[side, i, 0], x0[side, i, 1], x0[side, i, 2]
    for k in range(m):
        qk = q[q0 + k]
        a0 += psi[side, i, 0, k] * qk
        a1 += psi[side, i, 1, k] * qk
        a2 += psi[side, i, 2, k] * qk
    out[0], out[1], out[2] = a0, a1, a2


_point = _point_source


def _measure_kernel_source(q, body, slots, x0, axis, psi, out):  # pragma: no cover - compiled by numba
    r"""Axial displacements :math:`s_i = a_i^T A_b^T (p_{m,i} - p_{b,i})` of one group's actuators into ``out``.

    :math:`a_i` is the actuator axis in the back-plane frame, the points :math:`p = R + A(x + \Psi\zeta)` at
    the total object coordinates q (the measured quantity of :meth:`.system.ExudynSystem.actuator_displacement`;
    called with the sensed base point, the base node offset by r_0 in its frame).
    """
    n_u = body.shape[0]
    rot = np.zeros((n_u, 3, 3))
    gmat = np.zeros((3, 4))
    for j in range(n_u):
        _frame_rotation(q, body[j, 0], body[j, 1], rot[j], gmat)
    x = np.zeros(3)
    dp = np.zeros(3)
    for i in range(slots.shape[1]):
        for side in range(2):
            j = slots[side, i]
            _point(q, x0, psi, side, i, body[j, 2], body[j, 3], x)
            r0 = body[j, 0]
            for r in range(3):
                pr = q[r0 + r] + rot[j, r, 0] * x[0] + rot[j, r, 1] * x[1] + rot[j, r, 2] * x[2]
                dp[r] = pr if side == 0 else dp[r] - pr
        jb = slots[1, i]
        val = 0.0
        for c in range(3):
            val += axis[i, c] * (rot[jb, 0, c] * dp[0] + rot[jb, 1, c] * dp[1] + rot[jb, 2, c] * dp[2])
        out[i] = val


def _path_kernel_source(q_local, q_ref, v, force_all, idx, body, slots, x0, frame, body_fixed, kdiag, cdiag, psi,
                        out):  # pragma: no cover - compiled by numba
    """Generalized forces (object coordinates) of all paths of one group at q = q_ref + q_local, velocities v.

    Each sum runs in the same order as a plain row-by-row loop; the rows of a point (and its velocity) are
    accumulated side by side so that the six sums are independent (instruction-level parallelism, bit for
    bit the result of one sum after the other). Side 0 of ``x0``/``psi``/``slots`` is the mirror node, side 1
    the spring's base point; where ``slots[2, i]`` is set, the reaction of the controlled force acts on the base
    node (side 2 of ``x0``, ``psi``) instead of the spring's base point. ``out`` is overwritten.
    """
    n_u = body.shape[0]
    n_a = idx.shape[0]
    q = q_ref + q_local
    out[:] = 0.0
    rot = np.zeros((n_u, 3, 3))
    gmat = np.zeros((n_u, 3, 4))
    omega = np.zeros((n_u, 3))       # angular velocity, body frame
    _body_frames(q, v, body, rot, gmat, omega)
    fsum = np.zeros((n_u, 3))
    torque = np.zeros((n_u, 3))
    xl = np.zeros((2, 3))            # deformed points, body frames
    p = np.zeros((2, 3))             # global positions
    pv = np.zeros((2, 3))            # global velocities
    e = np.zeros((3, 3))             # path frame, global
    xd = np.zeros(3)
    dp, dv, wg = np.zeros(3), np.zeros(3), np.zeros(3)   # per-actuator work arrays, allocated once
    kd, floc, f, fl = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
    yb, gk = np.zeros(3), np.zeros(3)
    for i in range(n_a):
        for side in range(2):
            j = slots[side, i]
            m, q0 = body[j, 3], body[j, 2]
            a0, a1, a2 = x0[side, i, 0], x0[side, i, 1], x0[side, i, 2]
            b0 = b1 = b2 = 0.0
            for k in range(m):
                qk, vk = q[q0 + k], v[q0 + k]
                c0, c1, c2 = psi[side, i, 0, k], psi[side, i, 1, k], psi[side, i, 2, k]
                a0 += c0 * qk
                a1 += c1 * qk
                a2 += c2 * qk
                b0 += c0 * vk
                b1 += c1 * vk
                b2 += c2 * vk
            xl[side, 0], xl[side, 1], xl[side, 2] = a0, a1, a2
            xd[0], xd[1], xd[2] = b0, b1, b2
            w0, w1, w2 = omega[j, 0], omega[j, 1], omega[j, 2]
            lv0 = w1 * xl[side, 2] - w2 * xl[side, 1] + xd[0]
            lv1 = w2 * xl[side, 0] - w0 * xl[side, 2] + xd[1]
            lv2 = w0 * xl[side, 1] - w1 * xl[side, 0] + xd[2]
            r0 = body[j, 0]
            for r in range(3):
                p[side, r] = q[r0 + r] + rot[j, r, 0] * xl[side, 0] + rot[j, r, 1] * xl[side, 1] + rot[j, r, 2] * xl[side, 2]
                pv[side, r] = v[r0 + r] + rot[j, r, 0] * lv0 + rot[j, r, 1] * lv1 + rot[j, r, 2] * lv2
        jb = slots[1, i]
        for r in range(3):
            dp[r] = p[0, r] - p[1, r]
            dv[r] = pv[0, r] - pv[1, r]
        if body_fixed:
            for r in range(3):
                for c in range(3):
                    e[r, c] = rot[jb, r, 0] * frame[i, 0, c] + rot[jb, r, 1] * frame[i, 1, c] + rot[jb, r, 2] * frame[i, 2, c]
            for r in range(3):
                wg[r] = rot[jb, r, 0] * omega[jb, 0] + rot[jb, r, 1] * omega[jb, 1] + rot[jb, r, 2] * omega[jb, 2]
            dv[0] -= wg[1] * dp[2] - wg[2] * dp[1]
            dv[1] -= wg[2] * dp[0] - wg[0] * dp[2]
            dv[2] -= wg[0] * dp[1] - wg[1] * dp[0]
        else:
            for r in range(3):
                for c in range(3):
                    e[r, c] = frame[i, r, c]
        for c in range(3):
            d = e[0, c] * dp[0] + e[1, c] * dp[1] + e[2, c] * dp[2]
            dd = e[0, c] * dv[0] + e[1, c] * dv[1] + e[2, c] * dv[2]
            kd[c] = kdiag[c] * d
            floc[c] = -kd[c] - cdiag[i, c] * dd
        floc[2] += force_all[idx[i]]
        # f: on the mirror point, global
        for r in range(3):
            f[r] = e[r, 0] * floc[0] + e[r, 1] * floc[1] + e[r, 2] * floc[2]
        for side in range(2):
            j = slots[side, i]
            sign = 1.0 if side == 0 else -1.0
            for r in range(3):
                fl[r] = sign * (rot[j, 0, r] * f[0] + rot[j, 1, r] * f[1] + rot[j, 2, r] * f[2])
            m, o0 = body[j, 3], body[j, 2]
            f0, f1, f2 = fl[0], fl[1], fl[2]
            for k in range(m):
                out[o0 + k] += psi[side, i, 0, k] * f0 + psi[side, i, 1, k] * f1 + psi[side, i, 2, k] * f2
            for r in range(3):
                fsum[j, r] += sign * f[r]
            torque[j, 0] += xl[side, 1] * fl[2] - xl[side, 2] * fl[1]
            torque[j, 1] += xl[side, 2] * fl[0] - xl[side, 0] * fl[2]
            torque[j, 2] += xl[side, 0] * fl[1] - xl[side, 1] * fl[0]
        if body_fixed:                # the spring frame turns with the back-plane: torque y × F_i K d
            for r in range(3):
                yb[r] = rot[jb, 0, r] * dp[0] + rot[jb, 1, r] * dp[1] + rot[jb, 2, r] * dp[2]
                gk[r] = frame[i, r, 0] * kd[0] + frame[i, r, 1] * kd[1] + frame[i, r, 2] * kd[2]
            torque[jb, 0] += yb[1] * gk[2] - yb[2] * gk[1]
            torque[jb, 1] += yb[2] * gk[0] - yb[0] * gk[2]
            torque[jb, 2] += yb[0] * gk[1] - yb[1] * gk[0]
    for i in range(n_a):      # reactions apart: −E_i e_3 u moves from the spring's base point to the base node
        u = force_all[idx[i]]
        if slots[2, i] == 0 or u == 0.0:
            continue
        jb = slots[1, i]
        m, o0 = body[jb, 3], body[jb, 2]
        for r in range(3):    # the force on the base, its frame
            if body_fixed:
                fl[r] = -u * frame[i, r, 2]
            else:
                fl[r] = -u * (rot[jb, 0, r] * frame[i, 0, 2] + rot[jb, 1, r] * frame[i, 1, 2]
                              + rot[jb, 2, r] * frame[i, 2, 2])
        a0, a1, a2 = x0[2, i, 0] - x0[1, i, 0], x0[2, i, 1] - x0[1, i, 1], x0[2, i, 2] - x0[1, i, 2]
        f0, f1, f2 = fl[0], fl[1], fl[2]
        for k in range(m):
            qk = q[o0 + k]
            c0, c1, c2 = psi[2, i, 0, k] - psi[1, i, 0, k], psi[2, i, 1, k] - psi[1, i, 1, k], psi[2, i, 2, k] - psi[1, i, 2, k]
            a0 += c0 * qk
            a1 += c1 * qk
            a2 += c2 * qk
            out[o0 + k] += c0 * f0 + c1 * f1 + c2 * f2
        torque[jb, 0] += a1 * f2 - a2 * f1
        torque[jb, 1] += a2 * f0 - a0 * f2
        torque[jb, 2] += a0 * f1 - a1 * f0
    for j in range(n_u):
        r0, n_rot = body[j, 0], body[j, 1]
        for r in range(3):
            out[r0 + r] += fsum[j, r]
        for c in range(n_rot):
            out[r0 + 3 + c] += gmat[j, 0, c] * torque[j, 0] + gmat[j, 1, c] * torque[j, 1] + gmat[j, 2, c] * torque[j, 2]


_KERNEL = []


def _compiled():
    """The numba-compiled path kernel (compiled at first use, cached on disk)."""
    return _kernels()[0]


def _kernels():
    """(path kernel, measurement kernel), compiled at first use (cached on disk)."""
    global _frame_rotation, _point, _body_frames
    if not _KERNEL:
        _frame_rotation = numba.njit(cache=True)(_frame_rotation_source)
        _body_frames = numba.njit(cache=True)(_body_frames_source)
        _point = numba.njit(cache=True)(_point_source)
        _KERNEL.extend([numba.njit(cache=True)(_path_kernel_source), numba.njit(cache=True)(_measure_kernel_source)])
    return _KERNEL


def _groups(structure) -> list[list[int]]:
    """Actuator indices of each connected group of mirror/base bodies (one path object each)."""
    acts = structure.actuators
    parent = list(range(len(structure.bodies)))

    def find(b):
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        return b

    for m, b in zip(acts.mirror_body.tolist(), acts.base_body.tolist(), strict=True):
        parent[find(int(m))] = find(int(b))
    groups: dict = {}
    for i, m in enumerate(acts.mirror_body.tolist()):
        groups.setdefault(find(int(m)), []).append(i)
    return list(groups.values())


def add_path_objects(exu, mbs, structure, handles, n_rotation: int) -> list:
    """Add one path ``ObjectGenericODE2`` per group (before ``Assemble``); return [(object, actuators, bodies)]."""
    acts = structure.actuators
    out = []
    for idx in _groups(structure):
        used = sorted(set(acts.mirror_body[idx].tolist()) | set(acts.base_body[idx].tolist()))
        obj, holder = add_force_object(exu, mbs, structure, handles, used, n_rotation, "paths")
        out.append((obj, np.asarray(idx, dtype=np.int64), used, holder))
    return out


def add_force_object(exu, mbs, structure, handles, used, n_rotation: int, key: str) -> tuple[int, dict]:
    """One massless force ``ObjectGenericODE2`` on the rigid and modal nodes of the bodies ``used``.

    Its ``forceUserFunction`` calls ``holder[key].user_force`` (:func:`user_force_function`); the caller fills
    ``holder`` after ``Assemble``. Returns (object, holder).
    """
    nodes, n = [], 0
    for b in used:
        nodes.append(handles[b].node_rigid)
        n += 3 + n_rotation
        if handles[b].flexible:
            nodes.append(handles[b].node_modal)
            n += structure.bodies[b].n_modes
    empty = exu.MatrixContainer()
    empty.SetWithSparseMatrix(sp.csr_matrix((n, n)), useDenseMatrix=False)
    holder: dict = {}
    obj = mbs.AddObject(ObjectGenericODE2(nodeNumbers=nodes, massMatrix=empty,
                                          forceUserFunction=user_force_function(mbs, holder, key),
                                          visualization=VObjectGenericODE2(show=False)))
    return obj, holder


#: The compiled user functions read their object's coordinates from Exudyn's current state (numpy views,
#: indexed by the object's LTG map) instead of converting the Python lists Exudyn passes (two lists per call,
#: several calls per step). Exudyn evaluates every residual
#: and every column of its numerical Jacobian at the current state (the Jacobian perturbs that state), so both
#: are the same numbers; False: the lists.
STATE_VIEWS = True


def user_force_function(mbs, holder: dict, key: str):
    """The ``forceUserFunction`` of a compiled group object: ``holder[key].user_force(q, q_t)`` at the object's
    coordinates (:data:`STATE_VIEWS`)."""
    sd = mbs.systemData
    if STATE_VIEWS:
        def force(mbs_, t, item, q, q_t):
            g = holder[key]
            return g.user_force(sd.GetODE2Coordinates(copy=False)[g.ltg], sd.GetODE2Coordinates_t(copy=False)[g.ltg])
    else:
        def force(mbs_, t, item, q, q_t):
            return holder[key].user_force(q, q_t)
    return force


class _Group:
    """Kernel data of one path object (object-local coordinates)."""

    def __init__(self, system, obj, idx, used, holder, force):
        acts = system.structure.actuators
        self.obj = obj
        ltg = np.asarray(system.mbs.systemData.GetObjectLTGODE2(obj), dtype=np.int64)
        self.ltg = ltg
        self.q_ref = np.asarray(system._out["q_ref"])[ltg]
        position = {int(g): k for k, g in enumerate(ltg)}
        slot = {b: k for k, b in enumerate(used)}
        handles = [system.bodies[b] for b in used]
        m_max = max([h.modal_coords.size for h in handles] + [1])
        self.body = np.zeros((len(used), 4), dtype=np.int64)   # local rigid start, n_rot, local modal start, m
        for j, h in enumerate(handles):
            rc, mc = np.asarray(h.rigid_coords), np.asarray(h.modal_coords)
            self.body[j] = [position[int(rc[0])], rc.size - 3, position[int(mc[0])] if mc.size else 0, mc.size]
        n = idx.size
        self.idx = idx
        self.slots = np.stack([[slot[int(b)] for b in acts.mirror_body[idx]],     # the third row: reaction apart
                               [slot[int(b)] for b in acts.base_body[idx]], np.zeros(idx.size)]).astype(np.int64)
        self.x0 = np.zeros((3, n, 3))    # mirror node, spring's base point, base node
        self.psi = np.zeros((3, n, 3, m_max))
        self.frame = np.zeros((n, 3, 3))
        self.axis = np.zeros((n, 3))     # actuator axis in the back-plane frame (the measured direction)
        self.across = np.zeros(n, dtype=np.bool_)   # grids apart across the axis: the reaction on the base node
        self.r0 = np.zeros((n, 3))       # rest offset base node → mirror node, back-plane frame
        body_fixed = acts.formulation == "body"
        where = {int(a): k for k, a in enumerate(idx)}
        for (mb, bb), (gidx, axis_local) in system._out["act_groups"].items():
            for a_i, ax in zip(gidx.tolist(), axis_local, strict=True):
                if a_i not in where:
                    continue
                k = where[a_i]
                self.frame[k] = actuator_frame(ax if body_fixed else acts.axis[a_i])
                self.axis[k] = ax
            for side, key in ((0, f"act_m{mb}_{bb}"), (1, f"act_b{mb}_{bb}"), (2, f"act_n{mb}_{bb}")):
                _, x, rows = system._out[key]
                r0 = system._out[f"act_r{mb}_{bb}"]
                for r, a_i in enumerate(gidx.tolist()):
                    if a_i in where:
                        k = where[a_i]
                        if side == 2:
                            self.across[k] = bool(np.any(r0[r] != 0.0))
                            self.r0[k] = r0[r]
                        self.x0[side, k] = x[r]
                        if rows is not None:
                            self.psi[side, k, :, :rows.shape[1]] = rows[3 * r:3 * r + 3]
        self.body_fixed = bool(body_fixed)
        self.kdiag = np.array([acts.k_transverse, acts.k_transverse, acts.k_axial], float)
        c_t, c_a = acts.damping_of()
        self.cdiag = np.ascontiguousarray(np.column_stack([c_t, c_t, c_a])[idx])   # per path of the group
        self.force = force            # the shared force array of all actuators (indexed by idx in the kernel)
        self.x0_sensed, self.psi_sensed = self.x0, self.psi    # the measured base point: the node + r0
        self.slots[2] = self.across
        if self.across.any():
            self.x0_sensed, self.psi_sensed = self.x0.copy(), self.psi.copy()
            self.x0_sensed[1, self.across] = self.x0[2, self.across] + self.r0[self.across]
            self.psi_sensed[1, self.across] = self.psi[2, self.across]
        self.kernel, self.measure_kernel = _kernels()
        holder["paths"] = self

    def user_force(self, q, q_t) -> np.ndarray:
        """Generalized forces of the group's paths at object coordinates ``q`` (displacements) and ``q_t``."""
        out = np.empty(self.q_ref.size)
        self.kernel(np.asarray(q, dtype=np.float64), self.q_ref, np.asarray(q_t, dtype=np.float64), self.force,
                    self.idx, self.body, self.slots, self.x0, self.frame, self.body_fixed, self.kdiag, self.cdiag,
                    self.psi, out)
        return out


class ActuatorPaths:
    """All path objects of a system and the controlled forces they read (module docstring)."""

    def __init__(self, system, objects):
        self.force = np.zeros(system.structure.actuators.n)
        self.groups = [_Group(system, obj, idx, used, holder, self.force) for obj, idx, used, holder in objects]
        self.system = system

    def set_force(self, force: np.ndarray) -> None:
        """Hold the axial forces ``force`` [N] (+ on the mirror) from now on (no Exudyn call)."""
        self.force[:] = force

    def actuator_displacement(self, q_total: np.ndarray) -> np.ndarray:
        """(n_a,): relative axial displacement of every actuator along the back-plane's body-fixed axis [m].

        The quantity of :meth:`.system.ExudynSystem.actuator_displacement` (same formula, exact for any
        attitude), one compiled call per group instead of numpy array operations.
        """
        q = np.asarray(q_total, dtype=np.float64)
        out = np.empty(self.force.size)
        for g in self.groups:
            y = np.empty(g.idx.size)
            g.measure_kernel(q[g.ltg], g.body, g.slots, g.x0_sensed, g.axis, g.psi_sensed, y)
            out[g.idx] = y
        return out

    def path_displacements(self, q_total: np.ndarray) -> np.ndarray:
        """(n_a, 3): each path's (transverse, transverse, axial) displacement d_i [m] (module docstring)."""
        sy = self.system
        r, a = sy.frames(q_total)
        acts = sy.structure.actuators
        out = np.zeros((acts.n, 3))
        for (mb, bb), (idx, axis_local) in sy._out["act_groups"].items():
            dp = sy._points(f"act_m{mb}_{bb}", q_total, r, a) - sy._points(f"act_b{mb}_{bb}", q_total, r, a)
            for k, i in enumerate(idx.tolist()):
                e = a[bb] @ actuator_frame(axis_local[k]) if acts.formulation == "body" else actuator_frame(acts.axis[i])
                out[i] = e.T @ dp[k]
        return out

    def potential_energy(self, q_total: np.ndarray) -> float:
        """½ Σ dᵢᵀ K dᵢ [J]."""
        g = self.groups[0] if self.groups else None
        if g is None:
            return 0.0
        d = self.path_displacements(q_total)
        return float(0.5 * np.sum(g.kdiag * d * d))
