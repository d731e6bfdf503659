"""Nastran/MYSTRAN OP2 results: real modes, static displacements and the grid point weight table.

Conventions (nastran-io.md §3, mystran.md §2):

* Points follow the G-set order: sorted by external id over GRIDs (6 components) and SPOINTs (1, stored in
  column 0); EPOINTs and other point types are dropped. Values are returned as float64.
* ``OUGV1``/``OUG1``/``OPHIG`` hold each grid's CD (output) frame, ``BOUGV1`` the basic frame
  (``frame = "cd"`` / ``"basic"``).
* Eigenvalues come from LAMA when the file has it and its mode numbers match; otherwise from the eigenvector
  header (``eigns``, ω²). The header's ``mode_cycles`` is never used: MYSTRAN and Simcenter write ω [rad/s]
  there, not f [Hz].
* Generalized masses come from LAMA, else from an F06 with the same stem next to the OP2 (MYSTRAN writes
  ``model.F06`` beside ``model.OP2``) when its eigenvalues agree with the OP2's.

**Normalization rule.** ``"mass"`` when generalized masses are known and all equal 1 within
:data:`MASS_NORM_TOL`; otherwise ``"max"`` when every mode's largest absolute component equals 1 within
:data:`MAX_NORM_TOL` (EIGRL NORM=MAX); otherwise ``"unknown"`` — e.g. a mass-normalised OP2 without LAMA or
F06, which only a mass matrix can confirm. :func:`mass_normalized` rescales MAX-normalised modes whose
generalized masses are known.
"""

from __future__ import annotations

import contextlib
import io
import logging
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from activemirror.errors import NastranImportError
from activemirror.fem_import._pynastran import OP2, pynastran_log
from activemirror.fem_import.f06 import EigenvalueTable, read_f06_eigenvalues
from activemirror.fem_import.results import POINT_GRID, POINT_SPOINT, ModalResult, StaticResult

logger = logging.getLogger(__name__)

__all__ = [
    "MASS_NORM_TOL",
    "MAX_NORM_TOL",
    "GridPointWeight",
    "read_op2_modes",
    "read_op2_eigenvalues",
    "read_op2_static",
    "read_op2_spc_forces",
    "read_op2_gpwg",
    "mass_normalized",
]

#: |generalized mass − 1| below which modes count as mass-normalised.
MASS_NORM_TOL = 1.0e-3
#: | max |φ| − 1 | below which modes count as MAX-normalised (OP2 values are float32).
MAX_NORM_TOL = 1.0e-4
_STATIC = 1  # Nastran analysis code of statics


@dataclass(frozen=True)
class GridPointWeight:
    """Grid point weight generator output (OGPWG, ``PARAM,GRDPNT``), in the model's mass units as printed.

    Nastran prints these before WTMASS is applied; MYSTRAN likewise (mystran.md §1, PARAM WTMASS).

    Attributes
    ----------
    reference_point : int
        Grid id (0 = basic origin) about which ``mo`` is taken.
    mo : (6, 6) float64
        Rigid-body mass matrix about the reference point, basic frame; symmetric (MYSTRAN writes its lower-left
        3 × 3 block as zeros, mystran.md §1 PARAM GRDPNT; it is filled from the upper-right block).
    mass : (3,) float64
        Mass seen in the x, y, z directions of the mass axis system S [kg].
    cg : (3,) float64
        Centre of gravity in basic [m] (x from the y-direction row, y from the z row, z from the x row).
    inertia : (3, 3) float64
        I(S), inertia about the centre of gravity in the S axes [kg m²], as printed.
    source : str
    """

    reference_point: int
    mo: np.ndarray
    mass: np.ndarray
    cg: np.ndarray
    inertia: np.ndarray
    source: str


