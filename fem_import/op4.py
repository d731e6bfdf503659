"""OP4 matrix files: Nastran ASCII/binary via pyNastran, and MYSTRAN's binary OUTPUT4 by an own reader.

MYSTRAN's ``OUTPUT4`` files (``<deck>.OU1`` … ``.OU9``) cannot be read by pyNastran's ``read_op4`` (1.4.1 and
main fail on the trailer record, nastran-io.md §4). Their layout (mystran.md §2, checked on a hand-written
spring deck) is Fortran sequential unformatted, little-endian, each record framed by an int32 byte count
before and after. Per matrix:

1. header record (24 bytes): int32 NCOL, NROW, FORM, TYPE, then the 8-character blank-padded name;
2. one record per stored column: int32 ICOL (1-based), IROW (1-based first row), NW (number of 4-byte
   words that follow), then the values of rows IROW … IROW + n − 1;
3. a trailer record with ICOL = NCOL + 1, after which the next matrix header follows.

TYPE 1/2/3/4 = real single/real double/complex single/complex double (MYSTRAN writes only 2, dense). The
reader also accepts the same layout with columns left out or starting below row 1, which is how Nastran's
non-sparse binary OP4 stores zeros; sparse ("string") records (IROW = 0 or NROW < 0) are refused.
"""

from __future__ import annotations

import contextlib
import io
import logging
import re
import struct
from pathlib import Path

import numpy as np

from activemirror.errors import NastranImportError
from activemirror.fem_import._pynastran import pynastran_log
from activemirror.fem_import._pynastran import read_op4 as pn_read_op4
from activemirror.fem_import.results import LabeledMatrix

logger = logging.getLogger(__name__)

__all__ = ["read_op4", "read_mystran_output4"]

_MYSTRAN_SUFFIX = re.compile(r"\.OU\d$", re.IGNORECASE)
_HEADER_BYTES = 24
_DTYPES = {1: np.dtype("<f4"), 2: np.dtype("<f8"), 3: np.dtype("<c8"), 4: np.dtype("<c16")}


def read_op4(path: str | Path) -> dict[str, LabeledMatrix]:
    """Read every matrix of an OP4 file.

    MYSTRAN ``.OU1`` … ``.OU9`` files go to :func:`read_mystran_output4`; anything else to pyNastran's
    ``read_op4`` (ASCII or binary, dense or sparse), falling back to :func:`read_mystran_output4` when
    pyNastran cannot read it.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict of str to LabeledMatrix
        By matrix name, in file order; ``matrix`` is an ndarray or a scipy sparse matrix as stored, without
        DOF labels (OP4 carries none); ``form`` as in the file (1 square, 2 rectangular, 6 symmetric, …).

    Raises
    ------
    NastranImportError
        Missing, truncated or unreadable file.
    """
    path = Path(path)
    _require_file(path)
    if _MYSTRAN_SUFFIX.search(path.name):
        return read_mystran_output4(path)
    try:
        return _read_pynastran(path)
    except Exception as err:  # pyNastran raises NotImplementedError, struct.error, ValueError, ...
        logger.debug("pyNastran read_op4 failed on %s (%s); trying the MYSTRAN OUTPUT4 reader", path, err)
        try:
            return read_mystran_output4(path)
        except NastranImportError as own:
            raise NastranImportError(
                f"cannot read OP4 file {path}: pyNastran failed ({type(err).__name__}: {err}) and so did the "
                f"MYSTRAN OUTPUT4 reader ({own}). Check that the file is complete and is an OP4."
            ) from err


def read_mystran_output4(path: str | Path) -> dict[str, LabeledMatrix]:
    """Read a MYSTRAN binary OUTPUT4 file (layout in the module docstring).

    Parameters
    ----------
    path : str or Path
        e.g. ``model.OU1`` from ``OUTPUT4 KGG,MGG,,,//-1/21 $``.

    Returns
    -------
    dict of str to LabeledMatrix
        Dense ndarrays (NROW × NCOL), ``row_labels = col_labels = None``, ``form`` from the header.

    Raises
    ------
    NastranImportError
        Missing file, or a truncated or garbled record (the message names the file, record and matrix).
    """
    path = Path(path)
    _require_file(path)
    records = _Records(path)
    matrices: dict[str, LabeledMatrix] = {}
    while not records.at_end():
        name, matrix = _read_matrix(records)
        if name in matrices:
            logger.warning("%s holds matrix %s twice; keeping the last", path, name)
        matrices[name] = matrix
    if not matrices:
        raise NastranImportError(
            f"OUTPUT4 file {path} is empty; check the OUTPUT4 request and rerun MYSTRAN."
        )
    return matrices


