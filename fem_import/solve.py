"""From a Nastran deck (and MYSTRAN, or a user's own Nastran results) to an :class:`FEModel`.

Two routes end in the same assembly:

* :func:`solve_deck` reads the bulk data with pyNastran, writes MYSTRAN-safe SOL 103 / SOL 101 decks, runs
  MYSTRAN (cached by deck hash) and reads its OP2;
* :func:`import_results` takes a BDF and the OP2 files a user's MSC/NX Nastran run produced.

Mode shapes and influence functions are rotated from each grid's output (CD) frame to basic.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import logging
from pathlib import Path

import numpy as np

from activemirror.errors import NastranImportError
from activemirror.fem_import._pynastran import pynastran_log, read_bdf
from activemirror.fem_import.actuators import (
    ComponentMap,
    actuators_from_mpcs,
    assign_components,
    spoint_shapes_from_grids,
)
from activemirror.fem_import.deck import deck_text
from activemirror.fem_import.frames import below_spherical_equator, coord_rotation, mystran_cd_defects
from activemirror.fem_import.model import ElementBlock, FEModel, Influence, MassProperties, Modes
from activemirror.fem_import.mystran import check_conditioning, mystran_identity, run_mystran
from activemirror.fem_import.op2 import read_op2_gpwg, read_op2_modes, read_op2_static
from activemirror.fem_import.results import POINT_GRID, POINT_SPOINT, ModalResult, StaticResult

__all__ = ["read_bulk", "grid_frames", "model_geometry", "solve_deck", "import_results", "modes_deck_text",
           "influence_deck_text", "mass_properties_from_gpwg"]

logger = logging.getLogger(__name__)


def read_bulk(path: str | Path):
    """Read a Nastran deck (or bulk-data-only file) with pyNastran; errors name the file and the cause."""
    path = Path(path)
    if not path.is_file():
        raise NastranImportError(f"{path}: deck not found")
    raw = path.read_bytes()
    if b"\x00" in raw[:8192]:
        raise NastranImportError(f"{path}: a binary file (an OP2 result file?), not a Nastran deck; give the text "
                                 "deck (.bdf/.dat) that describes the model")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:  # e.g. accented comments in Latin-1, which pyNastran cannot read
        line = raw.count(b"\n", 0, err.start) + 1
        raise NastranImportError(f"{path}: not UTF-8 text: byte 0x{raw[err.start]:02x} at byte offset {err.start} "
                                 f"(line {line}); save the deck as UTF-8 or ASCII") from None
    punch = "BEGIN BULK" not in text.upper()
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # pyNastran also prints a failing card
            bulk = read_bdf(str(path), xref=True, punch=punch, log=pynastran_log())
    except Exception as err:  # pyNastran raises many types for malformed decks
        cause = " ".join(str(err).split())  # pyNastran's messages run over several lines
        cause = cause if len(cause) <= 300 else cause[:299] + "…"
        raise NastranImportError(f"{path}: pyNastran could not read the deck: {cause}") from err
    names = {card: _card_name(card) for card in map(tuple, getattr(bulk, "reject_lines", []))}
    mystran_only = [card for card, name in names.items() if name in MYSTRAN_ONLY_CARDS]
    if mystran_only:
        logger.warning("%s: MYSTRAN-only cards %s are not passed on to the decks activemirror writes", path,
                       sorted({names[c] for c in mystran_only}))
        bulk.reject_lines = [list(c) for c in names if c not in mystran_only]
    rejected = sorted({name for name in names.values() if name not in MYSTRAN_ONLY_CARDS})
    if rejected:
        raise NastranImportError(f"{path}: cards {rejected} are unknown to pyNastran 1.4.1 and cannot be passed on")
    return bulk


#: MYSTRAN bulk-data cards unknown to pyNastran that only steer MYSTRAN's own output (dropped with a warning).
MYSTRAN_ONLY_CARDS = frozenset({"DEBUG"})


def check_mass(bulk, path) -> None:
    """Raise NastranImportError if the deck ``bulk`` has no mass at all (no CONMi/CMASSi/PMASS, no material
    density, no non-structural mass): its normal modes do not exist (MYSTRAN then asks for a negative number of
    eigenvalues)."""
    if bulk.masses or getattr(bulk, "properties_mass", None) or getattr(bulk, "nsms", None):
        return
    if getattr(bulk, "dmig", None):  # a direct matrix input may be the mass (M2GG)
        return
    if any(_nonzero(getattr(m, "rho", None)) for m in bulk.materials.values()):
        return
    if any(_nonzero(getattr(p, "nsm", None)) for p in bulk.properties.values()):
        return
    raise NastranImportError(f"{path}: the model has no mass (no CONM2/CMASS cards, no material density RHO, no "
                             "non-structural mass), so it has no normal modes; give the materials their density "
                             "or add the masses")


def _nonzero(value) -> bool:
    """Whether a card field (a number, None, or per-station numbers as on PBEAM) holds a non-zero value."""
    if value is None:
        return False
    try:
        values = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return bool(np.any(np.isfinite(values) & (values != 0.0)))


def _card_name(card) -> str:
    """First field of a rejected card (its lines as pyNastran keeps them), upper case; "" if blank."""
    for line in card:
        text = str(line).strip()
        if text:
            return text.split(",")[0].split()[0].rstrip("*").upper()
    return ""


def grid_frames(bulk) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid ids (ascending), basic coordinates (n_g, 3) [m] and CD rotations T (u_basic = T u_cd), (n_g, 3, 3)."""
    ids = np.array(sorted(bulk.nodes), dtype=np.int64)
    xyz = np.array([bulk.nodes[i].get_position() for i in ids], dtype=float).reshape(-1, 3)
    rot = np.empty((ids.size, 3, 3))
    for k, nid in enumerate(ids):
        rot[k] = _cd_rotation(bulk, bulk.nodes[nid], xyz[k])
    below_spherical_equator(bulk)  # warns: MYSTRAN's results there are in another basis
    mystran_cd_defects(bulk, ids, rot)  # warns: RBE3s across CD frames that the deck writer cannot rewrite
    return ids, xyz, rot


