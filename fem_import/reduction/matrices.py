"""Assembled stiffness and mass matrices with DOF labels, and the geometric maps built on them.

A :class:`FEMatrices` holds sparse K and M on one independent DOF set (after MPC/rigid-element elimination),
each row labelled ``(point id, component)`` with component 1…6 = T1 T2 T3 R1 R2 R3 in the grid's CD (output)
frame, as Nastran assembles them, and 0 for a SPOINT. The geometric maps take each grid's rotation T
(u_basic = T u_cd, :attr:`~activemirror.fem_import.model.FEModel.grid_cd_rotation`) and work in basic.

The actuator output is the study's extraction matrix U (eq. (34)–(39)): ``S = U S_g`` and ``F_g = Uᵀ F``.
Where the actuator SPOINT is a DOF of the set, U selects it; where it is not (it was an MPC-dependent DOF, or
a G-set SPOINT that carries neither stiffness nor mass), U is formed from the two grids,
``S = nᵀ(u_mirror − u_body)`` (the definition in :class:`activemirror.fem_import.model.ActuatorMap`).
"""

from __future__ import annotations

import dataclasses
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from activemirror.atomic import atomic_write
from activemirror.errors import ModelFileError, NastranImportError

__all__ = [
    "MATRICES_FILE",
    "FEMatrices",
    "save_matrices",
    "load_matrices",
    "skew",
    "cd_blocks",
    "set_rows_from_basic",
    "spoints_to_grid_dofs", "spoint_exchange",
    "rigid_body_modes",
    "actuator_output_map",
    "dof_index",
    "motion_map",
]

logger = logging.getLogger(__name__)

_FORMAT = "activemirror.FEMatrices"
#: File name of saved K and M inside a model folder (the reference-model build, ``activemirror reduce``, the
#: Exudyn and plant builders).
MATRICES_FILE = "matrices.npz"


@dataclass(frozen=True)
class FEMatrices:
    """Sparse K and M on a labelled DOF set.

    Attributes
    ----------
    stiffness : (n, n) scipy.sparse.csr_matrix
        K [N/m, N, N·m/rad].
    mass : (n, n) scipy.sparse.csr_matrix
        M [kg, kg·m, kg·m²].
    dofs : (n, 2) int64
        ``(point id, component)`` per row; component 0 for SPOINTs, 1…6 for grid T1…R3 in the grid's CD frame.
    set_name : str
        Nastran set the matrices belong to (``"G"``, ``"A"``, …), for messages and reports.
    rigid_links : (k, 2) int64 or None
        ``(dependent grid, independent grid)`` of RBE2 elements with all six components, for grids the set
        has eliminated (A-set): their motion is recovered rigidly from the independent grid.
    held_grids : (h,) int64 or None
        Grids the set has eliminated because SPCs hold all six of their components: they do not move.
    rigid_elements : (r, 4) int64 or None
        ``(element id, independent grid, components, dependent grid)`` per dependent grid of every RBE2
        (components as written, e.g. 12345), for the elements the set has applied.
    """

    stiffness: sp.csr_matrix
    mass: sp.csr_matrix
    dofs: np.ndarray
    set_name: str = "G"
    rigid_links: np.ndarray | None = None
    held_grids: np.ndarray | None = None
    rigid_elements: np.ndarray | None = None

    def __post_init__(self):
        n = self.dofs.shape[0]
        for name in ("stiffness", "mass"):
            shape = getattr(self, name).shape
            if shape != (n, n):
                raise NastranImportError(f"{name} matrix is {shape[0]}x{shape[1]}, the DOF labels say {n}x{n}")

    @property
    def size(self) -> int:
        """Number of DOFs."""
        return int(self.dofs.shape[0])

    def with_(self, **changes) -> FEMatrices:
        """Return a copy with the given fields replaced."""
        return dataclasses.replace(self, **changes)

    def without_null_dofs(self) -> FEMatrices:
        """Drop DOFs whose rows of K and M are both zero (K: at most :data:`NULL_STIFFNESS_RATIO` of the largest
        diagonal term of its kind, translation or rotation): they are decoupled from everything.

        G-set SPOINTs defined only by an MPC, grids without elements (e.g. an SPC'd dummy grid), drilling
        rotations of flat shells without K6ROT or rotary inertia; MYSTRAN's AUTOSPC removes the same DOFs.
        """
        k_abs = abs(self.stiffness).sum(axis=1).A1
        m_abs = abs(self.mass).sum(axis=1).A1
        # "zero" stiffness: a row at round-off (MYSTRAN prints 1e-15 … 1e-13 of the largest term for a drilling rotation
        # at an MPC grid, which its AUTOSPC skips), relative to the largest diagonal term of that DOF kind
        rotation = self.dofs[:, 1] >= 4
        diag = np.abs(self.stiffness.diagonal())
        ref = np.where(rotation, diag[rotation].max(initial=0.0), diag[~rotation].max(initial=0.0))
        keep = ~((k_abs <= NULL_STIFFNESS_RATIO * ref) & (m_abs == 0.0))
        if keep.all():
            return self
        logger.info("dropping %d DOFs without stiffness or mass (%d of them SPOINTs)", int((~keep).sum()),
                    int(((~keep) & (self.dofs[:, 1] == 0)).sum()))
        idx = np.flatnonzero(keep)
        return self.with_(stiffness=self.stiffness[idx][:, idx].tocsr(), mass=self.mass[idx][:, idx].tocsr(),
                          dofs=self.dofs[idx])


