r"""A :class:`~.structure.Structure` of any FE model with a component map, from its A-set K and M.

Bodies: one per body component of the map. Connector components (springs, bushings: ``connector: true``, no
grids of their own) drop out; RBE2s inside a body are made internal, one between two bodies is a rigid joint
``rbe2_EID`` (:func:`split_rbe2s`); grids of no component must be massless and are condensed statically. Each
body is a Craig–Bampton body at its connector grids, :math:`\Psi = [[I, 0], [\Psi_{ib}, \Phi]]`
(fixed-interface modes up to a cutoff), plus one attachment mode :math:`K_{ii}^{-1}f` per actuator load on an
interior grid, so that the statics under the actuator forces is exact. A body whose own stiffness does not
annihilate the rigid-body fields is held by supports (its rigid-body fields not at 0 Hz: SPC'd DOFs, springs
to ground): its frame is held (``Structure.ground``) and every column is a mode.

Joints: every connector grid pair (:func:`connector_joints`: the 6 × 6 element stiffness at grid j),
named ``NAME:i-j`` and of kind ``NAME`` after the connector component whose elements join the pair.

Actuators (the SPOINT MPCs, ``fe.actuators``): the connector K^e between an actuator's grids becomes the
body-fixed path :math:`k_t(I - aa^T) + k_a aa^T` at the mirror grid (one k_t and k_a for all: the smallest)
plus a joint of kind ``actuator`` with the remainder, so that the linearized structure is the FE one; an
actuator without such a connector is a bare force pair on its two grids.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from activemirror.errors import ConfigError, NastranImportError
from activemirror.exudyn_model.bodies import _body, skew
from activemirror.exudyn_model.interface import InterfaceReduction, reduce_interfaces
from activemirror.exudyn_model.structure import Actuators, Joint, Structure
from activemirror.fem_import.model import attitude_axes
from activemirror.fem_import.reduction.component_prep import condense_grids, prepare_components
from activemirror.fem_import.reduction.craig_bampton import (
    basic_expansion,
    fixed_interface_modes,
    frame_columns,
    split_components,
)
from activemirror.fem_import.reduction.matrices import cd_blocks, rigid_body_modes, spoint_exchange

__all__ = ["structure_from_model", "grid_dofs", "prepared_split", "split_rbe2s", "RigidLink", "held_components", "connector_joints", "joint_groups",
           "MODEL_CUTOFF_HZ", "off_axis_actuators", "OFF_AXIS_TOL_M"]

logger = logging.getLogger(__name__)

#: Fixed-interface modes kept per body of a user's model [Hz] (twice the 500 Hz controller band, study §3).
MODEL_CUTOFF_HZ = 1000.0
#: A component whose rigid-body fields reach this frequency on its own (K, M) is held by supports [Hz].
HELD_HZ = 0.1
#: A connector is rigid-body invariant when it leaves less than this residual at its own grids (relative to
#: max|K| · max|rigid field|; MYSTRAN's AUTOSPC of drilling DOFs that are not along a CD axis leaves some).
CONNECTOR_TOL = 1e-2


def _clean(a) -> sp.csr_matrix:
    """``a`` without the round-off of a change of variables: entries below 1e-13 of √(|a_ii a_jj|) (of max|a|
    where a diagonal is zero)."""
    a = sp.csr_matrix(a).tocoo()
    d = np.abs(a.diagonal())
    scale = np.sqrt(d[a.row] * d[a.col])
    scale[scale == 0.0] = np.abs(a.data).max(initial=0.0)
    keep = (np.abs(a.data) > 1e-13 * scale) | (a.row == a.col)
    return sp.csr_matrix((a.data[keep], (a.row[keep], a.col[keep])), shape=a.shape)


def grid_dofs(fe, matrices):
    r"""``matrices`` on grid DOFs only: an actuator SPOINT S that is a DOF of the set (the independent DOF of its
    MPC, :math:`S = \sum c_k u_k`, which eliminated one grid DOF u_d) is replaced by u_d,
    :math:`K_G = P^TK_AP` with :math:`x_A = Px_G` (row S of P: the MPC's coefficients, each grid's CD frame).

    Raises
    ------
    NastranImportError
        If an actuator SPOINT of the set does not have exactly one of its MPC's grid DOFs eliminated
        (:func:`~activemirror.fem_import.reduction.matrices.spoint_exchange`).
    """
    mats = matrices.without_null_dofs()
    p, dofs = spoint_exchange(mats.dofs, fe.actuators, fe.grid_ids, fe.grid_cd_rotation)
    if p is None:
        return mats
    order = np.lexsort((dofs[:, 1], dofs[:, 0]))
    k_g, m_g = _clean(p.T @ mats.stiffness @ p), _clean(p.T @ mats.mass @ p)
    logger.info("%d actuator SPOINTs of the set replaced by the grid DOFs their MPCs eliminated",
                int(np.count_nonzero(mats.dofs[:, 1] == 0)))
    return mats.with_(stiffness=k_g[order][:, order].tocsr(), mass=m_g[order][:, order].tocsr(), dofs=dofs[order])


@dataclass(frozen=True)
class RigidLink:
    """An RBE2 between two body components, split at its independent grid (:func:`split_rbe2s`).

    Attributes
    ----------
    element_id : int
    grid : int
        The independent grid (it stays in the component that holds it).
    image : int
        The grid id given to its copy in the dependents' component (above every grid id of the model).
    components : int
        The RBE2's components as written (e.g. 12345).
    """

    element_id: int
    grid: int
    image: int
    components: int


def split_rbe2s(fe, mats):
    r"""(FE model, matrices, links) with every RBE2 between two body components split at its independent grid n.

    MYSTRAN's set holds the dependents' elements (component B) on n (component A). They move to a copy n' of n
    in B: :math:`K_{n'B} = K_{nB}`, and :math:`K_{n'n'}` from the rigid-body invariance of B's elements,
    :math:`K_{n'n'}R_{n} = -K_{n'B}R_B` (R the rigid fields about :math:`x_n`), is taken from
    :math:`K_{nn}`; n and n' are then held together in all six motions (:class:`RigidLink`, a rigid joint).
    An RBE2 with its grids all in one component stays inside that body.

    Raises
    ------
    ConfigError
        For an RBE2 whose dependents lie in two components or in the independent grid's own and another one,
        one that chains to another RBE2 between components, or mass that couples n to B.
    """
    rows = mats.rigid_elements
    if rows is None or not np.size(rows):
        return fe, mats, ()
    rows = np.asarray(rows, dtype=np.int64)
    comp = fe.grid_component
    names = fe.component_names
    present = set(mats.dofs[mats.dofs[:, 1] > 0, 0].tolist())
    cross = []
    for eid in np.unique(rows[:, 0]):
        r = rows[rows[:, 0] == eid]
        n, cm, deps = int(r[0, 1]), int(r[0, 2]), r[:, 3]
        c_n = int(comp[fe.grid_index([n])[0]])
        c_d = np.unique(comp[fe.grid_index(deps)])
        if c_n < 0 or (c_d < 0).any() or (c_d.size == 1 and c_d[0] == c_n):
            continue                          # inside one body, or grids of no component (condensed)
        if c_d.size > 1:
            raise ConfigError(f"RBE2 {int(eid)}: its independent grid {n} is in component {names[c_n]!r} and its "
                              f"dependent grids in {[names[c] for c in c_d]}; an RBE2 between two bodies needs all its "
                              "dependent grids in one component, the independent grid in the other: split it into one "
                              "RBE2 per body, or list its grids under one body in the map")
        if n not in present:
            raise ConfigError(f"RBE2 {int(eid)}: its independent grid {n} is itself eliminated (a chain of rigid "
                              "elements between components); make one RBE2 of the chain, independent grid in one body")
        cross.append((int(eid), n, cm, int(c_d[0]), deps))
    if not cross:
        return fe, mats, ()
    m = sp.csr_matrix(mats.mass)
    dofs, n_rows = mats.dofs, mats.size
    dof_comp = comp[fe.grid_index(dofs[:, 0])]
    new_ids, new_dofs, links, blocks = [], [], [], []
    next_id = int(fe.grid_ids.max()) + 1
    k_csr = sp.csr_matrix(mats.stiffness)
    for eid, n, cm, c_b, _ in cross:
        rn = np.flatnonzero(dofs[:, 0] == n)
        rb = np.flatnonzero(dof_comp == c_b)
        x_n = fe.grid_xyz[fe.grid_index([n])[0]]
        r_b = rigid_body_modes(dofs[rb], fe.grid_ids, fe.grid_xyz, about=x_n, grid_rotation=fe.grid_cd_rotation)
        r_n = rigid_body_modes(dofs[rn], fe.grid_ids, fe.grid_xyz, about=x_n, grid_rotation=fe.grid_cd_rotation)
        k_nb = k_csr[rn][:, rb].toarray()
        k_own = -np.linalg.lstsq(r_n.T, (k_nb @ r_b).T, rcond=1e-12)[0].T      # K_n'n' R_n = -K_n'B R_B
        scale = max(np.abs(k_nb).max(), 1e-300)
        if np.abs(k_own - k_own.T).max() > 1e-6 * scale:
            raise ConfigError(f"RBE2 {eid}: the elements of component {names[c_b]!r} at its dependent grids are not "
                              f"rigid-body invariant at grid {n} (asymmetry {np.abs(k_own - k_own.T).max() / scale:.1e}); "
                              "an SPC or a spring to ground at a dependent grid cannot be split off")
        if abs(m[rn][:, rb]).sum() > 0:
            raise ConfigError(f"RBE2 {eid}: mass couples its independent grid {n} to component {names[c_b]!r} "
                              "(coupled mass); use lumped mass (no PARAM,COUPMASS) for an RBE2 between bodies")
        k_own = 0.5 * (k_own + k_own.T)
        image = next_id
        next_id += 1
        blocks.append((rn, rb, k_nb, k_own, n_rows + len(new_dofs)))
        new_dofs += [(image, int(c)) for c in dofs[rn, 1]]
        new_ids.append((image, n, c_b))
        links.append(RigidLink(eid, n, image, cm))
    n_new = len(new_dofs)
    k = sp.lil_matrix(sp.block_diag([k_csr, sp.csr_matrix((n_new, n_new))]))
    for rn, rb, k_nb, k_own, start in blocks:
        ri = np.arange(start, start + rn.size)
        k[np.ix_(rn, rb)] = 0.0
        k[np.ix_(rb, rn)] = 0.0
        k[np.ix_(ri, rb)] = k_nb
        k[np.ix_(rb, ri)] = k_nb.T
        k_nn = k_csr[rn][:, rn].toarray()
        k_a = k_nn - k_own
        tiny = 1e-12 * np.abs(k_nn).max()          # the round-off of the difference: a DOF neither side stiffens
        k_own[np.abs(k_own) < tiny], k_a[np.abs(k_a) < tiny] = 0.0, 0.0
        k[np.ix_(ri, ri)] = k_own
        k[np.ix_(rn, rn)] = k_a
    mass = sp.block_diag([m, sp.csr_matrix((n_new, n_new))]).tocsr()
    rigid_links = mats.rigid_links
    if rigid_links is not None and np.size(rigid_links):        # dependents follow the copy in their body
        image_of = {(n, c): im for im, n, c in new_ids}
        rigid_links = np.array([(d, image_of.get((i, int(comp[fe.grid_index([d])[0]])), i))
                                for d, i in np.asarray(rigid_links)], dtype=np.int64).reshape(-1, 2)
    ids = np.array([im for im, _, _ in new_ids], dtype=np.int64)
    src = fe.grid_index([n for _, n, _ in new_ids])
    new_fe = fe.with_(grid_ids=np.r_[fe.grid_ids, ids], grid_xyz=np.vstack([fe.grid_xyz, fe.grid_xyz[src]]),
                      grid_cd_rotation=np.concatenate([fe.grid_cd_rotation, fe.grid_cd_rotation[src]]),
                      grid_component=np.r_[comp, [c for _, _, c in new_ids]], modes=None, influence=None)
    new_mats = mats.with_(stiffness=_clean(k.tocsr()), mass=mass, dofs=np.vstack([dofs, np.array(new_dofs)]),
                          rigid_links=rigid_links)
    logger.info("%d RBE2s between bodies split at their independent grids: %s", len(links),
                [(lk.element_id, lk.grid) for lk in links])
    return new_fe, new_mats, tuple(links)


def prepared_split(fe, matrices):
    """(prepared FE model, its split, RBE2 links) of ``fe`` on the A-set ``matrices`` (module docstring)."""
    mats = grid_dofs(fe, matrices)
    fe, mats, links = split_rbe2s(fe, mats)
    present = np.unique(mats.dofs[mats.dofs[:, 1] > 0, 0])
    comp = fe.grid_component[fe.grid_index(present)]
    loose = present[comp < 0]
    if loose.size:
        heavy = [int(g) for g in loose if abs(mats.mass[np.flatnonzero(mats.dofs[:, 0] == g)]).sum() > 0]
        if heavy:
            raise ConfigError(f"grids {heavy[:8]} belong to no component of the map but carry mass; list them under "
                              "'grids' of the body they belong to")
        if fe.actuators is not None and np.isin(loose, np.r_[fe.actuators.mirror_grid_ids,
                                                             fe.actuators.body_grid_ids]).any():
            raise ConfigError(f"actuator grids {sorted(set(loose.tolist()) & set(fe.actuators.mirror_grid_ids.tolist() + fe.actuators.body_grid_ids.tolist()))[:8]} "
                              "belong to no component; list them under 'grids' of their body")
        mats = condense_grids(mats, loose, loose, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                              grid_rotation=fe.grid_cd_rotation).matrices
        logger.info("%d massless grids of no component condensed into the connectors that reach them", loose.size)
    counts = np.bincount(fe.grid_component[fe.grid_component >= 0], minlength=len(fe.component_names))
    groups = {name: None for name, n in zip(fe.component_names, counts, strict=True) if n == 0}
    prep = prepare_components(fe, mats, groups=groups)
    split = split_components(prep.fe, prep.matrices, check_tol=np.inf)
    if links:           # both grids of every split RBE2 are boundary nodes of their bodies
        grids = np.array([g for lk in links for g in (lk.grid, lk.image)], dtype=np.int64)
        bnd = []
        for rows, b in zip(split.rows, split.boundary, strict=True):
            extra = np.flatnonzero(np.isin(split.matrices.dofs[rows, 0], grids))
            bnd.append(np.union1d(np.asarray(b, dtype=np.int64), extra))
        split = replace(split, boundary=tuple(bnd))
    return prep, split, links


def _support_hz(kc, mc, rigid) -> float:
    """Highest frequency [Hz] of the rigid-body fields ``rigid`` of a component on its own (K, M), the DOFs
    without mass relaxed (statically condensed); about 0 for a free component, of the order of its elastic
    modes for one held by supports. :func:`held_components` passes the three translations: rotation DOFs
    that MYSTRAN's AUTOSPC removed (drilling rotations not along a CD axis) leave the rotations of a free
    component and its connectors' reconstruction slightly inexact, never the translations."""
    massive = np.asarray(abs(mc).sum(axis=1)).ravel() > 0
    m_rows, z_rows = np.flatnonzero(massive), np.flatnonzero(~massive)
    k = kc.tocsr()
    r = np.asarray(rigid)[m_rows]
    kr = np.asarray(k[m_rows][:, m_rows] @ r)
    if z_rows.size:
        kzm = k[z_rows][:, m_rows] @ r
        kzz = k[z_rows][:, z_rows].toarray()
        kr -= np.asarray(k[m_rows][:, z_rows] @ np.linalg.lstsq(kzz, kzm, rcond=1e-12)[0])
    e = r.T @ kr
    mr = r.T @ np.asarray(mc.tocsr()[m_rows][:, m_rows] @ r)
    w2 = sla.eigh(0.5 * (e + e.T), 0.5 * (mr + mr.T), eigvals_only=True)
    return float(np.sqrt(max(w2.max(), 0.0)) / (2 * np.pi))


