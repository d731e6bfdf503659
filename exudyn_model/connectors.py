r"""Exudyn connectors of the satellite: actuator paths, rigid-body spring-damper joints, bus torque.

* **Actuator** (``actuator_paths = "connectors"``; study §2, ``docs/design/exudyn.md`` §4): an
  ``ObjectConnectorCartesianSpringDamper`` between the mirror node and a massless back-plane point at the same
  location, ``k_transverse`` across and ``k_axial`` along a global actuator axis; the controlled axial force u
  enters through the offset, f = k(p₁ − p₀ − offset) with offset = (u / k_axial)·axis (+u on the mirror, −u on
  the back-plane). The stiffness directions are global: valid for small attitude angles. The measured
  displacement is formed exactly in the back-plane's body frame (:mod:`.system`).
* **Joint** (hinges, interfaces): ``ObjectConnectorRigidBodySpringDamper`` on two rigid markers whose frames
  coincide at the joint point in the reference configuration (``localHT`` rotations). On a flexible body the
  marker is a small virtual-node set (triangle or triad) rigidly attached to one FE node
  (``docs/design/exudyn.md`` §2.3), or a weighted patch of FE nodes (``MarkerSuperElementRigid``, RBE3-like).
* **Attitude torque**: ``LoadTorqueVector`` on the bus node, body-fixed (it follows the bus).
* **Compiled joints** (``SolverSettings.compiled_joints``, default): the joints without node patches of one
  body pair as one ``ObjectGenericODE2`` whose ``forceUserFunction`` is a numba kernel
  (:func:`_joint_kernel_source`): the same joint-frame spring-damper on the joint point rigidly attached to the
  joint node (position exact, elastic rotation to first order). Joints with node patches stay connectors.
"""

from __future__ import annotations

import logging

import numba
import numpy as np

import activemirror.exudyn_model.paths as paths
from activemirror.errors import ConfigError
from activemirror.exudyn_model._exudyn import (
    LoadTorqueVector,
    MarkerNodeRigid,
    ObjectConnectorCartesianSpringDamper,
    ObjectConnectorRigidBodySpringDamper,
    VObjectConnectorCartesianSpringDamper,
    VObjectConnectorRigidBodySpringDamper,
)
from activemirror.exudyn_model.bodies import FlexibleBody, frame_rotation, virtual_rows
from activemirror.exudyn_model.paths import add_force_object

__all__ = ["cartesian_stiffness", "add_actuator", "add_joint", "add_torque", "actuator_offset", "CompiledJoints",
           "add_joint_objects", "compiled_joint_indices"]

logger = logging.getLogger(__name__)


def cartesian_stiffness(axis, k_transverse: float, k_axial: float) -> np.ndarray:
    """Global-axis stiffness vector (3,) of an actuator path along ``axis`` [N/m].

    Raises
    ------
    ConfigError
        If ``axis`` is not (±) a global coordinate axis.
    """
    a = np.asarray(axis, float)
    k = int(np.argmax(np.abs(a)))
    if abs(abs(a[k]) - 1.0) > 1e-9 or np.linalg.norm(a) - 1.0 > 1e-9:
        raise ConfigError(f"actuator axis {a.tolist()} is not a global coordinate axis: the Cartesian actuator "
                          "path acts along global axes; rotate the model so that the actuator axes are a global "
                          "axis (the study's are all along the spin axis z)")
    s = np.full(3, float(k_transverse))
    s[k] = k_axial
    return s


def actuator_offset(axis: np.ndarray, force: np.ndarray, k_axial: float) -> np.ndarray:
    """(n_a, 3): spring offsets giving the axial forces ``force`` [N] (+ on the mirror) [m]."""
    return axis * (np.asarray(force, float)[:, None] / k_axial)


def add_actuator(exu, mbs, marker_base: int, marker_mirror: int, axis, k_transverse: float, k_axial: float,
                 c_transverse: float = 0.0, c_axial: float = 0.0) -> int:
    """Add one actuator path between a base (back-plane) and a mirror position marker; return the object."""
    return mbs.AddObject(ObjectConnectorCartesianSpringDamper(
        markerNumbers=[marker_base, marker_mirror],
        stiffness=cartesian_stiffness(axis, k_transverse, k_axial).tolist(),
        damping=cartesian_stiffness(axis, c_transverse, c_axial).tolist() if (c_transverse or c_axial) else [0.0] * 3,
        offset=[0.0, 0.0, 0.0], visualization=VObjectConnectorCartesianSpringDamper(show=False)))


