"""Preparing a deck's matrices for the Craig–Bampton split (:func:`prepare_components`, then
:func:`~activemirror.fem_import.reduction.craig_bampton.split_components`), e.g. MYSTRAN's A-set printout of
the reference model (:func:`activemirror.fem_import.reference.components.prepare_craig_bampton`):

* RBE2s: MYSTRAN eliminates the dependent DOFs, so the elements at a dependent grid act on its independent
  grid. Each independent grid therefore joins its dependents' component (:func:`regroup_components`); the
  dependents come back as massless body nodes that follow it rigidly
  (:func:`~activemirror.fem_import.reduction.craig_bampton.with_rigid_dependents`).
* Connector grids (the actuator paths: stinger, two bearings, actuator body) are condensed statically onto
  the grids they hang on (:func:`condense_grids`): K exactly, their lumped masses moved to the attachment
  grids, the actuator output transformed exactly (U_b + U_iΨ_ib) with the path's own flexibility kept aside.
* DOFs the set lacks (AUTOSPC'd drilling rotations, SPC'd stinger spin) are absent from K and M alike: zero
  rows of the 6-DOF basis; massless DOFs that only a connector reaches are condensed into it, so that every
  body's reduced mass is definite.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import connected_components

from activemirror.errors import ConfigError, NastranImportError
from activemirror.fem_import.reduction.craig_bampton import split_components
from activemirror.fem_import.reduction.matrices import FEMatrices, actuator_output_map, cd_blocks, skew

__all__ = ["CondensedGrids", "PreparedComponents", "regroup_components", "condense_grids", "prepare_components",
           "prepare_user_components"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class CondensedGrids:
    """A matrix set with some grids statically condensed out (:func:`condense_grids`).

    Attributes
    ----------
    matrices : FEMatrices
        K condensed exactly (Guyan: :math:`K_{bb} - K_{bi}K_{ii}^{-1}K_{ib}`, exact in statics); M with the
        condensed grids' lumped masses moved onto their target grids.
    grids : (k,) int64
        The condensed grids.
    output_map : (n_a, n) scipy.sparse.csr_matrix or None
        Actuator output on the remaining DOFs, :math:`U_b + U_i\\Psi_{ib}` with :math:`\\Psi_{ib} = -K_{ii}^{-1}K_{ib}`.
    residual_flexibility : (n_a, n_a) float64 or None
        :math:`U_iK_{ii}^{-1}U_i^T` [m/N]: the actuator response of the condensed grids with the rest held
        (what the condensed set leaves out of K̄⁻¹).
    moved_mass_kg : float
        Translational mass moved onto the target grids [kg].
    """

    matrices: FEMatrices
    grids: np.ndarray
    output_map: sp.csr_matrix | None
    residual_flexibility: np.ndarray | None
    moved_mass_kg: float


@dataclass(frozen=True)
class PreparedComponents:
    """An FE model and matrix set ready for :func:`split_components` (:func:`prepare_components`).

    Attributes
    ----------
    fe : FEModel
        Components regrouped (one per Craig–Bampton body), the actuators re-attached to the grids that remain.
    matrices : FEMatrices
    actuator_map : (n_a, n) scipy.sparse.csr_matrix or None
        Exact actuator output on ``matrices`` (None: formed from ``fe.actuators``).
    residual_flexibility : (n_a, n_a) float64 or None
        Actuator flexibility of the condensed grids with the rest held [m/N].
    notes : tuple of str
    """

    fe: object
    matrices: FEMatrices
    actuator_map: sp.csr_matrix | None = None
    residual_flexibility: np.ndarray | None = None
    notes: tuple[str, ...] = ()


def regroup_components(fe, groups: dict | None = None, rigid_links=None) -> tuple[tuple[str, ...], np.ndarray]:
    """Component names and per-grid component index after merging components and following RBE2s.

    ``groups`` maps an FE component name to the body it joins (another name, possibly new) or to None
    (grids to be condensed out; index −1). Then every RBE2 (``rigid_links``: (dependent, independent) grid
    pairs) is made internal: its independent grid joins its dependents' component. After MYSTRAN has
    eliminated the dependent DOFs, the elements at a dependent grid act on the independent grid, so an RBE2
    across two components would otherwise leave multi-node couplings that no two-node connector describes.

    Raises
    ------
    NastranImportError
        If the dependents of one independent grid lie in different components.
    """
    groups = groups or {}
    old = fe.component_names
    target = [groups.get(name, name) for name in old]
    names = tuple(dict.fromkeys(t for t in target if t is not None))
    index = np.array([-1 if t is None else names.index(t) for t in target] + [-1], dtype=np.int64)
    comp = index[np.where(fe.grid_component >= 0, fe.grid_component, len(old))]
    if rigid_links is not None and np.size(rigid_links):
        links = np.asarray(rigid_links, dtype=np.int64)
        dep_c = comp[fe.grid_index(links[:, 0])]
        for indep in np.unique(links[:, 1]):
            owners = np.unique(dep_c[links[:, 1] == indep])
            if owners.size != 1:
                raise NastranImportError(
                    f"RBE2 independent grid {int(indep)} has dependents in components "
                    f"{[names[o] if o >= 0 else None for o in owners]}; a Craig-Bampton split needs each rigid "
                    "element inside one component (group those components with `groups`)")
            comp[fe.grid_index([indep])[0]] = owners[0]
    return names, comp


def _grid_blocks(dofs: np.ndarray, grids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each grid of ``grids`` its six rows in ``dofs`` (−1 where the DOF is not in the set)."""
    lookup = {(int(g), int(c)): r for r, (g, c) in enumerate(dofs)}
    rows = np.array([[lookup.get((int(g), c), -1) for c in range(1, 7)] for g in grids], dtype=np.int64)
    return rows, rows >= 0