def read_op2_modes(path: str | Path, *, subcase: int | None = None) -> ModalResult:
    """Read real normal modes (eigenvalues and eigenvectors of GRIDs and SPOINTs) from an OP2 file.

    Parameters
    ----------
    path : str or Path
        Nastran or MYSTRAN OP2 file of a normal-modes run.
    subcase : int, optional
        Subcase id when the file holds modes of several; default: the lowest (with a warning if several).

    Returns
    -------
    ModalResult
        See the module docstring for the frame, eigenvalue and normalization rules.

    Raises
    ------
    NastranImportError
        Missing, truncated or unreadable file; no eigenvector table; unknown subcase; inconsistent points.
    """
    path = Path(path)
    op2 = _load(path)
    ev = _select_eigenvectors(op2, path, subcase)
    ids, types, shapes = _points(ev.node_gridtype, ev.data, path, ev.table_name_str)
    table = _eigenvalues_for(op2, ev, path)
    genmass = None if np.all(np.isnan(table.generalized_mass)) else table.generalized_mass
    return ModalResult(
        eigenvalues=table.eigenvalues,
        point_ids=ids,
        point_types=types,
        shapes=shapes,
        normalization=_normalization(shapes, genmass),
        generalized_mass=genmass,
        frame=_frame(ev.table_name_str),
        source=str(path),
    )


def read_op2_eigenvalues(path: str | Path, *, subcase: int | None = None) -> EigenvalueTable:
    """Read the eigenvalue table of an OP2: LAMA, or the eigenvector header when there is no LAMA.

    Works on OP2s that hold LAMA without eigenvectors (e.g. SOL 111 runs). ``subcase`` selects the
    eigenvector subcase when the eigenvalues come from the header.

    Raises
    ------
    NastranImportError
        Missing or unreadable file, or neither LAMA nor eigenvectors in it.
    """
    path = Path(path)
    op2 = _load(path)
    if op2.eigenvectors:
        return _eigenvalues_for(op2, _select_eigenvectors(op2, path, subcase), path)
    if not op2.eigenvalues:
        raise NastranImportError(_no_modes_message(op2, path))
    title, lama = next(iter(op2.eigenvalues.items()))
    if len(op2.eigenvalues) > 1:
        logger.warning("%s holds %d LAMA tables; using the one titled %r", path, len(op2.eigenvalues), title)
    return _lama_table(lama, f"{path} (LAMA)")


def read_op2_static(path: str | Path) -> StaticResult:
    """Read the static displacements of every subcase (e.g. influence functions of unit loads).

    Parameters
    ----------
    path : str or Path
        OP2 of a SOL 101 run with ``DISP(PLOT)`` output.

    Returns
    -------
    StaticResult
        Subcases sorted by id; all subcases must output the same points.

    Raises
    ------
    NastranImportError
        Missing or unreadable file, no static displacement table, or subcases with different point sets.
    """
    path = Path(path)
    op2 = _load(path)
    static = [d for d in op2.displacements.values() if d.analysis_code == _STATIC and d.is_real]
    if not static:
        raise NastranImportError(_no_static_message(op2, path))
    static.sort(key=lambda d: d.isubcase)
    for d in static:
        if d.data.shape[0] != 1:
            raise NastranImportError(
                f"{path}: static subcase {d.isubcase} holds {d.data.shape[0]} load steps; read_op2_static expects "
                "one displacement field per subcase (linear SOL 101)."
            )
    ids, types, first = _points(static[0].node_gridtype, static[0].data, path, static[0].table_name_str)
    disps = [first[0]]
    for d in static[1:]:
        ids_k, _, values = _points(d.node_gridtype, d.data, path, d.table_name_str)
        if not np.array_equal(ids_k, ids):
            raise NastranImportError(
                f"{path}: subcase {d.isubcase} outputs {ids_k.size} points but subcase {static[0].isubcase} "
                f"outputs {ids.size}; request the same DISP set in every subcase."
            )
        disps.append(values[0])
    return StaticResult(
        subcase_ids=np.array([d.isubcase for d in static], dtype=np.int64),
        point_ids=ids,
        point_types=types,
        displacements=np.stack(disps),
        frame=_frame(static[0].table_name_str),
        source=str(path),
    )