def add_joint(exu, mbs, marker_a: int, marker_b: int, stiffness, damping) -> int:
    """Add a rigid-body spring-damper between two rigid markers with coinciding frames; return the object."""
    return mbs.AddObject(ObjectConnectorRigidBodySpringDamper(
        markerNumbers=[marker_a, marker_b], stiffness=np.asarray(stiffness, float).tolist(),
        damping=np.asarray(damping, float).tolist(), visualization=VObjectConnectorRigidBodySpringDamper(show=False)))


def add_torque(exu, mbs, node_rigid: int) -> int:
    """Add a body-fixed torque load on a rigid node (initially zero); return the load."""
    marker = mbs.AddMarker(MarkerNodeRigid(nodeNumber=node_rigid))
    return mbs.AddLoad(LoadTorqueVector(markerNumber=marker, loadVector=[0.0, 0.0, 0.0], bodyFixed=True))


# ---------------------------------------------------------------------- compiled joints
def _joint_kernel_source(q_local, q_ref, v, body, slots, x0, pt, pr, frame, kmat, dmat, out):  # pragma: no cover
    r"""Generalized forces (object coordinates) of all joints of one body pair at q = q_ref + q_local, q̇ = v.

    Per joint and side s (a = 0, b = 1): the joint point :math:`p_s = R + A(x_0 + \Psi_t\zeta)` and its marker
    frame :math:`M_s = A(I + S(\Psi_r\zeta))F_s` (the node's elastic rotation to first order, F_s the joint frame
    in the body frame); :math:`u = M_a^T(p_b - p_a)`, :math:`\theta` = axial vector of the skew part of
    :math:`M_a^TM_b`, rates :math:`M_a^T(\dot p_b - \dot p_a)` and :math:`M_a^T(\omega_b - \omega_a)`;
    :math:`f = -(K[u;\theta] + D[\dot u;\omega])`, force :math:`M_af_{1:3}` at :math:`p_b` and torque
    :math:`M_af_{4:6}` on b, the opposite on a, as generalized forces by virtual work (:mod:`.actuation`).
    """
    n_u = body.shape[0]
    q = q_ref + q_local
    out[:] = 0.0
    rot = np.zeros((n_u, 3, 3))
    gmat = np.zeros((n_u, 3, 4))
    omega = np.zeros((n_u, 3))
    _body_frames(q, v, body, rot, gmat, omega)
    torque = np.zeros((n_u, 3))
    xl = np.zeros((2, 3))
    p = np.zeros((2, 3))
    pv = np.zeros((2, 3))
    mk = np.zeros((2, 3, 3))
    wg = np.zeros((2, 3))
    th = np.zeros(3)
    thd = np.zeros(3)
    xd = np.zeros(3)
    b = np.zeros((3, 3))
    x6 = np.zeros(6)
    f6 = np.zeros(6)
    fg = np.zeros(3)
    tg = np.zeros(3)
    rd = np.zeros(6)
    for k in range(slots.shape[1]):
        for side in range(2):
            j = slots[side, k]
            r0, q0, m = body[j, 0], body[j, 2], body[j, 3]
            for r in range(3):
                a0 = x0[side, k, r]
                a1 = 0.0
                a2 = 0.0
                a3 = 0.0
                for c in range(m):
                    qc, vc = q[q0 + c], v[q0 + c]
                    a0 += pt[side, k, r, c] * qc
                    a1 += pt[side, k, r, c] * vc
                    a2 += pr[side, k, r, c] * qc
                    a3 += pr[side, k, r, c] * vc
                xl[side, r], xd[r], th[r], thd[r] = a0, a1, a2, a3
            w0, w1, w2 = omega[j, 0], omega[j, 1], omega[j, 2]
            lv0 = w1 * xl[side, 2] - w2 * xl[side, 1] + xd[0]
            lv1 = w2 * xl[side, 0] - w0 * xl[side, 2] + xd[1]
            lv2 = w0 * xl[side, 1] - w1 * xl[side, 0] + xd[2]
            for r in range(3):
                p[side, r] = q[r0 + r] + rot[j, r, 0] * xl[side, 0] + rot[j, r, 1] * xl[side, 1] + rot[j, r, 2] * xl[side, 2]
                pv[side, r] = v[r0 + r] + rot[j, r, 0] * lv0 + rot[j, r, 1] * lv1 + rot[j, r, 2] * lv2
            # B = (I + S(th)) F, marker frame M = A B; marker angular velocity A (omega + thd)
            for c in range(3):
                f0, f1, f2 = frame[side, k, 0, c], frame[side, k, 1, c], frame[side, k, 2, c]
                b[0, c] = f0 - th[2] * f1 + th[1] * f2
                b[1, c] = f1 + th[2] * f0 - th[0] * f2
                b[2, c] = f2 - th[1] * f0 + th[0] * f1
            for r in range(3):
                for c in range(3):
                    mk[side, r, c] = rot[j, r, 0] * b[0, c] + rot[j, r, 1] * b[1, c] + rot[j, r, 2] * b[2, c]
                wg[side, r] = (rot[j, r, 0] * (w0 + thd[0]) + rot[j, r, 1] * (w1 + thd[1])
                               + rot[j, r, 2] * (w2 + thd[2]))
        for c in range(3):
            x6[c] = (mk[0, 0, c] * (p[1, 0] - p[0, 0]) + mk[0, 1, c] * (p[1, 1] - p[0, 1])
                     + mk[0, 2, c] * (p[1, 2] - p[0, 2]))
            x6[3 + c] = (mk[0, 0, c] * (pv[1, 0] - pv[0, 0]) + mk[0, 1, c] * (pv[1, 1] - pv[0, 1])
                         + mk[0, 2, c] * (pv[1, 2] - pv[0, 2]))
        ud0, ud1, ud2 = x6[3], x6[4], x6[5]
        # relative rotation: axial vector of the skew part of M_a^T M_b
        for r in range(3):
            for c in range(3):
                b[r, c] = mk[0, 0, r] * mk[1, 0, c] + mk[0, 1, r] * mk[1, 1, c] + mk[0, 2, r] * mk[1, 2, c]
        x6[3] = 0.5 * (b[2, 1] - b[1, 2])
        x6[4] = 0.5 * (b[0, 2] - b[2, 0])
        x6[5] = 0.5 * (b[1, 0] - b[0, 1])
        rd[0], rd[1], rd[2] = ud0, ud1, ud2
        for c in range(3):
            rd[3 + c] = (mk[0, 0, c] * (wg[1, 0] - wg[0, 0]) + mk[0, 1, c] * (wg[1, 1] - wg[0, 1])
                         + mk[0, 2, c] * (wg[1, 2] - wg[0, 2]))
        for r in range(6):
            val = 0.0
            for c in range(6):
                val += kmat[k, r, c] * x6[c] + dmat[k, r, c] * rd[c]
            f6[r] = -val
        for r in range(3):           # on b, global
            fg[r] = mk[0, r, 0] * f6[0] + mk[0, r, 1] * f6[1] + mk[0, r, 2] * f6[2]
            tg[r] = mk[0, r, 0] * f6[3] + mk[0, r, 1] * f6[4] + mk[0, r, 2] * f6[5]
        for side in range(2):
            j = slots[side, k]
            r0, o0, m = body[j, 0], body[j, 2], body[j, 3]
            sign = -1.0 if side == 0 else 1.0
            fb0 = sign * (rot[j, 0, 0] * fg[0] + rot[j, 1, 0] * fg[1] + rot[j, 2, 0] * fg[2])
            fb1 = sign * (rot[j, 0, 1] * fg[0] + rot[j, 1, 1] * fg[1] + rot[j, 2, 1] * fg[2])
            fb2 = sign * (rot[j, 0, 2] * fg[0] + rot[j, 1, 2] * fg[1] + rot[j, 2, 2] * fg[2])
            tb0 = sign * (rot[j, 0, 0] * tg[0] + rot[j, 1, 0] * tg[1] + rot[j, 2, 0] * tg[2])
            tb1 = sign * (rot[j, 0, 1] * tg[0] + rot[j, 1, 1] * tg[1] + rot[j, 2, 1] * tg[2])
            tb2 = sign * (rot[j, 0, 2] * tg[0] + rot[j, 1, 2] * tg[1] + rot[j, 2, 2] * tg[2])
            for r in range(3):
                out[r0 + r] += sign * fg[r]
            torque[j, 0] += xl[side, 1] * fb2 - xl[side, 2] * fb1 + tb0
            torque[j, 1] += xl[side, 2] * fb0 - xl[side, 0] * fb2 + tb1
            torque[j, 2] += xl[side, 0] * fb1 - xl[side, 1] * fb0 + tb2
            for c in range(m):
                out[o0 + c] += (pt[side, k, 0, c] * fb0 + pt[side, k, 1, c] * fb1 + pt[side, k, 2, c] * fb2
                                + pr[side, k, 0, c] * tb0 + pr[side, k, 1, c] * tb1 + pr[side, k, 2, c] * tb2)
    for j in range(n_u):
        r0, n_rot = body[j, 0], body[j, 1]
        for c in range(n_rot):
            out[r0 + 3 + c] += gmat[j, 0, c] * torque[j, 0] + gmat[j, 1, c] * torque[j, 1] + gmat[j, 2, c] * torque[j, 2]