def _cd_rotation(bulk, node, xyz_basic: np.ndarray) -> np.ndarray:
    cd = node.cd
    if cd in (0, None):
        return np.eye(3)
    return coord_rotation(bulk.coords[cd], xyz_basic)


def _elements(bulk) -> list[tuple[str, int, int, tuple[int, ...]]]:
    out = []
    for eid, elem in sorted(bulk.elements.items()):
        nodes = tuple(int(n) if n else 0 for n in elem.node_ids)
        pid = int(getattr(elem, "pid", 0) or 0)
        out.append((elem.type, int(eid), pid, nodes))
    return out


def model_geometry(bulk, *, components: ComponentMap | None = None, mirror_of: dict[int, int] | None = None):
    """Geometry, components, elements and actuators of ``bulk`` (everything but results).

    ``mirror_of``: SPOINT id to mirror grid of the actuators whose side is declared (the component map's
    ``actuators_added``).

    Returns
    -------
    dict
        Keyword arguments for :class:`FEModel` (without results and identity).
    """
    ids, xyz, rot = grid_frames(bulk)
    elements = _elements(bulk)
    if components is None:
        names = ("structure",)
        grid_component = np.zeros(ids.size, dtype=np.int64)
        element_component = {eid: 0 for _, eid, _, _ in elements}
    else:
        names = components.names
        grid_component, element_component = assign_components(
            components, ids, [(eid, pid, nodes) for _, eid, pid, nodes in elements if pid]
        )
    blocks = _element_blocks(elements, element_component)
    index = {int(g): k for k, g in enumerate(ids)}
    actuators = actuators_from_mpcs(
        bulk, {int(g): rot[k] for k, g in enumerate(ids)},
        group_of_grid=lambda g: int(grid_component[index[g]]), group_names=names,
        mirror_groups=[] if components is None else [c for c, m in enumerate(components.mirror) if m],
        mirror_of=mirror_of,
    )
    return dict(grid_ids=ids, grid_xyz=xyz, grid_cd_rotation=rot, grid_component=grid_component,
                component_names=tuple(names), spoint_ids=np.array(sorted(bulk.spoints), dtype=np.int64),
                elements=blocks, actuators=actuators)