def read_op2_spc_forces(path: str | Path) -> StaticResult:
    """Read the single-point constraint forces of every static subcase (``SPCF(PLOT)`` output, table OQG1).

    Returns
    -------
    StaticResult
        ``displacements`` holds the forces [N] and moments [N·m] at the points the table lists.

    Raises
    ------
    NastranImportError
        Missing or unreadable file, or no SPC-force table.
    """
    path = Path(path)
    op2 = _load(path)
    tables = sorted((d for d in op2.spc_forces.values() if d.is_real), key=lambda d: d.isubcase)
    if not tables:
        raise NastranImportError(f"{path}: no SPC forces (request SPCF(PLOT) = ALL in the Case Control)")
    ids, types, _ = _points(tables[0].node_gridtype, tables[0].data, path, tables[0].table_name_str)
    values = [_points(d.node_gridtype, d.data, path, d.table_name_str)[2][0] for d in tables]
    return StaticResult(subcase_ids=np.array([d.isubcase for d in tables], dtype=np.int64), point_ids=ids,
                        point_types=types, displacements=np.stack(values), frame=_frame(tables[0].table_name_str),
                        source=str(path))


def read_op2_gpwg(path: str | Path) -> GridPointWeight:
    """Read the grid point weight generator table (OGPWG) of an OP2 (``PARAM,GRDPNT,<grid>`` in the deck).

    Raises
    ------
    NastranImportError
        Missing or unreadable file, or no OGPWG table.
    """
    path = Path(path)
    op2 = _load(path)
    if not op2.grid_point_weight:
        raise NastranImportError(
            f"{path} holds no grid point weight table (OGPWG); add PARAM,GRDPNT,0 to the bulk data and rerun."
        )
    gpwg = next(iter(op2.grid_point_weight.values()))
    cg = np.asarray(gpwg.cg, dtype=np.float64)
    return GridPointWeight(
        reference_point=int(gpwg.reference_point),
        mo=_symmetric_mo(np.asarray(gpwg.MO, dtype=np.float64), path),
        mass=np.asarray(gpwg.mass, dtype=np.float64),
        cg=np.array([cg[1, 0], cg[2, 1], cg[0, 2]]),
        inertia=np.asarray(gpwg.IS, dtype=np.float64),
        source=str(path),
    )


def _symmetric_mo(mo: np.ndarray, path: Path) -> np.ndarray:
    """Fill a zero lower-left 3 x 3 block (MYSTRAN) from the upper-right one; MO is symmetric."""
    if not np.any(mo[3:, :3]) and np.any(mo[:3, 3:]):
        logger.debug("%s: OGPWG MO lower-left block is zero; filled from the upper-right block", path)
        mo = mo.copy()
        mo[3:, :3] = mo[:3, 3:].T
    return mo


def mass_normalized(modes: ModalResult) -> ModalResult:
    """Return ``modes`` scaled to unit generalized mass, φ / √(φᵀMφ), using ``modes.generalized_mass``.

    Raises
    ------
    NastranImportError
        The generalized masses are unknown or not positive.
    """
    if modes.normalization == "mass":
        return modes
    m = modes.generalized_mass
    if m is None or not np.all(np.isfinite(m)) or np.any(m <= 0.0):
        raise NastranImportError(
            f"{modes.source}: cannot mass-normalise the modes without positive generalized masses "
            "(no LAMA table and no F06 beside the OP2); rerun with EIGRL NORM=MASS or supply the mass matrix."
        )
    shapes = modes.shapes / np.sqrt(m)[:, None, None]
    return replace(modes, shapes=shapes, normalization="mass", generalized_mass=np.ones_like(m))