_body_frames = None           # the compiled helper of :mod:`.paths`, set in _joint_kernel()
_JOINT_KERNEL = []


def _joint_kernel():
    """The numba-compiled joint kernel (compiled at first use, cached on disk)."""
    global _body_frames
    if not _JOINT_KERNEL:
        paths._kernels()
        _body_frames = paths._body_frames
        _JOINT_KERNEL.append(numba.njit(cache=True)(_joint_kernel_source))
    return _JOINT_KERNEL[0]


def compiled_joint_indices(structure) -> list[int]:
    """Joints the compiled kernel takes: those without node patches (patch joints stay Exudyn connectors) that are
    not rigid (a generic joint)."""
    return [k for k, j in enumerate(structure.joints)
            if not (getattr(j, "patch_a", ()) or getattr(j, "patch_b", ()) or any(getattr(j, "constrained", ())))]


def add_joint_objects(exu, mbs, structure, handles, indices, n_rotation: int) -> list:
    """One force ``ObjectGenericODE2`` per body pair of the joints ``indices`` (before ``Assemble``).

    It spans the rigid-body node (3 + ``n_rotation`` coordinates) and the modal node of both bodies, which the
    joints couple anyway (no new Jacobian entries), with an empty mass matrix. Returns
    [(object, joint indices, bodies, holder)]; :class:`CompiledJoints` fills the holders.
    """
    pairs: dict = {}
    for k in indices:
        j = structure.joints[k]
        pairs.setdefault(tuple(sorted((int(j.body_a), int(j.body_b)))), []).append(k)
    out = []
    for used, ks in pairs.items():
        obj, holder = add_force_object(exu, mbs, structure, handles, used, n_rotation, "joints")
        out.append((obj, np.asarray(ks, dtype=np.int64), list(used), holder))
    return out