def held_components(fe, split) -> tuple[int, ...]:
    """Indices of the components of ``split`` held by supports: a rigid translation of their own (K, M) above
    :data:`HELD_HZ` (:func:`_support_hz`; SPC'd DOFs or springs to ground hold it).

    Raises
    ------
    NastranImportError
        If a free component leaves a large rigid-body residual at its connector grids: a connector that is not
        a rigid-body-invariant two-node element (e.g. a CELAS between non-coincident grids).
    """
    rigid = rigid_body_modes(split.matrices.dofs, fe.grid_ids, fe.grid_xyz, about=fe.grid_xyz.mean(axis=0),
                             grid_rotation=fe.grid_cd_rotation)
    conn = np.unique(split.connector.tocoo().row)
    held = []
    for c, (name, rows, kc, mc) in enumerate(zip(split.names, split.rows, split.stiffness, split.mass, strict=True)):
        r = np.asarray(rigid[rows])[:, :3]
        hz = _support_hz(kc, mc, r)
        logger.debug("component %r: rigid-body fields up to %.3g Hz on its own", name, hz)
        if hz > HELD_HZ:
            held.append(c)
            continue
        field = np.abs(kc @ r).max(axis=1) / max(abs(kc).max() * np.abs(r).max(), 1e-300)
        at_conn = np.isin(rows, conn)
        if field[at_conn].max(initial=0.0) > CONNECTOR_TOL:
            k = int(np.argmax(np.where(at_conn, field, 0.0)))
            raise NastranImportError(f"component {name!r}: the connector at grid {int(split.matrices.dofs[rows[k], 0])} "
                                     f"is not a rigid-body-invariant two-node element (residual {field[k]:.1e}); "
                                     "join bodies by CBUSH, CBAR or coincident-grid CELAS elements")
    return tuple(held)


