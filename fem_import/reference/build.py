"""Build the reference model: write both decks, solve them with MYSTRAN, assemble and save the FEModel.

``build_reference_model`` writes into ``out_dir``:

* ``deck/reference_modes.bdf``, ``deck/reference_static.bdf`` (the exact MYSTRAN inputs) and ``mystran/``
  (the F06 and OP2 of the runs);
* ``matrices.npz`` (scipy eigen-solver only): MYSTRAN's A-set K and M of the modal deck with its RBE2 links
  (:class:`~activemirror.fem_import.reduction.matrices.FEMatrices`) for the Craig–Bampton step;
* ``femodel.h5`` (:class:`~activemirror.fem_import.model.FEModel`: SOL 103 modes up to the cut-off with the
  actuator rows formed from the grids, SOL 101 influence functions at the 186 SPOINTs = K̄⁻¹ of study eq.
  (22)/(39), mass properties from MYSTRAN's grid-point weight generator);
* ``components.h5`` (:mod:`.components`), ``info.json`` (:func:`.info.model_info`), ``build.json`` (inputs and
  deck hashes), figures and VTU files (:mod:`.figures`).

The modes come from one of two eigen-solvers (``eigen_solver``): ``"scipy"`` (default) solves MYSTRAN's
assembled A-set K and M (one SOL 101 run that prints them) by Sturm-checked shift-invert slices
(:mod:`.eigen_scipy`) and recovers the G-set shapes (SPC'd DOFs zero, RBE2-dependent grids rigid);
``"mystran"`` runs MYSTRAN SOL 103 slices (:mod:`.eigen`). Both give the same FEModel (same grids, DOF
order, mass normalisation and units; tests/reference/test_eigen_scipy.py compares them). A second call with
the same inputs finds ``build.json`` with the same deck hashes and returns at once.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import resource
import shutil
import threading
import time
from pathlib import Path

import numpy as np

from activemirror.atomic import atomic_write_text
from activemirror.errors import ConfigError, NastranImportError, SolverRunError
from activemirror.fem_import.actuators import spoint_shapes_from_grids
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
from activemirror.fem_import.reduction.matrices import MATRICES_FILE, save_matrices
from activemirror.fem_import.reduction.nastran import a_set_matrices, case_requests, rbe2_links, read_deck
from activemirror.fem_import.reference.builder import COMPONENTS
from activemirror.fem_import.reference.components import COMPONENTS_FILE, save_components
from activemirror.fem_import.reference.deck import (
    ReferenceDeck,
    build_deck,
    modal_deck_text,
    static_deck_text,
)
from activemirror.fem_import.reference.eigen import _EDGE, mystran_cpu_s, mystran_slicer, sliced_modes
from activemirror.fem_import.reference.eigen_scipy import (
    DEFAULT_ROOTS_PER_SLICE,
    ScipyEigenError,
    grid_shapes_from_a_set,
    sliced_eigsh,
)
from activemirror.fem_import.reference.figures import write_all as write_figures
from activemirror.fem_import.reference.info import model_info
from activemirror.fem_import.reference.params import ReferenceParams, reference_params
from activemirror.fem_import.solve import influence_from_result, mass_properties_from_gpwg, modes_from_result

__all__ = ["build_reference_model", "FEMODEL_FILE", "BUILD_FILE", "MATRICES_FILE", "EIGEN_SOLVERS",
           "assemble_femodel", "geometry_of", "scipy_modes"]

logger = logging.getLogger(__name__)

BUILD_FILE = "build.json"
#: Bump when the build's outputs change for the same decks.
BUILD_VERSION = "5"
#: Eigen-solvers of the modal step, the default first.
EIGEN_SOLVERS = ("scipy", "mystran")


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
    """Modes up to ``cutoff_hz`` (sorted modes: a prefix, kept as views of the arrays) and whether any was above."""
    n = int(np.count_nonzero(modes.frequencies_hz <= cutoff_hz))
    reached = n < modes.count
    kept = Modes(eigenvalues=modes.eigenvalues[:n], grid_shapes=modes.grid_shapes[:n],
                 spoint_shapes=modes.spoint_shapes[:n], normalization=modes.normalization)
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
                     metadata: dict, geometry: dict | None = None) -> tuple[FEModel, dict]:
    """Assemble the FEModel from the joined modes (a ModalResult, or Modes from :func:`scipy_modes`), the
    static OP2 and the GPWG of ``gpwg_op2``; returns it and solve facts for ``build.json``."""
    geometry = geometry or geometry_of(rd)
    if isinstance(modal, Modes):
        _check_eigenvalues(modal.eigenvalues, "scipy eigen-solution")
        modes = modal
    else:
        _check_eigenvalues(np.asarray(modal.eigenvalues), modal.source)
        modes = modes_from_result(modal, geometry)
    if np.any(np.diff(modes.eigenvalues) < 0):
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


def _inputs(p: ReferenceParams, eigen_solver: str) -> dict:
    return {"preset": p.preset, "hinge_target_hz": p.hinge.target_hz, "hinge_stiffness": p.hinge.stiffness,
            "n_modes": p.solve.n_modes, "cutoff_hz": p.solve.cutoff_hz, "max_slices": p.solve.max_slices,
            "budget_s": p.solve.budget_s, "workers": p.solve.workers, "build_version": BUILD_VERSION,
            "eigen_solver": eigen_solver}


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


def _a_set_matrices(deck: Path, out_dir: Path):
    """MYSTRAN's A-set K, M of the modal ``deck`` with its RBE2 links, saved atomically as ``matrices.npz``.

    The same run (same deck text, hence the same cache entry) as
    :func:`activemirror.fem_import.reduction.nastran.deck_matrices`.

    Raises
    ------
    NastranImportError
        If the deck has MPCs, RBE2s with fewer than six components or grids with an output frame: the G-set
        recovery of :func:`.eigen_scipy.grid_shapes_from_a_set` covers SPCs and full RBE2s only.
    """
    bulk, extra = read_deck(deck)
    partial = [e for e, el in bulk.rigid_elements.items() if el.type != "RBE2" or "".join(sorted(str(el.cm))) != "123456"]
    if bulk.mpcs or partial or any(int(n.cd or 0) != 0 for n in bulk.nodes.values()):
        raise NastranImportError(f"{deck}: the scipy eigen-solver recovers SPC'd DOFs and full RBE2s only (MPC sets "
                                 f"{sorted(bulk.mpcs)[:3]}, other rigid elements {partial[:3]}, or CD frames): use "
                                 "eigen_solver='mystran'")
    links = rbe2_links(bulk)
    mats = a_set_matrices(bulk, case_control=case_requests(bulk), extra_bulk=extra, name=deck.stem + "_kaa")
    mats = mats.with_(rigid_links=links if links.size else None)
    save_matrices(mats, out_dir / MATRICES_FILE)
    return mats


def scipy_modes(matrices, geometry: dict, *, cutoff_hz: float, max_roots: int, workers: int,
                n_per_slice: int = DEFAULT_ROOTS_PER_SLICE):
    """:class:`Modes` of the A-set ``matrices`` on the model's grids and SPOINTs, and the :class:`ScipyModes`
    record (its vectors dropped).

    When ``max_roots`` (the MYSTRAN route's root budget, n_modes × max_slices) binds before ``cutoff_hz``, the
    lowest ``max_roots`` roots are solved and the top ``_EDGE`` of their span is dropped, the rule of one
    MYSTRAN window (:func:`.eigen._trusted`), so both routes keep the same modes.
    """
    res = sliced_eigsh(matrices.stiffness, matrices.mass, cutoff_hz=cutoff_hz, workers=workers,
                       max_roots=max_roots, n_per_slice=n_per_slice)
    lam = res.eigenvalues
    n = lam.size
    if res.complete_to < (2.0 * np.pi * cutoff_hz) ** 2:
        n = int(np.count_nonzero(lam <= lam[-1] - _EDGE * (lam[-1] - lam[0])))
    grid_shapes = grid_shapes_from_a_set(res.vectors[:n], matrices.dofs, geometry["grid_ids"], geometry["grid_xyz"],
                                         matrices.rigid_links)
    res = dataclasses.replace(res, vectors=np.zeros((0, 0)))
    actuators = geometry["actuators"]
    spoint_shapes = np.zeros((n, geometry["spoint_ids"].size))
    if actuators is not None:
        cols = np.searchsorted(geometry["spoint_ids"], actuators.spoint_ids)
        spoint_shapes[:, cols] = spoint_shapes_from_grids(grid_shapes, geometry["grid_ids"], actuators)
    return Modes(eigenvalues=lam[:n].copy(), grid_shapes=grid_shapes, spoint_shapes=spoint_shapes,
                 normalization="mass"), res


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _scipy_timing(res, workers: int, cpu_s: float) -> dict:
    """Eigen-solution record of the scipy route; ``modal_round_cpu_s`` = CPU / workers (slices in a pool)."""
    rows = [{"sigma_rad2_s2": sl.sigma, "round": sl.round, "lowest_hz": sl.lowest_hz, "highest_hz": sl.highest_hz,
             "n_roots": sl.n_roots, "sturm_count": sl.sturm_count, "cpu_s": sl.cpu_s, "wall_s": sl.wall_s,
             "restarts": sl.restarts, "from_cache": False} for sl in res.slices]
    return {"eigen_workers": workers, "eigen_slices": len(rows), "eigen_rounds": 1 + max(r["round"] for r in rows),
            "eigen_restarts": sum(r["restarts"] for r in rows),
            "modal_wall_s": float(sum(r["wall_s"] for r in rows)), "modal_cpu_s": float(cpu_s),
            "modal_round_cpu_s": float(cpu_s) / workers, "slices_from_cache": 0,
            "complete_to_hz_sturm": float(np.sqrt(res.complete_to) / (2.0 * np.pi)),
            "sturm_points": [[float(a), int(b)] for a, b in res.sturm_points], "slices": rows}


def _solve_scipy(rd, p, out_dir: Path, geometry: dict, static_text: str):
    """A-set matrices and the static run at once (two MYSTRAN processes), then the scipy slices; returns
    (modes, timing, static run, gpwg OP2, in-process eigen CPU [s])."""
    s = p.solve
    static: dict = {}

    def run_static():
        try:
            static["run"] = run_mystran(static_text, name=f"reference_{p.preset}_static", timeout_s=s.timeout_s)
        except BaseException as err:  # re-raised in the calling thread
            static["error"] = err

    t0 = time.perf_counter()
    thread = threading.Thread(target=run_static, name="static-solve")
    thread.start()
    try:
        mats = _a_set_matrices(out_dir / "deck" / "reference_modes.bdf", out_dir)
    finally:
        thread.join()
    if "error" in static:
        raise static["error"]
    t1, cpu0, child0 = time.perf_counter(), time.process_time(), _children_cpu_s()
    modes, res = scipy_modes(mats, geometry, cutoff_hz=s.cutoff_hz, max_roots=s.n_modes * s.max_slices,
                             workers=s.workers)
    own_cpu = time.process_time() - cpu0
    timing = _scipy_timing(res, s.workers, own_cpu + _children_cpu_s() - child0)
    # A-set printout (MYSTRAN + F06 parse) beside the static run, then the slices alone
    timing |= {"a_set_and_static_wall_s": t1 - t0, "modal_elapsed_s": time.perf_counter() - t1}
    return modes, timing, static["run"], static["run"].op2, own_cpu


def _solve_mystran(rd, p, static_text: str):
    """MYSTRAN SOL 103 slices, then the static run; returns (modal result, timing, static run, gpwg OP2, slices)."""
    s = p.solve
    solve = mystran_slicer(lambda n, sigma: modal_deck_text(rd, n, sigma), name=f"reference_{p.preset}_modes",
                           timeout_s=s.timeout_s)
    t0 = time.perf_counter()
    modal, slices = sliced_modes(solve, cutoff_hz=s.cutoff_hz, n_per_slice=s.n_modes, max_slices=s.max_slices,
                                 budget_s=s.budget_s, workers=s.workers)
    timing = _eigen_timing(slices, s.workers) | {"modal_elapsed_s": time.perf_counter() - t0}
    static_run = run_mystran(static_text, name=f"reference_{p.preset}_static", timeout_s=s.timeout_s)
    return modal, timing, static_run, slices[0].run.op2, slices


def _metadata(rd, p, timing: dict, static_run, eigen_solver: str) -> dict:
    rows = timing["slices"]
    return {"preset": p.preset, "hinge_stiffness_Nm_per_rad": rd.hinge_stiffness,
            "hinge_inertia_kgm2": rd.hinge_inertia, "hinge_target_hz": p.hinge.target_hz,
            "modal_damping": p.modal_damping, "static_wall_s": static_run.wall_s,
            "n_modes_requested": p.solve.n_modes, "eigen_solver": eigen_solver,
            **{k: v for k, v in timing.items() if k not in ("slices", "sturm_points")},
            "slice_cpu_s": " ".join(f"{r['cpu_s']:.2f}" for r in rows),
            "slice_wall_s": " ".join(f"{r['wall_s']:.2f}" for r in rows),
            "slice_rounds": " ".join(str(r["round"]) for r in rows),
            # grids the reduced models read (fem_import.reduction.modal.model_grids): attitude rotations and
            # torques at the bus support grid; LOS = three secondary-mirror grids then the image-sensor grid (§10)
            "bus_grid": str(rd.support_grid),
            "los_grids": " ".join(str(int(g)) for g in (*rd.special["los_grids"], rd.special["sensor_grid"])),
            "slice_shifts_rad2_s2": " ".join(f"{r['sigma_rad2_s2']:.6g}" for r in rows),
            "actuator_spoint": "SPOINT = T3(stinger lower grid) - T3(body lower grid)",
            "deck_notes": " | ".join(rd.notes)}


def build_reference_model(preset: str = "coarse", *, hinge: str = "baseline", petal_hinge_hz: float | None = None,
                          hinge_stiffness: float | None = None, out_dir: Path, figures: bool = True,
                          eigen_solver: str = "scipy") -> Path:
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
    eigen_solver : {"scipy", "mystran"}
        Modes from MYSTRAN's A-set K, M with scipy (:mod:`.eigen_scipy`; also writes ``matrices.npz``) or
        from MYSTRAN SOL 103 slices (:mod:`.eigen`).
    """
    if eigen_solver not in EIGEN_SOLVERS:
        raise ConfigError(f"eigen_solver = {eigen_solver!r}: use one of {EIGEN_SOLVERS}")
    out_dir = Path(out_dir)
    p = reference_params(preset, hinge=hinge, petal_hinge_hz=petal_hinge_hz, hinge_stiffness=hinge_stiffness)
    rd = build_deck(p)
    modal_text = modal_deck_text(rd, p.solve.n_modes)
    static_text = static_deck_text(rd)
    deck_hash = hashlib.sha256((modal_text + static_text).encode()).hexdigest()
    record = out_dir / BUILD_FILE
    if record.is_file() and (out_dir / FEMODEL_FILE).is_file():
        old = json.loads(record.read_text())
        if old.get("deck_hash") == deck_hash and old.get("inputs") == _inputs(p, eigen_solver):
            logger.info("reference model in %s is up to date (deck hash %s…)", out_dir, deck_hash[:12])
            return out_dir / FEMODEL_FILE
    (out_dir / "deck").mkdir(parents=True, exist_ok=True)
    (out_dir / "deck" / "reference_modes.bdf").write_text(modal_text)
    (out_dir / "deck" / "reference_static.bdf").write_text(static_text)
    t0, cpu0 = time.perf_counter(), time.process_time()
    geometry = geometry_of(rd)
    eigen_own_cpu = 0.0
    used_solver, fallback = eigen_solver, None
    if eigen_solver == "scipy":
        try:
            modal, timing, static_run, gpwg_op2, eigen_own_cpu = _solve_scipy(rd, p, out_dir, geometry, static_text)
            runs = [static_run]
        except ScipyEigenError as err:
            fallback = str(err)
            logger.warning("scipy eigen-solver failed (%s); falling back to MYSTRAN's SOL 103 slices "
                           "(eigen_solver='mystran', slower)", err)
            used_solver = "mystran"
    if used_solver == "mystran":
        if eigen_solver == "mystran":  # (after a fallback the A-set matrices are this deck's and stay)
            (out_dir / MATRICES_FILE).unlink(missing_ok=True)  # not this build's
        modal, timing, static_run, gpwg_op2, slices = _solve_mystran(rd, p, static_text)
        runs = [sl.run for sl in slices] + [static_run]
    for run in runs:
        _copy_results(run, out_dir / "mystran")
    meta = _metadata(rd, p, timing, static_run, used_solver)
    model, facts = assemble_femodel(rd, modal, static_run.op2, gpwg_op2, deck_hash=deck_hash, metadata=meta,
                                    geometry=geometry)
    del modal
    save_femodel(model, out_dir / FEMODEL_FILE)
    save_components(rd, model, out_dir / COMPONENTS_FILE)
    info = model_info(out_dir, model=model, deck=rd)
    (out_dir / "info.json").write_text(json.dumps(info, indent=1))
    if figures:
        write_figures(rd, model, info, out_dir)
    python_cpu = time.process_time() - cpu0 - eigen_own_cpu
    static_cpu = mystran_cpu_s(static_run)
    atomic_write_text(record, json.dumps({
        "inputs": _inputs(p, eigen_solver), "deck_hash": deck_hash, "eigen_solver": used_solver,
        "eigen_fallback": fallback, **facts,
        **{k: v for k, v in timing.items() if k != "slices"},
        "static_wall_s": static_run.wall_s, "static_cpu_s": static_cpu,
        "python_cpu_s": python_cpu, "build_s": time.perf_counter() - t0,
        # the build's time on a quiet machine with `workers` free cores: eigen rounds, static run, Python side
        # (scipy route: the A-set MYSTRAN run overlaps the static run and is not counted)
        "quiet_machine_estimate_s": timing["modal_round_cpu_s"] + static_cpu + python_cpu,
        "slices": timing["slices"]}, indent=1))
    logger.info("reference model %s written to %s", preset, out_dir)
    return out_dir / FEMODEL_FILE
