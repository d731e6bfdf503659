r"""Named joints of a :class:`~.structure.Structure` and their single-DOF what-ifs.

A named joint is every joint of that kind (the connector component of the map, :func:`~.from_map.joint_groups`)
or of that name; a rigid one (``rbe2_EID``, an RBE2 between bodies) has no what-if. Its stiffness, transported
to the group's mean point p (:math:`K_p = \sum_i T_i^TF_iK_iF_i^TT_i`), has a softest rotation: the axis t of the
smallest eigenvalue k of the Schur complement :math:`K_{rr} - K_{rt}K_{tt}^{-1}K_{tr}`. The single-DOF estimate
takes bodies, other joints and actuator paths as rigid: cutting the named joints splits the bodies into sides
A, B; with their rigid-body masses :math:`M_A, M_B` and the twist :math:`s = [u + p\times t;\ t]`
(:math:`u = -K_{tt}^{-1}K_{tr}t`),
:math:`J = s^TM_Bs - s^TM_B(M_A + M_B)^{-1}M_Bs` (A held: :math:`s^TM_Bs`), :math:`f = \sqrt{k/J}/2\pi`.
Where rigid joints (RBE2s leaving a rotation free) tie the sides, the estimate is the one zero-energy motion φ
of the linearized structure without the named joints' stiffness that deforms them, at unit relative rotation t:
:math:`k = \sum_i \delta_i^TK_i\delta_i`, J = φᵀMφ less its share in the motions that leave them undeformed.

A what-if (:func:`with_joint_line`) adds :math:`(k' - k)/n\;tt^T` to the rotational block of each of the n
joints (t in its frame), which moves the stiffness about t from k to k' and leaves the rest, and the damper
:math:`c/n\;tt^T`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from activemirror.errors import ConfigError
from activemirror.exudyn_model.structure import (
    Structure,
    _body_mass,
    held_coordinates,
    joint_motion,
    linearized_matrices,
    rigid_joint_rows,
)

__all__ = ["JointLine", "joint_line", "with_joint_line", "joint_names"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class JointLine:
    """A named joint of a structure (module docstring).

    Attributes
    ----------
    name : str
    joints : tuple of str
        Names of its joints.
    point : (3,) float64
        Mean joint point [m].
    axis : (3,) float64
        Unit softest rotation axis (global frame).
    stiffness_nm_per_rad : float
        Rotational stiffness k about the axis (Schur complement) [N·m/rad].
    inertia_kgm2 : float or None
        Single-DOF inertia J of the rigid sides about the axis [kg·m²]; None where the estimate does not apply
        (:attr:`no_estimate` says why).
    no_estimate : str
        Why there is no single-DOF estimate (empty where there is one).
    """

    name: str
    joints: tuple
    point: np.ndarray
    axis: np.ndarray
    stiffness_nm_per_rad: float
    inertia_kgm2: float | None
    no_estimate: str = ""

    @property
    def frequency_hz(self) -> float | None:
        """Single-DOF frequency √(k/J)/2π [Hz] of the joint as it is."""
        if self.inertia_kgm2 is None:
            return None
        return float(np.sqrt(self.stiffness_nm_per_rad / self.inertia_kgm2) / (2 * np.pi))


def joint_names(structure: Structure, name: str) -> tuple[str, ...]:
    """Names of the joints of kind ``name`` or called ``name``.

    Raises
    ------
    ConfigError
        If there are none (the message lists the joint kinds).
    """
    names = tuple(j.name for j in structure.joints if j.kind == name or j.name == name)
    if not names:
        kinds = sorted({j.kind for j in structure.joints} - {"actuator"})
        if not kinds:
            raise ConfigError(f"structure.joints.{name}: model {structure.name!r} has no joints (its component map "
                              "names no connector joining two bodies), so there is no joint to change; remove "
                              "structure.joints")
        raise ConfigError(f"structure.joints.{name}: no joint of that name in model {structure.name!r}; its "
                          f"joints are {kinds}")
    return names


def _transport(d) -> np.ndarray:
    t = np.eye(6)
    d = np.asarray(d, float)
    t[:3, 3:] = -np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]])
    return t


def _global_stiffness(joint) -> np.ndarray:
    f = np.zeros((6, 6))
    f[:3, :3] = f[3:, 3:] = np.asarray(joint.frame, float)
    return f @ np.asarray(joint.stiffness, float) @ f.T


def _rigid_mass(body) -> np.ndarray:
    """(6, 6) rigid-body mass of ``body`` on the twist (v₀ at the global origin, ω)."""
    a = _transport(np.asarray(body.origin, float))   # frame velocity = v0 + ω × origin
    m = _body_mass(body)[:6, :6]
    return a.T @ m @ a


def _sides(structure: Structure, cut: set) -> list[set]:
    """Connected sets of bodies when the joints ``cut`` are removed (other joints and paths rigid)."""
    parent = list(range(len(structure.bodies)))

    def find(b):
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        return b

    links = [(j.body_a, j.body_b) for j in structure.joints if j.name not in cut]
    acts = structure.actuators
    links += list(zip(acts.mirror_body.tolist(), acts.base_body.tolist(), strict=True))
    held = list(structure.ground)
    links += list(zip(held[:-1], held[1:], strict=False))     # the held bodies share the ground
    for a, b in links:
        parent[find(int(a))] = find(int(b))
    groups: dict = {}
    for b in range(len(structure.bodies)):
        groups.setdefault(find(b), set()).add(b)
    return list(groups.values())


def joint_line(structure: Structure, name: str) -> JointLine:
    """The named joint ``name`` of ``structure``: axis, stiffness and single-DOF inertia (module docstring)."""
    names = joint_names(structure, name)
    joints = [j for j in structure.joints if j.name in names]
    rigid = [j.name for j in joints if j.rigid]
    if rigid:
        raise ConfigError(f"structure.joints.{name}: {rigid[:4]} are rigid (an RBE2 between bodies): a rigid element "
                          "has no stiffness to scale or set to a frequency, and no damping; model the joint's "
                          "compliance in the deck (e.g. a CBUSH in place of the RBE2, its property named by a "
                          "connector component of the map)")
    p = np.mean([np.asarray(j.point, float) for j in joints], axis=0)
    k = np.zeros((6, 6))
    for j in joints:
        t = _transport(np.asarray(j.point, float) - p)
        k += t.T @ _global_stiffness(j) @ t
    ktt, ktr, krr = k[:3, :3], k[:3, 3:], k[3:, 3:]
    schur = krr - ktr.T @ np.linalg.pinv(ktt, rcond=1e-12) @ ktr
    w, v = np.linalg.eigh(0.5 * (schur + schur.T))
    axis = v[:, 0] * (1.0 if v[np.argmax(np.abs(v[:, 0])), 0] > 0 else -1.0)
    sides = _sides(structure, set(names))
    inertia = None
    ends = {frozenset(s) for j in joints for s in sides if j.body_a in s or j.body_b in s}
    if len(ends) == 2:
        a, b = (set(s) for s in ends)
        held = set(int(g) for g in structure.ground)
        if a & held and b & held:
            a = b = None
        elif b & held:
            a, b = b, a
        if a is not None:
            ma = sum(_rigid_mass(structure.bodies[i]) for i in a)
            mb = sum(_rigid_mass(structure.bodies[i]) for i in b)
            u = -np.linalg.pinv(ktt, rcond=1e-12) @ ktr @ axis   # the translation at p that goes with it
            s = np.r_[u + np.cross(p, axis), axis]
            jb = float(s @ mb @ s)
            inertia = jb if a & held else float(jb - (mb @ s) @ np.linalg.solve(ma + mb, mb @ s))
    k_axis, why = float(w[0]), ""
    if inertia is None:
        why = "both sides are held" if len(ends) == 2 else "the named joints do not split the bodies in two"
        if len(ends) != 2 and any(j.rigid for j in structure.joints):
            found = _mechanism(structure, joints)
            if isinstance(found, str):
                why = found
            else:
                axis, k_axis, inertia = found
                why = ""
    logger.info("joint %r: %d joints, axis %s, k = %.4g N·m/rad, J = %s kg·m²", name, len(names),
                np.round(axis, 6).tolist(), k_axis, "n/a" if inertia is None else f"{inertia:.4g}")
    return JointLine(name, names, p, axis, k_axis, inertia, why)


#: Zero-energy motions: stiffness eigenvalues below this share of the largest one.
_ZERO_TOL = 1e-12


def _mechanism(structure: Structure, joints: list) -> tuple[np.ndarray, float, float] | str:
    """(axis, k, J) of the one zero-energy motion that deforms the named ``joints`` once their stiffness is
    removed (module docstring), or the reason there is none."""
    cut = structure
    for j in joints:
        cut = cut.with_joint(j.name, stiffness=np.zeros((6, 6)))
    m, k, blocks = linearized_matrices(cut)
    n = blocks[-1].stop
    keep = np.setdiff1d(np.arange(n), held_coordinates(cut, blocks))
    rows = rigid_joint_rows(cut, blocks)[:, keep]
    z = sla.null_space(rows) if rows.shape[0] else np.eye(keep.size)
    kz = z.T @ k[np.ix_(keep, keep)] @ z
    w, v = np.linalg.eigh(0.5 * (kz + kz.T))
    free = np.zeros((n, int(np.sum(w < _ZERO_TOL * w[-1]))))
    free[keep] = z @ v[:, w < _ZERO_TOL * w[-1]]
    rel = [joint_motion(cut, j, blocks) for j in joints]
    _, sv, vt = np.linalg.svd(np.vstack(rel) @ free) if free.shape[1] else (None, np.zeros(0), None)
    count = int(np.sum(sv > 1e-6 * np.linalg.norm(np.vstack(rel), 2)))   # against the joints' own scale
    if count != 1:
        return ("the rigid joints hold every relative motion of the named joints" if count == 0 else
                f"with the named joints' stiffness removed the structure has {count} free relative motions at "
                "them, not one")
    phi, rest = free @ vt[0], free @ vt[1:].T
    turns = [np.asarray(j.frame, float) @ (r[3:] @ phi) for j, r in zip(joints, rel, strict=True)]
    big = max(turns, key=np.linalg.norm)
    if not np.linalg.norm(big) > 1e-6 * np.linalg.norm(np.vstack(rel) @ phi):
        return "the one free relative motion at the named joints is a translation, not a rotation"
    sign = 1.0 if big[np.argmax(np.abs(big))] > 0 else -1.0
    phi = phi * sign / np.linalg.norm(big)
    axis = sign * big / np.linalg.norm(big)
    k_axis = float(sum((r @ phi) @ np.asarray(j.stiffness, float) @ (r @ phi) for j, r in zip(joints, rel, strict=True)))
    mr = m @ rest
    inertia = float(phi @ m @ phi - (mr.T @ phi) @ np.linalg.pinv(rest.T @ mr, rcond=1e-12) @ (mr.T @ phi))
    return axis, k_axis, inertia


def with_joint_line(structure: Structure, line: JointLine, stiffness_nm_per_rad: float | None = None,
                    damping_nms_per_rad: float = 0.0, stiffness_scale: float | None = None) -> Structure:
    """Copy of ``structure`` with the named joint ``line`` changed (module docstring).

    ``stiffness_nm_per_rad``: the rotational stiffness k' about the axis (the change split equally over the
    joints);
    ``stiffness_scale``: every joint's whole stiffness times this factor instead; ``damping_nms_per_rad``: a
    rotational damper about the axis (split equally).
    """
    if stiffness_nm_per_rad is not None and not stiffness_nm_per_rad > 0:
        raise ConfigError(f"joint {line.name!r}: stiffness {stiffness_nm_per_rad} N·m/rad must be > 0")
    if stiffness_scale is not None and not stiffness_scale > 0:
        raise ConfigError(f"joint {line.name!r}: stiffness_scale {stiffness_scale} must be > 0")
    if not damping_nms_per_rad >= 0:
        raise ConfigError(f"joint {line.name!r}: damping {damping_nms_per_rad} N·m·s/rad must be >= 0")
    n = len(line.joints)
    joints = {j.name: j for j in structure.joints}
    for name in line.joints:
        j = joints[name]
        t = np.asarray(j.frame, float).T @ line.axis
        tt = np.zeros((6, 6))
        tt[3:, 3:] = np.outer(t, t)
        stiff, damp = np.array(j.stiffness, float), np.array(j.damping, float)
        if stiffness_scale is not None:
            stiff = stiff * stiffness_scale
        elif stiffness_nm_per_rad is not None:
            stiff += (stiffness_nm_per_rad - line.stiffness_nm_per_rad) / n * tt
        if damping_nms_per_rad:
            damp += damping_nms_per_rad / n * tt
        structure = structure.with_joint(name, stiffness=stiff, damping=damp)
    return structure