def _link_roots(grids: np.ndarray, dofs: np.ndarray, rigid_links) -> np.ndarray:
    """Each grid, or its RBE2 independent grid where the set has eliminated it (:attr:`FEMatrices.rigid_links`).

    Raises
    ------
    NastranImportError
        If a grid is neither in the set nor rigidly linked to a grid that is.
    """
    present = set(np.unique(dofs[dofs[:, 1] > 0, 0]).tolist())
    links = {} if rigid_links is None else {int(d): int(i) for d, i in np.asarray(rigid_links)}
    out = np.array([g if g in present else links.get(g, -1) for g in np.asarray(grids, np.int64).tolist()],
                   dtype=np.int64)
    bad = np.asarray(grids)[(out < 0) | ~np.isin(out, list(present))]
    if bad.size:
        raise NastranImportError(f"grids {bad[:8].tolist()} have no DOFs in the matrix set and no RBE2 link to a grid "
                                 "that has")
    return out


def _blockwise_solve(a: sp.csr_matrix, b: sp.csr_matrix) -> sp.csr_matrix:
    """A⁻¹B for a sparse A made of many small uncoupled blocks (connected components of its graph).

    Raises
    ------
    NastranImportError
        If a block is singular (condensed grids not held by the remaining DOFs).
    """
    n_blocks, label = connected_components(a, directed=False)
    order = np.argsort(label, kind="stable")
    bounds = np.searchsorted(label[order], np.arange(n_blocks + 1))
    a_p, b_p = a[order][:, order].tocsr(), b[order].tocsr()
    rows, cols, vals = [], [], []
    for k in range(n_blocks):
        lo, hi = bounds[k], bounds[k + 1]
        idx = order[lo:hi]
        bk = b_p[lo:hi].tocsc()
        used = np.flatnonzero(np.diff(bk.indptr))
        if not used.size:
            continue
        ak = a_p[lo:hi, lo:hi]
        rhs = bk[:, used].toarray()
        if idx.size > 2000:
            xk = spla.splu(ak.tocsc()).solve(rhs)
        else:
            ad = ak.toarray()
            try:
                xk = np.linalg.solve(ad, rhs)
            except np.linalg.LinAlgError as err:
                raise NastranImportError(f"condense_grids: the stiffness of a condensed block of {idx.size} DOFs is "
                                         "singular; condensed grids must be held by the remaining grids") from err
            if np.linalg.cond(ad) > 1e14:
                raise NastranImportError(f"condense_grids: the stiffness of a condensed block of {idx.size} DOFs is "
                                         f"singular (condition {np.linalg.cond(ad):.1e})")
        r, c = np.nonzero(xk)
        rows.append(idx[r])
        cols.append(used[c])
        vals.append(xk[r, c])
    cat = (lambda v, t: np.concatenate(v) if v else np.zeros(0, t))  # noqa: E731
    return sp.csr_matrix((cat(vals, float), (cat(rows, np.int64), cat(cols, np.int64))), shape=(a.shape[0], b.shape[1]))