def _sym_basis(n: int = 6) -> np.ndarray:
    """(n(n+1)/2, n, n): a basis of the symmetric n × n matrices."""
    out = []
    for r in range(n):
        for c in range(r, n):
            e = np.zeros((n, n))
            e[r, c] = e[c, r] = 1.0
            out.append(e)
    return np.array(out)




def connector_joints(fe, split) -> list[tuple[int, int, np.ndarray]]:
    r"""(grid i, grid j, K_J (6, 6) at x_j, basic axes) of every connector grid pair, i < j.

    The joint's element couples i and j by :math:`-\Gamma^TK_J` (Γ transports node i to x_j); K_J is the
    symmetric matrix whose coupling, seen on the DOFs the set has at both grids (each in its CD frame),
    equals the set's :math:`K_{ij}` in the least-squares sense: exact where both grids have all six DOFs,
    and where MYSTRAN's AUTOSPC removed a rotation the part along it that the coupling cannot show is left
    out of the joint (and stays in the body, :func:`_component_stiffness`).
    """
    mats = split.matrices
    k = sp.csr_matrix(mats.stiffness)
    lookup = {(int(g), int(c)): r for r, (g, c) in enumerate(mats.dofs)}
    comp = np.full(mats.size, -1)
    for c, rows in enumerate(split.rows):
        comp[rows] = c
    coo = k.tocoo()
    cross = (comp[coo.row] != comp[coo.col]) & (coo.data != 0.0)
    pairs = sorted({tuple(sorted((int(mats.dofs[r, 0]), int(mats.dofs[c, 0]))))
                    for r, c in zip(coo.row[cross], coo.col[cross], strict=True)})
    xyz = {int(g): x for g, x in zip(fe.grid_ids, fe.grid_xyz, strict=True)}
    out = []
    for gi, gj in pairs:
        ri = np.array([lookup.get((gi, c), -1) for c in range(1, 7)])
        rj = np.array([lookup.get((gj, c), -1) for c in range(1, 7)])
        pi, pj = ri >= 0, rj >= 0
        kij = k[ri[pi]][:, rj[pj]].toarray()                           # on the set: CD frames, present DOFs
        t_i, t_j = cd_blocks(fe.grid_ids, fe.grid_cd_rotation, [gi, gj])
        gamma = np.eye(6)
        gamma[:3, 3:] = -skew(xyz[gj] - xyz[gi])                         # δ_j = u_j − Γ u_i (basic)
        ei, ej = t_i[:, pi], t_j[:, pj]                                  # basic motion per present DOF
        out.append((gi, gj, _joint_fit(kij, gamma @ ei, ej, np.hstack([gamma @ t_i[:, ~pi], t_j[:, ~pj]]))))
    return out


