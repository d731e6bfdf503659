r"""Build the Exudyn system of a :class:`~.structure.Structure` and evaluate its outputs exactly.

Bodies become ``ObjectFFRFreducedOrder`` objects (flexible, ``docs/design/exudyn.md`` §2.1) or ``ObjectRigidBody`` (the bus),
joints and actuators the connectors of :mod:`.connectors`. The satellite floats freely; a clamped structure's
held bodies (``Structure.ground``) have their frames fixed by a generic joint to ground.

Outputs are computed in numpy from the generalized coordinates, exactly for any attitude (no linearization):
with body frame (R, A) and modal coordinates ζ a body point moves to :math:`p = R + A(x + \Psi\zeta)`, so

* actuator displacement (the SPOINT): :math:`s = a_b^T (A_b^T (p_{mirror} - p_{base}) - r_0)` with :math:`a_b`
  the actuator axis in the base (back-plane) frame, :math:`p_{base}` the reaction node and :math:`r_0` its rest
  offset to the mirror node in the base frame (the MPC's reaction translation) — a rigid motion gives zero;
* attitude: the rotation vector of :math:`A_{bus}A_{bus,0}^T` about the principal axes, rates from the bus
  angular velocity (study §6: rotations about the principal axes);
* line-of-sight points: translation :math:`p - p_0` and rotation (body rotation vector plus the elastic
  rotation :math:`A\Psi_r\zeta` of the node, first order in ζ) in the global frame.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from activemirror.errors import ConfigError
from activemirror.exudyn_model._exudyn import (
    FEMinterface,
    MarkerBodyPosition,
    MarkerBodyRigid,
    MarkerNodeRigid,
    MarkerSuperElementPosition,
    MarkerSuperElementRigid,
    ObjectFFRFreducedOrderInterface,
    ObjectGround,
    ObjectJointGeneric,
    RigidBodyInertia,
    VObjectJointGeneric,
)
from activemirror.exudyn_model._exudyn import load as load_exudyn
from activemirror.exudyn_model.actuation import add_load_object
from activemirror.exudyn_model.bodies import (
    TRIAD_EPSILON_M,
    FlexibleBody,
    RigidBodyData,
    frame_rotation,
    virtual_rows,
)
from activemirror.exudyn_model.connectors import (
    CompiledJoints,
    add_actuator,
    add_joint,
    add_joint_objects,
    add_torque,
    compiled_joint_indices,
)
from activemirror.exudyn_model.modal_damper import ModalDamper, add_modal_damper
from activemirror.exudyn_model.paths import ActuatorPaths, add_path_objects
from activemirror.exudyn_model.settings import ACTUATOR_INPUTS, ACTUATOR_PATHS
from activemirror.exudyn_model.structure import Structure, actuator_frame

__all__ = ["ExudynSystem", "build_system", "rotation_vector", "marker_offsets",
           "joint_patch", "joint_patch_weights", "patch_marker_frame", "hinge_patches", "RBE2_DEPENDENT_WEIGHT"]

logger = logging.getLogger(__name__)


def rotation_vector(a: np.ndarray) -> np.ndarray:
    """Rotation vector (axis × angle) [rad] of a rotation matrix (angle < π); on Python floats (called a few
    times per control sample by the measurement)."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = np.asarray(a, float).tolist()
    c = min(1.0, max(-1.0, (a00 + a11 + a22 - 1.0) / 2.0))
    wx, wy, wz = (a21 - a12) / 2.0, (a02 - a20) / 2.0, (a10 - a01) / 2.0
    s = math.sqrt(wx * wx + wy * wy + wz * wz)
    if s < 1e-12:
        return np.array([wx, wy, wz])
    f = math.atan2(s, c) / s
    return np.array([wx * f, wy * f, wz * f])


@dataclass
class _Body:
    """Exudyn handles and coordinate indices of one body."""

    flexible: bool
    obj: int
    node_rigid: int
    node_modal: int
    n_mesh: int
    virtual: list = field(default_factory=list)  # requested (node, offset) per virtual node, in order
    rigid_coords: np.ndarray | None = None
    modal_coords: np.ndarray | None = None


