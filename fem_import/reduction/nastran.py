"""Reduced matrices the Nastran way, with MYSTRAN: the G-set K, M via OUTPUT4 and the Guyan matrices via SOL 31.

* :func:`g_set_matrices` runs the deck with ``OUTPUT4 KGG,MGG`` and ``PARAM,GRIDSEQ,GRID`` (rows in ascending
  grid/SPOINT id, six per grid, one per SPOINT; docs/design/mystran.md §2). OUTPUT4 writes every column
  densely (N²·8 bytes), so this route is for small models (≲ 10 000 DOFs) and for checking the others.
* :func:`a_set_matrices` asks MYSTRAN to print KAA and MAA as sparse text (``PARAM,PRTSTIFF`` /
  ``PARAM,PRTMASS``, A-set field; mystran.md §2) and reads them back (:func:`read_f06_sparse`): every
  nonzero with its ``grid-component`` row and column labels, in full double precision. This scales to the
  reference model: the A-set is the set after MPC, rigid-element, SPC and AUTOSPC elimination, i.e. the
  independent DOFs the reductions need (actuator SPOINTs that are MPC-dependent are not in it; the actuator
  output is then formed from the grids).
* :func:`sol31_guyan` puts the master DOFs in the SOL 31 boundary set (``SUPORT``, which is the R-set in
  SOL 31 and an SPC in SOL 101/103) and reads MYSTRAN's Craig–Bampton boundary matrices ``KRRcb``/``MRRcb``
  (requested as ``KBB``/``MR``: mystran.md §2), which are the Guyan K̃ and M̃ of eq. (44)–(45): a
  Craig–Bampton model without its fixed-interface modes is the static condensation. Only MYSTRAN's sparse
  factorization touches the full model; the files hold R-set-sized matrices.

Both were checked on a free-floating CBAR/CBUSH model against the dense route (tests/reduction/test_mystran.py).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from activemirror.errors import ConfigError, ModelFileError, NastranImportError
from activemirror.fem_import._pynastran import pynastran_log, read_bdf
from activemirror.fem_import.deck import deck_text
from activemirror.fem_import.mystran import run_mystran
from activemirror.fem_import.op4 import read_op4
from activemirror.fem_import.reduction.matrices import MATRICES_FILE, FEMatrices, save_matrices

__all__ = ["g_set_dofs", "g_set_matrices", "read_f06_sparse", "a_set_matrices", "Sol31Result", "sol31_guyan",
           "case_requests", "rbe2_links", "rbe2_elements", "read_deck", "find_deck", "deck_matrices"]

logger = logging.getLogger(__name__)

_DECK_SUFFIXES = (".bdf", ".dat", ".nas", ".blk")


def g_set_dofs(grid_ids: Sequence[int], spoint_ids: Sequence[int]) -> np.ndarray:
    """(id, component) of MYSTRAN's G-set rows under ``PARAM,GRIDSEQ,GRID``: ascending id, 6 per grid, 1 per SPOINT."""
    spoints = {int(s) for s in spoint_ids}
    rows: list[tuple[int, int]] = []
    for i in sorted({int(g) for g in grid_ids} | spoints):
        rows += [(i, 0)] if i in spoints else [(i, c) for c in range(1, 7)]
    return np.array(rows, dtype=np.int64)


def read_deck(path: str | Path):
    """Read a deck with pyNastran; return the BDF and the card lines pyNastran does not know (e.g. MYSTRAN's
    ``DEBUG``), to be passed on unchanged as extra bulk data (they are taken out of the BDF's reject list).

    Raises
    ------
    NastranImportError
        If pyNastran cannot read the deck.
    """
    path = Path(path)
    if not path.is_file():
        raise NastranImportError(f"{path}: deck not found")
    try:
        bulk = read_bdf(str(path), xref=True, log=pynastran_log())
    except Exception as err:  # pyNastran raises many types for malformed decks
        raise NastranImportError(f"{path}: pyNastran could not read the deck: {err}") from err
    extra = ["".join(part for part in card if part).strip() for card in getattr(bulk, "reject_lines", [])]
    extra = [line for line in extra if line]
    bulk.reject_lines = []  # they travel as extra bulk lines instead
    if extra:
        logger.info("%s: passing %d card(s) unknown to pyNastran through unchanged: %s", path, len(extra),
                    [line.split()[0] for line in extra][:5])
    return bulk, extra


def case_requests(bulk) -> list[str]:
    """``SPC = n`` / ``MPC = n`` of the deck's Case Control (global or first subcase)."""
    ccd = getattr(bulk, "case_control_deck", None)
    lines = []
    if ccd is None:
        return lines
    for key in ("SPC", "MPC"):
        for sub_id in (0, 1):
            sub = ccd.subcases.get(sub_id)
            if sub is not None and key in sub.params:
                lines.append(f"{key} = {sub.get_parameter(key)[0]}")
                break
    return lines