#: A DOF row of K at most this fraction of the largest diagonal term of its kind is round-off (no stiffness).
NULL_STIFFNESS_RATIO = 1.0e-12


def dof_index(dofs: np.ndarray, ids, components) -> np.ndarray:
    """Row of each ``(id, component)`` pair in ``dofs``.

    Raises
    ------
    NastranImportError
        Naming the first pairs that are not in the set.
    """
    ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
    components = np.broadcast_to(np.asarray(components, dtype=np.int64), ids.shape)
    keys = dofs[:, 0] * 8 + dofs[:, 1]
    wanted = ids * 8 + components
    order = np.argsort(keys, kind="stable")
    pos = np.clip(np.searchsorted(keys, wanted, sorter=order), 0, keys.size - 1)
    found = order[pos]
    missing = keys[found] != wanted
    if missing.any():
        pairs = list(zip(ids[missing][:6].tolist(), components[missing][:6].tolist(), strict=True))
        raise NastranImportError(
            f"DOFs (id, component) {pairs} are not in the {dofs.shape[0]}-DOF matrix set; "
            "export the matrices on a set that keeps them (e.g. the G or A set)"
        )
    return found


def skew(x: np.ndarray) -> np.ndarray:
    """Cross-product matrices: ``skew(x) @ v = x × v`` for (3,) or (n, 3) ``x``."""
    x = np.asarray(x, dtype=float)
    out = np.zeros(x.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -x[..., 2], x[..., 1]
    out[..., 1, 0], out[..., 1, 2] = x[..., 2], -x[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -x[..., 1], x[..., 0]
    return out


def cd_blocks(grid_ids: np.ndarray, grid_rotation, ids) -> np.ndarray:
    """(k, 6, 6) blockdiag(T, T) of grids ``ids`` (u_basic = T u_cd), identity where ``grid_rotation`` is None.

    ``grid_rotation`` is (n_g, 3, 3), aligned with the ascending ``grid_ids``.
    """
    ids = np.asarray(ids, dtype=np.int64)
    out = np.zeros((ids.size, 6, 6))
    if grid_rotation is None:
        out[:] = np.eye(6)
        return out
    t = np.asarray(grid_rotation, dtype=float)[np.searchsorted(grid_ids, ids)]
    out[:, :3, :3] = t
    out[:, 3:, 3:] = t
    return out


def set_rows_from_basic(values: np.ndarray, dofs: np.ndarray, grid_ids: np.ndarray, grid_rotation=None) -> np.ndarray:
    """Grid values in basic (e.g. mode shapes, (n, n_g, 6)) as rows on the DOF set: (n_dofs, n), each grid's DOFs
    in its CD frame (u_cd = Tᵀ u_basic); SPOINT rows zero."""
    values = np.asarray(values, dtype=float)
    out = np.zeros((dofs.shape[0], values.shape[0]))
    rows = np.flatnonzero(dofs[:, 1] > 0)
    gi = np.searchsorted(grid_ids, dofs[rows, 0])
    t6 = cd_blocks(grid_ids, grid_rotation, dofs[rows, 0])
    local = np.einsum("dji,ndj->ndi", t6, values[:, gi, :])  # (n, n_rows, 6): Tᵀ u per DOF
    out[rows] = local[:, np.arange(rows.size), dofs[rows, 1] - 1].T
    return out


def rigid_body_modes(dofs: np.ndarray, grid_ids: np.ndarray, grid_xyz: np.ndarray, about=(0.0, 0.0, 0.0), *,
                     grid_rotation=None, actuators=None) -> np.ndarray:
    """The six rigid-body fields on a DOF set: translations along and rotations about basic x, y, z.

    Column k < 3 is a unit translation along basic axis k; column 3 + k a unit rotation [rad] about the basic
    axis k through ``about``: u = θ × (x − about), rotation components = θ, each grid's row in its CD frame
    (u_cd = Tᵀ u_basic). An actuator SPOINT row is S = nᵀ(u_mirror − u_body) of the field (zero when the two
    grids lie on the axis); other SPOINT rows are zero.

    Parameters
    ----------
    dofs : (n, 2) int64
    grid_ids : (n_g,) int64, ascending
    grid_xyz : (n_g, 3) float64 [m]
    about : (3,) [m]
    grid_rotation : (n_g, 3, 3) float64, optional
        T of each grid's CD frame (:attr:`FEModel.grid_cd_rotation`); basic when omitted.
    actuators : ActuatorMap, optional
        For the SPOINT rows of actuators that are DOFs of the set.

    Returns
    -------
    (n, 6) ndarray
    """
    out = np.zeros((dofs.shape[0], 6))
    is_grid = dofs[:, 1] > 0
    rows = np.flatnonzero(is_grid)
    gi = np.searchsorted(grid_ids, dofs[rows, 0])
    if np.any(gi >= grid_ids.size) or np.any(grid_ids[np.minimum(gi, grid_ids.size - 1)] != dofs[rows, 0]):
        bad = np.unique(dofs[rows, 0][(gi >= grid_ids.size) | (grid_ids[np.minimum(gi, grid_ids.size - 1)]
                                                               != dofs[rows, 0])])
        raise NastranImportError(f"the matrix DOF labels name grids {bad[:8].tolist()} that are not in the model "
                                 "geometry (a SPOINT printed as 'id-1' is a SPOINT: read it with a_set_matrices)")
    fields = _basic_fields(grid_xyz[gi] - np.asarray(about, dtype=float))
    fields = np.einsum("dji,djk->dik", cd_blocks(grid_ids, grid_rotation, dofs[rows, 0]), fields)
    out[rows] = fields[np.arange(rows.size), dofs[rows, 1] - 1]
    if actuators is not None:
        spoint_rows = {int(i): r for r, (i, c) in enumerate(dofs) if c == 0}
        for a in range(actuators.count):
            r = spoint_rows.get(int(actuators.spoint_ids[a]))
            if r is None:
                continue
            ends = np.searchsorted(grid_ids, [actuators.mirror_grid_ids[a], actuators.body_grid_ids[a]])
            f = _basic_fields(grid_xyz[ends] - np.asarray(about, dtype=float))[:, :3]
            out[r] = np.asarray(actuators.axes[a], float) @ (f[0] - f[1])
    return out


def _basic_fields(r: np.ndarray) -> np.ndarray:
    """Per point (k, 6, 6) G = [[I, −S(r)], [0, I]]: its six basic motions per rigid translation and rotation."""
    fields = np.zeros((r.shape[0], 6, 6))
    fields[:, :3, :3] = np.eye(3)
    fields[:, :3, 3:] = -skew(r)
    fields[:, 3:, 3:] = np.eye(3)
    return fields


def motion_map(dofs: np.ndarray, grid_ids: np.ndarray, grid_xyz: np.ndarray, grids, rigid_links=None, *,
               grid_rotation=None, held_grids=None) -> sp.csr_matrix:
    """Rows giving the six basic motions (T1 T2 T3 R1 R2 R3) of each of ``grids`` from the DOF set.

    A grid with DOFs in the set reads them, rotated from its CD frame (u_basic = T u_cd; DOFs it lacks, e.g.
    AUTOSPC'd drilling rotations, are zero); a grid eliminated by an RBE2 (``rigid_links``) follows its
    independent grid rigidly, u_dep = [[I, −S(x_dep − x_ind)], [0, I]] u_ind (basic).

    Parameters
    ----------
    grid_rotation : (n_g, 3, 3) float64, optional
        T of each grid's CD frame (:attr:`FEModel.grid_cd_rotation`); basic when omitted.
    held_grids : sequence of int, optional
        Grids held in all six components (:attr:`FEMatrices.held_grids`): zero rows.

    Returns
    -------
    (6·len(grids), n) scipy.sparse.csr_matrix

    Raises
    ------
    NastranImportError
        If a grid is neither in the set nor rigidly linked to a grid that is.
    """
    grids = np.atleast_1d(np.asarray(grids, dtype=np.int64))
    present = {int(g) for g in dofs[dofs[:, 1] > 0, 0]}
    links = {} if rigid_links is None else {int(d): int(i) for d, i in np.asarray(rigid_links)}
    lookup = {(int(g), int(c)): r for r, (g, c) in enumerate(dofs)}
    xyz = dict(zip(grid_ids.tolist(), grid_xyz, strict=True))
    held = set() if held_grids is None else {int(g) for g in held_grids}
    rows, cols, vals = [], [], []
    for k, grid in enumerate(grids.tolist()):
        source, transfer = grid, np.eye(6)
        if grid not in present and grid in held and grid not in links:
            continue
        if grid not in present:
            if grid not in links or links[grid] not in present:
                raise NastranImportError(f"grid {grid} has no DOFs in the {dofs.shape[0]}-DOF matrix set and no RBE2 "
                                         "link to a grid that has; export a set that keeps it")
            source = links[grid]
            transfer[:3, 3:] = -skew(np.asarray(xyz[grid]) - np.asarray(xyz[source]))
        transfer = transfer @ cd_blocks(grid_ids, grid_rotation, [source])[0]
        for c_src in range(6):
            r = lookup.get((source, c_src + 1))
            if r is None:
                continue
            for c_out in np.flatnonzero(transfer[:, c_src]):
                rows.append(6 * k + c_out)
                cols.append(r)
                vals.append(transfer[c_out, c_src])
    return sp.csr_matrix((vals, (rows, cols)), shape=(6 * grids.size, dofs.shape[0]))


def actuator_output_map(dofs: np.ndarray, actuators, *, grid_ids=None, grid_xyz=None, rigid_links=None,
                        grid_rotation=None, held_grids=None) -> sp.csr_matrix:
    """The extraction matrix U (study eq. (34)–(39)): actuator displacements ``S = U u`` [m].

    Parameters
    ----------
    dofs : (n, 2) int64
    actuators : activemirror.fem_import.model.ActuatorMap
    grid_ids, grid_xyz, rigid_links : optional
        Needed only when an attachment grid is RBE2-dependent (see :func:`motion_map`).
    grid_rotation : (n_g, 3, 3) float64, optional
        T of each grid's CD frame (:attr:`FEModel.grid_cd_rotation`), the frame of its DOFs; basic when omitted.
    held_grids : sequence of int, optional
        Grids held in all six components (e.g. the reaction grid of an actuator against ground): they do not move.

    Returns
    -------
    (n_a, n) scipy.sparse.csr_matrix
        The SPOINT row where the SPOINT is a DOF of the set, else ``nᵀ(u_mirror − u_body)``.
    """
    n_a = actuators.count
    spoint_rows = {int(i): r for r, i in enumerate(dofs[:, 0]) if dofs[r, 1] == 0}
    if grid_ids is None:
        if grid_rotation is not None:
            raise ValueError("actuator_output_map: grid_rotation needs grid_ids (the grids it belongs to)")
        grid_ids = np.unique(dofs[dofs[:, 1] > 0, 0])
        grid_xyz = np.zeros((grid_ids.size, 3))
    via_spoint = np.array([int(s) in spoint_rows for s in actuators.spoint_ids], dtype=bool)
    pick = np.zeros((n_a, dofs.shape[0]))
    for a in np.flatnonzero(via_spoint):
        pick[a, spoint_rows[int(actuators.spoint_ids[a])]] = 1.0
    out = sp.csr_matrix(pick)
    grid_acts = np.flatnonzero(~via_spoint)
    if grid_acts.size:
        both = np.r_[actuators.mirror_grid_ids[grid_acts], actuators.body_grid_ids[grid_acts]]
        motion = motion_map(dofs, grid_ids, grid_xyz, both, rigid_links, grid_rotation=grid_rotation,
                            held_grids=held_grids)
        m = grid_acts.size
        cols_m = (np.arange(m)[:, None] * 6 + np.arange(3)).ravel()
        axis = np.asarray(actuators.axes, dtype=float)[grid_acts]
        select = sp.csr_matrix((np.r_[axis.ravel(), -axis.ravel()],
                                (np.r_[np.repeat(grid_acts, 3), np.repeat(grid_acts, 3)],
                                 np.r_[cols_m, cols_m + 6 * m])), shape=(n_a, 12 * m))
        out = out + select @ motion
    return out.tocsr()


def spoint_exchange(dofs: np.ndarray, actuators, grid_ids: np.ndarray, grid_rotation=None):
    """``(L, labels)`` of the change of variables q = L q' that exchanges every actuator SPOINT of the set ``dofs``
    for the grid DOF its MPC made dependent (:func:`spoints_to_grid_dofs`); ``(None, dofs)`` when the set holds
    no SPOINT. ``labels`` are the (id, component) of q', in the order of ``dofs``.

    Raises
    ------
    NastranImportError
        If a set SPOINT is no actuator, or its grids lack no or several translations with a term in its MPC.
    """
    spoint_rows = np.flatnonzero(dofs[:, 1] == 0)
    if not spoint_rows.size:
        return None, dofs
    if actuators is None:
        raise NastranImportError(f"the matrix set holds SPOINTs {dofs[spoint_rows[:8], 0].tolist()} but the model has "
                                 "no actuators defining them")
    index = {int(s): a for a, s in enumerate(actuators.spoint_ids)}
    lookup = {(int(g), int(c)): r for r, (g, c) in enumerate(dofs)}
    L = sp.lil_matrix((dofs.shape[0], dofs.shape[0]))
    L.setdiag(1.0)
    labels = dofs.copy()
    for r in spoint_rows:
        spoint = int(dofs[r, 0])
        if spoint not in index:
            raise NastranImportError(f"SPOINT {spoint} is a DOF of the matrix set but no actuator MPC defines it")
        a = index[spoint]
        terms = []
        for grid, sign in ((actuators.mirror_grid_ids[a], 1.0), (actuators.body_grid_ids[a], -1.0)):
            t = cd_blocks(grid_ids, grid_rotation, [grid])[0][:3, :3]
            v = sign * (t.T @ np.asarray(actuators.axes[a], float))
            terms += [(int(grid), c + 1, float(v[c])) for c in range(3) if abs(v[c]) > 1e-12]
        missing = [term for term in terms if (term[0], term[1]) not in lookup]
        if len(missing) != 1:
            raise NastranImportError(
                f"SPOINT {spoint} is a DOF of the matrix set; its MPC's dependent grid DOF should be the one "
                f"translation of grids {int(actuators.mirror_grid_ids[a])}/{int(actuators.body_grid_ids[a])} "
                f"missing from the set, but {len(missing)} are missing ({[(g, c) for g, c, _ in missing][:4]}); "
                "write the actuator MPC with the SPOINT as its dependent (first) term")
        grid, comp, v_d = missing[0]
        L[r, r] = v_d
        for g, c, v in terms:
            if (g, c) in lookup:
                L[r, lookup[g, c]] = v
        labels[r] = (grid, comp)
    return L.tocsr(), labels


def spoints_to_grid_dofs(matrices: FEMatrices, actuators, grid_ids: np.ndarray, grid_rotation=None) -> FEMatrices:
    """``matrices`` with every actuator SPOINT of the set replaced by the grid DOF its MPC made dependent.

    Where the SPOINT S is the independent term of S = nᵀ(T_m u_m − T_b u_b), the set holds S and lacks one
    translation u_d of the two grids (in its CD frame). With S = v_d u_d + Σ v_k u_k (v = ±Tᵀn, the u_k in the
    set or constrained to zero), q = L q' for q' = (u_d, the rest), and K' = LᵀKL, M' = LᵀML: the same model on
    grid DOFs only, which the Craig–Bampton split needs. Rows end sorted by (id, component).

    Raises
    ------
    NastranImportError
        If a set SPOINT is no actuator, or its grids lack no or several translations with a term in its MPC.
    """
    L, labels = spoint_exchange(matrices.dofs, actuators, grid_ids, grid_rotation)
    if L is None:
        return matrices
    order = np.lexsort((labels[:, 1], labels[:, 0]))
    k = _without_round_off((L.T @ matrices.stiffness @ L).tocsr()[order][:, order])
    m = _without_round_off((L.T @ matrices.mass @ L).tocsr()[order][:, order])
    logger.info("%d actuator SPOINTs of the set replaced by the grid DOFs their MPCs made dependent",
                int(np.count_nonzero(matrices.dofs[:, 1] == 0)))
    return matrices.with_(stiffness=(0.5 * (k + k.T)).tocsr(), mass=(0.5 * (m + m.T)).tocsr(), dofs=labels[order])


#: Terms the change of variables of :func:`spoints_to_grid_dofs` leaves where the model has none (the eliminated
#: MPC undone on printed matrices), relative to √(|a_ii a_jj|), are dropped.
_ROUND_OFF = 1e-9


def _without_round_off(mat: sp.csr_matrix) -> sp.csr_matrix:
    coo = mat.tocoo()
    d = np.sqrt(np.abs(mat.diagonal()))
    keep = np.abs(coo.data) > _ROUND_OFF * d[coo.row] * d[coo.col]
    return sp.csr_matrix((coo.data[keep], (coo.row[keep], coo.col[keep])), shape=mat.shape)


def save_matrices(matrices: FEMatrices, path: str | os.PathLike) -> Path:
    """Write ``matrices`` to a ``.npz`` file (sparse CSR arrays) atomically; returns the path."""
    data = {"format": np.array(_FORMAT), "set_name": np.array(matrices.set_name), "dofs": matrices.dofs}
    if matrices.rigid_links is not None:
        data["rigid_links"] = np.asarray(matrices.rigid_links, dtype=np.int64)
    if matrices.held_grids is not None:
        data["held_grids"] = np.asarray(matrices.held_grids, dtype=np.int64)
    if matrices.rigid_elements is not None:
        data["rigid_elements"] = np.asarray(matrices.rigid_elements, dtype=np.int64)
    for name in ("stiffness", "mass"):
        mat = getattr(matrices, name).tocsr()
        data |= {f"{name}_data": mat.data, f"{name}_indices": mat.indices, f"{name}_indptr": mat.indptr}

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **data)

    return atomic_write(path, write)


def load_matrices(path: str | os.PathLike) -> FEMatrices:
    """Read a file written by :func:`save_matrices`.

    Raises
    ------
    ModelFileError
        If the file is missing or not an FEMatrices file.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{path}: no such matrix file (write one with save_matrices)")
    with np.load(path, allow_pickle=False) as data:
        if "format" not in data or str(data["format"]) != _FORMAT:
            raise ModelFileError(f"{path}: not an activemirror FEMatrices file (no 'format' = {_FORMAT!r})")
        n = data["dofs"].shape[0]
        mats = {
            name: sp.csr_matrix((data[f"{name}_data"], data[f"{name}_indices"], data[f"{name}_indptr"]), shape=(n, n))
            for name in ("stiffness", "mass")
        }
        links = data["rigid_links"] if "rigid_links" in data else None
        held = data["held_grids"].astype(np.int64) if "held_grids" in data else None
        rigid = data["rigid_elements"].astype(np.int64) if "rigid_elements" in data else None
        return FEMatrices(dofs=data["dofs"].astype(np.int64), set_name=str(data["set_name"]), rigid_links=links,
                          held_grids=held, rigid_elements=rigid, **mats)
