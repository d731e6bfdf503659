"""Build the reference model: write both decks, solve them with MYSTRAN, assemble and save the FEModel.

``build_reference_model`` writes into ``out_dir``:

* ``deck/reference_modes.bdf`` and ``deck/reference_static.bdf`` (the exact MYSTRAN inputs, readable by any
  Nastran pre-processor);
* ``mystran/`` with the F06 and OP2 of both runs;
* ``femodel.h5`` (:class:`~activemirror.fem_import.model.FEModel`: SOL 103 modes up to the cut-off with the
  actuator rows formed from the grids, SOL 101 influence functions at the 186 SPOINTs = K̄⁻¹ of study eq.
  (22)/(39), mass properties from MYSTRAN's grid-point weight generator);
* ``components.h5`` (per-component data for the Exudyn bodies, see :mod:`.components`);
* ``info.json`` (:func:`.info.model_info`), ``build.json`` (inputs and deck hashes);
* figures and VTU files (:mod:`.figures`).

A second call with the same inputs finds ``build.json`` with the same deck hashes and returns at once; the
MYSTRAN driver also caches each run by deck hash.
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
import time
from pathlib import Path

import numpy as np

from activemirror.errors import SolverRunError
from activemirror.fem_import.model import (
    FEMODEL_FILE,
    ActuatorMap,
    ElementBlock,
    FEModel,
    Modes,
    save_femodel,
)
from activemirror.fem_import.mystran import run_mystran
from activemirror.fem_import.op2 import read_op2_gpwg, read_op2_static
from activemirror.fem_import.reference import components
from activemirror.fem_import.reference.builder import COMPONENTS
from activemirror.fem_import.reference.deck import (
    ReferenceDeck,
    build_deck,
    modal_deck_text,
    static_deck_text,
)
from activemirror.fem_import.reference.eigen import mystran_cpu_s, mystran_slicer, sliced_modes
from activemirror.fem_import.reference.params import ReferenceParams, reference_params
from activemirror.fem_import.solve import influence_from_result, mass_properties_from_gpwg, modes_from_result

__all__ = ["build_reference_model", "FEMODEL_FILE", "BUILD_FILE", "assemble_femodel", "geometry_of"]

logger = logging.getLogger(__name__)

BUILD_FILE = "build.json"
#: Bump when the build's outputs change for the same decks.
BUILD_VERSION = "4"


def geometry_of(rd: ReferenceDeck) -> dict:
    """FEModel geometry fields (grids in basic, components, elements, actuators) of a reference deck."""
    n_g = rd.grid_ids.size
    group_names = ("central_mirror", *(f"petal_{k}" for k in range(1, 7)))
    actuators = ActuatorMap(
        spoint_ids=rd.spoint_ids, mirror_grid_ids=rd.actuator_stinger, body_grid_ids=rd.actuator_body,
        axes=np.tile(np.asarray(rd.params.actuators.axis, dtype=float), (rd.spoint_ids.size, 1)),
        group=rd.actuator_group, group_names=group_names)
    return dict(grid_ids=rd.grid_ids, grid_xyz=rd.grid_xyz, grid_cd_rotation=np.tile(np.eye(3), (n_g, 1, 1)),
                grid_component=rd.grid_component, component_names=COMPONENTS, spoint_ids=rd.spoint_ids,
                elements=_element_blocks(rd), actuators=actuators)


def _element_blocks(rd: ReferenceDeck) -> tuple[ElementBlock, ...]:
    bulk = rd.bulk
    rows: dict[str, list] = {}
    for eid, elem in bulk.elements.items():
        rows.setdefault(elem.type, []).append((eid, int(elem.pid), [int(n or 0) for n in elem.node_ids]))
    for eid, elem in bulk.rigid_elements.items():
        rows.setdefault(elem.type, []).append((eid, 0, [int(elem.gn), *(int(g) for g in elem.Gmi)]))
    for eid, elem in bulk.masses.items():
        rows.setdefault(elem.type, []).append((eid, 0, [int(elem.nid)]))
    comp = {int(e): c for e, c in bulk_element_components(rd).items()}
    blocks = []
    for etype in sorted(rows):
        items = sorted(rows[etype])
        width = max(len(r[2]) for r in items)
        nodes = np.zeros((len(items), width), dtype=np.int64)
        for k, (_, _, ns) in enumerate(items):
            nodes[k, :len(ns)] = ns
        ids = np.array([r[0] for r in items], dtype=np.int64)
        blocks.append(ElementBlock(element_type=etype, element_ids=ids, node_ids=nodes,
                                   component=np.array([comp.get(int(e), -1) for e in ids], dtype=np.int64),
                                   property_ids=np.array([r[1] for r in items], dtype=np.int64)))
    return tuple(blocks)


def bulk_element_components(rd: ReferenceDeck) -> dict:
    """Component index of every element, rigid element and mass: (c+1)·100000 < id ≤ (c+2)·100000."""
    ids = list(rd.bulk.elements) + list(rd.bulk.rigid_elements) + list(rd.bulk.masses)
    return {e: e // 100000 - 1 for e in ids}


def _keep_modes(modes: Modes, cutoff_hz: float) -> tuple[Modes, bool]:
    f = modes.frequencies_hz
    keep = f <= cutoff_hz
    reached = bool(np.any(~keep))
    kept = Modes(eigenvalues=modes.eigenvalues[keep], grid_shapes=modes.grid_shapes[keep],
                 spoint_shapes=modes.spoint_shapes[keep], normalization=modes.normalization)
    return kept, reached


def _check_eigenvalues(eigenvalues: np.ndarray, source: str) -> None:
    """Fail on negative eigenvalues beyond round-off and on eigenvalues ≈ σ = −1 (massless singular DOFs,
    mystran.md §0.5/§7.3)."""
    tol = (2.0 * np.pi * 0.05) ** 2
    bad = eigenvalues[eigenvalues < -tol]
    if bad.size:
        raise SolverRunError(f"{source}: {bad.size} negative eigenvalues (e.g. {bad[:3].tolist()} rad²/s²): "
                             "spurious modes from singular DOFs; check drilling/AUTOSPC (mystran.md §0.5)")


def assemble_femodel(rd: ReferenceDeck, modal, static_op2: Path, gpwg_op2: Path, *, deck_hash: str,
                     metadata: dict) -> tuple[FEModel, dict]:
    """Assemble the FEModel from the joined modes (a ModalResult), the static OP2 and the GPWG of the first
    modal OP2; returns it and solve facts for ``build.json``."""
    geometry = geometry_of(rd)
    _check_eigenvalues(np.asarray(modal.eigenvalues), modal.source)
    modes = modes_from_result(modal, geometry)
    order = np.argsort(modes.eigenvalues, kind="stable")
    modes = Modes(modes.eigenvalues[order], modes.grid_shapes[order], modes.spoint_shapes[order],
                  modes.normalization)
    n_computed = modes.count
    highest_computed = float(modes.frequencies_hz[-1])
    modes, reached = _keep_modes(modes, rd.params.solve.cutoff_hz)
    static = read_op2_static(static_op2)
    influence = influence_from_result(static, geometry, rd.spoint_ids)
    mass = mass_properties_from_gpwg(read_op2_gpwg(gpwg_op2))
    cutoff = rd.params.solve.cutoff_hz
    facts = {"modes_computed": n_computed, "highest_computed_hz": highest_computed,
             "cutoff_hz": cutoff, "cutoff_reached": reached,
             # every mode up to this frequency is kept: the cut-off, or the highest computed mode short of it
             "complete_to_hz": cutoff if reached else highest_computed,
             "modes_kept": modes.count, "highest_kept_hz": float(modes.frequencies_hz[-1])}
    if not reached:
        logger.warning("the %d computed modes end at %.1f Hz, below the %.0f Hz cut-off: every computed mode "
                       "is kept and the cut-off is %.1f Hz", n_computed, highest_computed,
                       rd.params.solve.cutoff_hz, highest_computed)
    meta = {**metadata, **{k: str(v) for k, v in facts.items()}}
    model = FEModel(name=f"reference_{rd.params.preset}", source=str(gpwg_op2), deck_hash=deck_hash,
                    modes=modes, influence=influence, mass=mass, metadata=meta, **geometry)
    return model, facts


def _inputs(p: ReferenceParams) -> dict:
    return {"preset": p.preset, "hinge_target_hz": p.hinge.target_hz, "hinge_stiffness": p.hinge.stiffness,
            "n_modes": p.solve.n_modes, "cutoff_hz": p.solve.cutoff_hz, "max_slices": p.solve.max_slices,
            "budget_s": p.solve.budget_s, "workers": p.solve.workers, "build_version": BUILD_VERSION}


def _copy_results(run, dest: Path) -> None:
    dest.mkdir(parents=True, exist_ok=True)
    for path in (run.f06, run.op2):
        if path is None:
            continue
        target = dest / path.name
        target.unlink(missing_ok=True)
        try:
            target.hardlink_to(path)
        except OSError:
            shutil.copy2(path, target)


def _eigen_timing(slices, workers: int) -> dict:
    """Solver time of the eigen-slices [s]: per slice, summed, and per round.

    A round's slices run at once, one per core, and the next round starts when its slowest slice ends, so
    ``modal_round_cpu_s`` (the sum over rounds of the largest slice CPU time) is what the eigen-solution takes
    with ``workers`` free cores. Cached slices count with the times of their original run.
    """
    rows = [{"sigma_rad2_s2": sl.sigma, "round": sl.round, "lowest_hz": sl.lowest_hz, "highest_hz": sl.highest_hz,
             "cpu_s": sl.cpu_s, "wall_s": sl.wall_s, "from_cache": bool(getattr(sl.run, "from_cache", False))}
            for sl in slices]
    rounds = sorted({sl.round for sl in slices})
    critical = sum(max((0.0 if np.isnan(sl.cpu_s) else sl.cpu_s) for sl in slices if sl.round == k) for k in rounds)
    return {"eigen_workers": workers, "eigen_slices": len(slices), "eigen_rounds": len(rounds),
            "modal_wall_s": float(np.nansum([sl.wall_s for sl in slices])),
            "modal_cpu_s": float(np.nansum([sl.cpu_s for sl in slices])), "modal_round_cpu_s": float(critical),
            "slices_from_cache": sum(r["from_cache"] for r in rows), "slices": rows}


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def build_reference_model(preset: str = "coarse", *, hinge: str = "baseline", petal_hinge_hz: float | None = None,
                          hinge_stiffness: float | None = None, out_dir: Path, figures: bool = True) -> Path:
    """Build (or reuse) the reference satellite model in ``out_dir``; return the path of ``femodel.h5``.

    Parameters
    ----------
    preset : {"coarse", "standard", "fine"}
    hinge : {"baseline", "stiffened"}
        First petal-hinge mode 6 Hz (study §2) or ≥ 20 Hz (§11).
    petal_hinge_hz : float, optional
        Target first petal-hinge frequency [Hz] instead of ``hinge``.
    hinge_stiffness : float, optional
        Rotational stiffness of each petal's hinge line [N·m/rad] instead of a target frequency.
    out_dir : Path
    figures : bool
        Also write the PNG figures and VTU files.
    """
    from activemirror.fem_import.reference import figures as figs  # noqa: PLC0415 (matplotlib only when asked)
    from activemirror.fem_import.reference.info import model_info  # noqa: PLC0415

    out_dir = Path(out_dir)
    p = reference_params(preset, hinge=hinge, petal_hinge_hz=petal_hinge_hz, hinge_stiffness=hinge_stiffness)
    rd = build_deck(p)
    modal_text = modal_deck_text(rd, p.solve.n_modes)
    static_text = static_deck_text(rd)
    deck_hash = hashlib.sha256((modal_text + static_text).encode()).hexdigest()
    record = out_dir / BUILD_FILE
    if record.is_file() and (out_dir / FEMODEL_FILE).is_file():
        old = json.loads(record.read_text())
        if old.get("deck_hash") == deck_hash and old.get("inputs") == _inputs(p):
            logger.info("reference model in %s is up to date (deck hash %s…)", out_dir, deck_hash[:12])
            return out_dir / FEMODEL_FILE
    (out_dir / "deck").mkdir(parents=True, exist_ok=True)
    (out_dir / "deck" / "reference_modes.bdf").write_text(modal_text)
    (out_dir / "deck" / "reference_static.bdf").write_text(static_text)
    t0, cpu0 = time.perf_counter(), time.process_time()
    s = p.solve
    solve = mystran_slicer(lambda n, sigma: modal_deck_text(rd, n, sigma), name=f"reference_{preset}_modes",
                           timeout_s=s.timeout_s)
    modal, slices = sliced_modes(solve, cutoff_hz=s.cutoff_hz, n_per_slice=s.n_modes, max_slices=s.max_slices,
                                 budget_s=s.budget_s, workers=s.workers)
    modal_wall = time.perf_counter() - t0
    static_run = run_mystran(static_text, name=f"reference_{preset}_static", timeout_s=s.timeout_s)
    for sl in slices:
        _copy_results(sl.run, out_dir / "mystran")
    _copy_results(static_run, out_dir / "mystran")
    timing = _eigen_timing(slices, s.workers)
    meta = {"preset": preset, "hinge_stiffness_Nm_per_rad": rd.hinge_stiffness,
            "hinge_inertia_kgm2": rd.hinge_inertia, "hinge_target_hz": p.hinge.target_hz,
            "modal_damping": p.modal_damping, "static_wall_s": static_run.wall_s, "modal_elapsed_s": modal_wall,
            "n_modes_requested": p.solve.n_modes, **{k: v for k, v in timing.items() if k != "slices"},
            "slice_cpu_s": " ".join(f"{sl.cpu_s:.2f}" for sl in slices),
            "slice_wall_s": " ".join(f"{sl.wall_s:.2f}" for sl in slices),
            "slice_rounds": " ".join(str(sl.round) for sl in slices),
            # grids the reduced models read (fem_import.reduction.modal.model_grids): attitude rotations and
            # torques at the bus support grid; LOS = three secondary-mirror grids then the image-sensor grid (§10)
            "bus_grid": str(rd.support_grid),
            "los_grids": " ".join(str(int(g)) for g in (*rd.special["los_grids"], rd.special["sensor_grid"])),
            "slice_shifts_rad2_s2": " ".join(f"{sl.sigma:.6g}" for sl in slices),
            "actuator_spoint": "SPOINT = T3(stinger lower grid) - T3(body lower grid)",
            "deck_notes": " | ".join(rd.notes)}
    model, facts = assemble_femodel(rd, modal, static_run.op2, slices[0].run.op2, deck_hash=deck_hash, metadata=meta)
    save_femodel(model, out_dir / FEMODEL_FILE)
    components.save_components(rd, model, out_dir / components.COMPONENTS_FILE)
    info = model_info(out_dir, model=model, deck=rd)
    (out_dir / "info.json").write_text(json.dumps(info, indent=1))
    if figures:
        figs.write_all(rd, model, info, out_dir)
    python_cpu = time.process_time() - cpu0
    static_cpu = mystran_cpu_s(static_run)
    _write_atomic(record, json.dumps({
        "inputs": _inputs(p), "deck_hash": deck_hash, **facts, **{k: v for k, v in timing.items() if k != "slices"},
        "modal_elapsed_s": modal_wall, "static_wall_s": static_run.wall_s, "static_cpu_s": static_cpu,
        "python_cpu_s": python_cpu, "build_s": time.perf_counter() - t0,
        # the build's time on a quiet machine with `workers` free cores: eigen rounds, static run, Python side
        "quiet_machine_estimate_s": timing["modal_round_cpu_s"] + static_cpu + python_cpu,
        "slices": timing["slices"]}, indent=1))
    logger.info("reference model %s written to %s", preset, out_dir)
    return out_dir / FEMODEL_FILE