@dataclass
class ExudynSystem:
    """An assembled Exudyn system and the data to evaluate its outputs (module docstring).

    Attributes
    ----------
    exu : module
    SC, mbs : Exudyn system container and main system
    structure : Structure
    bodies : list of _Body
    actuator_objects : list of int
        One actuator-path connector per actuator.
    joint_objects : list of int
    torque_load : int
    load_object : int or None
        The ``ObjectGenericODE2`` carrying all actuator forces (``actuator_input = "vector"``), else None.
    paths : ActuatorPaths or None
        The compiled actuator paths (``actuator_paths = "kernel"``, :mod:`.paths`); then there are no
        actuator connectors and no load object.
    compiled_measurement : bool
        With compiled paths, :meth:`actuator_displacement` through their compiled kernel (same formula).
    joints : CompiledJoints or None
        The compiled joints (``compiled_joints = True``, :mod:`.connectors`); their ``joint_objects`` are None.
    modal_damper : ModalDamper or None
        The system-level modal damper (:attr:`Structure.modal_damping`, :mod:`.modal_damper`).
    """

    exu: object
    SC: object
    mbs: object
    structure: Structure
    bodies: list
    actuator_objects: list
    joint_objects: list
    torque_load: int
    load_object: int | None = None
    paths: object = None
    compiled_measurement: bool = True
    joints: object = None
    modal_damper: object = None
    _out: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ state access
    def frames(self, q_total: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body frame positions (n_b, 3) [m] and rotations (n_b, 3, 3) from the total coordinates."""
        nb = len(self.bodies)
        r = np.empty((nb, 3))
        a = np.empty((nb, 3, 3))
        for i, b in enumerate(self.bodies):
            c = q_total[b.rigid_coords]
            r[i] = c[:3]
            a[i] = frame_rotation(c[3:])
        return r, a

    def _points(self, key: str, q_total, r, a) -> np.ndarray:
        """Global positions of a precomputed point set."""
        body, x, psi = self._out[key]
        b = self.bodies[body]
        local = x if psi is None else x + (psi @ q_total[b.modal_coords]).reshape(-1, 3)
        return r[body] + local @ a[body].T

    def actuator_displacement(self, q_total: np.ndarray) -> np.ndarray:
        """Relative axial displacement of every actuator along the base's body-fixed axis [m]."""
        if self.paths is not None and self.compiled_measurement:
            return self.paths.actuator_displacement(q_total)
        r, a = self.frames(q_total)
        out = np.empty(self.structure.actuators.n)
        for (mb, bb), (idx, axis_local) in self._out["act_groups"].items():
            dp = self._points(f"act_m{mb}_{bb}", q_total, r, a) - self._points(f"act_n{mb}_{bb}", q_total, r, a)
            out[idx] = np.einsum("ij,ij->i", dp @ a[bb] - self._out[f"act_r{mb}_{bb}"], axis_local)
        return out

    def attitude(self, q_total: np.ndarray) -> np.ndarray:
        """Bus rotation vector about the principal axes [rad]."""
        b = self.bodies[self.structure.bus]
        a = frame_rotation(q_total[b.rigid_coords][3:])
        return self.structure.principal_axes.T @ rotation_vector(a @ self._out["bus_a0"].T)

    def attitude_rate(self) -> np.ndarray:
        """Bus angular velocity about the principal axes [rad/s]."""
        w = self.mbs.GetNodeOutput(self.bodies[self.structure.bus].node_rigid, self.exu.OutputVariableType.AngularVelocity)
        return self.structure.principal_axes.T @ np.asarray(w)

    def los_points(self, q_total: np.ndarray) -> np.ndarray:
        """(n_los, 6): T1 T2 T3 [m], R1 R2 R3 [rad] of the line-of-sight points, global frame."""
        points = self._out["los"]
        out = np.zeros((len(points), 6))
        frames: dict = {}                     # only the LOS bodies' frames (one evaluation per body)
        for k, (body, rigid, modal, x, t_rows, r_rows, x0, a0) in enumerate(points):
            if body not in frames:
                c = q_total[rigid]
                frames[body] = (c[:3], frame_rotation(c[3:]))
            r, a = frames[body]
            rot = rotation_vector(a @ a0.T)
            if modal is not None:
                zeta = q_total[modal]
                x = x + t_rows @ zeta
                rot = rot + a @ (r_rows @ zeta)
            out[k, :3] = r + a @ x - x0
            out[k, 3:] = rot
        return out

    def body_damping_matrix(self) -> np.ndarray:
        """(ODE2, ODE2) the flexible bodies' modal damping (``damping_reduced`` [N·s/m] on each body's modal
        coordinates), the bodies' share of the damping Jacobian at rest
        (:func:`~.plant.linearized_damping`); the rest is the joints' and actuator paths' dampers."""
        n = self.mbs.systemData.ODE2Size()
        c = np.zeros((n, n))
        for b, data in zip(self.bodies, self.structure.bodies, strict=True):
            if b.flexible:
                c[np.ix_(b.modal_coords, b.modal_coords)] = data.damping_reduced
        return c

    def q_total(self) -> np.ndarray:
        """Current total ODE2 coordinates (reference + displacement)."""
        return self._out["q_ref"] + self.mbs.systemData.GetODE2Coordinates()


# ---------------------------------------------------------------------- building
def marker_offsets(frame: np.ndarray, nodes: int = 3, epsilon: float = TRIAD_EPSILON_M) -> np.ndarray:
    """(nodes, 3) body-frame offsets of the virtual nodes of a single-node rigid marker.

    ``nodes = 3``: an equilateral triangle of radius ε in the plane normal to ``frame[:, 2]`` (centroid at
    the point, three non-collinear nodes: the fewest a ``MarkerSuperElementRigid`` accepts); ``nodes = 6``:
    the symmetric triad ±ε along the frame axes (``docs/design/exudyn.md`` §2.3). Both give the node's 6-DOF motion exactly
    (the virtual nodes move rigidly with it) and put the marker centre on the point.
    """
    f = np.asarray(frame, float)
    if nodes == 6:
        return np.concatenate([f.T, -f.T]) * epsilon
    if nodes != 3:
        raise ConfigError(f"rigid_marker_nodes = {nodes!r}; allowed: 3 (triangle) or 6 (triad)")
    angles = 2 * np.pi * np.arange(3) / 3
    return epsilon * (np.cos(angles)[:, None] * f[:, 0] + np.sin(angles)[:, None] * f[:, 1])


def _virtual_requests(structure: Structure, marker_nodes: int = 3, actuator_nodes: bool = True) -> list[list]:
    """Per body, the (tag, key, node, body-frame offset) of every virtual node, in creation order.

    ``actuator_nodes = False``: none for the actuators (compiled paths work on the point rows directly).
    """
    req = [[] for _ in structure.bodies]
    acts = structure.actuators
    body_fixed = acts.formulation == "body"
    for i in range(acts.n if actuator_nodes else 0):
        bb, bn = int(acts.base_body[i]), int(acts.base_node[i])
        mb, mn = int(acts.mirror_body[i]), int(acts.mirror_node[i])
        body = structure.bodies[bb]
        p = structure.global_position(mb, mn)
        frame = actuator_frame(acts.axis[i])
        if isinstance(body, FlexibleBody):
            d = body.rotation.T @ (p - structure.global_position(bb, bn))
            offsets = [d + e for e in marker_offsets(body.rotation.T @ frame, marker_nodes)] if body_fixed else [d]
            req[bb].extend(("act", i, bn, off) for off in offsets)
        mirror = structure.bodies[mb]
        if body_fixed and isinstance(mirror, FlexibleBody):
            req[mb].extend(("act_m", i, mn, e) for e in marker_offsets(mirror.rotation.T @ frame, marker_nodes))
    for k, j in enumerate(structure.joints):
        for side, (bi, ni) in enumerate(((j.body_a, j.node_a), (j.body_b, j.node_b))):
            body = structure.bodies[bi]
            if isinstance(body, FlexibleBody) and not len(joint_patch(j, side)):
                d = body.rotation.T @ (np.asarray(j.point, float) - structure.global_position(bi, ni))
                for e in marker_offsets(body.rotation.T @ np.asarray(j.frame, float), marker_nodes):
                    req[bi].append(("joint", (k, side), ni, d + e))
    return req


def joint_patch_weights(joint, side: int) -> np.ndarray:
    """Patch weights of side ``side`` of ``joint`` (empty: equal weights; absent on older :class:`Joint` data)."""
    return np.asarray(getattr(joint, "patch_weights_a" if side == 0 else "patch_weights_b", ()) or (), dtype=float)


def joint_patch(joint, side: int) -> np.ndarray:
    """Patch node indices of side ``side`` (0 = a, 1 = b) of ``joint``; empty = single-node marker.

    Read from the joint's optional ``patch_a`` / ``patch_b`` fields (absent on older :class:`Joint` data).
    """
    return np.asarray(getattr(joint, "patch_a" if side == 0 else "patch_b", ()) or (), dtype=np.int64)


def _node_type(exu, rotation_parameters: str):
    return exu.NodeType.RotationRxyz if rotation_parameters == "Rxyz" else exu.NodeType.RotationEulerParameters


def _add_flexible(exu, mbs, body: FlexibleBody, requests, velocity, omega, rotation_parameters) -> _Body:
    n = body.n_nodes
    t_rows = (np.arange(n)[:, None] * 6 + np.arange(3)).ravel()
    fem = FEMinterface()
    fem.nodes = {"Position": body.positions.copy()}
    fem.massMatrix = sp.diags(body.lumped_mass).tocsr()
    fem.stiffnessMatrix = sp.csr_matrix((3 * n, 3 * n))
    fem.modeBasis = {"matrix": body.basis[t_rows], "type": "NormalModes"}
    cms = ObjectFFRFreducedOrderInterface(fem, rigidBodyNodeType=_node_type(exu, rotation_parameters))
    cms.massMatrixReduced = body.mass_reduced.copy()
    cms.stiffnessMatrixReduced = body.stiffness_reduced.copy()
    cms.totalMass = float(body.total_mass)
    cms.chiU = body.chi_u.copy()
    cms.inertiaLocal = body.inertia_local.copy()
    cms.mPhitTPsi = body.m_phit_psi.copy()
    cms.mXRefTildePsi = body.m_xref_tilde_psi.copy()
    n7 = cms.nODE2rigid
    cms.massMatrixFFRFreduced[0:3, 0:3] = body.total_mass * np.eye(3)
    cms.massMatrixFFRFreduced[n7:, n7:] = body.mass_reduced
    if requests:
        rows = np.concatenate([virtual_rows(body, node, off) for _, _, node, off in requests])
        pos = np.array([body.positions[node] + off for _, _, node, off in requests])
        cms.modeBasis = np.vstack([cms.modeBasis, rows])
        cms.xRef = np.concatenate([cms.xRef, pos.ravel()])
        cms.nNodes = n + len(requests)
    d = cms.AddObjectFFRFreducedOrder(mbs, positionRef=body.origin.tolist(), rotationMatrixRef=body.rotation.tolist(),
                                      initialVelocity=list(velocity), initialAngularVelocity=list(omega),
                                      name=body.name)
    obj = d["oFFRFreducedOrder"]
    if np.any(body.damping_reduced):
        mc = exu.MatrixContainer()
        mc.SetWithDenseMatrix(body.damping_reduced, useDenseMatrix=False)
        mbs.SetObjectParameter(obj, "dampingMatrixReduced", mc)
    return _Body(True, obj, d["nRigidBody"], d["nGenericODE2"], n, list(requests))


def _add_rigid(exu, mbs, body: RigidBodyData, velocity, omega, rotation_parameters) -> _Body:
    inertia = RigidBodyInertia(mass=body.total_mass, inertiaTensor=body.inertia_local, com=body.chi_u)
    d = mbs.CreateRigidBody(name=body.name, referencePosition=body.origin.tolist(),
                            referenceRotationMatrix=body.rotation.tolist(), initialVelocity=list(velocity),
                            initialAngularVelocity=list(omega), inertia=inertia, gravity=[0.0, 0.0, 0.0],
                            nodeType=_node_type(exu, rotation_parameters), show=False, returnDict=True)
    return _Body(False, d["bodyNumber"], d["nodeNumber"], -1, body.n_nodes)


def _virtual_node(handle: _Body, tag, key) -> list[int]:
    return [handle.n_mesh + k for k, (t, kk, _, _) in enumerate(handle.virtual) if t == tag and kk == key]


def _position_marker(mbs, structure, bodies, body: int, node: int | None, mesh_nodes=None, local=None):
    h = bodies[body]
    if h.flexible:
        nodes = mesh_nodes if mesh_nodes is not None else [node]
        return mbs.AddMarker(MarkerSuperElementPosition(bodyNumber=h.obj, meshNodeNumbers=list(nodes),
                                                        weightingFactors=[1.0 / len(nodes)] * len(nodes)))
    data = structure.bodies[body]
    p = data.positions[node] if local is None else local
    return mbs.AddMarker(MarkerBodyPosition(bodyNumber=h.obj, localPosition=list(map(float, p))))


def _body_fixed_actuators(exu, mbs, structure, bodies) -> list[int]:
    """Actuator paths as rigid-body spring-dampers in the base's actuator frame (formulation "body")."""
    acts = structure.actuators
    k = np.diag([acts.k_transverse, acts.k_transverse, acts.k_axial, 0.0, 0.0, 0.0])
    c_t, c_a = acts.damping_of()
    out = []
    for i in range(acts.n):
        c = np.diag([c_t[i], c_t[i], c_a[i], 0.0, 0.0, 0.0])
        mb, mn = int(acts.mirror_body[i]), int(acts.mirror_node[i])
        p = structure.global_position(mb, mn)
        frame = actuator_frame(acts.axis[i])
        m_base = _rigid_marker(exu, mbs, structure, bodies, int(acts.base_body[i]), i, p, frame, tag="act")
        m_mirror = _rigid_marker(exu, mbs, structure, bodies, mb, i, p, frame, tag="act_m")
        out.append(add_joint(exu, mbs, m_base, m_mirror, k, c))
    return out


def _rank(x: np.ndarray) -> int:
    """Rank of the centred point set x (k, 3): 2 or 3 for a patch that can carry a rotation."""
    return int(np.linalg.matrix_rank(x - x.mean(axis=0), tol=1e-9 * max(np.ptp(x), 1e-30))) if len(x) else 0


#: Weight of each RBE2 dependent grid in an RBE2 hinge patch (the joint grid carries the rest): the patch
#: centre lies within 1e-3 × (dependents' distance) of the joint grid. Exudyn's ``MarkerSuperElementRigid``
#: does not carry its centre-to-point offset (``localHT`` translation) exactly with the patch's elastic
#: rotation; the smaller the offset, the closer the petal modes stay to the FE ones
#: (``docs/design/exudyn.md`` §9.5).
RBE2_DEPENDENT_WEIGHT = 1.0e-3


def hinge_patches(structure: Structure, n_nodes: int = 4, kinds=("hinge",), *, rbe2=None, names=()) -> Structure:
    """Copy of ``structure`` whose hinge joints act on node patches of flexible bodies.

    The joints patched are those of the given ``kinds`` and those named in ``names`` (e.g. the reference
    model's hinge CBUSHes, which are ``"interface"`` joints: :func:`~.from_fe.hinge_joint_names`). Each
    flexible side without a patch gets, in this order of preference:

    1. **the RBE2 patch**: when the side's joint grid is the independent grid of an RBE2 in ``rbe2``
       (independent grid id → dependent grid ids, :func:`~.from_fe.rbe2_dependents`), the joint grid and
       the dependent grids that are nodes of the body, provided they are not collinear. These grids move
       rigidly with the joint grid (that is how the deck models the hinge: the petal back-plane's hinge
       grid is an RBE2 on three back-plane grids), so the patch marker carries the joint grid's 6-DOF motion
       for any positive weights; the dependents get :data:`RBE2_DEPENDENT_WEIGHT` each and the joint grid
       the rest, so that the marker centre stays on the joint point (see there why);
    2. otherwise (no RBE2, or too few or collinear RBE2 grids in the body; logged) **the nearest nodes**:
       the ``n_nodes`` FE nodes nearest to the joint's node (itself included), extended by the next nearest
       until they are not collinear;
    3. a body without such nodes keeps its single-node marker (logged).

    The patch becomes ``patch_a``/``patch_b`` (:class:`~.structure.Joint`; equal weights, marker shifted to the
    joint point: :func:`patch_marker_frame`).
    """
    if n_nodes < 3:
        raise ConfigError(f"n_nodes = {n_nodes}: a patch needs at least three nodes")
    rbe2 = {int(k): tuple(int(g) for g in v) for k, v in (rbe2 or {}).items()}
    names = set(names)
    unknown = names - {j.name for j in structure.joints}
    if unknown:
        raise ConfigError(f"hinge_patches: no joints named {sorted(unknown)[:4]} in structure {structure.name!r}")
    joints = []
    for j in structure.joints:
        changes = {}
        for side, (bi, ni) in enumerate(((j.body_a, j.node_a), (j.body_b, j.node_b))):
            body = structure.bodies[bi]
            if (j.kind not in kinds and j.name not in names) or not isinstance(body, FlexibleBody) \
                    or len(joint_patch(j, side)):
                continue
            patch = _rbe2_patch(body, ni, rbe2, j.name) if rbe2 else None
            weights = ()
            if patch is not None:
                weights = (1.0 - RBE2_DEPENDENT_WEIGHT * (patch.size - 1),) + (RBE2_DEPENDENT_WEIGHT,) * (patch.size - 1)
            else:
                patch = _nearest_patch(body, ni, n_nodes)
            if patch is None:
                logger.info("joint %r: body %r has no non-collinear node patch; single-node marker kept",
                            j.name, body.name)
                continue
            key = "a" if side == 0 else "b"
            changes[f"patch_{key}"] = tuple(int(x) for x in patch)
            changes[f"patch_weights_{key}"] = weights
        joints.append(j.with_(**changes) if changes else j)
    return structure.with_(joints=tuple(joints))


def _rbe2_patch(body: FlexibleBody, node: int, rbe2: dict, name: str):
    """Body nodes of the RBE2 whose independent grid is ``node`` (hinge_patches, 1.), or None (logged)."""
    grid = int(body.grid_ids[node])
    if grid not in rbe2:
        logger.info("joint %r: grid %d of body %r is no RBE2 independent grid; nearest-node patch", name, grid,
                    body.name)
        return None
    index = {int(g): k for k, g in enumerate(body.grid_ids)}
    patch = [node, *(index[g] for g in rbe2[grid] if g in index and index[g] != node)]
    if len(patch) < 3 or _rank(body.positions[patch]) < 2:
        logger.info("joint %r: the RBE2 on grid %d gives body %r only %d grids or collinear ones (%s); "
                    "nearest-node patch", name, grid, body.name, len(patch), [int(body.grid_ids[k]) for k in patch])
        return None
    return np.asarray(patch, dtype=np.int64)


def _nearest_patch(body: FlexibleBody, node: int, n_nodes: int):
    """The ``n_nodes`` nodes nearest to ``node``, extended until not collinear (hinge_patches, 2.), or None."""
    order = np.argsort(np.linalg.norm(body.positions - body.positions[node], axis=1), kind="stable")
    k = min(n_nodes, order.size)
    while k < order.size and _rank(body.positions[order[:k]]) < 2:
        k += 1
    return order[:k] if _rank(body.positions[order[:k]]) >= 2 else None


def patch_marker_frame(positions: np.ndarray, patch: np.ndarray, point_local: np.ndarray, name: str, weights=None):
    """Weights (equal unless given; normalised) and the ``localHT`` translation [m] of a patch marker centred
    on ``point_local``.

    ``MarkerSuperElementRigid`` puts its centre at the weighted mean of the patch nodes and fits its rotation
    to their motion (an RBE3-like average); the translation moves the centre to the joint point.

    Raises
    ------
    ConfigError
        If the patch has fewer than three nodes or they are collinear (no rotation can be fitted).
    """
    if patch.size and (patch.min() < 0 or patch.max() >= positions.shape[0]):
        raise ConfigError(f"joint {name!r}: patch nodes {patch.tolist()} outside the body's {positions.shape[0]} nodes")
    x = positions[patch]
    if patch.size < 3 or _rank(x) < 2:
        raise ConfigError(f"joint {name!r}: a hinge patch needs at least three non-collinear nodes, got "
                          f"{patch.tolist()} at {x.round(6).tolist()}")
    w = np.full(patch.size, 1.0) if weights is None or not len(weights) else np.asarray(weights, float)
    if w.shape != (patch.size,) or np.any(w <= 0):
        raise ConfigError(f"joint {name!r}: patch weights {w.tolist()} must be {patch.size} positive values")
    w = w / w.sum()
    return w, np.asarray(point_local, float) - w @ x


def _rigid_marker(exu, mbs, structure, bodies, body: int, key, point, frame, tag="joint", patch=None, name="",
                  weights=None):
    h = bodies[body]
    data = structure.bodies[body]
    rot = data.rotation.T @ frame
    local = data.rotation.T @ (np.asarray(point, float) - data.origin)
    if h.flexible and patch is not None and patch.size:
        weights, shift = patch_marker_frame(data.positions, patch, local, name, weights)
        return mbs.AddMarker(MarkerSuperElementRigid(bodyNumber=h.obj, meshNodeNumbers=patch.tolist(),
                                                     weightingFactors=weights.tolist(),
                                                     localHT=exu.HT(rotation=rot.tolist(), translation=shift.tolist())))
    if h.flexible:
        triad = _virtual_node(h, tag, key)
        return mbs.AddMarker(MarkerSuperElementRigid(bodyNumber=h.obj, meshNodeNumbers=triad,
                                                     weightingFactors=[1.0 / len(triad)] * len(triad),
                                                     localHT=exu.HT(rotation=rot.tolist(), translation=[0.0, 0.0, 0.0])))
    return mbs.AddMarker(MarkerBodyRigid(bodyNumber=h.obj, localHT=exu.HT(rotation=rot.tolist(), translation=local.tolist())))


def _hold_frames(mbs, structure: Structure, bodies) -> None:
    """Fix the frames of the bodies in ``structure.ground`` (a clamped structure): a generic joint with all six
    axes constrained between the rigid-body node and a ground frame coinciding with it."""
    if not structure.ground:
        return
    ground = mbs.AddObject(ObjectGround(referencePosition=[0.0, 0.0, 0.0]))
    for b in structure.ground:
        data = structure.bodies[int(b)]
        m_ground = mbs.AddMarker(MarkerBodyRigid(bodyNumber=ground, localPosition=np.asarray(data.origin, float).tolist()))
        m_node = mbs.AddMarker(MarkerNodeRigid(nodeNumber=bodies[int(b)].node_rigid))
        mbs.AddObject(ObjectJointGeneric(markerNumbers=[m_ground, m_node], constrainedAxes=[1] * 6,
                                         rotationMarker0=np.asarray(data.rotation, float).tolist(),
                                         rotationMarker1=np.eye(3).tolist(), visualization=VObjectJointGeneric(show=False)))


def build_system(structure: Structure, *, fast_module: bool = True, angular_velocity=(0.0, 0.0, 0.0),
                 about=None, rotation_parameters: str = "EulerParameters", actuator_input: str = "vector",
                 rigid_marker_nodes: int = 3, actuator_paths: str = "kernel",
                 compiled_measurement: bool = True, compiled_joints: bool = True) -> ExudynSystem:
    """Create and assemble the Exudyn system of ``structure``.

    Parameters
    ----------
    structure : Structure
    fast_module : bool
        Load the fast Exudyn module if Exudyn is not imported yet (:mod:`._exudyn`).
    angular_velocity : (3,) [rad/s]
        Initial rigid rotation rate of the whole satellite (global frame), e.g. for invariance checks.
    about : (3,) [m], optional
        Point the initial rotation is about (default: the first body's origin).
    rotation_parameters : str
        "EulerParameters" or "Rxyz" (:class:`~.settings.SolverSettings`).
    actuator_input : str
        "vector": all actuator forces in one ``ObjectGenericODE2`` force vector (:mod:`.actuation`);
        "offset": through each actuator path's spring offset.
    rigid_marker_nodes : int
        Virtual nodes of each single-node rigid marker: 3 (triangle) or 6 (triad), :func:`marker_offsets`.
    actuator_paths : str
        "kernel": all actuator paths and forces in compiled user functions (:mod:`.paths`, no connectors);
        "connectors": one Exudyn connector per actuator (:mod:`.connectors`), forces per ``actuator_input``.
    compiled_measurement : bool
        With compiled paths, evaluate the actuator displacements in their compiled kernel (else numpy).
    compiled_joints : bool
        Joints without node patches as compiled user functions, one object per body pair
        (:func:`~.connectors.add_joint_objects`, default, as ``SolverSettings.compiled_joints``), instead of one
        ``RigidBodySpringDamper`` each (False).
    """
    exu = load_exudyn(fast_module)
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    omega = np.asarray(angular_velocity, float)
    c = structure.bodies[0].origin if about is None else np.asarray(about, float)
    if actuator_paths not in ACTUATOR_PATHS:
        raise ConfigError(f"actuator_paths = {actuator_paths!r}; allowed: {ACTUATOR_PATHS}")
    kernel = actuator_paths == "kernel"
    requests = _virtual_requests(structure, rigid_marker_nodes, actuator_nodes=not kernel)
    bodies = []
    for i, body in enumerate(structure.bodies):
        v = np.cross(omega, body.origin - c)
        if isinstance(body, FlexibleBody):
            bodies.append(_add_flexible(exu, mbs, body, requests[i], v, omega, rotation_parameters))
        else:
            if requests[i]:
                raise ConfigError(f"rigid body {body.name!r} got virtual-node requests")
            bodies.append(_add_rigid(exu, mbs, body, v, omega, rotation_parameters))
    acts = structure.actuators
    act_objects = []
    c_t, c_a = acts.damping_of()
    for i in range(acts.n if acts.formulation == "cartesian" and not kernel else 0):
        bb, bn = int(acts.base_body[i]), int(acts.base_node[i])
        mb, mn = int(acts.mirror_body[i]), int(acts.mirror_node[i])
        p = structure.global_position(mb, mn)
        if bodies[bb].flexible:
            m_base = _position_marker(mbs, structure, bodies, bb, None, mesh_nodes=_virtual_node(bodies[bb], "act", i))
        else:
            data = structure.bodies[bb]
            m_base = _position_marker(mbs, structure, bodies, bb, bn, local=data.rotation.T @ (p - data.origin))
        m_mirror = _position_marker(mbs, structure, bodies, mb, mn)
        act_objects.append(add_actuator(exu, mbs, m_base, m_mirror, acts.axis[i], acts.k_transverse, acts.k_axial,
                                        float(c_t[i]), float(c_a[i])))
    if acts.formulation == "body" and not kernel:
        act_objects = _body_fixed_actuators(exu, mbs, structure, bodies)
    joint_objects = []
    compiled = set(compiled_joint_indices(structure)) if compiled_joints else set()
    for k, j in enumerate(structure.joints):
        if k in compiled:
            joint_objects.append(None)
            continue
        frame = np.asarray(j.frame, float)
        ma = _rigid_marker(exu, mbs, structure, bodies, j.body_a, (k, 0), j.point, frame, patch=joint_patch(j, 0),
                           name=j.name, weights=joint_patch_weights(j, 0))
        mb_ = _rigid_marker(exu, mbs, structure, bodies, j.body_b, (k, 1), j.point, frame, patch=joint_patch(j, 1),
                            name=j.name, weights=joint_patch_weights(j, 1))
        if j.rigid:     # an RBE2 between bodies: the relative motions it holds, in the joint frame
            joint_objects.append(mbs.AddObject(ObjectJointGeneric(
                markerNumbers=[ma, mb_], constrainedAxes=[int(c) for c in j.constrained],
                rotationMarker0=np.eye(3).tolist(),
                rotationMarker1=np.eye(3).tolist(), visualization=VObjectJointGeneric(show=False))))
            continue
        joint_objects.append(add_joint(exu, mbs, ma, mb_, j.stiffness, j.damping))
    _hold_frames(mbs, structure, bodies)
    torque = add_torque(exu, mbs, bodies[structure.bus].node_rigid)
    if actuator_input not in ACTUATOR_INPUTS:
        raise ConfigError(f"actuator_input = {actuator_input!r}; allowed: {ACTUATOR_INPUTS}")
    n_rotation = 3 if rotation_parameters == "Rxyz" else 4
    load = add_load_object(exu, mbs, structure, bodies, n_rotation) if actuator_input == "vector" and not kernel else None
    path_objects = add_path_objects(exu, mbs, structure, bodies, n_rotation) if kernel else []
    joint_groups = add_joint_objects(exu, mbs, structure, bodies, sorted(compiled), n_rotation) if compiled else []
    damper = add_modal_damper(exu, mbs, structure, bodies, n_rotation)
    mbs.Assemble()
    sd = mbs.systemData
    for b in bodies:
        b.rigid_coords = np.asarray(sd.GetNodeLTGODE2(b.node_rigid), dtype=np.int64)
        b.modal_coords = np.asarray(sd.GetNodeLTGODE2(b.node_modal), dtype=np.int64) if b.flexible else np.zeros(0, np.int64)
    system = ExudynSystem(exu, SC, mbs, structure, bodies, act_objects, joint_objects, torque, load,
                          compiled_measurement=compiled_measurement)
    _prepare_outputs(system)
    if actuator_input == "offset" and not kernel and any(np.any(v != 0.0) for k, v in system._out.items()
                                                         if k.startswith("act_r")):
        raise ConfigError("actuator_input = 'offset' puts an actuator's reaction on the spring's base point, but "
                          f"{structure.name!r} has actuators whose grids lie apart across their axis; use "
                          "actuator_input = 'vector' or actuator_paths = 'kernel'")
    if kernel:
        system.paths = ActuatorPaths(system, path_objects)
    if compiled:
        system.joints = CompiledJoints(system, joint_groups)
    if damper is not None:
        system.modal_damper = ModalDamper(exu, mbs, structure, bodies, *damper)
    logger.info("Exudyn system %r: %d bodies, %d actuators, %d joints, %d ODE2 coordinates", structure.name,
                len(bodies), acts.n, len(joint_objects), sd.ODE2Size())
    return system


#: Distance [m] across its axis between an actuator's two grids up to which (plus 1e-9 of the distance
#: itself, round-off of the axis) the reaction node's point and the spring's point are one (:func:`_prepare_outputs`).
ACROSS_TOL_M = 1e-12


def _point_set(system: ExudynSystem, body: int, x: np.ndarray, psi: np.ndarray | None):
    return body, np.asarray(x, float).reshape(-1, 3), psi


def _prepare_outputs(system: ExudynSystem) -> None:
    """Point sets of the outputs. Per (mirror body, base body) of the actuators: ``act_m`` the mirror nodes,
    ``act_b`` the spring's base point (coincident with the mirror node, moving rigidly with the base node),
    ``act_n`` the point the reaction force acts on (the base node) and ``act_r`` its rest offset to the mirror
    node in the base frame; where the two grids lie on the axis, ``act_n`` is ``act_b`` and ``act_r`` zero."""
    s = system.structure
    acts = s.actuators
    out = system._out
    out["q_ref"] = np.asarray(system.mbs.systemData.GetODE2Coordinates(configuration=system.exu.ConfigurationType.Reference))
    groups: dict = {}
    for i in range(acts.n):
        groups.setdefault((int(acts.mirror_body[i]), int(acts.base_body[i])), []).append(i)
    out["act_groups"] = {}
    for (mb, bb), idx in groups.items():
        idx = np.asarray(idx, dtype=np.int64)
        mdata, bdata = s.bodies[mb], s.bodies[bb]
        mnodes = acts.mirror_node[idx]
        if isinstance(mdata, FlexibleBody):
            out[f"act_m{mb}_{bb}"] = _point_set(system, mb, mdata.positions[mnodes], mdata.translation_rows(mnodes))
        else:
            out[f"act_m{mb}_{bb}"] = _point_set(system, mb, mdata.positions[mnodes], None)
        xb, pb, xn, pn, r0 = [], [], [], [], []
        axis_local = acts.axis[idx] @ bdata.rotation
        for i, a in zip(idx.tolist(), axis_local, strict=True):
            p = s.global_position(mb, int(acts.mirror_node[i]))
            node = int(acts.base_node[i])
            d = bdata.rotation.T @ (p - s.global_position(bb, node))      # rest offset, base frame
            xb.append(bdata.rotation.T @ (p - bdata.origin))
            rows = virtual_rows(bdata, node, d) if isinstance(bdata, FlexibleBody) else None
            if rows is not None:
                pb.append(rows)
            across = np.linalg.norm(d - (d @ a) * a) > ACROSS_TOL_M + 1e-9 * np.linalg.norm(d)
            xn.append(bdata.positions[node] if across else xb[-1])
            r0.append(d if across else np.zeros(3))
            if rows is not None:
                pn.append(bdata.translation_rows([node]) if across else rows)
        out[f"act_b{mb}_{bb}"] = _point_set(system, bb, np.array(xb), np.vstack(pb) if pb else None)
        out[f"act_n{mb}_{bb}"] = _point_set(system, bb, np.array(xn), np.vstack(pn) if pn else None)
        out[f"act_r{mb}_{bb}"] = np.array(r0)
        out["act_groups"][(mb, bb)] = (idx, axis_local)
    out["bus_a0"] = s.bodies[s.bus].rotation
    out["los_ref"] = [(s.global_position(b, n), s.bodies[b].rotation) for b, n in s.los]
    # per LOS point: body, its rigid and modal coordinates, node position, Ψ₆ translation and rotation rows, and
    # the reference position and rotation (cheaper per sample than all body frames and the mode basis each call)
    out["los"] = []
    for (b, n), (x0, a0) in zip(s.los, out["los_ref"], strict=True):
        data, handle = s.bodies[b], system.bodies[b]
        flexible = handle.flexible
        out["los"].append((int(b), np.asarray(handle.rigid_coords), np.asarray(handle.modal_coords) if flexible else None,
                           np.asarray(data.positions[n], float), data.translation_rows([n]) if flexible else None,
                           data.rotation_rows([n]) if flexible else None, x0, a0))
