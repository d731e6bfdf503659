r"""A :class:`~.structure.Structure` from Craig–Bampton components and the connectors of the FE model.

The reductions package splits the global K into components and two-node connectors
(:func:`~activemirror.fem_import.reduction.split_components`). Every rigid-body-invariant connector between
grid i (component a) and grid j (component b) is a six-component spring at grid j,

.. math:: U = \tfrac12 (u_j - T_{ji}u_i)^T K^e_{jj} (u_j - T_{ji}u_i), \qquad
          T_{ji} = \begin{bmatrix} I & -S(x_j - x_i) \\ 0 & I \end{bmatrix},
          \qquad K^e_{jj} = -K_{ij}^T\begin{bmatrix} I & S(x_j - x_i) \\ 0 & I \end{bmatrix},

i.e. exactly a :class:`~.structure.Joint` at x_j with the full 6 × 6 stiffness :math:`K^e_{jj}` (basic axes)
between node i transported to x_j and node j. Connectors between an actuator's mirror and body grids become
the actuator path instead (their translational K^e must be diagonal in basic: transverse, axial; their
rotational part zero: spherical stinger ends, study §2).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from activemirror.errors import ConfigError
from activemirror.exudyn_model.bases import attachment_body, hybrid_body, point_load
from activemirror.exudyn_model.bodies import (
    RigidBodyData,
    _centre_of_mass,
    _rigid_fields,
    body_from_component,
    skew,
)
from activemirror.exudyn_model.interface import DEFAULT_INTERFACE, InterfaceReduction, reduce_interfaces
from activemirror.exudyn_model.structure import Actuators, Joint, Structure, actuator_frame
from activemirror.fem_import.model import attitude_axes, load_femodel
from activemirror.fem_import.reduction.craig_bampton import component_models, split_components
from activemirror.fem_import.reduction.matrices import MATRICES_FILE, cd_blocks, load_matrices
from activemirror.fem_import.reduction.nastran import deck_matrices
from activemirror.fem_import.reference.components import (
    COMPONENTS_FILE,
    load_components,
    prepare_craig_bampton,
)

__all__ = ["structure_from_components", "structure_from_split", "structure_from_reference", "connector_elements",
           "rbe2_dependents", "hinge_joint_names"]

logger = logging.getLogger(__name__)


def connector_elements(fe, split) -> list[tuple[int, int, np.ndarray]]:
    """(grid i, grid j, K^e_jj (6, 6), basic axes) of every connector grid pair, i < j (module docstring; the
    matrix DOFs are in each grid's CD frame, ``fe.grid_cd_rotation``)."""
    mats = split.matrices
    k = split.connector.tocsr()
    lookup = {(int(g), int(c)): r for r, (g, c) in enumerate(mats.dofs)}
    coo = k.tocoo()
    gr, gc = mats.dofs[coo.row, 0], mats.dofs[coo.col, 0]
    pairs = sorted({(int(a), int(b)) for a, b in zip(gr, gc, strict=True) if a < b})
    xyz = {int(g): x for g, x in zip(fe.grid_ids, fe.grid_xyz, strict=True)}
    out = []
    for gi, gj in pairs:
        ri = np.array([lookup.get((gi, c), -1) for c in range(1, 7)])
        rj = np.array([lookup.get((gj, c), -1) for c in range(1, 7)])
        kij = np.zeros((6, 6))  # a DOF not in the set (AUTOSPC'd, condensed) carries nothing
        kij[np.ix_(ri >= 0, rj >= 0)] = k[ri[ri >= 0]][:, rj[rj >= 0]].toarray()
        t_i, t_j = cd_blocks(fe.grid_ids, fe.grid_cd_rotation, [gi, gj])
        kij = t_i @ kij @ t_j.T  # from the grids' CD frames to basic
        gamma = np.eye(6)
        gamma[:3, 3:] = skew(xyz[gj] - xyz[gi])
        kjj = -kij.T @ gamma
        out.append((gi, gj, 0.5 * (kjj + kjj.T)))
    return out


def rbe2_dependents(fe) -> dict[int, tuple[int, ...]]:
    """Independent grid id → dependent grid ids of every RBE2 of ``fe`` (its ``"RBE2"`` element block, rows
    ``[independent, dependent, …, 0 …]``); empty without RBE2s. For :func:`~.system.hinge_patches`.

    The FE model does not record the RBE2 components; the reference deck's RBE2s tie all six
    (``DeckBuilder.rbe2``).
    """
    out: dict[int, tuple[int, ...]] = {}
    for block in fe.elements:
        if block.element_type != "RBE2":
            continue
        for row in np.asarray(block.node_ids, dtype=np.int64):
            deps = tuple(int(g) for g in row[1:] if g > 0)
            out[int(row[0])] = out.get(int(row[0]), ()) + deps
    return out


def hinge_joint_names(structure: Structure, hinge_pairs) -> tuple[str, ...]:
    """Names of the joints of ``structure`` that join the grid pairs ``hinge_pairs`` ((n, 2) grid ids, e.g.
    ``components.h5: interfaces/hinges`` of a reference model), in pair order.

    Raises
    ------
    ConfigError
        If a pair is joined by no joint.
    """
    by_grids = {frozenset((int(structure.bodies[j.body_a].grid_ids[j.node_a]),
                           int(structure.bodies[j.body_b].grid_ids[j.node_b]))): j.name for j in structure.joints}
    names = []
    for a, b in np.asarray(hinge_pairs, dtype=np.int64).reshape(-1, 2):
        name = by_grids.get(frozenset((int(a), int(b))))
        if name is None:
            raise ConfigError(f"hinge grids {int(a)}-{int(b)}: no joint of structure {structure.name!r} joins them")
        names.append(name)
    return tuple(names)


def _rigid(component) -> RigidBodyData:
    return RigidBodyData(name=component.name, total_mass=float(component.total_mass),
                         chi_u=np.asarray(component.chi_u, float), inertia_local=np.asarray(component.inertia_local, float),
                         origin=np.asarray(component.origin, float), rotation=np.eye(3),
                         positions=np.asarray(component.positions, float), grid_ids=np.asarray(component.grid_ids))


def structure_from_components(fe, split, components, *, rigid=(), zeta: float = 0.0, bus: str | None = None,
                              los_grids=(), actuator_damping: tuple[float, float] = (0.0, 0.0),
                              name: str | None = None) -> Structure:
    """Assemble bodies, joints and actuators from Craig–Bampton ``components`` and the ``split`` connectors.

    Parameters
    ----------
    fe : FEModel
        With ``actuators`` (mirror grid, body grid, axis per actuator).
    split : ComponentSplit
    components : sequence of ComponentModel
        In ``split.names`` order.
    rigid : sequence of str
        Components modelled as rigid bodies (e.g. the bus) with their exact FE mass properties.
    zeta : float
        Modal damping ratio of the flexible bodies [-].
    bus : str, optional
        Component carrying the attitude sensors and torque (default: "bus" if there is one, else the first
        rigid component, else the first).
    los_grids : sequence of int
        Line-of-sight grids (secondary mirror ×3, image sensor).
    actuator_damping : (float, float)
        Transverse and axial damping of each actuator path [N·s/m].

    Raises
    ------
    ConfigError
        If an actuator connector is not a diagonal translational spring along a basic axis, the actuators
        do not share one transverse and one axial stiffness, or a component is held by supports.
    """
    held = [c.name for c in components if c.frame_grid < 0]
    if held:
        raise ConfigError(f"components {held} are held by supports (no FFRF frame); the reference model's route "
                          "takes free components only: build a user's model with from_map.structure_from_model")
    bodies = [(_rigid(c) if c.name in rigid else body_from_component(c, zeta=zeta)) for c in components]
    where = {}
    for b, c in enumerate(components):
        for n, g in enumerate(c.grid_ids):
            where[int(g)] = (b, n)
    return _assemble(fe, split, bodies, where, rigid=rigid, bus=bus, los_grids=los_grids,
                     actuator_damping=actuator_damping, name=name)


def _assemble(fe, split, bodies, where, *, rigid, bus, los_grids, actuator_damping, name) -> Structure:
    """Joints and actuators from the split connectors, on bodies whose nodes are mapped by ``where``."""
    names = list(split.names)
    acts = fe.actuators
    act_pair = {}
    for i in range(acts.count):
        act_pair[tuple(sorted((int(acts.mirror_grid_ids[i]), int(acts.body_grid_ids[i]))))] = i
    k_act = np.full((acts.count, 2), np.nan)
    joints = []
    for gi, gj, kjj in connector_elements(fe, split):
        i = act_pair.get((gi, gj))
        if i is None:
            (ba, na), (bb, nb) = where[gi], where[gj]
            joints.append(Joint(name=f"{names[ba]}:{gi}-{names[bb]}:{gj}", body_a=ba, node_a=na, body_b=bb, node_b=nb,
                                point=fe.grid_xyz[fe.grid_index([gj])[0]], frame=np.eye(3), stiffness=kjj,
                                damping=np.zeros((6, 6)), kind="interface"))
            continue
        if gj != int(acts.mirror_grid_ids[i]):
            gamma = np.eye(6)  # re-express the element at the mirror grid
            xi, xj = (fe.grid_xyz[fe.grid_index([g])[0]] for g in (gi, gj))
            gamma[:3, 3:] = -skew(xj - xi)  # T_ji: the spring seen from x_i
            kjj = gamma.T @ kjj @ gamma
        kt = kjj[:3, :3]
        axis = np.asarray(acts.axes[i], float)
        ax = int(np.argmax(np.abs(axis)))
        scale = np.abs(kt).max()
        off = kt - np.diag(np.diag(kt))
        if np.abs(off).max() > 1e-9 * scale or np.abs(kjj[3:, :]).max() > 1e-9 * scale or abs(abs(axis[ax]) - 1) > 1e-9:
            raise ConfigError(f"actuator {i} (SPOINT {int(acts.spoint_ids[i])}): its connector is not a diagonal "
                              "translational spring along a basic axis at the mirror grid; the Exudyn actuator "
                              "path needs transverse/axial stiffness along a basic axis and spherical ends")
        k_act[i] = [np.delete(np.diag(kt), ax).mean(), kt[ax, ax]]
    if np.isnan(k_act).any():
        missing = np.flatnonzero(np.isnan(k_act[:, 0]))[:8].tolist()
        raise ConfigError(f"actuators {missing} have no connector between their mirror and body grids")
    if np.ptp(k_act[:, 0]) > 1e-9 * k_act[:, 0].max() or np.ptp(k_act[:, 1]) > 1e-9 * k_act[:, 1].max():
        raise ConfigError("the actuators differ in transverse or axial stiffness; one value of each is supported")
    mirror = np.array([where[int(g)] for g in acts.mirror_grid_ids])
    base = np.array([where[int(g)] for g in acts.body_grid_ids])
    actuators = Actuators(mirror_body=mirror[:, 0], mirror_node=mirror[:, 1], base_body=base[:, 0],
                          base_node=base[:, 1], axis=np.asarray(acts.axes, float), k_transverse=float(k_act[0, 0]),
                          k_axial=float(k_act[0, 1]), c_transverse=actuator_damping[0], c_axial=actuator_damping[1],
                          group=np.asarray(acts.group, dtype=np.int64))
    if bus is None:
        bus_index = names.index("bus") if "bus" in names else next(
            (b for b, body in enumerate(bodies) if body.name in rigid), 0)
    else:
        bus_index = names.index(bus)
    axes = attitude_axes(fe.mass.inertia)[1] if fe.mass is not None else np.eye(3)
    los = tuple(where[int(g)] for g in los_grids)
    logger.info("structure: %d bodies (%d rigid), %d joints, %d actuators (k_t = %.3g, k_a = %.3g N/m)",
                len(bodies), len(rigid), len(joints), acts.count, k_act[0, 0], k_act[0, 1])
    return Structure(bodies=tuple(bodies), joints=tuple(joints), actuators=actuators, bus=bus_index,
                     principal_axes=axes, los=los, name=name or fe.name)


def _component_6dof(fe, split, c: int):
    """Grid ids, basic coordinates and K₆, M₆ (node-by-node T1…R3) of component ``c`` of the split."""
    dofs = split.matrices.dofs[split.rows[c]]
    nodes = np.unique(dofs[:, 0])
    row6 = np.searchsorted(nodes, dofs[:, 0]) * 6 + dofs[:, 1] - 1
    if row6.size != 6 * nodes.size:
        raise ConfigError(f"component {split.names[c]!r}: every grid needs all six DOFs in the matrix set")
    e = sp.csr_matrix((np.ones(row6.size), (row6, np.arange(row6.size))), shape=(6 * nodes.size, row6.size))
    xyz = fe.grid_xyz[fe.grid_index(nodes)]
    return nodes, xyz, (e @ split.stiffness[c] @ e.T).tocsr(), (e @ split.mass[c] @ e.T).tocsr()


def structure_from_split(fe, split, *, n_modes: int = 10, rigid=(), actuator_dofs: str = "axial",
                         interface: str = "hybrid", zeta: float = 0.0, bus: str | None = None, los_grids=(),
                         actuator_damping: tuple[float, float] = (0.0, 0.0), name: str | None = None) -> Structure:
    """Like :func:`structure_from_components` with interface-reduced bodies.

    ``interface="hybrid"`` (:func:`~.bodies.hybrid_body`): a component with joint grids is a Craig–Bampton
    body fixed at those grids with ``n_modes`` fixed-interface modes, its actuator grids reduced to one
    attachment mode per load direction (the actuator axis, ``actuator_dofs="axial"``; "all" = the axial
    and the two transverse bearing forces, at the base grid with the moment of their offset to the mirror
    point); a component without joints (a mirror on its actuators) gets ``n_modes`` free-free modes
    plus the attachment modes. ``interface="free"``: free-free + attachment modes everywhere (joint loads
    too, :func:`~.bodies.attachment_body`). Statics under the connector loads is exact in both.

    Needs every grid of a component with all six DOFs in the matrix set: the reference model's bus (grids
    with AUTOSPC'd DOFs) is refused with a :class:`ConfigError`; reduce its Craig–Bampton structure with
    :func:`~.interface.reduce_interfaces` instead (the default of :func:`structure_from_reference`).
    """
    if interface not in ("hybrid", "free"):
        raise ConfigError(f"interface = {interface!r}; allowed: 'hybrid', 'free'")
    if actuator_dofs not in ("axial", "all"):
        raise ConfigError(f"actuator_dofs = {actuator_dofs!r}; allowed: 'axial', 'all'")
    acts = fe.actuators
    act_pair = {tuple(sorted((int(m), int(b)))): i
                for i, (m, b) in enumerate(zip(acts.mirror_grid_ids, acts.body_grid_ids, strict=True))}
    loads: dict[int, dict] = {}   # grid -> {key: 6-vector load}
    joint_grids: set = set()
    xyz_of = {int(g): x for g, x in zip(fe.grid_ids, fe.grid_xyz, strict=True)}
    for gi, gj, _ in connector_elements(fe, split):
        i = act_pair.get((gi, gj))
        if i is None:
            joint_grids.update((gi, gj))
            continue
        mirror, base = int(acts.mirror_grid_ids[i]), int(acts.body_grid_ids[i])
        frame = actuator_frame(acts.axes[i])
        dirs = [frame[:, 2]] if actuator_dofs == "axial" else [frame[:, 0], frame[:, 1], frame[:, 2]]
        d = xyz_of[mirror] - xyz_of[base]
        for k, e in enumerate(dirs):  # forces at the mirror point, seen at the mirror node and at the base grid
            loads.setdefault(mirror, {})[(i, k)] = point_load(e, np.zeros(3))
            loads.setdefault(base, {})[(i, k)] = point_load(e, d)
    bodies, where = [], {}
    for c, cname in enumerate(split.names):
        nodes, xyz, k6, m6 = _component_6dof(fe, split, c)
        origin = xyz.mean(axis=0)
        for n, g in enumerate(nodes):
            where[int(g)] = (c, n)
        if cname in rigid:
            phi6, big_x, _ = _rigid_fields(xyz - origin)
            mphi = np.asarray(m6 @ phi6)
            total = float((phi6.T @ mphi)[0, 0])
            bodies.append(RigidBodyData(name=cname, total_mass=total, chi_u=_centre_of_mass(mphi, big_x, total),
                                        inertia_local=big_x.T @ np.asarray(m6 @ big_x), origin=origin,
                                        rotation=np.eye(3), positions=xyz - origin, grid_ids=nodes))
            continue
        index = {int(g): n for n, g in enumerate(nodes)}
        joints = sorted(index[g] for g in joint_grids if g in index)
        load_dofs = [(index[g], v) for g in sorted(loads) if g in index and g not in joint_grids
                     for v in loads[g].values()]
        if interface == "free" or not joints:
            load_dofs += [(j, k) for j in joints for k in range(6)]
            bodies.append(attachment_body(cname, k6, m6, xyz - origin, load_dofs, n_modes, origin=origin,
                                          grid_ids=nodes, zeta=zeta))
        else:
            bodies.append(hybrid_body(cname, k6, m6, xyz - origin, joints, load_dofs, n_modes, origin=origin,
                                      grid_ids=nodes, zeta=zeta))
        logger.info("body %r: %d modal coordinates (%d joint grids, %d attachment loads)", cname,
                    bodies[-1].n_modes, len(joints), len(load_dofs))
    return _assemble(fe, split, bodies, where, rigid=rigid, bus=bus, los_grids=los_grids,
                     actuator_damping=actuator_damping, name=name)


def structure_from_reference(model_dir, *, matrices=None, cutoff_hz: float = 150.0, rigid=(), zeta: float = 0.0,
                             actuator_damping: tuple[float, float] = (0.0, 0.0), work_dir=None,
                             interface: InterfaceReduction | None = DEFAULT_INTERFACE,
                             stiffened_hinges: bool = False) -> Structure:
    """The :class:`Structure` of a built reference model (``activemirror model build``) from its Craig–Bampton
    components: 17 bodies (central mirror, six petals, central back-plane, six petal back-planes, bus with
    payload repository and baffle, solar panels, spike), the hinges and interfaces as joints, the 186
    condensed stinger/bearing paths as actuators, the line-of-sight grids of the model's metadata; by default
    the bodies' Craig–Bampton boundaries are interface-reduced (:func:`~.interface.reduce_interfaces`: far
    fewer modal coordinates, the static response at the actuators and the first 30 elastic frequencies
    kept, a much cheaper FFRF step).

    Parameters
    ----------
    model_dir : path
        Folder with ``femodel.h5``, ``components.h5`` and ``deck/reference_modes.bdf``.
    matrices : FEMatrices, optional
        A-set K, M of the modal deck; default ``model_dir/matrices.npz``, else MYSTRAN's printout (cached by
        deck hash), saved to ``work_dir`` (default ``model_dir``).
    cutoff_hz : float
        Fixed-interface modes kept per body [Hz] (the default keeps the first 30 elastic modes of the coarse
        model within the 1 % requirement: ``tests/exudyn_model/test_reference_model.py``).
    rigid : sequence of str
        Bodies modelled rigid (e.g. ``("bus",)``).
    interface : InterfaceReduction or None
        System-level interface reduction of the bodies (default settings); None keeps the full
        Craig–Bampton bodies.
    stiffened_hinges : bool
        With ``interface``: the bases also hold the modes of the structure with the petal hinges of
        ``components.h5`` stiffened (``reduce_interfaces(stiffened_joints=...)``), for hinge what-ifs.
    """
    model_dir = Path(model_dir)
    fe = load_femodel(model_dir / "femodel.h5")
    if matrices is None:
        saved = model_dir / MATRICES_FILE
        matrices = load_matrices(saved) if saved.is_file() else deck_matrices(
            model_dir / "deck" / "reference_modes.bdf", Path(work_dir) if work_dir else model_dir)
    prep = prepare_craig_bampton(model_dir, fe, matrices)
    split = split_components(prep.fe, prep.matrices)
    comps = component_models(prep.fe, prep.matrices, cutoff_hz=cutoff_hz, split=split)
    los = [int(g) for g in str(fe.metadata.get("los_grids", "")).replace(",", " ").split()]
    structure = structure_from_components(prep.fe, split, comps, rigid=rigid, zeta=zeta, los_grids=los,
                                          actuator_damping=actuator_damping, name=fe.name)
    if interface is None:
        return structure
    hinges = hinge_joint_names(structure, load_components(model_dir / COMPONENTS_FILE)["hinges"]) \
        if stiffened_hinges else ()
    return reduce_interfaces(structure, interface, stiffened_joints=hinges)
