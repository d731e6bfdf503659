"""G-set vectors from A-set vectors: the MPC and rigid-element recovery of a Nastran solution, and frames.

MYSTRAN's A-set is what is left of the G-set after the multipoint constraints (``MPC``, ``RBE2``, ``RBE3``:
their dependent DOFs form the M-set) and the single-point constraints (``SPC``, ``AUTOSPC``: the S-set, zero) are
eliminated. Each M-set DOF is a linear combination of other DOFs,

    u_m = C_mm u_m + C_ma u_a  →  u_m = (I − C_mm)⁻¹ C_ma u_a,

with the MPC's first term dependent (``u_d = −Σ_{i>0} A_i u_i / A_0``) and an RBE2's dependent grids moving
rigidly with its independent grid, ``u_dep = u_ind + θ_ind × (x_dep − x_ind)``, ``θ_dep = θ_ind`` (in basic,
each grid's DOFs in its CD frame), an RBE3's reference grid following the weighted least-squares rigid fit to its
independent grids. Grid rows are then rotated to basic, ``u_basic = T u_cd``.
:func:`g_set_recovery` builds the map once, :func:`recover` applies it to many vectors.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from activemirror.errors import NastranImportError
from activemirror.fem_import.frames import rbe3_fit
from activemirror.fem_import.reduction.matrices import skew

__all__ = ["GSetRecovery", "g_set_recovery", "recover"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class GSetRecovery:
    """The linear map from A-set vectors to every grid (basic, six components) and SPOINT.

    Attributes
    ----------
    grid_ids : (n_g,) int64, ascending
    spoint_ids : (n_s,) int64, ascending
    matrix : (6 n_g + n_s, n_a) scipy.sparse.csr_matrix
        Rows: grid ``k`` component ``c`` (1…6, basic) at ``6 k + c − 1``, SPOINT ``j`` at ``6 n_g + j``.
    dependent : (n_m, 2) int64
        ``(id, component)`` of the M-set DOFs (CD frame; component 0 for SPOINTs).
    """

    grid_ids: np.ndarray
    spoint_ids: np.ndarray
    matrix: sp.csr_matrix
    dependent: np.ndarray


def _row(grid_pos: dict, spoint_pos: dict, n_g: int, point: int, component: int, where: str) -> int:
    if point in spoint_pos:
        return 6 * n_g + spoint_pos[point]
    if point not in grid_pos:
        raise NastranImportError(f"{where}: point {point} is neither a GRID nor an SPOINT of the deck")
    if not 1 <= component <= 6:
        raise NastranImportError(f"{where}: component {component} of GRID {point} is not 1…6")
    return 6 * grid_pos[point] + component - 1


def _equations(bulk, grid_ids, spoint_ids, xyz, rot, mpc_ids) -> tuple[list, list]:
    """(dependent row, {row: coefficient}) of every MPC term set in ``mpc_ids``, RBE2 and RBE3 (CD frames)."""
    grid_pos = {int(g): k for k, g in enumerate(grid_ids)}
    spoint_pos = {int(s): k for k, s in enumerate(spoint_ids)}
    n_g = grid_ids.size
    deps, rows = [], []
    for sid in mpc_ids:
        for mpc in bulk.mpcs.get(sid, []):
            where = f"MPC {sid}"
            terms = [(_row(grid_pos, spoint_pos, n_g, int(n), int(c or 0), where), float(a))
                     for n, c, a in zip(mpc.nodes, mpc.components, mpc.coefficients, strict=True)]
            (dep, a0), rest = terms[0], terms[1:]
            if a0 == 0.0:
                raise NastranImportError(f"{where}: the dependent term (point {mpc.nodes[0]}) has coefficient 0")
            deps.append(dep)
            rows.append({r: -a / a0 for r, a in rest})
    for eid, elem in sorted(bulk.rigid_elements.items()):
        if elem.type == "RBE3":
            for dep, eq in _rbe3(elem, grid_pos, xyz, rot):
                deps.append(dep)
                rows.append(eq)
            continue
        if elem.type != "RBE2":
            raise NastranImportError(f"{elem.type} {eid}: the scipy eigen route recovers MPC, RBE2 and RBE3 only; "
                                     "write it as one of them")
        ind = grid_pos[int(elem.Gn())]
        t_ind = np.kron(np.eye(2), rot[ind])
        for dep_id in elem.Gmi_node_ids:
            dep = grid_pos[int(dep_id)]
            rigid = np.eye(6)
            rigid[:3, 3:] = -skew(xyz[dep] - xyz[ind])
            coeff = np.kron(np.eye(2), rot[dep]).T @ rigid @ t_ind  # dep CD ← ind CD
            for c in sorted({int(ch) for ch in str(elem.cm)}):
                deps.append(6 * dep + c - 1)
                rows.append({6 * ind + j: float(coeff[c - 1, j]) for j in range(6) if coeff[c - 1, j] != 0.0})
    return deps, rows


def _rbe3(elem, grid_pos: dict, xyz: np.ndarray, rot: np.ndarray) -> list[tuple[int, dict]]:
    """Equations of an RBE3: the reference grid's motion is the weighted least-squares fit of a rigid motion to
    the listed components of the independent grids, ``u_ref = (Gᵀ W G)⁻¹ Gᵀ W u_ind``, rotational components
    weighted by w·L², L the mean distance of the independent grids from the reference grid (MSC's rule)."""
    if elem.Gmi_node_ids:
        raise NastranImportError(f"RBE3 {elem.eid}: UM grids are not supported (MYSTRAN has no UM field)")
    ref = grid_pos[int(elem.refgrid)]
    groups = [(float(w), str(c), [int(g) for g in gs]) for w, c, gs in
              zip(elem.weights, elem.comps, elem.Gijs_node_ids, strict=True)]
    dist = [np.linalg.norm(xyz[grid_pos[g]] - xyz[ref]) for _, _, gs in groups for g in gs]
    terms, cols = [], []
    for w, comps, grids in groups:
        for g in grids:
            k = grid_pos[g]
            for c in sorted({int(ch) for ch in comps}):
                terms.append((xyz[k], rot[k], c, w))
                cols.append(6 * k + c - 1)
    to_ref = rbe3_fit(xyz[ref], rot[ref], terms, float(np.mean(dist)) if dist else 1.0)  # reference grid's CD
    out = []
    for c in sorted({int(ch) for ch in str(elem.refc)}):
        out.append((6 * ref + c - 1, {col: float(v) for col, v in zip(cols, to_ref[c - 1], strict=True) if v != 0.0}))
    return out


def g_set_recovery(bulk, a_dofs: np.ndarray, *, grid_ids: np.ndarray, grid_xyz: np.ndarray,
                   grid_cd_rotation: np.ndarray, spoint_ids: np.ndarray, mpc_ids=()) -> GSetRecovery:
    """The recovery map of ``bulk`` for the A-set labelled ``a_dofs`` ((id, component), CD frames).

    Parameters
    ----------
    bulk : pyNastran BDF (cross-referenced)
    a_dofs : (n_a, 2) int
    grid_ids, grid_xyz, grid_cd_rotation, spoint_ids : the model geometry (:func:`.solve.model_geometry`)
    mpc_ids : MPC set ids in force (the Case Control's ``MPC = n``, expanded through MPCADD)

    Raises
    ------
    NastranImportError
        A rigid element other than RBE2, an MPC on unknown points, or an A-set DOF that is also dependent.
    """
    grid_ids = np.asarray(grid_ids, dtype=np.int64)
    spoint_ids = np.asarray(spoint_ids, dtype=np.int64)
    n_g, n_s = grid_ids.size, spoint_ids.size
    n = 6 * n_g + n_s
    grid_pos = {int(g): k for k, g in enumerate(grid_ids)}
    spoint_pos = {int(s): k for k, s in enumerate(spoint_ids)}
    a_rows = np.array([_row(grid_pos, spoint_pos, n_g, int(p), int(c), "A-set") for p, c in a_dofs], dtype=np.int64)
    deps, eqs = _equations(bulk, grid_ids, spoint_ids, grid_xyz, grid_cd_rotation, mpc_ids)
    deps = np.asarray(deps, dtype=np.int64)
    if np.unique(deps).size != deps.size or np.intersect1d(deps, a_rows).size:
        both = np.intersect1d(deps, a_rows)
        raise NastranImportError(f"the dependent DOFs of the MPCs and RBE2s repeat or lie in the A-set (rows "
                                 f"{both[:5].tolist()}): a DOF may be dependent in one constraint only")
    a_index = -np.ones(n, dtype=np.int64)
    a_index[a_rows] = np.arange(a_rows.size)
    m_index = -np.ones(n, dtype=np.int64)
    m_index[deps] = np.arange(deps.size)
    cmm, cma = sp.lil_matrix((deps.size, deps.size)), sp.lil_matrix((deps.size, a_rows.size))
    for i, eq in enumerate(eqs):
        for r, c in eq.items():
            if m_index[r] >= 0:
                cmm[i, m_index[r]] = c
            elif a_index[r] >= 0:
                cma[i, a_index[r]] = c  # other DOFs are SPC'd or AUTOSPC'd: zero
    if deps.size:
        um = sla.spsolve((sp.identity(deps.size) - cmm).tocsc(), cma.tocsc())
        um = sp.csr_matrix(um.reshape(deps.size, a_rows.size) if not sp.issparse(um) else um)
    else:
        um = sp.csr_matrix((0, a_rows.size))
    cd = sp.lil_matrix((n, a_rows.size))
    cd[a_rows, np.arange(a_rows.size)] = 1.0
    full = sp.csr_matrix(cd) + sp.csr_matrix((um.tocoo().data, (deps[um.tocoo().row], um.tocoo().col)),
                                             shape=(n, a_rows.size))
    blocks = [sp.block_diag([np.kron(np.eye(2), t) for t in grid_cd_rotation])] if n_g else []
    rotate = sp.block_diag(blocks + ([sp.identity(n_s)] if n_s else []), format="csr")
    dependent = np.array([_label(r, grid_ids, spoint_ids) for r in deps], dtype=np.int64).reshape(-1, 2)
    return GSetRecovery(grid_ids=grid_ids, spoint_ids=spoint_ids, matrix=(rotate @ full).tocsr(), dependent=dependent)


def _label(row: int, grid_ids, spoint_ids) -> tuple[int, int]:
    n_g = grid_ids.size
    if row >= 6 * n_g:
        return int(spoint_ids[row - 6 * n_g]), 0
    return int(grid_ids[row // 6]), row % 6 + 1


def recover(recovery: GSetRecovery, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grid rows (n_v, n_g, 6) in basic and SPOINT rows (n_v, n_s) of A-set ``vectors`` (n_v, n_a)."""
    full = (recovery.matrix @ np.asarray(vectors, dtype=float).T).T
    n_g = recovery.grid_ids.size
    return full[:, : 6 * n_g].reshape(-1, n_g, 6), full[:, 6 * n_g:]