def rbe2_links(bulk) -> np.ndarray:
    """``(dependent grid, independent grid)`` of every RBE2 with components 123456, chains followed to the root.

    Returns
    -------
    (k, 2) int64
    """
    links: dict[int, int] = {}
    for elem in bulk.rigid_elements.values():
        if elem.type == "RBE2" and "".join(sorted(str(elem.cm))) == "123456":
            for dep in elem.Gmi_node_ids:
                links[int(dep)] = int(elem.Gn())
    for dep in list(links):
        root, seen = links[dep], {dep}
        while root in links and root not in seen:
            seen.add(root)
            root = links[root]
        links[dep] = root
    return np.array(sorted(links.items()), dtype=np.int64).reshape(-1, 2)


def rbe2_elements(bulk) -> np.ndarray:
    """``(element id, independent grid, components, dependent grid)`` per dependent grid of every RBE2
    (components as the card writes them, e.g. 12345), sorted by element id.

    Returns
    -------
    (r, 4) int64
    """
    rows = [(int(eid), int(elem.Gn()), int(str(elem.cm)), int(dep))
            for eid, elem in sorted(bulk.rigid_elements.items()) if elem.type == "RBE2" for dep in elem.Gmi_node_ids]
    return np.array(rows, dtype=np.int64).reshape(-1, 4)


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


_HEADER = re.compile(r"MATRIX\s+(\w+)\s+\(with PARAM SPARSTOR")
_COUNT = re.compile(r"Matrix has\s+(\d+)\s+rows and\s+(\d+)\s+nonzeros")
_TERM = re.compile(r"^\s*\d+\s+(\d+)(?:-(\d))?\s+(\d+)(?:-(\d))?\s+([-+]?\d\.\d+E[-+]\d+)(?:\s+\d+)?\s*$")