def condense_grids(matrices: FEMatrices, grids, lump_to, *, grid_ids, grid_xyz, rigid=None,
                   output_map=None, grid_rotation=None) -> CondensedGrids:
    """Condense every DOF of ``grids`` out of ``matrices`` (exact static condensation of K, lumped M).

    Parameters
    ----------
    matrices : FEMatrices
    grids : (k,) int
        Grids to remove (e.g. the stinger and actuator-body grids of the reference model's actuator paths).
    lump_to : (k,) int
        Per grid, the remaining grid that takes its mass.
    grid_ids, grid_xyz : model geometry (ascending ids, basic [m])
    rigid : (k,) bool, optional
        True: the mass moves rigidly with the target grid (translation and rotation, with its offset); False
        (default): its translational mass joins the target's translations (a grid pinned to the target, as a
        stinger on its mirror attachment). Rotary mass of a False grid must be zero.
    output_map : (n_a, n) sparse, optional
        Actuator output on ``matrices``, transformed to the remaining DOFs.
    grid_rotation : (n_g, 3, 3), optional
        T of each grid's CD frame, the frame of its DOFs (basic when omitted); masses move in basic.

    Raises
    ------
    NastranImportError
        If the condensed grids are not held by the remaining DOFs (singular K_ii), their mass couples to
        other grids, or a target grid lacks the DOFs the moved mass needs.
    """
    grids = np.asarray(grids, dtype=np.int64)
    lump_to = np.asarray(lump_to, dtype=np.int64)
    rigid = np.zeros(grids.size, dtype=bool) if rigid is None else np.asarray(rigid, dtype=bool)
    dofs = matrices.dofs
    cond = np.isin(dofs[:, 0], grids) & (dofs[:, 1] > 0)
    i_rows, b_rows = np.flatnonzero(cond), np.flatnonzero(~cond)
    K, M = matrices.stiffness.tocsr(), matrices.mass.tocsr()
    if abs(M[i_rows][:, b_rows]).max() if i_rows.size and b_rows.size else 0.0:
        raise NastranImportError("condense_grids: the mass matrix couples the condensed grids with the others "
                                 "(lumped masses expected)")
    kii = K[i_rows][:, i_rows].tocsr()
    kib = K[i_rows][:, b_rows].tocsr()
    x = _blockwise_solve(kii, kib)  # K_ii⁻¹ K_ib, block by block (each actuator path is its own block)
    nb = b_rows.size
    k_new = K[b_rows][:, b_rows] - (kib.T @ x).tocsr()
    m_new = M[b_rows][:, b_rows].tolil()
    pos_b = np.full(dofs.shape[0], -1)
    pos_b[b_rows] = np.arange(nb)
    src, src_ok = _grid_blocks(dofs, grids)
    roots = _link_roots(lump_to, dofs, matrices.rigid_links)
    tgt, tgt_ok = _grid_blocks(dofs, roots)
    xyz = grid_xyz[np.searchsorted(grid_ids, grids)]
    xyz_t = grid_xyz[np.searchsorted(grid_ids, lump_to)]
    xyz_r = grid_xyz[np.searchsorted(grid_ids, roots)]
    moved = 0.0
    for k in range(grids.size):
        mg = np.zeros((6, 6))
        ok = src_ok[k]
        mg[np.ix_(ok, ok)] = M[src[k][ok]][:, src[k][ok]].toarray()
        if not np.any(mg):
            continue
        t = np.eye(6)  # grid motion per motion of the root grid (the target, or its RBE2 independent grid)
        if rigid[k]:
            t[:3, 3:] = -skew(xyz[k] - xyz_r[k])
        else:
            if np.any(mg[3:, :]) or np.any(mg[:, 3:]):
                raise NastranImportError(f"condense_grids: grid {int(grids[k])} has rotary mass; move it rigidly "
                                         "(rigid=True) or give it translational mass only")
            t[:3, 3:] = -skew(xyz_t[k] - xyz_r[k])
            t[3:, 3:] = 0.0
        ts, tr = cd_blocks(grid_ids, grid_rotation, [grids[k], roots[k]])
        mt = tr.T @ (t.T @ (ts @ mg @ ts.T) @ t) @ tr  # source CD → basic, moved rigidly, → the root's CD
        mt[np.abs(mt) <= 1e-15 * np.abs(mt).max()] = 0.0
        need = np.any(mt != 0.0, axis=0)
        if np.any(need & ~tgt_ok[k]):
            raise NastranImportError(f"condense_grids: target grid {int(lump_to[k])} of grid {int(grids[k])} lacks "
                                     f"the DOFs {np.flatnonzero(need & ~tgt_ok[k]) + 1} its moved mass needs")
        r = pos_b[tgt[k][need]]
        if np.any(r < 0):
            raise NastranImportError(f"condense_grids: target grid {int(lump_to[k])} is itself condensed")
        m_new[np.ix_(r, r)] = m_new[np.ix_(r, r)].toarray() + mt[np.ix_(need, need)]
        moved += float(mg[0, 0])
    out_map = resid = None
    if output_map is not None:
        u = sp.csr_matrix(output_map)
        ui = u[:, i_rows]
        out_map = (u[:, b_rows] - ui @ x).tocsr()
        resid = (ui @ _blockwise_solve(kii, ui.T.tocsr())).toarray()
        resid = 0.5 * (resid + resid.T)
    new = matrices.with_(stiffness=(0.5 * (k_new + k_new.T)).tocsr(), mass=m_new.tocsr(), dofs=dofs[b_rows])
    logger.info("condensed %d grids (%d DOFs); %.4g kg moved to their target grids", grids.size, i_rows.size, moved)
    return CondensedGrids(matrices=new, grids=grids, output_map=out_map, residual_flexibility=resid,
                          moved_mass_kg=moved)


