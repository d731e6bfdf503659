"""The satellite as plain data: bodies, joints, actuators, attitude and line-of-sight points.

A :class:`Structure` is everything :class:`~.plant.ExudynPlant` needs, independent of Exudyn: the bodies
(:mod:`.bodies`), the rigid-body spring-damper joints between them (hinges, interfaces: a full 6 × 6
stiffness in a joint frame at a point), the actuators (stinger/bearing path between a mirror node and the
back-plane point coincident with it, study §2) and which body carries the attitude sensors and torques (§6).
A structural what-if (stiffer hinge, hinge damper, bearing stiffness) is a copy with other connector
parameters (:meth:`Structure.with_joint`, :meth:`Actuators.with_`), not a new finite-element run.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from activemirror.errors import ConfigError
from activemirror.exudyn_model.bodies import FlexibleBody, RigidBodyData, skew

__all__ = ["Joint", "Actuators", "Structure", "K_TRANSVERSE_N_PER_M", "K_AXIAL_N_PER_M", "ACTUATOR_FORMULATIONS",
           "actuator_frame", "linearized_matrices", "held_coordinates", "rigid_joint_rows",
           "joint_motion", "actuator_motion"]


def actuator_frame(axis) -> np.ndarray:
    """(3, 3) right-handed frame with third column ``axis`` (unit) and two transverse columns."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(helper, a)
    t1 /= np.linalg.norm(t1)
    return np.column_stack([t1, np.cross(a, t1), a])

#: Bearing transverse stiffness of each stinger, study §2: 6000 kN/m.
K_TRANSVERSE_N_PER_M = 6.0e6
#: Fictitious axial stiffness of each actuator, study §2: 1 N/m.
K_AXIAL_N_PER_M = 1.0
#: Actuator path formulations (:class:`Actuators`).
ACTUATOR_FORMULATIONS = ("cartesian", "body")


@dataclass(frozen=True)
class Joint:
    """A rigid-body spring-damper between a point of body ``a`` and the same point of body ``b``.

    The point moves with node ``node_a`` of a (and ``node_b`` of b) rigidly (6-DOF node motion transported
    to the point), and the relative displacement and rotation at the point, in the joint frame, meet
    ``stiffness`` and ``damping``. This is exactly the linear behaviour of a CBUSH-like two-node element.

    Attributes
    ----------
    name : str
    body_a, node_a, body_b, node_b : int
        Body indices into :attr:`Structure.bodies` and local node indices.
    point : (3,) float64
        Joint point in the global frame (reference configuration) [m].
    frame : (3, 3) float64
        Joint-frame axes in the global frame (columns); for a hinge, column 3 = hinge axis.
    stiffness : (6, 6) float64
        [N/m, N·m/rad] on (dx, dy, dz, rx, ry, rz) in the joint frame.
    damping : (6, 6) float64
        [N·s/m, N·m·s/rad].
    kind : str
        "hinge", "interface", … (names modes and what-ifs).
    patch_a, patch_b : tuple of int
        Optional node patches (local node indices, at least three non-collinear) on which the joint acts
        on body a / b instead of the single node: a ``MarkerSuperElementRigid`` centred on ``point``
        (RBE3-like; e.g. the grids of a hinge RBE2). Empty: single node.
    patch_weights_a, patch_weights_b : tuple of float
        Weights of the patch nodes (positive, normalised to sum 1); empty: equal weights.
    constrained : tuple of int
        Six flags (dx, dy, dz, rx, ry, rz in the joint frame): the relative motions the joint holds rigidly (an
        RBE2 between two bodies), a generic joint in Exudyn and constraints in the linearization
        (:func:`rigid_joint_rows`); ``stiffness`` and ``damping`` must then be zero. Empty: a spring-damper.
    """

    name: str
    body_a: int
    node_a: int
    body_b: int
    node_b: int
    point: np.ndarray
    frame: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    kind: str = "interface"
    patch_a: tuple = ()
    patch_b: tuple = ()
    patch_weights_a: tuple = ()
    patch_weights_b: tuple = ()
    constrained: tuple = ()

    def __post_init__(self):
        if np.shape(self.stiffness) != (6, 6) or np.shape(self.damping) != (6, 6):
            raise ConfigError(f"joint {self.name!r}: stiffness and damping must be 6 x 6 matrices")
        if len(self.constrained) and (len(self.constrained) != 6 or not set(self.constrained) <= {0, 1}):
            raise ConfigError(f"joint {self.name!r}: constrained must be six flags 0 or 1, got {self.constrained}")
        if self.rigid and (np.any(self.stiffness) or np.any(self.damping)):
            raise ConfigError(f"joint {self.name!r} is rigid: it has no stiffness or damping to set")
        f = np.asarray(self.frame, float)
        if f.shape != (3, 3) or not np.allclose(f.T @ f, np.eye(3), atol=1e-9):
            raise ConfigError(f"joint {self.name!r}: frame must be a 3 x 3 rotation matrix (orthonormal columns)")
        for side in ("a", "b"):
            w, patch = getattr(self, f"patch_weights_{side}"), getattr(self, f"patch_{side}")
            if len(w) and (len(w) != len(patch) or min(w) <= 0):
                raise ConfigError(f"joint {self.name!r}: patch_weights_{side} must be {len(patch)} positive values "
                                  f"(one per patch node), got {list(w)}")

    @property
    def rigid(self) -> bool:
        """Whether the joint holds relative motions rigidly (:attr:`constrained`)."""
        return any(getattr(self, "constrained", ()))

    def with_(self, **changes) -> Joint:
        """Copy with fields replaced."""
        return replace(self, **changes)

    def with_rotational_stiffness(self, k_nm_per_rad: float, damping_nms_per_rad: float | None = None,
                                  axis: int = 5) -> Joint:
        """Copy with the stiffness (and damping) about joint-frame rotation ``axis`` (5 = rz) replaced."""
        k = np.array(self.stiffness, float)
        k[axis, :] = 0.0
        k[:, axis] = 0.0
        k[axis, axis] = k_nm_per_rad
        d = np.array(self.damping, float)
        if damping_nms_per_rad is not None:
            d[axis, :] = 0.0
            d[:, axis] = 0.0
            d[axis, axis] = damping_nms_per_rad
        return replace(self, stiffness=k, damping=d)


