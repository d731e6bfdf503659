"""The REAL EIGENVALUES table of a Nastran or MYSTRAN F06 file, as a fallback to the OP2.

pyNastran 1.4.1 has no general F06 reader (its matrix parser asserts on MSC 2005 page headers, nastran-io.md §6),
so this is a line parser: after a line containing ``R E A L   E I G E N V A L U E S`` it takes the lines that
split into 7 fields (5 when the generalized mass and stiffness are blank) whose first two are integers (mode
number, extraction order). MYSTRAN marks negative eigenvalues with a trailing ``*``, which is dropped. A table
that runs over a page break repeats its heading; blocks whose first mode number follows the last one of the
previous block are joined, a block that starts again at a lower mode number begins a new table (a new
subcase).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from activemirror.errors import NastranImportError

logger = logging.getLogger(__name__)

__all__ = ["EigenvalueTable", "read_f06_eigenvalues", "read_f06_eigenvalue_tables", "TABLE_HEADING"]

TABLE_HEADING = "R E A L   E I G E N V A L U E S"
_ARRAY_FIELDS = ("modes", "eigenvalues", "radians", "cycles", "generalized_mass", "generalized_stiffness")


@dataclass(frozen=True)
class EigenvalueTable:
    """One REAL EIGENVALUES table (LAMA), all arrays of shape (n_modes,).

    Attributes
    ----------
    modes : int64
        Mode numbers (1-based).
    eigenvalues : float64
        ω² [rad²/s²].
    radians : float64
        ω = √|ω²| [rad/s].
    cycles : float64
        f = ω / 2π [Hz].
    generalized_mass : float64
        φᵀ M φ (1 for mass-normalised modes); NaN where the file does not give it.
    generalized_stiffness : float64
        φᵀ K φ; NaN where the file does not give it.
    source : str
        File (and table) the values came from.
    """

    modes: np.ndarray
    eigenvalues: np.ndarray
    radians: np.ndarray
    cycles: np.ndarray
    generalized_mass: np.ndarray
    generalized_stiffness: np.ndarray
    source: str

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Natural frequencies √|ω²| / 2π [Hz], computed from the eigenvalue column."""
        return np.sqrt(np.abs(self.eigenvalues)) / (2.0 * math.pi)

    def take(self, rows) -> EigenvalueTable:
        """A copy holding only the given row indices, in that order."""
        rows = np.asarray(rows, dtype=np.int64)
        return replace(
            self,
            **{name: getattr(self, name)[rows] for name in _ARRAY_FIELDS},
        )


def read_f06_eigenvalues(path: str | Path) -> EigenvalueTable:
    """Read the first REAL EIGENVALUES table of an F06 file.

    Parameters
    ----------
    path : str or Path
        Nastran or MYSTRAN ``.f06`` / ``.F06`` file.

    Returns
    -------
    EigenvalueTable

    Raises
    ------
    NastranImportError
        The file is missing or holds no eigenvalue table.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> text = (TABLE_HEADING + "\\n MODE EXTRACTION\\n"
    ...         "  1  1  3.947842E+01  6.283185E+00  1.000000E+00  1.000000E+00  3.947842E+01\\n\\n")
    >>> f06 = pathlib.Path(tempfile.mkdtemp()) / "one.f06"
    >>> _ = f06.write_text(text)
    >>> read_f06_eigenvalues(f06).cycles
    array([1.])
    """
    tables = read_f06_eigenvalue_tables(path)
    if len(tables) > 1:
        logger.info("%s holds %d eigenvalue tables; using the first", path, len(tables))
    return tables[0]


def read_f06_eigenvalue_tables(path: str | Path) -> list[EigenvalueTable]:
    """Read every REAL EIGENVALUES table of an F06 file (one per subcase), in file order.

    Raises
    ------
    NastranImportError
        The file is missing or holds no eigenvalue table.
    """
    path = Path(path)
    lines = _read_lines(path)
    blocks = [_rows_after(lines, i) for i, line in enumerate(lines) if TABLE_HEADING in line]
    blocks = [b for b in blocks if b]
    if not blocks:
        raise NastranImportError(_no_table_message(path, lines))
    tables = []
    for block in blocks:
        if tables and block[0][0] == tables[-1][-1][0] + 1:
            tables[-1].extend(block)
        else:
            tables.append(list(block))
    return [
        _to_table(rows, f"{path} (table {k + 1})" if len(tables) > 1 else str(path))
        for k, rows in enumerate(tables)
    ]


def _read_lines(path: Path) -> list[str]:
    if not path.is_file():
        raise NastranImportError(
            f"F06 file not found: {path}; check the path (Nastran writes <jobname>.f06)."
        )
    try:
        return path.read_text(encoding="latin-1").splitlines()
    except OSError as err:
        raise NastranImportError(f"cannot read F06 file {path}: {err}") from err


def _rows_after(lines: list[str], start: int) -> list[tuple]:
    """Rows (mode, order, λ, ω, f, m, k) following the heading at ``lines[start]``, up to the table's end."""
    rows = []
    for line in lines[start + 1 :]:
        if rows and (not line.strip() or line.startswith("1")):
            break
        row = _parse_row(line)
        if row is not None:
            rows.append(row)
        elif rows:
            break
    return rows


def _parse_row(line: str) -> tuple | None:
    fields = [f.rstrip("*") for f in line.split()]
    if len(fields) not in (5, 7) or not (fields[0].isdigit() and fields[1].isdigit()):
        return None
    try:
        values = [float(f) for f in fields[2:]]
    except ValueError:
        return None
    values += [math.nan] * (5 - len(values))
    return (int(fields[0]), int(fields[1]), *values)


def _to_table(rows: list[tuple], source: str) -> EigenvalueTable:
    data = np.array([r[2:] for r in rows], dtype=np.float64)
    return EigenvalueTable(
        modes=np.array([r[0] for r in rows], dtype=np.int64),
        eigenvalues=data[:, 0],
        radians=data[:, 1],
        cycles=data[:, 2],
        generalized_mass=data[:, 3],
        generalized_stiffness=data[:, 4],
        source=source,
    )


def _no_table_message(path: Path, lines: list[str]) -> str:
    fatal = next((line.strip() for line in lines if "FATAL" in line.upper()), None)
    hint = (
        f" The run reported a fatal error ({fatal!r}): fix the deck and rerun."
        if fatal
        else " Eigenvalues are printed by a normal-modes run (SOL 103 with METHOD and an EIGRL card)."
    )
    return f"no REAL EIGENVALUES table in F06 file {path}.{hint}"