def read_f06_sparse(path: str | Path, names: Sequence[str] = ("KAA", "MAA")) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Sparse matrices MYSTRAN printed to an F06 (``NONZERO TERMS OF SPARSE CRS ... MATRIX <name>``).

    Returns
    -------
    dict of name to (row_labels (nnz, 2), col_labels (nnz, 2), values (nnz,))
        Labels ``(id, component)``, component 0 for a label without ``-c`` (SPOINT).

    Raises
    ------
    NastranImportError
        If a requested matrix is missing or has more terms than its header says (MYSTRAN counts stored exact
        zeros in the header but does not print them, so fewer terms are accepted).
    """
    wanted = {n.upper() for n in names}
    terms: dict[str, list] = {}
    expected: dict[str, int] = {}
    current = None
    with open(path, errors="replace") as fh:
        for line in fh:
            head = _HEADER.search(line)
            if head:
                current = head.group(1).upper() if head.group(1).upper() in wanted else None
                if current is not None:
                    terms[current] = []
                continue
            if current is None:
                continue
            count = _COUNT.search(line)
            if count:
                expected[current] = int(count.group(2))
                continue
            term = _TERM.match(line)
            if term:
                terms[current].append(term.groups())
    out = {}
    for name in names:
        rows = terms.get(name.upper())
        if rows is None:
            raise NastranImportError(f"{path}: no printed matrix {name} (PARAM,PRTSTIFF/PRTMASS with the A-set field)")
        if len(rows) > expected.get(name.upper(), -1):
            raise NastranImportError(f"{path}: matrix {name} has {len(rows)} printed terms, the header says "
                                     f"{expected.get(name.upper())}")
        if len(rows) < expected[name.upper()]:
            # MYSTRAN counts stored exact zeros (e.g. cancellations after RBE2 elimination) but does not print
            # them; a_set_matrices checks that the printed pattern is symmetric
            logger.info("%s: %s has %d printed terms of %d stored (the rest are exact zeros, not printed)", path,
                        name, len(rows), expected[name.upper()])
        arr = np.array([(int(a), int(b or 0), int(c), int(d or 0)) for a, b, c, d, _ in rows], dtype=np.int64)
        out[name] = (arr[:, :2].reshape(-1, 2), arr[:, 2:].reshape(-1, 2),
                     np.array([float(r[4]) for r in rows]))
    return out


#: Terms printed on one side only that are accepted as round-off, relative to the largest term: MYSTRAN leaves
#: out exact zeros, and a cancellation can leave a tiny term on one side and 0 on the other (a few such terms,
#: twenty orders below the largest, in the standard reference model).
ROUND_OFF = 1e-14


def _structurally_symmetric(mat: sp.csr_matrix, key: str, f06) -> sp.csr_matrix:
    """``mat`` with the terms printed on one side only dropped when they are round-off (:data:`ROUND_OFF`).

    Raises
    ------
    NastranImportError
        If a one-sided term is larger: terms are missing from the printout.
    """
    pattern = (mat != 0).astype(np.int8)
    odd = (pattern - pattern.T).tocoo()
    odd = odd.row[odd.data > 0], odd.col[odd.data > 0]
    if not odd[0].size:
        return mat
    worst = float(np.abs(mat[odd[0], odd[1]]).max())
    scale = float(abs(mat).max())
    if worst > ROUND_OFF * scale:
        raise NastranImportError(f"{f06}: printed {key} is not structurally symmetric (a one-sided term of "
                                 f"{worst:.3g} against {scale:.3g}); terms are missing")
    logger.info("%s: %d one-sided round-off terms of %s (at most %.2g of %.3g) dropped", f06, odd[0].size, key,
                worst, scale)
    mat = mat.tolil()
    mat[odd[0], odd[1]] = 0.0
    mat = mat.tocsr()
    mat.eliminate_zeros()
    return mat


def a_set_matrices(bulk, *, case_control: Sequence[str] = (), extra_bulk: Sequence[str] = (), name: str = "kaa",
                   timeout_s: float = 1800.0) -> FEMatrices:
    """KAA and MAA of ``bulk`` from MYSTRAN's sparse F06 printout, labelled from the printout, rows sorted by
    (id, component). A DOF that appears in neither matrix (a null row of both) is not in the result. A SPOINT
    in the A-set (e.g. the independent DOF of its actuator MPC) is printed ``id-1`` and labelled ``(id, 0)``.

    Parameters
    ----------
    bulk : pyNastran BDF (``PARAM,PRTSTIFF``/``PRTMASS`` are set; the object is modified)
    case_control : ``SPC = …`` / ``MPC = …`` requests of the model
    extra_bulk : bulk-data lines passed through (see :func:`read_deck`)
    """
    bulk.add_param("PRTSTIFF", [0, 0, 0, 1, 0])
    bulk.add_param("PRTMASS", [0, 0, 0, 1, 0])
    text = deck_text(bulk, sol=101, case_control=list(case_control), extra_bulk=list(extra_bulk),
                     title="A-set stiffness and mass (printed)")
    run = run_mystran(text, name=name, timeout_s=timeout_s)
    printed = read_f06_sparse(run.f06, ("KAA", "MAA"))
    spoints = np.array(sorted(int(i) for i in bulk.spoints), dtype=np.int64)
    for r, c, _ in printed.values():
        for lab in (r, c):  # MYSTRAN prints an A-set SPOINT as "id-1"; it is the scalar point, component 0
            lab[np.isin(lab[:, 0], spoints), 1] = 0
    # (id, component) as one sortable key (component < 8): a 1-D unique, much faster than unique(axis=0)
    keys = np.unique(np.concatenate([lab[:, 0] * 8 + lab[:, 1] for r, c, _ in printed.values() for lab in (r, c)]))
    labels = np.column_stack([keys // 8, keys % 8])
    mats = {}
    for key, (r, c, v) in printed.items():
        ri, ci = np.searchsorted(keys, r[:, 0] * 8 + r[:, 1]), np.searchsorted(keys, c[:, 0] * 8 + c[:, 1])
        mats[key] = _structurally_symmetric(sp.csr_matrix((v, (ri, ci)), shape=(labels.shape[0],) * 2), key, run.f06)
    logger.info("A-set matrices of %d DOFs (%d + %d nonzeros) from %s", labels.shape[0], mats["KAA"].nnz,
                mats["MAA"].nnz, run.f06)
    return FEMatrices(stiffness=mats["KAA"], mass=mats["MAA"], dofs=labels, set_name="A")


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


def find_deck(model_dir: Path, fe, deck: Path | None) -> Path | None:
    """The deck to take K and M from: ``deck``, the reference modal deck, or the FE model's source deck."""
    if deck is not None:
        if not deck.is_file():
            raise ModelFileError(f"--deck {deck}: no such file")
        return deck
    candidates = [model_dir / "deck" / "reference_modes.bdf", Path(fe.source)]
    return next((c for c in candidates if c.suffix.lower() in _DECK_SUFFIXES and c.is_file()), None)


def deck_matrices(deck: Path, out_dir: Path) -> FEMatrices:
    """A-set K, M of ``deck`` from MYSTRAN, with the RBE2 links of the deck; saved as ``out_dir/matrices.npz``."""
    bulk, extra = read_deck(deck)
    links = rbe2_links(bulk)
    mats = a_set_matrices(bulk, case_control=case_requests(bulk), extra_bulk=extra, name=deck.stem + "_kaa")
    mats = mats.with_(rigid_links=links if links.size else None)
    save_matrices(mats, out_dir / MATRICES_FILE)
    return mats
