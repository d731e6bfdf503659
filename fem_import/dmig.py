"""DMIG matrices from Nastran punch (``.pch``) or bulk-data files, via pyNastran.

Symmetric DMIGs (IFO 6) store one triangle; they are mirrored. Rows and columns are put in Nastran G/A-set
order, ascending (point id, component), component 0 for SPOINTs (nastran-io.md §5).
"""

from __future__ import annotations

import contextlib
import io
import logging
from pathlib import Path

import numpy as np

from activemirror.errors import NastranImportError
from activemirror.fem_import._pynastran import pynastran_log, read_bdf
from activemirror.fem_import.results import LabeledMatrix

logger = logging.getLogger(__name__)

__all__ = ["read_dmig"]


def read_dmig(path: str | Path) -> dict[str, LabeledMatrix]:
    """Read every DMIG matrix of a punch or bulk-data file.

    Parameters
    ----------
    path : str or Path
        Punch file of bulk data (a ``.pch`` from ``PARAM,EXTOUT,DMIGPCH`` or similar), or a complete deck
        with ``BEGIN BULK``; only its DMIG cards are returned.

    Returns
    -------
    dict of str to LabeledMatrix
        By matrix name: dense float64 (complex for complex DMIGs) ``matrix``, ``row_labels`` and
        ``col_labels`` (n, 2) int64 (id, component) in ascending order, ``form`` = IFO.

    Raises
    ------
    NastranImportError
        Missing or unreadable file, or one without DMIG cards.
    """
    path = Path(path)
    if not path.is_file():
        raise NastranImportError(f"DMIG file not found: {path}; check the path.")
    model = _read_punch(path)
    if not model.dmig:
        raise NastranImportError(
            f"{path} holds no DMIG cards; DMIG matrices come from PARAM,EXTOUT,DMIGPCH or EXTSEOUT(DMIGPCH) runs."
        )
    return {name: _labeled(name, dmig, path) for name, dmig in model.dmig.items()}


def _read_punch(path: Path):
    punch = not _has_bulk_section(path)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            return read_bdf(str(path), punch=punch, xref=False, log=pynastran_log())
    except Exception as err:  # pyNastran raises SyntaxError, RuntimeError, ValueError, ...
        raise NastranImportError(
            f"cannot read DMIG file {path}: {type(err).__name__}: {err}. Check that it is a punch file of bulk "
            "data or a complete deck with BEGIN BULK, and that every DMIG card is complete."
        ) from err


def _has_bulk_section(path: Path) -> bool:
    """True for a complete deck (with BEGIN BULK), False for a bulk-only punch file."""
    with open(path, encoding="latin-1") as fh:
        return any(line.lstrip().upper().startswith("BEGIN BULK") for line in fh)


def _labeled(name: str, dmig, path: Path) -> LabeledMatrix:
    try:
        matrix, rows, cols = dmig.get_matrix(is_sparse=False, apply_symmetry=True)
    except Exception as err:
        raise NastranImportError(
            f"{path}, DMIG {name}: cannot assemble the matrix ({type(err).__name__}: {err})."
        ) from err
    row_labels, row_order = _sorted_labels(rows)
    col_labels, col_order = _sorted_labels(cols)
    matrix = np.asarray(matrix)[np.ix_(row_order, col_order)]
    matrix = matrix.astype(np.complex128 if np.iscomplexobj(matrix) else np.float64)
    logger.debug("%s: DMIG %s %s, form %s", path, name, matrix.shape, dmig.matrix_form)
    return LabeledMatrix(matrix, row_labels, col_labels, int(dmig.matrix_form), name)


def _sorted_labels(index_to_label: dict) -> tuple[np.ndarray, np.ndarray]:
    """(labels sorted by (id, component), matrix indices in that order) from pyNastran's {index: (id, comp)}."""
    indices = np.array(sorted(index_to_label), dtype=np.int64)
    labels = np.array([index_to_label[i] for i in indices], dtype=np.int64).reshape(-1, 2)
    order = np.lexsort((labels[:, 1], labels[:, 0]))
    return labels[order], indices[order]