# --------------------------------------------------------------------------------------------- helpers
def _require_file(path: Path) -> None:
    if not path.is_file():
        raise NastranImportError(
            f"OP4 file not found: {path}; check the path (MYSTRAN writes <deck>.OU1 for unit 21)."
        )


def _read_pynastran(path: Path) -> dict[str, LabeledMatrix]:
    with contextlib.redirect_stdout(io.StringIO()):
        mats = pn_read_op4(str(path), log=pynastran_log())
    return {name: LabeledMatrix(m.data, None, None, int(m.form), name) for name, m in mats.items()}


class _Records:
    """Sequential reader of Fortran unformatted records (int32 little-endian byte counts)."""

    def __init__(self, path: Path):
        self.path = path
        self.data = path.read_bytes()
        self.pos = 0
        self.count = 0

    def at_end(self) -> bool:
        return self.pos >= len(self.data)

    def next(self, what: str) -> bytes:
        self.count += 1
        where = f"{self.path}, record {self.count} ({what}) at byte {self.pos}"
        if self.pos + 4 > len(self.data):
            raise NastranImportError(
                f"OUTPUT4 file {where}: file ends inside the record marker; it is truncated, rerun MYSTRAN."
            )
        (n,) = struct.unpack_from("<i", self.data, self.pos)
        end = self.pos + 4 + n
        if n < 0 or end + 4 > len(self.data):
            raise NastranImportError(
                f"OUTPUT4 file {where}: record of {n} bytes runs past the end of the file ({len(self.data)} bytes); "
                "the file is truncated or not a little-endian Fortran binary file; rerun MYSTRAN."
            )
        (tail,) = struct.unpack_from("<i", self.data, end)
        if tail != n:
            raise NastranImportError(
                f"OUTPUT4 file {where}: record markers {n} and {tail} differ; the file is garbled."
            )
        record = self.data[self.pos + 4 : end]
        self.pos = end + 4
        return record

    def where(self) -> str:
        return f"{self.path}, record {self.count}"


def _read_matrix(records: _Records) -> tuple[str, LabeledMatrix]:
    header = records.next("matrix header")
    if len(header) != _HEADER_BYTES:
        raise NastranImportError(
            f"OUTPUT4 file {records.where()}: a matrix header has 24 bytes (NCOL, NROW, FORM, TYPE, NAME), this "
            f"record has {len(header)}; the file is not a MYSTRAN OUTPUT4 file or is garbled."
        )
    ncol, nrow, form, mtype = struct.unpack_from("<4i", header)
    name = header[16:24].decode("ascii", errors="replace").strip()
    if ncol < 0 or nrow <= 0 or mtype not in _DTYPES:
        raise NastranImportError(
            f"OUTPUT4 file {records.where()}, matrix {name!r}: NCOL={ncol}, NROW={nrow}, TYPE={mtype} is not a "
            "dense real/complex matrix this reader handles (NROW < 0 marks a sparse BIGMAT file)."
        )
    dtype = _DTYPES[mtype]
    matrix = np.zeros((nrow, ncol), dtype=dtype)
    while True:
        icol = _read_column(records, matrix, name, dtype)
        if icol > ncol:
            break
    logger.debug("%s: %s %d x %d form %d type %d", records.path, name, nrow, ncol, form, mtype)
    return name, LabeledMatrix(matrix, None, None, form, name)


def _read_column(records: _Records, matrix: np.ndarray, name: str, dtype: np.dtype) -> int:
    """Read one column record into ``matrix``; return its ICOL (> NCOL for the trailer)."""
    record = records.next(f"column of {name}")
    if len(record) < 12:
        raise NastranImportError(
            f"OUTPUT4 file {records.where()}, matrix {name}: column record of {len(record)} bytes is too short."
        )
    icol, irow, nw = struct.unpack_from("<3i", record)
    nrow, ncol = matrix.shape
    if icol > ncol:
        return icol
    if icol < 1 or irow < 1:
        raise NastranImportError(
            f"OUTPUT4 file {records.where()}, matrix {name}: column {icol} starts at row {irow}; sparse (string) "
            "OP4 records are not supported by this reader."
        )
    nvalues = nw * 4 // dtype.itemsize
    if len(record) != 12 + nw * 4 or irow - 1 + nvalues > nrow:
        raise NastranImportError(
            f"OUTPUT4 file {records.where()}, matrix {name}: column {icol} claims {nw} words from row {irow} in a "
            f"{len(record)}-byte record of a {nrow}-row matrix; the file is garbled."
        )
    matrix[irow - 1 : irow - 1 + nvalues, icol - 1] = np.frombuffer(
        record, dtype=dtype, count=nvalues, offset=12
    )
    return icol