def _joint_fit(kij, gi_basic, ej_basic, absent) -> np.ndarray:
    r"""The symmetric K_J whose coupling :math:`-(\Gamma e_i)^T K_J e_j` is ``kij`` in the least-squares sense.

    Directions a grid does not have in the set (``absent``: the basic motions at x_j of its missing DOFs) are
    first kept out of K_J (:math:`K_J = QSQ^T`, Q spanning their complement): where the set's coupling is then
    met to round-off, a direction AUTOSPC removed for want of stiffness carries none in the joint either,
    whatever axes the fit is written in. Otherwise (an element with stiffness along a DOF the supports hold)
    the fit over every symmetric K_J is taken.
    """
    q = sla.null_space(absent.T, rcond=1e-8) if absent.shape[1] else np.eye(6)  # a direction both grids lack: once
    for basis in (q, np.eye(6)) if absent.shape[1] else (q,):
        sym = np.einsum("ia,kab,jb->kij", basis, _sym_basis(basis.shape[1]), basis)
        a = np.array([(-gi_basic.T @ e @ ej_basic).ravel() for e in sym]).T
        coef = np.linalg.lstsq(a, kij.ravel(), rcond=1e-12)[0]
        fit = np.einsum("k,kij->ij", coef, sym)
        scale = max(np.abs(kij).max(initial=0.0), 1e-300)
        if np.abs(a @ coef - kij.ravel()).max(initial=0.0) <= 1e-10 * scale:
            return fit
    return fit