@dataclass(frozen=True)
class Actuators:
    """The actuators: stinger/bearing path plus the controlled axial force pair (study §2).

    Each actuator connects mirror node ``mirror_node`` of body ``mirror_body`` to the point of base body
    ``base_body`` (the back-plane) that coincides with it, rigidly attached to base node ``base_node``. The
    path is stiff across the actuator axis (``k_transverse``) and soft along it (``k_axial``); the
    controlled force acts along the axis, +u on the mirror and −u on the base. The measured quantity is the
    relative axial displacement (mirror − base) along the base's body-fixed axis (the SPOINT).

    Attributes
    ----------
    mirror_body, mirror_node, base_body, base_node : (n_a,) int64
    axis : (n_a, 3) float64
        Unit actuator axis in the global frame at the reference configuration.
    k_transverse, k_axial : float
        [N/m] (study: 6000 kN/m, 1 N/m); 0 for a bare force pair (compiled paths; the spring-offset input
        needs ``k_axial > 0``).
    c_transverse, c_axial : float or (n_a,) float64
        Path damping [N·s/m], one value for all actuators or one per actuator (:meth:`damping_of`).
    group : (n_a,) int64
        Mirror index of each actuator (0 central, 1.. petals).
    formulation : str
        "body" (default): transverse and axial springs along the back-plane's body-fixed actuator frame
        (exact for any attitude; with the compiled paths of :mod:`.paths` as cheap as global axes);
        "cartesian": global-axis Cartesian springs between coincident points (axes fixed in the reference
        configuration, valid for small attitude angles only).
    """

    mirror_body: np.ndarray
    mirror_node: np.ndarray
    base_body: np.ndarray
    base_node: np.ndarray
    axis: np.ndarray
    k_transverse: float = K_TRANSVERSE_N_PER_M
    k_axial: float = K_AXIAL_N_PER_M
    c_transverse: float | np.ndarray = 0.0
    c_axial: float | np.ndarray = 0.0
    group: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    formulation: str = "body"

    def __post_init__(self):
        n = np.size(self.mirror_node)
        if self.formulation not in ACTUATOR_FORMULATIONS:
            raise ConfigError(f"actuator formulation {self.formulation!r}; allowed: {ACTUATOR_FORMULATIONS}")
        for name in ("mirror_body", "base_body", "base_node"):
            if np.size(getattr(self, name)) != n:
                raise ConfigError(f"actuators: {name} has {np.size(getattr(self, name))} entries, mirror_node {n}")
        if np.shape(self.axis) != (n, 3):
            raise ConfigError(f"actuators: axis must be ({n}, 3), got {np.shape(self.axis)}")
        if not (self.k_axial >= 0 and self.k_transverse >= 0):
            raise ConfigError(f"actuators: k_axial = {self.k_axial} and k_transverse = {self.k_transverse} N/m "
                              "must be >= 0 (0: a force pair without a path spring, compiled paths only)")
        for name in ("c_transverse", "c_axial"):
            c = np.asarray(getattr(self, name), float)
            if c.shape not in ((), (n,)) or np.any(c < 0):
                raise ConfigError(f"actuators: {name} must be one value >= 0 or {n} values >= 0 [N·s/m], got shape "
                                  f"{c.shape}, min {c.min(initial=0.0):g}")
        if self.group.size == 0:
            object.__setattr__(self, "group", np.zeros(n, dtype=np.int64))

    def damping_of(self) -> tuple[np.ndarray, np.ndarray]:
        """(n_a,) transverse and (n_a,) axial path damping of every actuator [N·s/m]."""
        return (np.broadcast_to(np.asarray(self.c_transverse, float), (self.n,)).copy(),
                np.broadcast_to(np.asarray(self.c_axial, float), (self.n,)).copy())

    @property
    def n(self) -> int:
        """Number of actuators n_a."""
        return int(np.size(self.mirror_node))

    def with_(self, **changes) -> Actuators:
        """Copy with fields replaced (e.g. another bearing stiffness)."""
        return replace(self, **changes)