class _JointGroup:
    """Kernel data of the joints of one body pair (object-local coordinates)."""

    def __init__(self, system, obj, ks, used, holder):
        st = system.structure
        self.obj, self.joints = obj, ks
        ltg = np.asarray(system.mbs.systemData.GetObjectLTGODE2(obj), dtype=np.int64)
        self.ltg = ltg
        self.q_ref = np.asarray(system._out["q_ref"])[ltg]
        position = {int(g): i for i, g in enumerate(ltg)}
        handles = [system.bodies[b] for b in used]
        m_max = max([h.modal_coords.size for h in handles] + [1])
        self.body = np.zeros((len(used), 4), dtype=np.int64)   # local rigid start, n_rot, local modal start, m
        for i, h in enumerate(handles):
            rc, mc = np.asarray(h.rigid_coords), np.asarray(h.modal_coords)
            self.body[i] = [position[int(rc[0])], rc.size - 3, position[int(mc[0])] if mc.size else 0, mc.size]
        slot = {b: i for i, b in enumerate(used)}
        n = ks.size
        self.slots = np.zeros((2, n), dtype=np.int64)
        self.x0 = np.zeros((2, n, 3))
        self.pt = np.zeros((2, n, 3, m_max))
        self.pr = np.zeros((2, n, 3, m_max))
        self.frame = np.zeros((2, n, 3, 3))
        self.kmat = np.zeros((n, 6, 6))
        self.dmat = np.zeros((n, 6, 6))
        for i, k in enumerate(ks.tolist()):
            j = st.joints[k]
            self.kmat[i], self.dmat[i] = np.asarray(j.stiffness, float), np.asarray(j.damping, float)
            for side, (bi, ni) in enumerate(((j.body_a, j.node_a), (j.body_b, j.node_b))):
                data = st.bodies[bi]
                self.slots[side, i] = slot[int(bi)]
                self.x0[side, i] = data.rotation.T @ (np.asarray(j.point, float) - data.origin)
                self.frame[side, i] = data.rotation.T @ np.asarray(j.frame, float)
                if isinstance(data, FlexibleBody):
                    d = data.rotation.T @ (np.asarray(j.point, float) - st.global_position(bi, ni))
                    m = data.n_modes
                    self.pt[side, i, :, :m] = virtual_rows(data, int(ni), d)
                    self.pr[side, i, :, :m] = data.rotation_rows([int(ni)])
        self.kernel = _joint_kernel()
        holder["joints"] = self

    def user_force(self, q, q_t) -> np.ndarray:
        """Generalized forces of the group's joints at object coordinates ``q`` (displacements) and ``q_t``."""
        out = np.empty(self.q_ref.size)
        self.kernel(np.asarray(q, dtype=np.float64), self.q_ref, np.asarray(q_t, dtype=np.float64), self.body,
                    self.slots, self.x0, self.pt, self.pr, self.frame, self.kmat, self.dmat, out)
        return out