def _component_stiffness(fe, split, joints) -> list:
    """Per component, the set's K minus the joints' elements on its DOFs (so that bodies plus joints are the
    set's K exactly: :func:`connector_joints`)."""
    mats = split.matrices
    lookup = {(int(g), int(c)): r for r, (g, c) in enumerate(mats.dofs)}
    xyz = {int(g): x for g, x in zip(fe.grid_ids, fe.grid_xyz, strict=True)}
    rows_, cols_, vals_ = [], [], []
    for gi, gj, kj in joints:
        t_i, t_j = cd_blocks(fe.grid_ids, fe.grid_cd_rotation, [gi, gj])
        gamma = np.eye(6)
        gamma[:3, 3:] = -skew(xyz[gj] - xyz[gi])
        d = np.hstack([-gamma @ t_i, t_j])                               # δ_j per (i, j) CD DOFs
        element = d.T @ kj @ d
        idx = np.array([lookup.get((g, c), -1) for g in (gi, gj) for c in range(1, 7)])
        ok = idx >= 0
        rows_.append(np.repeat(idx[ok], ok.sum()))
        cols_.append(np.tile(idx[ok], ok.sum()))
        vals_.append(element[np.ix_(ok, ok)].ravel())
    cat = (lambda v, t: np.concatenate(v) if v else np.zeros(0, t))  # noqa: E731
    conn = sp.csr_matrix((cat(vals_, float), (cat(rows_, np.int64), cat(cols_, np.int64))), shape=(mats.size,) * 2)
    k = (sp.csr_matrix(mats.stiffness) - conn).tocsr()
    return [k[rows][:, rows].tocsr() for rows in split.rows]


def _pair_names(fe, pairs) -> dict:
    """Connector component name of each grid pair (the components of the elements holding both grids)."""
    out: dict = {}
    for block in fe.elements:
        nodes = np.asarray(block.node_ids, dtype=np.int64)
        for row, c in zip(nodes, np.asarray(block.component), strict=True):
            if c < 0:
                continue
            grids = {int(g) for g in row if g > 0}
            for pair in pairs:
                if pair[0] in grids and pair[1] in grids:
                    out.setdefault(pair, []).append(fe.component_names[int(c)])
    return {p: "+".join(dict.fromkeys(v)) for p, v in out.items()}


def joint_groups(structure: Structure) -> dict[str, tuple[str, ...]]:
    """Joint kind → names of its joints (the connector components of :func:`structure_from_model`)."""
    out: dict = {}
    for j in structure.joints:
        out.setdefault(j.kind, []).append(j.name)
    return {k: tuple(v) for k, v in out.items()}


def _cb_basis(kc, mc, boundary, loads, cutoff_hz, n_modes, name):
    """Craig–Bampton basis on the component's set DOFs: constraint modes (boundary order), fixed-interface modes,
    attachment modes of the interior ``loads`` (columns on the set DOFs)."""
    n = kc.shape[0]
    interior = np.setdiff1d(np.arange(n), boundary)
    kii = kc[interior][:, interior].tocsc()
    mii = mc[interior][:, interior].tocsc()
    try:
        lu = spla.splu(kii) if interior.size else None
    except RuntimeError as err:
        raise ConfigError(f"body {name!r}: its stiffness with the connector grids held is singular (a mechanism "
                          "inside the body, or a body joined to nothing)") from err
    basis = np.zeros((n, boundary.size))
    basis[boundary, np.arange(boundary.size)] = 1.0
    if interior.size:
        basis[interior] = -lu.solve(kc[interior][:, boundary].toarray())
    w2, phi = fixed_interface_modes(kii, mii, cutoff_hz, n_modes) if interior.size else (np.zeros(0), None)
    cols = [basis]
    if w2.size:
        full = np.zeros((n, w2.size))
        full[interior] = phi
        cols.append(full)
    f = loads[interior] if interior.size else np.zeros((0, 0))
    if f.size and np.abs(f).max() > 0:
        psi = lu.solve(f)
        if w2.size:
            psi -= phi @ (phi.T @ (mii @ psi))
        mp = psi.T @ (mii @ psi)
        s, v = np.linalg.eigh(0.5 * (mp + mp.T))
        keep = s > 1e-10 * max(s.max(), 1e-300)
        full = np.zeros((n, int(keep.sum())))
        full[interior] = psi @ (v[:, keep] / np.sqrt(s[keep]))
        cols.append(full)
    return np.hstack(cols), w2


def _damping(k_red, m_red, zeta: float) -> np.ndarray:
    r"""Modal damping :math:`M X\,\mathrm{diag}(2\zeta\omega)\,X^TM` of a reduced body whose mass is only
    semi-definite (constraint modes of rotations that no mass follows): X the M-orthonormal modes with the
    massless combinations following statically (they carry no damping)."""
    if not zeta or not m_red.size:
        return np.zeros_like(m_red)
    s, v = np.linalg.eigh(0.5 * (m_red + m_red.T))
    massive = s > 1e-10 * s.max()
    vm, vz = v[:, massive], v[:, ~massive]
    k = 0.5 * (k_red + k_red.T)
    follow = -np.linalg.lstsq(vz.T @ k @ vz, vz.T @ k @ vm, rcond=1e-12)[0] if vz.size else np.zeros((0, vm.shape[1]))
    t = vm + vz @ follow
    w2, phi = sla.eigh(t.T @ k @ t, t.T @ m_red @ t)
    mx = m_red @ (t @ phi)
    return (mx * (2.0 * zeta * np.sqrt(np.maximum(w2, 0.0)))) @ mx.T