def prepare_components(fe, matrices: FEMatrices, *, groups: dict | None = None, condensed: dict | None = None,
                       notes: Sequence[str] = ()) -> PreparedComponents:
    """Regroup the components (:func:`regroup_components`, RBE2s made internal) and condense connector grids.

    Parameters
    ----------
    fe : FEModel
    matrices : FEMatrices
        Without SPOINTs (e.g. MYSTRAN's A-set of a modal deck), with ``rigid_links`` when the deck has RBE2s.
    groups : dict, optional
        FE component name → body name, or None for components whose grids are condensed out.
    condensed : dict, optional
        ``grids``, ``lump_to``, ``rigid`` for :func:`condense_grids` (every grid of a None component must be
        in it), ``mirror_grids`` and ``body_grids`` (per actuator, the remaining grids the actuator now
        connects; the actuator output is transformed exactly).
    """
    matrices = matrices.without_null_dofs()
    names, comp = regroup_components(fe, groups, matrices.rigid_links)
    actuator_map = resid = None
    actuators = fe.actuators
    notes = list(notes)
    if condensed is not None:
        u = None if fe.actuators is None else actuator_output_map(
            matrices.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz, rigid_links=matrices.rigid_links,
            grid_rotation=fe.grid_cd_rotation)
        cg = condense_grids(matrices, condensed["grids"], condensed["lump_to"], grid_ids=fe.grid_ids,
                            grid_xyz=fe.grid_xyz, rigid=condensed.get("rigid"), output_map=u,
                            grid_rotation=fe.grid_cd_rotation)
        left = np.setdiff1d(fe.grid_ids[comp < 0], cg.grids)
        left = left[np.isin(left, cg.matrices.dofs[:, 0])]
        if left.size:
            raise ConfigError(f"grids {left[:8].tolist()} belong to a condensed component but are not condensed")
        matrices, actuator_map, resid = cg.matrices, cg.output_map, cg.residual_flexibility
        if actuators is not None and "mirror_grids" in condensed:
            actuators = dataclasses.replace(
                actuators, mirror_grid_ids=_link_roots(condensed["mirror_grids"], matrices.dofs, matrices.rigid_links),
                body_grid_ids=_link_roots(condensed["body_grids"], matrices.dofs, matrices.rigid_links))
        notes.append(f"{cg.grids.size} connector grids condensed statically, {cg.moved_mass_kg:.4g} kg of their "
                     "mass moved to the attachment grids")
    comp, moved = _attach_isolated_grids(fe, matrices, comp, names)
    if moved:
        notes.append(f"grids joined the only body they connect to (no stiffness inside their own): {moved}")
    matrices, actuator_map, dangling = _condense_dangling_dofs(fe, matrices, comp, actuator_map)
    if dangling.size:
        notes.append(f"{dangling.shape[0]} massless DOFs that only connectors reach condensed into their connector "
                     f"(e.g. {[tuple(d) for d in dangling[:4].tolist()]})")
    new_fe = fe.with_(component_names=names, grid_component=comp, actuators=actuators)
    return PreparedComponents(fe=new_fe, matrices=matrices, actuator_map=actuator_map, residual_flexibility=resid,
                              notes=tuple(notes))


def _dof_components(fe, matrices: FEMatrices, comp: np.ndarray) -> np.ndarray:
    return comp[fe.grid_index(matrices.dofs[:, 0])]