def _element_blocks(elements, element_component) -> tuple[ElementBlock, ...]:
    by_type: dict[str, list] = {}
    for etype, eid, pid, nodes in elements:
        by_type.setdefault(etype, []).append((eid, pid, nodes))
    blocks = []
    for etype, rows in sorted(by_type.items()):
        width = max(len(r[2]) for r in rows)
        nodes = np.zeros((len(rows), width), dtype=np.int64)
        for k, (_, _, ns) in enumerate(rows):
            nodes[k, : len(ns)] = ns
        blocks.append(ElementBlock(
            element_type=etype, element_ids=np.array([r[0] for r in rows], dtype=np.int64), node_ids=nodes,
            component=np.array([element_component.get(r[0], -1) for r in rows], dtype=np.int64),
            property_ids=np.array([r[1] for r in rows], dtype=np.int64)))
    return tuple(blocks)


def _align(result: ModalResult | StaticResult, grid_ids, grid_rot, spoint_ids, values: np.ndarray, what: str):
    """Split point-based ``values`` (n, n_points, 6) into basic-frame grid rows and SPOINT rows of the model."""
    grids = result.point_ids[result.point_types == POINT_GRID]
    spoints = result.point_ids[result.point_types == POINT_SPOINT]
    if not (np.array_equal(grids, grid_ids) and set(spoints) <= set(spoint_ids)):
        extra = sorted(set(grids) - set(grid_ids))[:5]
        missing = sorted(set(grid_ids) - set(grids))[:5]
        raise NastranImportError(
            f"{result.source}: {what} do not match the deck: OP2 has {grids.size} grids and {spoints.size} SPOINTs, "
            f"the deck {grid_ids.size} grids and {spoint_ids.size} SPOINTs (only in OP2: {extra}, only in deck: "
            f"{missing}); use the OP2 of this very deck")
    g_rows = values[:, result.point_types == POINT_GRID, :]
    if result.frame == "cd":
        g_rows = np.concatenate([np.einsum("gij,ngj->ngi", grid_rot, g_rows[..., :3]),
                                 np.einsum("gij,ngj->ngi", grid_rot, g_rows[..., 3:])], axis=-1)
    s_rows = np.zeros((values.shape[0], spoint_ids.size))
    if spoints.size:
        s_rows[:, np.searchsorted(spoint_ids, spoints)] = values[:, result.point_types == POINT_SPOINT, 0]
    return g_rows, s_rows


def modes_from_result(result: ModalResult, geometry: dict) -> Modes:
    """:class:`Modes` in basic on the model's grids and SPOINTs; SPOINT rows formed from the actuator grids
    where the result has none (modal decks without the actuator MPCs)."""
    grid_shapes, spoint_shapes = _align(result, geometry["grid_ids"], geometry["grid_cd_rotation"],
                                        geometry["spoint_ids"], result.shapes, "mode shapes")
    actuators = geometry["actuators"]
    if actuators is not None and not np.any(result.point_types == POINT_SPOINT):
        cols = np.searchsorted(geometry["spoint_ids"], actuators.spoint_ids)
        spoint_shapes[:, cols] = spoint_shapes_from_grids(grid_shapes, geometry["grid_ids"], actuators)
    return Modes(eigenvalues=np.asarray(result.eigenvalues, dtype=float), grid_shapes=grid_shapes,
                 spoint_shapes=spoint_shapes, normalization=result.normalization)


def influence_from_result(result: StaticResult, geometry: dict, load_spoint_ids: np.ndarray) -> Influence:
    """:class:`Influence` from a SOL 101 result with subcase k = unit SLOAD on ``load_spoint_ids[k]``."""
    if result.subcase_ids.size != load_spoint_ids.size:
        raise NastranImportError(f"{result.source}: {result.subcase_ids.size} subcases for {load_spoint_ids.size} loaded SPOINTs")
    grid_disp, spoint_disp = _align(result, geometry["grid_ids"], geometry["grid_cd_rotation"],
                                    geometry["spoint_ids"], result.displacements, "static displacements")
    return Influence(load_spoint_ids=np.asarray(load_spoint_ids, dtype=np.int64),
                     spoint_displacements=spoint_disp, grid_displacements=grid_disp)