def _flexible_body(fe, split, c, kc, loads, held, cutoff_hz, n_modes, zeta):
    """The body of component ``c`` with stiffness ``kc`` (module docstring)."""
    name, rows = split.names[c], split.rows[c]
    kc, mc = kc.tocsr(), split.mass[c].tocsr()
    dofs = split.matrices.dofs[rows]
    bnd = np.asarray(split.boundary[c], dtype=np.int64)
    if not held and not bnd.size:
        raise ConfigError(f"body {name!r} is joined to no other body (no connector grid) and held by no support")
    basis, w2 = _cb_basis(kc, mc, bnd, loads, cutoff_hz, n_modes, name)
    nodes, e = basic_expansion(dofs, fe.grid_ids, fe.grid_cd_rotation)   # set DOFs (CD frames) -> basic rows
    xyz = fe.grid_xyz[fe.grid_index(nodes)]
    origin = xyz.mean(axis=0)
    keep = np.arange(basis.shape[1])
    if not held:
        frame = frame_columns(name, dofs[bnd], None, fe.grid_ids, fe.grid_xyz, origin, fe.grid_cd_rotation)
        keep = np.setdiff1d(keep, frame)
    basis = basis[:, keep]
    k_red, m_red = basis.T @ (kc @ basis), basis.T @ (mc @ basis)
    psi6 = np.asarray(e @ basis)
    m6 = (e @ mc @ e.T).tocsr()
    links = split.matrices.rigid_links
    grid_ids, positions = nodes, xyz - origin
    if links is not None and np.size(links):
        links = np.asarray(links, dtype=np.int64)
        links = links[np.isin(links[:, 1], nodes) & ~np.isin(links[:, 0], nodes)]
        if links.size:
            extra = []
            for dep, ind in links:
                t = np.eye(6)
                k = int(np.searchsorted(nodes, ind))
                x_dep = fe.grid_xyz[fe.grid_index([dep])[0]]
                t[:3, 3:] = -skew(x_dep - xyz[k])
                extra.append(t @ psi6[6 * k:6 * k + 6])
            psi6 = np.vstack([psi6, *extra])
            grid_ids = np.r_[nodes, links[:, 0]]
            positions = np.vstack([positions, fe.grid_xyz[fe.grid_index(links[:, 0])] - origin])
            m6 = sp.block_diag([m6, sp.csr_matrix((6 * links.shape[0], 6 * links.shape[0]))]).tocsr()
    fixed = _clamped_actuator_ends(fe, name, grid_ids)
    if fixed.size:  # a reaction grid the supports hold in all six DOFs: a node that does not move
        psi6 = np.vstack([psi6, np.zeros((6 * fixed.size, psi6.shape[1]))])
        grid_ids = np.r_[grid_ids, fixed]
        positions = np.vstack([positions, fe.grid_xyz[fe.grid_index(fixed)] - origin])
        m6 = sp.block_diag([m6, sp.csr_matrix((6 * fixed.size, 6 * fixed.size))]).tocsr()
    body = replace(_body(name, m6, psi6, k_red, m_red, positions, origin, None, grid_ids, 0.0),
                   damping_reduced=_damping(k_red, m_red, zeta))
    logger.info("body %r: %d boundary DOFs, %d fixed-interface modes, %d modal coordinates%s", name, bnd.size,
                w2.size, body.n_modes, " (held by supports)" if held else "")
    return body


def _clamped_actuator_ends(fe, name, grid_ids) -> np.ndarray:
    """Actuator grids of component ``name`` that are not among the body's ``grid_ids`` (no DOF in the set: held
    in all six by SPCs, e.g. the reaction grid of an actuator against ground)."""
    if fe.actuators is None or name not in fe.component_names:
        return np.zeros(0, dtype=np.int64)
    ends = np.unique(np.r_[fe.actuators.mirror_grid_ids, fe.actuators.body_grid_ids])
    mine = fe.grid_component[fe.grid_index(ends)] == fe.component_names.index(name)
    return ends[mine & ~np.isin(ends, grid_ids)].astype(np.int64)


def _actuator_loads(fe, split):
    """Per component, (n_c, n_a) unit actuator force pairs on its set DOFs (+axis at the mirror grid, −axis at
    the body grid), for the attachment modes."""
    acts = fe.actuators
    lookup = {(int(g), int(k)): r for r, (g, k) in enumerate(split.matrices.dofs)}
    out = []
    for rows in split.rows:
        local = {int(r): i for i, r in enumerate(rows)}
        f = np.zeros((rows.size, acts.count))
        for a in range(acts.count):
            for grid, sign in ((int(acts.mirror_grid_ids[a]), 1.0), (int(acts.body_grid_ids[a]), -1.0)):
                t = fe.grid_cd_rotation[fe.grid_index([grid])[0]]
                force = t.T @ (sign * np.asarray(acts.axes[a], float))    # in the grid's CD frame
                for k in range(3):
                    r = lookup.get((grid, k + 1))
                    if r is not None and r in local:
                        f[local[r], a] += force[k]
        out.append(f)
    return out


