"""Reduced matrices the Nastran way, with MYSTRAN: the G-set K, M via OUTPUT4 and the Guyan matrices via SOL 31.

* :func:`g_set_matrices` runs the deck with ``OUTPUT4 KGG,MGG`` and ``PARAM,GRIDSEQ,GRID`` (rows in ascending
  grid/SPOINT id, six per grid, one per SPOINT; shared/notes/mystran.md §2). OUTPUT4 writes every column
  densely (N²·8 bytes), so this route is for small models (≲ 10 000 DOFs) and for checking the others.
* :func:`sol31_guyan` puts the master DOFs in the SOL 31 boundary set (``SUPORT``, which is the R-set in
  SOL 31 and an SPC in SOL 101/103) and reads MYSTRAN's Craig–Bampton boundary matrices ``KRRcb``/``MRRcb``
  (requested as ``KBB``/``MR``: mystran.md §2), which are the Guyan K̃ and M̃ of eq. (44)–(45): a
  Craig–Bampton model without its fixed-interface modes is the static condensation. Only MYSTRAN's sparse
  factorization touches the full model; the files hold R-set-sized matrices.

Both were checked on a free-floating CBAR/CBUSH model against the dense route (tests/reduction/test_mystran.py).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from activemirror.errors import ConfigError, NastranImportError
from activemirror.fem_import.deck import deck_text
from activemirror.fem_import.mystran import run_mystran
from activemirror.fem_import.op4 import read_op4
from activemirror.fem_import.reduction.matrices import FEMatrices

__all__ = ["g_set_dofs", "g_set_matrices", "Sol31Result", "sol31_guyan"]

logger = logging.getLogger(__name__)


def g_set_dofs(grid_ids: Sequence[int], spoint_ids: Sequence[int]) -> np.ndarray:
    """(id, component) of MYSTRAN's G-set rows under ``PARAM,GRIDSEQ,GRID``: ascending id, 6 per grid, 1 per SPOINT."""
    spoints = {int(s) for s in spoint_ids}
    rows: list[tuple[int, int]] = []
    for i in sorted({int(g) for g in grid_ids} | spoints):
        rows += [(i, 0)] if i in spoints else [(i, c) for c in range(1, 7)]
    return np.array(rows, dtype=np.int64)


def _dense(matrix) -> np.ndarray:
    return np.asarray(matrix.toarray() if hasattr(matrix, "toarray") else matrix, dtype=float)


def _with_gridseq(bulk):
    if "GRIDSEQ" not in bulk.params:
        bulk.add_param("GRIDSEQ", ["GRID"])
    elif str(bulk.params["GRIDSEQ"].values[0]).upper() != "GRID":
        raise ConfigError("PARAM,GRIDSEQ must be GRID for matrix export (rows in ascending grid id)")
    return bulk


def g_set_matrices(bulk, *, case_control: Sequence[str] = (), name: str = "kgg", timeout_s: float = 600.0) -> FEMatrices:
    """KGG and MGG of ``bulk`` from MYSTRAN (SOL 101 run with OUTPUT4), labelled with :func:`g_set_dofs`.

    Parameters
    ----------
    bulk : pyNastran BDF (``PARAM,GRIDSEQ,GRID`` is added when missing; the object is modified)
    case_control : sequence of str
        ``SPC = …`` / ``MPC = …`` requests of the model.
    """
    bulk = _with_gridseq(bulk)
    text = deck_text(bulk, sol=101, case_control=list(case_control), executive=["OUTPUT4 KGG,MGG,,,//-1/21 $"],
                     title="G-set stiffness and mass")
    run = run_mystran(text, name=name, timeout_s=timeout_s)
    mats = read_op4(run.output4[21])
    dofs = g_set_dofs(bulk.nodes, bulk.spoints)
    k, m = _dense(mats["KGG"].matrix), _dense(mats["MGG"].matrix)
    if k.shape != (dofs.shape[0],) * 2:
        raise NastranImportError(f"{run.folder}: KGG is {k.shape}, the model has {dofs.shape[0]} G-set DOFs")
    return FEMatrices(stiffness=sp.csr_matrix(k), mass=sp.csr_matrix(m), dofs=dofs, set_name="G")