@dataclass(frozen=True)
class Structure:
    r"""The whole free-floating satellite.

    Attributes
    ----------
    bodies : tuple of FlexibleBody or RigidBodyData
    joints : tuple of Joint
    actuators : Actuators
    bus : int
        Body carrying the attitude sensors and the attitude torque (study §6).
    principal_axes : (3, 3) float64
        Principal inertia axes of the satellite (columns, global frame): attitude angles, rates and torques
        are about these axes.
    los : tuple of (int, int)
        (body, node) of the line-of-sight points: three secondary-mirror grids, then the image sensor.
    name : str
    ground : tuple of int
        Bodies whose frame is held fixed (a clamped structure: bodies held by supports); empty: free floating.
    modal_damping : tuple
        Empty, or (U, c): a system-level damping :math:`U\,\mathrm{diag}(c)\,U^T` [N·s/m …] on the coordinates
        of :func:`linearized_matrices` (U (n, r), c (r,)), added to the bodies', joints' and paths' dampers
        (:mod:`.damping`; one ``ObjectGenericODE2`` in the Exudyn system).
    """

    bodies: tuple
    joints: tuple
    actuators: Actuators
    bus: int = 0
    principal_axes: np.ndarray = field(default_factory=lambda: np.eye(3))
    los: tuple = ()
    name: str = "structure"
    ground: tuple = ()
    modal_damping: tuple = ()

    def __post_init__(self):
        nb = len(self.bodies)
        for b in self.bodies:
            if not isinstance(b, (FlexibleBody, RigidBodyData)):
                raise ConfigError(f"bodies must be FlexibleBody or RigidBodyData, got {type(b).__name__}")
        for j in self.joints:
            for b, n in ((j.body_a, j.node_a), (j.body_b, j.node_b)):
                if not (0 <= b < nb and 0 <= n < self.bodies[b].n_nodes):
                    raise ConfigError(f"joint {j.name!r}: body {b} / node {n} does not exist")
        a = self.actuators
        for b, n in ((a.mirror_body, a.mirror_node), (a.base_body, a.base_node)):
            for bi, ni in zip(np.atleast_1d(b), np.atleast_1d(n), strict=True):
                if not (0 <= bi < nb and 0 <= ni < self.bodies[bi].n_nodes):
                    raise ConfigError(f"actuator on body {bi} / node {ni}: no such body or node")
        if not 0 <= self.bus < nb:
            raise ConfigError(f"bus = {self.bus} is not a body index (0 … {nb - 1})")
        if any(not 0 <= int(b) < nb for b in self.ground):
            raise ConfigError(f"ground = {list(self.ground)}: not body indices (0 … {nb - 1})")
        if self.modal_damping:
            n = sum(6 + b.n_modes for b in self.bodies)
            u, c = self.modal_damping
            if np.shape(u) != (n, np.size(c)) or np.ndim(c) != 1:
                raise ConfigError(f"modal_damping: U must be ({n}, r) and c (r,), got {np.shape(u)} and "
                                  f"{np.shape(c)}")

    def with_joint(self, name: str, **changes) -> Structure:
        """Copy with the joint ``name`` changed (e.g. ``stiffness=...``)."""
        names = [j.name for j in self.joints]
        if name not in names:
            raise ConfigError(f"no joint {name!r}; joints are {names}")
        joints = tuple(j.with_(**changes) if j.name == name else j for j in self.joints)
        return replace(self, joints=joints)

    def with_(self, **changes) -> Structure:
        """Copy with fields replaced."""
        return replace(self, **changes)

    def body_index(self, name: str) -> int:
        """Index of the body called ``name``."""
        for i, b in enumerate(self.bodies):
            if b.name == name:
                return i
        raise ConfigError(f"no body {name!r}; bodies are {[b.name for b in self.bodies]}")

    def rotated(self, rotation, about=(0.0, 0.0, 0.0)) -> Structure:
        """The same satellite rigidly rotated by ``rotation`` (3 × 3) about the point ``about`` [m]."""
        r = np.asarray(rotation, float)
        c = np.asarray(about, float)
        bodies = tuple(replace(b, origin=c + r @ (b.origin - c), rotation=r @ b.rotation) for b in self.bodies)
        joints = tuple(j.with_(point=c + r @ (np.asarray(j.point, float) - c), frame=r @ np.asarray(j.frame, float))
                       for j in self.joints)
        acts = self.actuators.with_(axis=self.actuators.axis @ r.T)
        modal = self.modal_damping
        if modal:   # frame translations and rotations are global coordinates: they turn with the satellite
            u = np.array(modal[0], float)
            start = 0
            for b in self.bodies:
                u[start:start + 3] = r @ u[start:start + 3]
                u[start + 3:start + 6] = r @ u[start + 3:start + 6]
                start += 6 + b.n_modes
            modal = (u, modal[1])
        return replace(self, bodies=bodies, joints=joints, actuators=acts, principal_axes=r @ self.principal_axes,
                       modal_damping=modal)

    def global_position(self, body: int, node: int) -> np.ndarray:
        """Reference global position of a body node [m]."""
        b = self.bodies[body]
        return b.origin + b.rotation @ b.positions[node]