def _path_stiffness(axis, k_t: float, k_a: float) -> np.ndarray:
    a = np.asarray(axis, float)
    out = np.zeros((6, 6))
    out[:3, :3] = k_t * (np.eye(3) - np.outer(a, a)) + k_a * np.outer(a, a)
    return out


def _at_point(kjj, x_from, x_to):
    """The 6 × 6 element stiffness at x_from re-expressed at x_to (the spring seen from the other point)."""
    gamma = np.eye(6)
    gamma[:3, 3:] = -skew(np.asarray(x_from, float) - np.asarray(x_to, float))  # δ_from = Γ δ_to
    return gamma.T @ kjj @ gamma


#: Distance [m] across its axis between an actuator's two grids above which a free reaction body's frame turn
#: enters the FFRF plant's measured displacement (and not the FE model's linear MPC).
OFF_AXIS_TOL_M = 1e-6


def off_axis_actuators(mirror_xyz, base_xyz, axes, base_fixed) -> tuple[np.ndarray, np.ndarray]:
    """Actuators whose two grids lie apart across their axis on a reaction body that is not held.

    The FFRF plant takes the MPC ``S = n·(u_mirror − u_body)`` (study §2) with the rest offset ``r`` from the
    reaction grid to the mirror grid carried in the reaction body's frame (:mod:`.paths`), so a rigid motion
    reads zero; the FE model's linear MPC reads ``n·(θ × r)`` of a rotation θ of that frame. The two differ
    only for an offset across the axis on a body whose frame turns (not one held by supports).

    Parameters
    ----------
    mirror_xyz, base_xyz : (n, 3) float
        Positions of the mirror and reaction grids [m].
    axes : (n, 3) float
        Unit actuator axes.
    base_fixed : (n,) bool
        Whether each reaction grid is held or lies on a held body (its frame does not turn).

    Returns
    -------
    index : (k,) int64
        The actuators concerned.
    across_m : (k,) float
        Their grids' distance across the axis [m].
    """
    r = np.asarray(mirror_xyz, float) - np.asarray(base_xyz, float)
    a = np.asarray(axes, float)
    across = np.linalg.norm(r - np.sum(r * a, axis=1)[:, None] * a, axis=1)
    index = np.flatnonzero((across > OFF_AXIS_TOL_M) & ~np.asarray(base_fixed, bool))
    return index.astype(np.int64), across[index]


def _warn_off_axis_paths(model: str, acts, xyz: dict, fixed: set) -> None:
    """Log :func:`off_axis_actuators` of ``acts`` as one warning naming the SPOINTs."""
    index, across = off_axis_actuators([xyz[int(g)] for g in acts.mirror_grid_ids],
                                       [xyz[int(g)] for g in acts.body_grid_ids], acts.axes,
                                       [int(g) in fixed for g in acts.body_grid_ids])
    if index.size:
        logger.warning("model %r: %d actuator(s) (SPOINTs %s) join grids up to %.3g m apart across their axis on a "
                       "reaction body that is not held; the FFRF plant carries that offset in the reaction body's "
                       "frame (a rigid turn reads zero), the FE model's linear MPC (the modal and Guyan plants) "
                       "does not: the plants differ by n·(θ × r) for a turn θ of that body's frame; put both grids "
                       "of an actuator at one point (or along its axis), or hold the reaction body", model, index.size,
                       [int(acts.spoint_ids[i]) for i in index[:8]], float(across.max()))