def mass_properties_from_gpwg(gpwg) -> MassProperties:
    """Total mass [kg], centre of mass and inertia about it (basic) from the OGPWG rigid-body mass matrix."""
    mo = gpwg.mo
    mass = float(mo[0, 0])
    cg = np.asarray(gpwg.cg, dtype=float)
    ref = np.zeros(3)  # PARAM,GRDPNT,0: about the basic origin
    d = cg - ref
    inertia = mo[3:, 3:] - mass * (d @ d * np.eye(3) - np.outer(d, d))
    return MassProperties(mass=mass, center_of_mass=cg, inertia=0.5 * (inertia + inertia.T), source="GPWG")


def _case_requests(bulk) -> list[str]:
    """SPC/MPC requests of the user's Case Control (kept in the decks activemirror writes)."""
    lines = []
    ccd = getattr(bulk, "case_control_deck", None)
    if ccd is None:
        return lines
    for key in ("SPC", "MPC"):
        for sub in (ccd.subcases.get(0), ccd.subcases.get(1)):
            if sub is not None and all(sub.has_parameter(key)):  # has_parameter returns one bool per name
                lines.append(f"{key} = {sub.get_parameter(key)[0]}")
                break
    return lines


def modes_deck_text(bulk, *, n_modes: int, method: str = "lanczos", title: str = "") -> str:
    """SOL 103 deck: ``n_modes`` roots, shapes of all points to OP2, the grid point weight table (``PARAM,GRDPNT,0``).

    ``method="lanczos"`` (``EIGRL``, default shift σ = −1, rigid-body safe; MYSTRAN needs clearly fewer roots
    than free DOFs) or ``"giv"`` (``EIGR`` Givens, dense: tiny models with a non-singular mass matrix).
    """
    sid = max(bulk.methods, default=0) + 1
    if method == "lanczos":
        eig = f"EIGRL,{sid},,,{int(n_modes)}"
    elif method == "giv":
        eig = f"EIGR,{sid},GIV,0.,1.E+9,,{int(n_modes)}"
    else:
        raise ValueError(f"eigen method {method!r}: use 'lanczos' or 'giv'")
    extra = [eig] + ([] if "GRDPNT" in bulk.params else ["PARAM,GRDPNT,0"])
    case = [*_case_requests(bulk), f"METHOD = {sid}", "DISP(PLOT) = ALL"]
    return deck_text(bulk, sol=103, case_control=case, extra_bulk=extra, title=title or "normal modes")


def influence_deck_text(bulk, spoint_ids, *, title: str = "", support=(), extra=(), spc_forces: bool = False) -> str:
    """SOL 101 deck with one subcase per SPOINT carrying a unit SLOAD [N] (influence functions, K̄⁻¹).

    ``support``: ``(grid, component)`` pairs (CD frame) held by an added SPC1 set, combined by SPCADD with the
    deck's own SPC request; ``extra``: more bulk lines (e.g. ``PARAM,GRDPNT,0``); ``spc_forces``: also request
    the SPC forces (``SPCF(PLOT) = ALL``).
    """
    base = max(bulk.loads, default=0) + 1
    case = _case_requests(bulk)
    extra = list(extra)
    if support:
        sid = max([*bulk.spcs, *bulk.spcadds], default=0) + 1
        extra += [f"SPC1,{sid},{int(c)},{int(g)}" for g, c in support]
        own = [line for line in case if line.startswith("SPC")]
        if own:
            extra.append(f"SPCADD,{sid + 1},{own[0].split('=')[1].strip()},{sid}")
            sid += 1
        case = [line for line in case if not line.startswith("SPC")] + [f"SPC = {sid}"]
    case += ["DISP(PLOT) = ALL"] + (["SPCF(PLOT) = ALL"] if spc_forces else [])
    for k, sp in enumerate(spoint_ids):
        extra.append(f"SLOAD,{base + k},{int(sp)},1.0")
        case += [f"SUBCASE {k + 1}", f"  LOAD = {base + k}"]
    return deck_text(bulk, sol=101, case_control=case, extra_bulk=extra, title=title or "unit loads on SPOINTs")