# --------------------------------------------------------------------------------------------- helpers
def _load(path: Path):
    """Read an OP2 with pyNastran, turning every failure into a NastranImportError naming file and table."""
    if not path.is_file():
        raise NastranImportError(
            f"OP2 file not found: {path}; check the path (the solver writes <jobname>.op2)."
        )
    op2 = OP2(log=pynastran_log(), debug=None)
    screen = io.StringIO()
    try:
        with contextlib.redirect_stdout(screen):
            op2.read_op2(str(path), build_dataframe=False)
    except Exception as err:  # pyNastran raises struct.error, OSError, FatalError, AssertionError, ...
        failed = re.findall(r"failed reading b?'?(\w+)'? isubtable", screen.getvalue())
        where = f" in table {failed[-1]}" if failed else ""
        raise NastranImportError(
            f"cannot read OP2 file {path}{where}: {type(err).__name__}: {err}. The file is truncated, "
            "corrupt or not an OP2; rerun the solver (PARAM,POST,-1 for Nastran, (PLOT) requests for MYSTRAN) "
            "or copy the file again."
        ) from err
    if screen.getvalue().strip():
        logger.debug("pyNastran printed while reading %s: %s", path, screen.getvalue().strip())
    return op2


def _select_eigenvectors(op2, path: Path, subcase: int | None):
    if not op2.eigenvectors:
        raise NastranImportError(_no_modes_message(op2, path))
    by_subcase = {}
    for ev in op2.eigenvectors.values():
        by_subcase.setdefault(int(ev.isubcase), ev)
    if subcase is None:
        subcase = min(by_subcase)
        if len(by_subcase) > 1:
            logger.warning(
                "%s holds modes of subcases %s; using subcase %d", path, sorted(by_subcase), subcase
            )
    if subcase not in by_subcase:
        raise NastranImportError(
            f"{path} has no modes for subcase {subcase}; it has subcases {sorted(by_subcase)}."
        )
    return by_subcase[subcase]


def _points(node_gridtype: np.ndarray, data: np.ndarray, path: Path, table: str):
    """G-set ordered (ids, types, values[n_cases, n_points, 6] float64) of GRIDs and SPOINTs."""
    if np.iscomplexobj(data):
        raise NastranImportError(
            f"{path} table {table} holds complex values (complex modes or frequency response); only real "
            "normal modes (SOL 103) and real statics (SOL 101) are read."
        )
    ids = np.asarray(node_gridtype[:, 0], dtype=np.int64)
    types = np.asarray(node_gridtype[:, 1], dtype=np.int64)
    keep = (types == POINT_GRID) | (types == POINT_SPOINT)
    if not np.all(keep):
        logger.info(
            "%s %s: dropping %d points that are not GRIDs or SPOINTs", path, table, int(np.sum(~keep))
        )
    order = np.argsort(ids[keep], kind="stable")
    ids, types = ids[keep][order], types[keep][order]
    if np.any(np.diff(ids) == 0):
        dup = ids[:-1][np.diff(ids) == 0][0]
        raise NastranImportError(
            f"{path} table {table}: point id {dup} appears twice; the file is inconsistent."
        )
    values = np.asarray(data, dtype=np.float64)[:, keep, :][:, order, :].copy()
    values[:, types == POINT_SPOINT, 1:] = 0.0
    return ids, types.astype(np.int8), values


def _frame(table_name: str) -> str:
    return "basic" if table_name.upper().startswith("B") else "cd"


def _eigenvalues_for(op2, ev, path: Path) -> EigenvalueTable:
    """Eigenvalue table matching the eigenvector object ``ev``: LAMA, else header (+ F06 generalized masses)."""
    modes = np.asarray(ev.modes, dtype=np.int64)
    lama = _matching_lama(op2, ev, modes, path)
    if lama is not None:
        return lama
    eig = np.asarray(ev.eigns, dtype=np.float64)
    omega = np.sqrt(np.abs(eig))
    nan = np.full(eig.shape, np.nan)
    table = EigenvalueTable(
        modes, eig, omega, omega / (2 * np.pi), nan, nan, f"{path} ({ev.table_name_str} header)"
    )
    f06 = _f06_beside(path, table)
    if f06 is not None:
        table = replace(
            table, generalized_mass=f06.generalized_mass, generalized_stiffness=f06.generalized_stiffness
        )
    return table