def _node_rows(body, node: int) -> tuple[np.ndarray, np.ndarray]:
    """(6, n_q) global translation and rotation of a node per body coordinate q = [R, θ, ζ] (small motion)."""
    a0 = np.asarray(body.rotation, float)
    x = a0 @ np.asarray(body.positions[node], float)
    m = body.n_modes
    out = np.zeros((6, 6 + m))
    out[:3, :3] = np.eye(3)
    out[:3, 3:6] = -skew(x)
    out[3:, 3:6] = np.eye(3)
    if m:
        out[:3, 6:] = a0 @ body.basis[6 * node:6 * node + 3]
        out[3:, 6:] = a0 @ body.basis[6 * node + 3:6 * node + 6]
    return out[:3], out[3:]


def _body_mass(body) -> np.ndarray:
    """Linearised FFRF mass on q = [R (global), θ (global), ζ] at rest (``docs/design/exudyn.md`` §1, body frame A₀)."""
    a0 = np.asarray(body.rotation, float)
    m, chi = float(body.total_mass), np.asarray(body.chi_u, float)
    s = skew(chi)
    nm = body.n_modes
    local = np.zeros((6 + nm, 6 + nm))
    local[:3, :3] = m * np.eye(3)
    local[:3, 3:6] = -m * s
    local[3:6, :3] = m * s
    local[3:6, 3:6] = body.inertia_local
    if nm:
        local[:3, 6:] = body.m_phit_psi
        local[3:6, 6:] = -body.m_xref_tilde_psi
        local[6:, :3] = body.m_phit_psi.T
        local[6:, 3:6] = -body.m_xref_tilde_psi.T
        local[6:, 6:] = body.mass_reduced
    t = np.eye(6 + nm)
    t[:3, :3] = a0.T
    t[3:6, 3:6] = a0.T
    return t.T @ local @ t


def held_coordinates(structure: Structure, blocks) -> np.ndarray:
    """Indices (into :func:`linearized_matrices`) of the frame coordinates R, θ of the bodies held fixed
    (:attr:`Structure.ground`); the others are free."""
    return np.array([blocks[int(b)].start + k for b in structure.ground for k in range(6)], dtype=np.int64)


def rigid_joint_rows(structure: Structure, blocks) -> np.ndarray:
    """(c, n): the relative motions δ that the rigid joints hold (:attr:`Joint.constrained`) per coordinate of
    :func:`linearized_matrices`; the linearized structure moves in their null space."""
    n = blocks[-1].stop
    rows = [joint_motion(structure, j, blocks)[np.flatnonzero(j.constrained)] for j in structure.joints if j.rigid]
    return np.vstack(rows) if rows else np.zeros((0, n))


