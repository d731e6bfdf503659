"""Natural frequencies [Hz] of a model folder, an FE model file, or a Nastran/MYSTRAN OP2 or F06 file, with the
mode normalization when it can be told.

A model folder (any folder with ``femodel.h5`` or ``model.h5``) and an ``.h5`` FE model give their modes.

An OP2 with eigenvectors gives its modes (:func:`~activemirror.fem_import.op2.read_op2_modes`); one with a LAMA
table only (e.g. a SOL 111 run) and an F06 give their REAL EIGENVALUES table, read as mass-normalized only
when every generalized mass is 1.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from activemirror.errors import NastranImportError
from activemirror.fem_import.f06 import EigenvalueTable, read_f06_eigenvalues
from activemirror.fem_import.model import load_femodel, model_file
from activemirror.fem_import.op2 import read_op2_eigenvalues, read_op2_modes

__all__ = ["frequencies_of"]

logger = logging.getLogger(__name__)


def frequencies_of(path: Path) -> dict:
    """Frequencies [Hz], source and normalization of a model folder, an FE model ``.h5``, an OP2 or an F06 file.

    Returns
    -------
    dict
        ``{"frequencies_hz": [...], "source": str, "normalization": "mass" | "max" | "unknown"}``.

    Raises
    ------
    NastranImportError
        If the file is none of these, or holds no eigenvalues (a model folder without an FE model raises
        :class:`~activemirror.errors.ModelFileError`).
    """
    path = Path(path)
    if path.is_dir() or path.suffix.lower() == ".h5":
        fe = load_femodel(model_file(path) if path.is_dir() else path)
        if fe.modes is None:
            raise NastranImportError(f"{path}: the FE model has no modes (import it with `activemirror import`)")
        return {"frequencies_hz": fe.modes.frequencies_hz.tolist(), "source": str(path),
                "normalization": fe.modes.normalization}
    suffix = path.suffix.lower()
    if suffix == ".op2":
        try:
            modes = read_op2_modes(path)
        except NastranImportError as err:  # LAMA without eigenvectors (e.g. SOL 111 runs): eigenvalues only
            try:
                table = read_op2_eigenvalues(path)
            except NastranImportError:
                raise err from None
            return _table_info(table, path)
        return {"frequencies_hz": modes.frequencies_hz.tolist(), "source": str(path),
                "normalization": modes.normalization}
    if suffix == ".f06":
        return _table_info(read_f06_eigenvalues(path), path)
    raise NastranImportError(f"{path}: expected a model folder, an FE model .h5, an .op2 or an .f06 file (got "
                             f"'{path.suffix or 'no suffix'}')")


def _table_info(table: EigenvalueTable, path: Path) -> dict:
    """Frequencies of an eigenvalue table; "mass" normalization only when every generalized mass is 1."""
    genmass = table.generalized_mass
    mass = bool(np.all(np.isfinite(genmass)) and np.allclose(genmass, 1.0, atol=1e-3))
    return {"frequencies_hz": table.frequencies_hz.tolist(), "source": str(path),
            "normalization": "mass" if mass else "unknown"}