def _deck_hash(*texts: str) -> str:
    return hashlib.sha256("\n".join(texts).encode()).hexdigest()


def solve_deck(path: str | Path, *, sol: int, n_modes: int = 20, components: ComponentMap | None = None,
               timeout_s: float = 1800.0, eig_method: str = "lanczos") -> FEModel:
    """Solve a user's deck with MYSTRAN and return the :class:`FEModel`.

    Parameters
    ----------
    path : path of the deck (its Executive/Case Control is replaced; SPC/MPC requests are kept)
    sol : 103 (modes, with GPWG mass properties) or 101 (unit SLOAD on every SPOINT: influence functions)
    n_modes : number of roots for SOL 103
    eig_method : "lanczos" (EIGRL) or "giv" (EIGR GIV, tiny models), see :func:`modes_deck_text`
    components : optional component map (:func:`.actuators.read_component_map`)
    timeout_s : MYSTRAN wall-clock limit [s]
    """
    if sol not in (101, 103):
        raise NastranImportError(f"--sol {sol}: activemirror runs SOL 103 (modes) or SOL 101 (influence functions)")
    bulk = read_bulk(path)  # PARAM,POST and thermal materials are left out by deck.deck_text, with a warning
    geometry = model_geometry(bulk, components=components)
    name = Path(path).stem
    safe = "".join(c if c.isalnum() or c in "_-" else "_" for c in name) or "model"
    results: dict = {}
    if sol == 103:
        check_mass(bulk, path)
        text = modes_deck_text(bulk, n_modes=n_modes, method=eig_method)
        run = run_mystran(text, name=safe, timeout_s=timeout_s)
        results["modes"] = modes_from_result(read_op2_modes(run.op2), geometry)
        results["mass"] = mass_properties_from_gpwg(read_op2_gpwg(run.op2))
    else:
        if geometry["spoint_ids"].size == 0:
            raise NastranImportError(f"{path}: SOL 101 influence functions need SPOINTs (actuators); the deck has none")
        text = influence_deck_text(bulk, geometry["spoint_ids"])
        run = run_mystran(text, name=safe, timeout_s=timeout_s)
        check_conditioning(run, path)
        results["influence"] = influence_from_result(read_op2_static(run.op2), geometry, geometry["spoint_ids"])
    return FEModel(name=name, source=str(path), deck_hash=_deck_hash(text),
                   metadata={"solver": "MYSTRAN", "solver_sha256": mystran_identity(), "sol": str(sol),
                             "run_folder": str(run.folder)},
                   **geometry, **results)


def import_results(bdf_path: str | Path, *, modes_op2: str | Path | None = None,
                   static_op2: str | Path | None = None, components: ComponentMap | None = None) -> FEModel:
    """Build an :class:`FEModel` from a BDF and a user's own Nastran OP2 files (no solver run).

    ``static_op2`` must hold one subcase per SPOINT, in ascending SPOINT order, each a unit load on it.
    """
    bulk = read_bulk(bdf_path)
    geometry = model_geometry(bulk, components=components)
    results: dict = {}
    if modes_op2 is not None:
        results["modes"] = modes_from_result(read_op2_modes(modes_op2), geometry)
    if static_op2 is not None:
        results["influence"] = influence_from_result(read_op2_static(static_op2), geometry, geometry["spoint_ids"])
    text = Path(bdf_path).read_text(errors="replace")
    return FEModel(name=Path(bdf_path).stem, source=str(bdf_path), deck_hash=_deck_hash(text),
                   metadata={"solver": "user results", "modes_op2": str(modes_op2), "static_op2": str(static_op2)},
                   **geometry, **results)