def linearized_matrices(structure: Structure) -> tuple[np.ndarray, np.ndarray, list[slice]]:
    """Mass and stiffness of the free-floating structure linearised about its reference configuration.

    Plain numpy from the :class:`Structure` data alone (no Exudyn), as a reference for the Exudyn system:
    per body the coordinates q = [R, θ, ζ] (frame translation and small rotation in the global frame, modal
    coordinates), the FFRF mass at rest, :math:`K_{ff}` on ζ; each joint the energy
    ½ δᵀKδ of the relative motion δ at its point in its frame; each actuator its transverse and axial springs
    between the mirror node and the base point coincident with it (rigidly attached to the base node). The
    frames of the bodies held fixed (:attr:`Structure.ground`) stay coordinates here; eliminate
    :func:`held_coordinates` for the clamped structure. Rigid joints add no stiffness: they are the constraints
    :func:`rigid_joint_rows`.

    Returns
    -------
    M, K : (n, n) float64
    blocks : list of slice
        Coordinates of each body in ``M`` and ``K``.
    """
    sizes = [6 + b.n_modes for b in structure.bodies]
    starts = np.concatenate([[0], np.cumsum(sizes)])
    n = int(starts[-1])
    blocks = [slice(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:], strict=True)]
    M, K = np.zeros((n, n)), np.zeros((n, n))
    for b, body in enumerate(structure.bodies):
        M[blocks[b], blocks[b]] = _body_mass(body)
        if body.n_modes:
            K[starts[b] + 6:starts[b + 1], starts[b] + 6:starts[b + 1]] = body.stiffness_reduced

    def add(body_a: int, body_b: int, d: np.ndarray, k: np.ndarray) -> None:
        """K += dᵀ k d on the coordinates of the two bodies only (d is zero elsewhere)."""
        cols = np.r_[np.arange(n)[blocks[body_a]], np.arange(n)[blocks[body_b]]] if body_a != body_b \
            else np.arange(n)[blocks[body_a]]
        dc = d[:, cols]
        K[np.ix_(cols, cols)] += dc.T @ k @ dc

    for j in structure.joints:
        if not j.rigid:
            add(j.body_a, j.body_b, joint_motion(structure, j, blocks), np.asarray(j.stiffness, float))
    a = structure.actuators
    for i in range(a.n):
        f = actuator_frame(a.axis[i])
        add(int(a.mirror_body[i]), int(a.base_body[i]), actuator_motion(structure, i, blocks),
            f @ np.diag([a.k_transverse, a.k_transverse, a.k_axial]) @ f.T)
    return 0.5 * (M + M.T), 0.5 * (K + K.T), blocks


def _point_rows(structure: Structure, blocks, body_i: int, node: int, point) -> np.ndarray:
    """(6, n): global translation and rotation of ``point`` moving rigidly with node ``node`` of body ``body_i``."""
    n = blocks[-1].stop
    body = structure.bodies[body_i]
    t, r = _node_rows(body, node)
    arm = np.asarray(point, float) - structure.global_position(body_i, node)
    rows = np.zeros((6, n))
    rows[:3, blocks[body_i]] = t - skew(arm) @ r
    rows[3:, blocks[body_i]] = r
    return rows


def joint_motion(structure: Structure, joint: Joint, blocks) -> np.ndarray:
    """(6, n): the relative motion δ (displacement, rotation of b relative to a) of ``joint`` at its point in its
    frame per coordinate of :func:`linearized_matrices` (``blocks`` its body blocks), at rest."""
    f = np.asarray(joint.frame, float)
    ff = np.zeros((6, 6))
    ff[:3, :3] = ff[3:, 3:] = f
    return ff.T @ (_point_rows(structure, blocks, joint.body_b, joint.node_b, joint.point)
                   - _point_rows(structure, blocks, joint.body_a, joint.node_a, joint.point))


def actuator_motion(structure: Structure, i: int, blocks) -> np.ndarray:
    """(3, n): the global relative displacement (mirror − base point) of actuator ``i`` per coordinate of
    :func:`linearized_matrices`, at rest."""
    a = structure.actuators
    p = structure.global_position(int(a.mirror_body[i]), int(a.mirror_node[i]))
    return (_point_rows(structure, blocks, int(a.mirror_body[i]), int(a.mirror_node[i]), p)
            - _point_rows(structure, blocks, int(a.base_body[i]), int(a.base_node[i]), p))[:3]