def structure_from_model(fe, matrices, *, cutoff_hz: float | None = MODEL_CUTOFF_HZ, n_modes: int | None = None,
                         zeta: float = 0.0, actuator_damping: tuple[float, float] = (0.0, 0.0), bus: str | None = None,
                         los_grids=(), name: str | None = None, interface: InterfaceReduction | None = None) -> Structure:
    """The FFRF structure of ``fe`` (component map, actuators) on its A-set ``matrices`` (module docstring).

    Parameters
    ----------
    fe : FEModel
        With ``grid_component`` from a component map and ``actuators`` from the SPOINT MPCs.
    matrices : FEMatrices
        The A-set K and M (``matrices.npz`` of the model folder), grid DOFs in basic.
    cutoff_hz, n_modes : optional
        Fixed-interface modes kept per body [Hz] and/or count.
    zeta : float
        Modal damping ratio of the bodies [-].
    actuator_damping : (float, float)
        Transverse and axial damping of each actuator path [N·s/m].
    bus : str, optional
        Body carrying the attitude sensors and torque (default: the heaviest free body, else the first).
    los_grids : sequence of int
        Line-of-sight grids.
    interface : InterfaceReduction, optional
        Interface-reduce the bodies (:func:`~.interface.reduce_interfaces`, a body only where that makes it
        smaller; :data:`~.interface.MODEL_INTERFACE` is what a study uses); None keeps the Craig–Bampton bodies.

    Raises
    ------
    ConfigError, NastranImportError
        For a model without actuators, a map that leaves massive grids out, a connector that is not a two-node
        rigid-body-invariant element, or a body joined to nothing.
    """
    if fe.actuators is None or fe.actuators.count == 0:
        raise ConfigError(f"model {fe.name!r} has no actuators (SPOINTs defined by MPCs); the FFRF plant needs them")
    prep, split, links = prepared_split(fe, matrices)
    pfe = prep.fe
    held = held_components(pfe, split)
    loads = _actuator_loads(pfe, split)
    elements = connector_joints(pfe, split)
    stiffness = _component_stiffness(pfe, split, elements)
    bodies, where = [], {}
    for c in range(len(split.names)):
        body = _flexible_body(pfe, split, c, stiffness[c], loads[c], c in held, cutoff_hz, n_modes, zeta)
        for n, g in enumerate(body.grid_ids):
            where.setdefault(int(g), (c, n))
        bodies.append(body)
    acts = pfe.actuators
    missing = [int(g) for g in np.r_[acts.mirror_grid_ids, acts.body_grid_ids] if int(g) not in where]
    if missing:
        raise ConfigError(f"actuator grids {missing[:8]} are in no body of the map")
    xyz = {int(g): x for g, x in zip(pfe.grid_ids, pfe.grid_xyz, strict=True)}
    pair_name = _pair_names(fe, [(gi, gj) for gi, gj, _ in elements])   # element components: the map's
    act_of = {}
    for i in range(acts.count):
        act_of.setdefault(tuple(sorted((int(acts.mirror_grid_ids[i]), int(acts.body_grid_ids[i])))), i)
    k_act = [None] * acts.count
    joints = []
    for gi, gj, kjj in elements:
        i = act_of.get((gi, gj))
        if i is not None:
            mirror = int(acts.mirror_grid_ids[i])
            k_act[i] = kjj if gj == mirror else _at_point(kjj, xyz[gj], xyz[mirror])
            continue
        kind = pair_name.get((gi, gj), "connector")
        (ba, na), (bb, nb) = where[gi], where[gj]
        joints.append(Joint(name=f"{kind}:{gi}-{gj}", body_a=ba, node_a=na, body_b=bb, node_b=nb, point=xyz[gj],
                            frame=np.eye(3), stiffness=kjj, damping=np.zeros((6, 6)), kind=kind))
    sdofs = split.matrices.dofs
    for lk in links:      # held in the DOFs both copies keep, in the grid's CD frame
        (ba, na), (bb, nb) = where[lk.grid], where[lk.image]
        kept = np.intersect1d(sdofs[sdofs[:, 0] == lk.grid, 1], sdofs[sdofs[:, 0] == lk.image, 1])
        joints.append(Joint(name=f"rbe2_{lk.element_id}", body_a=ba, node_a=na, body_b=bb, node_b=nb,
                            point=xyz[lk.grid], frame=pfe.grid_cd_rotation[pfe.grid_index([lk.grid])[0]],
                            stiffness=np.zeros((6, 6)), damping=np.zeros((6, 6)), kind=f"rbe2_{lk.element_id}",
                            constrained=tuple(int(c in kept) for c in range(1, 7))))
    axes = np.asarray(acts.axes, float)
    kt = np.array([0.0 if k is None else 0.5 * np.trace((np.eye(3) - np.outer(a, a)) @ k[:3, :3])
                   for k, a in zip(k_act, axes, strict=True)])
    ka = np.array([0.0 if k is None else a @ k[:3, :3] @ a for k, a in zip(k_act, axes, strict=True)])
    k_t, k_a = float(max(kt.min(), 0.0)), float(max(ka.min(), 0.0))
    for i, k in enumerate(k_act):
        if k is None:
            continue
        rest = k - _path_stiffness(axes[i], k_t, k_a)
        if np.abs(rest).max() > 1e-9 * np.abs(k).max():
            mirror, base = int(acts.mirror_grid_ids[i]), int(acts.body_grid_ids[i])
            (ba, na), (bb, nb) = where[base], where[mirror]
            joints.append(Joint(name=f"actuator:{int(acts.spoint_ids[i])}", body_a=ba, node_a=na, body_b=bb,
                                node_b=nb, point=xyz[mirror], frame=np.eye(3), stiffness=0.5 * (rest + rest.T),
                                damping=np.zeros((6, 6)), kind="actuator"))
    fixed = {int(g) for g in (matrices.held_grids if matrices.held_grids is not None else ())}
    fixed |= {int(g) for b in held for g in bodies[b].grid_ids}
    _warn_off_axis_paths(fe.name, acts, xyz, fixed)
    mirror = np.array([where[int(g)] for g in acts.mirror_grid_ids])
    base = np.array([where[int(g)] for g in acts.body_grid_ids])
    actuators = Actuators(mirror_body=mirror[:, 0], mirror_node=mirror[:, 1], base_body=base[:, 0],
                          base_node=base[:, 1], axis=axes, k_transverse=k_t, k_axial=k_a,
                          c_transverse=actuator_damping[0], c_axial=actuator_damping[1],
                          group=np.asarray(acts.group, dtype=np.int64), formulation="body")
    names = list(split.names)
    if bus is not None:
        if bus not in names:
            raise ConfigError(f"bus = {bus!r}: no body of that name; bodies are {names}")
        bus_index = names.index(bus)
    else:
        free = [b for b in range(len(bodies)) if b not in held] or list(range(len(bodies)))
        bus_index = max(free, key=lambda b: bodies[b].total_mass)
    principal = attitude_axes(pfe.mass.inertia)[1] if pfe.mass is not None else np.eye(3)
    los = tuple(where[int(g)] for g in los_grids if int(g) in where)
    logger.info("structure of %r: %d bodies (%d held), %d joints, %d actuators (k_t = %.3g, k_a = %.3g N/m)",
                fe.name, len(bodies), len(held), len(joints), acts.count, k_t, k_a)
    structure = Structure(bodies=tuple(bodies), joints=tuple(joints), actuators=actuators, bus=bus_index,
                          principal_axes=principal, los=los, name=name or fe.name, ground=tuple(held))
    return structure if interface is None else reduce_interfaces(structure, interface, keep_larger=False)