class CompiledJoints:
    """The compiled joints of a system (:func:`compiled_joint_indices`), one object per body pair."""

    def __init__(self, system, objects):
        self.system = system
        self.groups = [_JointGroup(system, obj, ks, used, holder) for obj, ks, used, holder in objects]
        self.indices = sorted(int(k) for g in self.groups for k in g.joints)

    def coordinates(self, q_total: np.ndarray) -> np.ndarray:
        """(n_joints, 6): (u, θ) of every compiled joint (kernel docstring) [m, rad]; rows of the others are NaN.

        numpy, for energies and mode naming (``½ xᵀKx``, :mod:`.modes`).
        """
        out = np.full((len(self.system.structure.joints), 6), np.nan)
        q_total = np.asarray(q_total, float)
        for g in self.groups:
            q = q_total[g.ltg]
            frames = []
            for side in range(2):
                pts, mks = [], []
                for i in range(g.joints.size):
                    r0, n_rot, q0, m = g.body[g.slots[side, i]]
                    a = frame_rotation(q[r0 + 3:r0 + 3 + n_rot])
                    zeta = q[q0:q0 + m]
                    th = g.pr[side, i, :, :m] @ zeta
                    s = np.array([[0.0, -th[2], th[1]], [th[2], 0.0, -th[0]], [-th[1], th[0], 0.0]])
                    pts.append(q[r0:r0 + 3] + a @ (g.x0[side, i] + g.pt[side, i, :, :m] @ zeta))
                    mks.append(a @ (np.eye(3) + s) @ g.frame[side, i])
                frames.append((np.array(pts), np.array(mks)))
            (pa, ma), (pb, mb) = frames
            u = np.einsum("kji,kj->ki", ma, pb - pa)
            rel = np.einsum("kji,kjl->kil", ma, mb)
            theta = 0.5 * np.stack([rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0],
                                    rel[:, 1, 0] - rel[:, 0, 1]], axis=1)
            out[g.joints] = np.hstack([u, theta])
        return out