@dataclass(frozen=True)
class Sol31Result:
    """MYSTRAN SOL 31 matrices.

    Attributes
    ----------
    master_dofs : (n_r, 2) int64
        R-set (boundary) labels, ascending (id, component).
    stiffness, mass : (n_r, n_r) float64
        KRRcb, MRRcb = Guyan K̃, M̃ (eq. (44)–(45)).
    fixed_interface_eigenvalues : (n_q,) float64
        ω² of the fixed-interface modes [rad²/s²] (EIGEN_VAL).
    kxx, mxx : (n_r + n_q, n_r + n_q) float64
        The Craig–Bampton matrices.
    """

    master_dofs: np.ndarray
    stiffness: np.ndarray
    mass: np.ndarray
    fixed_interface_eigenvalues: np.ndarray
    kxx: np.ndarray
    mxx: np.ndarray


def sol31_guyan(bulk, master_dofs: np.ndarray, *, case_control: Sequence[str] = (), n_modes: int = 1,
                name: str = "sol31", timeout_s: float = 600.0) -> Sol31Result:
    """Guyan (and Craig–Bampton) matrices on ``master_dofs`` from MYSTRAN SOL 31.

    Parameters
    ----------
    bulk : pyNastran BDF (SUPORT cards and ``PARAM,GRIDSEQ,GRID`` are added; the object is modified)
    master_dofs : (n, 2) int
        ``(grid id, component 1…6)`` in basic (grids with CD = 0).
    n_modes : int
        Fixed-interface modes SOL 31 computes besides the boundary matrices (at least 1).
    """
    master_dofs = np.unique(np.asarray(master_dofs, dtype=np.int64), axis=0)
    if np.any((master_dofs[:, 1] < 1) | (master_dofs[:, 1] > 6)):
        raise ConfigError("sol31_guyan: master components must be 1…6 (SUPORT on grids; SPOINT or inclined-axis "
                          "masters need the dense route, guyan_model)")
    if bulk.suport:
        raise ConfigError("sol31_guyan: the model already has SUPORT cards; remove them (they define the boundary)")
    bulk = _with_gridseq(bulk)
    for grid in np.unique(master_dofs[:, 0]):
        bulk.add_suport([int(grid)], ["".join(str(c) for c in master_dofs[master_dofs[:, 0] == grid, 1])])
    sid = max(bulk.methods, default=0) + 1
    text = deck_text(bulk, sol=31, case_control=[*case_control, f"METHOD = {sid}"],
                     executive=["OUTPUT4 KBB,MR,KXX,MXX,EIGEN_VAL // -1/21 $"],
                     extra_bulk=[f"EIGRL,{sid},,,{max(int(n_modes), 1)}"], title="Guyan boundary matrices (SOL 31)")
    run = run_mystran(text, name=name, timeout_s=timeout_s)
    mats = {key: _dense(value.matrix) for key, value in read_op4(run.output4[21]).items()}
    k, m = mats["KRRcb"], mats["MRRcb"]
    if k.shape != (master_dofs.shape[0],) * 2:
        raise NastranImportError(f"{run.folder}: KRRcb is {k.shape} for {master_dofs.shape[0]} boundary DOFs")
    logger.info("SOL 31: %d boundary DOFs, %d fixed-interface modes (%s)", k.shape[0], mats["EIGEN_VA"].size,
                run.folder)
    return Sol31Result(master_dofs=master_dofs, stiffness=0.5 * (k + k.T), mass=0.5 * (m + m.T),
                       fixed_interface_eigenvalues=mats["EIGEN_VA"].ravel(), kxx=mats["KXX"], mxx=mats["MXX"])