def _matching_lama(op2, ev, modes: np.ndarray, path: Path) -> EigenvalueTable | None:
    if not op2.eigenvalues:
        return None
    lamas = op2.eigenvalues
    title = str(getattr(ev, "title", "")).strip()
    lama = lamas.get(title) if title in lamas else (next(iter(lamas.values())) if len(lamas) == 1 else None)
    if lama is None:
        logger.warning(
            "%s: no LAMA table titled %r among %s; using the eigenvector header", path, title, list(lamas)
        )
        return None
    index = {int(m): k for k, m in enumerate(lama.mode)}
    if not all(int(m) in index for m in modes):
        logger.warning(
            "%s: LAMA modes %s do not cover eigenvector modes %s", path, list(lama.mode), list(modes)
        )
        return None
    rows = np.array([index[int(m)] for m in modes])
    return _lama_table(lama, f"{path} (LAMA)").take(rows)


def _lama_table(lama, source: str) -> EigenvalueTable:
    def f64(a):
        return np.asarray(a, dtype=np.float64)

    return EigenvalueTable(
        modes=np.asarray(lama.mode, dtype=np.int64),
        eigenvalues=f64(lama.eigenvalues),
        radians=f64(lama.radians),
        cycles=f64(lama.cycles),
        generalized_mass=f64(lama.generalized_mass),
        generalized_stiffness=f64(lama.generalized_stiffness),
        source=source,
    )


def _f06_beside(path: Path, header: EigenvalueTable) -> EigenvalueTable | None:
    """The F06 with the OP2's stem, if it exists and its eigenvalues agree with the OP2 header."""
    candidates = [path.with_suffix(s) for s in (".f06", ".F06")]
    f06 = next((c for c in candidates if c.is_file()), None)
    if f06 is None:
        return None
    try:
        table = read_f06_eigenvalues(f06)
    except NastranImportError as err:
        logger.warning("ignoring %s beside %s: %s", f06, path, err)
        return None
    scale = max(float(np.max(np.abs(header.eigenvalues))), 1.0)
    if table.modes.shape != header.modes.shape or not np.allclose(
        table.eigenvalues, header.eigenvalues, rtol=1e-4, atol=1e-6 * scale
    ):
        logger.warning("ignoring %s: its eigenvalues do not match those of %s", f06, path)
        return None
    logger.debug("generalized masses of %s taken from %s", path, f06)
    return table


def _normalization(shapes: np.ndarray, generalized_mass: np.ndarray | None) -> str:
    if generalized_mass is not None and np.all(np.abs(generalized_mass - 1.0) <= MASS_NORM_TOL):
        return "mass"
    peaks = np.max(np.abs(shapes.reshape(shapes.shape[0], -1)), axis=1) if shapes.size else np.zeros(0)
    if peaks.size and np.all(np.abs(peaks - 1.0) <= MAX_NORM_TOL):
        return "max"
    return "unknown"


def _no_modes_message(op2, path: Path) -> str:
    found = [
        name for name in ("displacements", "eigenvalues", "grid_point_weight") if getattr(op2, name, None)
    ]
    if op2.eigenvalues:
        return (
            f"{path} holds eigenvalues (LAMA) but no eigenvector table (OUGV1/BOUGV1): add DISP(PLOT)=ALL (or a "
            "SET) to the Case Control of the normal-modes run and rerun, or use read_op2_eigenvalues for the "
            "frequencies alone."
        )
    what = ", ".join(found) if found else "no result tables pyNastran recognises"
    return (
        f"{path} holds no eigenvectors (found: {what}); it is not the OP2 of a normal-modes run "
        "(SOL 103 with METHOD and DISP(PLOT) requests)."
    )


def _no_static_message(op2, path: Path) -> str:
    if op2.eigenvectors:
        return f"{path} holds eigenvectors, not static displacements; read it with read_op2_modes."
    if op2.displacements:
        codes = sorted({int(d.analysis_code) for d in op2.displacements.values()})
        return (
            f"{path} holds displacements of analysis code(s) {codes} (e.g. 5 = frequency response, 6 = transient), "
            "not static subcases (code 1); influence functions need a SOL 101 run."
        )
    return f"{path} holds no displacement table (OUGV1); request DISP(PLOT)=ALL in every SOL 101 subcase."