def _attach_isolated_grids(fe, matrices: FEMatrices, comp: np.ndarray, names) -> tuple[np.ndarray, list]:
    """Grids with no stiffness to the rest of their own component (e.g. the spike foot once the hub it hangs on
    has joined the back-plane) join the one other component they are connected to."""
    comp = comp.copy()
    K = matrices.stiffness.tocoo()
    dc = _dof_components(fe, matrices, comp)
    g_row, g_col = matrices.dofs[K.row, 0], matrices.dofs[K.col, 0]
    nz = K.data != 0.0
    moved = []
    for grid in np.unique(matrices.dofs[:, 0]):
        mine = nz & (g_row == grid)
        if not mine.any():
            continue
        c_own = dc[K.row[mine][0]]
        other = g_col[mine] != grid
        own = other & (dc[K.col[mine]] == c_own)
        if own.any() or not other.any():
            continue
        targets = np.unique(dc[K.col[mine][other]])
        if targets.size == 1 and np.sum(comp == c_own) > 1:
            comp[fe.grid_index([grid])[0]] = targets[0]
            dc = _dof_components(fe, matrices, comp)
            moved.append((int(grid), names[c_own], names[targets[0]]))
    return comp, moved


def _condense_dangling_dofs(fe, matrices: FEMatrices, comp: np.ndarray, actuator_map):
    """Condense DOFs without mass and without stiffness inside their component (reached only by connectors:
    e.g. a panel grid's drilling rotation held only by the torsion of the hinge beam). Exact (no mass); keeps
    every component's reduced mass matrix definite, which Exudyn's bodies need."""
    K, M = matrices.stiffness.tocsr(), matrices.mass.tocsr()
    split = split_components(fe.with_(grid_component=comp), matrices, check_tol=np.inf)
    inside = np.zeros(matrices.size, dtype=bool)
    for rows, kc in zip(split.rows, split.stiffness, strict=True):
        a = abs(kc).max(axis=1).toarray().ravel()
        inside[rows] = a > 1e-12 * max(a.max(initial=0.0), 1e-300)
    massless = abs(M).sum(axis=1).A1 == 0.0
    d = np.flatnonzero(~inside & massless)
    if not d.size:
        return matrices, actuator_map, np.zeros((0, 2), np.int64)
    keep = np.setdiff1d(np.arange(matrices.size), d)
    kdd, kdb = K[d][:, d].tocsr(), K[d][:, keep].tocsr()
    x = _blockwise_solve(kdd, kdb)
    k_new = K[keep][:, keep] - (kdb.T @ x).tocsr()
    if actuator_map is not None:
        u = sp.csr_matrix(actuator_map)
        actuator_map = (u[:, keep] - u[:, d] @ x).tocsr()
    new = matrices.with_(stiffness=(0.5 * (k_new + k_new.T)).tocsr(), mass=M[keep][:, keep].tocsr(),
                         dofs=matrices.dofs[keep])
    logger.info("condensed %d massless DOFs reached only by connectors", d.size)
    return new, actuator_map, matrices.dofs[d]


def prepare_user_components(fe, matrices: FEMatrices) -> PreparedComponents:
    """:func:`prepare_components` for a user's component map: the grids no component claims (those only
    connector elements use, e.g. the inner grids of an actuator path) are condensed statically into the
    connectors that reach them, and components left without grids (connectors) drop out.

    Raises
    ------
    ConfigError
        Naming the grids of no component that carry mass or are actuator grids (list them under ``grids`` of
        the body they belong to).
    """
    mats = matrices.without_null_dofs()
    present = np.unique(mats.dofs[mats.dofs[:, 1] > 0, 0])
    loose = present[fe.grid_component[fe.grid_index(present)] < 0]
    notes = []
    if loose.size:
        mass = abs(mats.mass).sum(axis=1).A1
        heavy = [int(g) for g in loose if mass[mats.dofs[:, 0] == g].sum() > 0.0]
        if heavy:
            raise ConfigError(f"grids {heavy[:8]} belong to no component of the map but carry mass; list them under "
                              "'grids' of the body they belong to")
        if fe.actuators is not None:
            ends = sorted(set(loose.tolist()) & set(np.r_[fe.actuators.mirror_grid_ids, fe.actuators.body_grid_ids]
                                                    .tolist()))
            if ends:
                raise ConfigError(f"actuator grids {ends[:8]} belong to no component of the map; list them under "
                                  "'grids' of their body")
        mats = condense_grids(mats, loose, loose, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                              grid_rotation=fe.grid_cd_rotation).matrices
        notes.append(f"{loose.size} massless grids of no component condensed into the connectors that reach them")
    counts = np.bincount(fe.grid_component[fe.grid_component >= 0], minlength=len(fe.component_names))
    groups = {name: None for name, n in zip(fe.component_names, counts, strict=True) if n == 0}
    return prepare_components(fe, mats, groups=groups, notes=notes)
