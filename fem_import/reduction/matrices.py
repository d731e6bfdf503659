"""Assembled stiffness and mass matrices with DOF labels, and the geometric maps built on them.

A :class:`FEMatrices` holds sparse K and M on one independent DOF set (after MPC/rigid-element elimination),
each row labelled ``(point id, component)`` with component 1…6 = T1 T2 T3 R1 R2 R3 in basic and 0 for a
SPOINT, the convention of :class:`activemirror.fem_import.results.LabeledMatrix`.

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

from activemirror.errors import ModelFileError, NastranImportError

__all__ = [
    "FEMatrices",
    "save_matrices",
    "load_matrices",
    "skew",
    "rigid_body_modes",
    "actuator_output_map",
    "dof_index",
]

logger = logging.getLogger(__name__)

_FORMAT = "activemirror.FEMatrices"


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
        ``(point id, component)`` per row; component 0 for SPOINTs, 1…6 for grid T1…R3 in basic.
    set_name : str
        Nastran set the matrices belong to (``"G"``, ``"A"``, …), for messages and reports.
    """

    stiffness: sp.csr_matrix
    mass: sp.csr_matrix
    dofs: np.ndarray
    set_name: str = "G"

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
        """Drop DOFs whose rows of K and M are both zero: they are decoupled from everything.

        G-set SPOINTs defined only by an MPC, grids without elements (e.g. an SPC'd dummy grid), drilling
        rotations of flat shells without K6ROT or rotary inertia; MYSTRAN's AUTOSPC removes the same DOFs.
        """
        k_abs = abs(self.stiffness).sum(axis=1).A1
        m_abs = abs(self.mass).sum(axis=1).A1
        keep = ~((k_abs == 0.0) & (m_abs == 0.0))
        if keep.all():
            return self
        logger.info("dropping %d DOFs without stiffness or mass (%d of them SPOINTs)", int((~keep).sum()),
                    int(((~keep) & (self.dofs[:, 1] == 0)).sum()))
        idx = np.flatnonzero(keep)
        return self.with_(stiffness=self.stiffness[idx][:, idx].tocsr(), mass=self.mass[idx][:, idx].tocsr(),
                          dofs=self.dofs[idx])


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


def rigid_body_modes(dofs: np.ndarray, grid_ids: np.ndarray, grid_xyz: np.ndarray, about=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The six rigid-body fields on a DOF set: translations along and rotations about basic x, y, z.

    Column k < 3 is a unit translation along axis k; column 3 + k a unit rotation [rad] about the axis k
    through ``about``: u = θ × (x − about), rotation components = θ. SPOINT rows are zero (relative
    displacements do not see rigid motion).

    Parameters
    ----------
    dofs : (n, 2) int64
    grid_ids : (n_g,) int64, ascending
    grid_xyz : (n_g, 3) float64 [m]
    about : (3,) [m]

    Returns
    -------
    (n, 6) ndarray
    """
    out = np.zeros((dofs.shape[0], 6))
    is_grid = dofs[:, 1] > 0
    rows = np.flatnonzero(is_grid)
    gi = np.searchsorted(grid_ids, dofs[rows, 0])
    if np.any(gi >= grid_ids.size) or np.any(grid_ids[np.minimum(gi, grid_ids.size - 1)] != dofs[rows, 0]):
        raise NastranImportError("the matrix DOF labels name grids that are not in the model geometry")
    r = grid_xyz[gi] - np.asarray(about, dtype=float)
    comp = dofs[rows, 1] - 1
    fields = np.zeros((rows.size, 6, 6))  # per DOF: the 6x6 G = [[I, -S(r)], [0, I]]
    fields[:, :3, :3] = np.eye(3)
    fields[:, :3, 3:] = -skew(r)
    fields[:, 3:, 3:] = np.eye(3)
    out[rows] = fields[np.arange(rows.size), comp]
    return out


def actuator_output_map(dofs: np.ndarray, actuators) -> sp.csr_matrix:
    """The extraction matrix U (study eq. (34)–(39)): actuator displacements ``S = U u`` [m].

    Parameters
    ----------
    dofs : (n, 2) int64
    actuators : activemirror.fem_import.model.ActuatorMap

    Returns
    -------
    (n_a, n) scipy.sparse.csr_matrix
        The SPOINT row where the SPOINT is a DOF of the set, else ``nᵀ(u_mirror − u_body)``.
    """
    n_a = actuators.count
    rows, cols, vals = [], [], []
    spoint_rows = {int(i): r for r, i in enumerate(dofs[:, 0]) if dofs[r, 1] == 0}
    for a in range(n_a):
        sid = int(actuators.spoint_ids[a])
        if sid in spoint_rows:
            rows.append(a)
            cols.append(spoint_rows[sid])
            vals.append(1.0)
            continue
        axis = np.asarray(actuators.axes[a], dtype=float)
        for grid, sign in ((actuators.mirror_grid_ids[a], 1.0), (actuators.body_grid_ids[a], -1.0)):
            for k in np.flatnonzero(axis != 0.0):
                rows.append(a)
                cols.append(int(dof_index(dofs, grid, k + 1)[0]))
                vals.append(sign * axis[k])
    return sp.csr_matrix((vals, (rows, cols)), shape=(n_a, dofs.shape[0]))


def save_matrices(matrices: FEMatrices, path: str | os.PathLike) -> Path:
    """Write ``matrices`` to a ``.npz`` file (sparse CSR arrays); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"format": np.array(_FORMAT), "set_name": np.array(matrices.set_name), "dofs": matrices.dofs}
    for name in ("stiffness", "mass"):
        mat = getattr(matrices, name).tocsr()
        data |= {f"{name}_data": mat.data, f"{name}_indices": mat.indices, f"{name}_indptr": mat.indptr}
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **data)
    return path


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
        return FEMatrices(dofs=data["dofs"].astype(np.int64), set_name=str(data["set_name"]), **mats)
