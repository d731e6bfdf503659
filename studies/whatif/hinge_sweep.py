r"""Hinge what-if sweeps on the Exudyn FFRF system: ``activemirror hinge-whatif``.

A point is a single-DOF target frequency F (k = (2πF)²J) or damping ratio ζ (c = 2ζ√(kJ)) of the petal hinges
(connector changes and linear analysis: :mod:`.hinge_whatif`), its linearized hinge modes, and the closed loop
of §11 simulation 4 (``sim04_rigid_motions.yaml``, variant ``baseline_2hz``: ±0.5 mm rigid mirror motions,
0.5 s steps, Table 2 at 4 kHz, attitude loop on) on the modified Exudyn system, with its settling fraction and
end-of-step precision (:data:`~.metrics.METRICS`). The threshold is the lowest swept value from which on every
point meets ±200 nm (§11: "rigid-motion transients need ≥ 20 Hz hinges"). The closed loop is the study with
``structure.hinge_hz`` = F, ``structure.hinge_damping_ratio`` = ζ, ``plant: exudyn`` run by
:func:`~.study.run_study_metrics`, as ``activemirror sweep`` runs ``sweeps/hinge_stiffness_exudyn.yaml``; this
module adds the hinge modes, the thresholds and the comparison with the modal engine, which damps the hinge
modes differently (``docs/design/hinge-whatif.md``).

Folder layout (every file written atomically)::

    OUT/whatif.json                 the expanded points
    OUT/points/<id>.json            one finished point (linear analysis, metrics, CPU time)
    OUT/points/<id>/results/*.h5    its closed-loop history; OUT/points/<id>/figures/, its summary row .json
    OUT/summary.json, summary.md    table and threshold; OUT/figures/<metric>_vs_<parameter>.png
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from activemirror.atomic import atomic_write, atomic_write_text
from activemirror.errors import ConfigError
from activemirror.fem_import.model import FEMODEL_FILE, load_femodel
from activemirror.fem_import.reference.params import PRESETS
from activemirror.studies.engine import figures
from activemirror.studies.setup.catalogue import reference_study_files
from activemirror.studies.setup.config import StructureConfig, apply_overrides, load_study_file, replace_path
from activemirror.studies.setup.hinges import HingePoint, hinge_lines_of, single_dof_frequency, with_hinges
from activemirror.studies.setup.plants import plant_data_key, reduced_structure
from activemirror.studies.setup.study import load_model, run_study_metrics
from activemirror.studies.sweep import dask_map
from activemirror.studies.whatif.hinge_whatif import hinge_modes

__all__ = ["whatif_points", "base_study", "model_preset", "point_id", "run_point",
           "modal_reference", "run_whatif", "threshold", "summarize", "summary_markdown", "MODAL_ENGINE_SWEEP_NM", "TOLERANCE_NM"]

logger = logging.getLogger(__name__)

#: Requirement on the end-of-step error (study §11) [nm].
TOLERANCE_NM = 200.0
#: A recorded hinge sweep on the modal engine (coarse model, FE model rebuilt per target, sim04 baseline
#: history), shown beside the Exudyn points: target F [Hz] -> end-of-step error [nm].
MODAL_ENGINE_SWEEP_NM = {6.0: 14990.0, 12.0: 1647.0, 20.0: 170.0, 45.0: 132.0}


# ------------------------------------------------------------------------------------------ the points
def whatif_points(stiffness_hz=(), damping_ratio=()) -> list[HingePoint]:
    """Points of a stiffness sweep (no damper) and of a damping sweep (model's stiffness)."""
    points = [HingePoint(float(f)) for f in stiffness_hz] + [HingePoint(None, float(z)) for z in damping_ratio]
    if not points:
        raise ConfigError("hinge-whatif: give --stiffness-hz F [F ...] and/or --damping-ratio Z [Z ...]")
    return points


def base_study(steps: int = 1, step_s: float = 0.5, preset: str = "coarse", *, noise: bool = True):
    """§11 simulation 4 (``reference:sim04_rigid_motions``, variant ``baseline_2hz``) on ``preset`` with
    ``steps`` command steps of ``step_s`` [s]; ``noise = False``: sensor/actuator noise and quantization off (the
    plants' difference alone)."""
    path = next(p for p in reference_study_files() if p.stem == "sim04_rigid_motions")
    cfg = load_study_file(path).variant("baseline_2hz")
    changes = {"model.preset": preset, "history.steps": int(steps), "history.step_s": float(step_s),
               "name": "sim04_hinge_whatif"}
    if not noise:
        changes.update({"controller.noise": False, "controller.quantization": False,
                        "name": "sim04_hinge_whatif_noise_off"})
    return apply_overrides(cfg, changes, source="hinge-whatif")


def model_preset(model_dir) -> str:
    """The mesh preset a reference model folder was built with (``build.json`` ``inputs.preset``), so that a
    what-if on ``--model-dir`` records that preset and ``--compare-modal`` rebuilds the same mesh.

    Raises
    ------
    ConfigError
        No readable ``build.json`` with a known preset in ``model_dir``.
    """
    path = Path(model_dir) / "build.json"
    try:
        preset = json.loads(path.read_text())["inputs"]["preset"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ConfigError(f"hinge-whatif --model-dir {model_dir}: {path} gives no inputs.preset ({err}); "
                          "give a folder written by `activemirror model build`") from err
    if preset not in PRESETS:
        raise ConfigError(f"hinge-whatif --model-dir {model_dir}: {path}: inputs.preset = {preset!r}, expected one "
                          f"of {sorted(PRESETS)}")
    return preset


def point_id(point: HingePoint, config) -> str:
    """Hash of the point, the study it runs and the code building the FFRF structure
    (:func:`~.plants.plant_data_key`: a point of another structure is not read back)."""
    text = json.dumps({"point": dataclasses.asdict(point), "study": dataclasses.asdict(config),
                       "structure": plant_data_key()}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _atomic_json(path: Path, data) -> None:
    atomic_write_text(path, json.dumps(data, indent=1, default=float))


def _closed_loop(config, point: HingePoint, fe, model_dir: Path, out_dir: Path, progress: bool, what: dict) -> dict:
    """Run ``config`` on the Exudyn FFRF plant with the petal hinges of ``point`` (``structure`` section of the
    study, :func:`~.study.run_study_metrics`); its :data:`~.metrics.METRICS`."""
    changed = dataclasses.replace(config, plant="exudyn", structure=StructureConfig(point.stiffness_hz,
                                                                                    point.damping_ratio))
    _, metrics = run_study_metrics(changed, out_dir, plant="exudyn", fe=fe, progress=progress, model_dir=model_dir,
                                   attrs={"hinge_whatif": json.dumps(what)})
    return metrics


def run_point(point: HingePoint, config, model_dir, out_dir, *, closed_loop: bool = True,
              progress: bool = False) -> dict:
    """Linear analysis and (``closed_loop``) the closed-loop run of one point; ``OUT/points/<id>.json``.

    A point already finished under ``out_dir`` is read back, not rerun.
    """
    model_dir, out_dir = Path(model_dir), Path(out_dir)
    pid = point_id(point, config) + ("" if closed_loop else "-linear")
    done = out_dir / "points" / f"{pid}.json"
    if done.is_file():
        previous = json.loads(done.read_text())
        if previous.get("status") == "ok":
            return previous
    cpu0, wall0 = time.process_time(), time.perf_counter()
    fe = load_femodel(model_dir / FEMODEL_FILE)
    structure = reduced_structure(fe, model_dir, zeta=config.reduction.damping, stiffened_hinges=True)
    hinges = hinge_lines_of(model_dir, structure)
    k, c = point.connector(hinges)
    modes = hinge_modes(with_hinges(structure, hinges, k, c), hinges)
    record = {"id": pid, "status": "ok", **dataclasses.asdict(point),
              "modal_coordinates": int(sum(getattr(b, "n_modes", 0) for b in structure.bodies)),
              "stiffness_nm_per_rad": k,
              "damping_nms_per_rad": c, "inertia_kgm2": hinges.inertia_kgm2,
              "single_dof_hz": single_dof_frequency(k, hinges.inertia_kgm2),
              "hinge_modes_hz": modes.frequencies_hz.tolist(), "hinge_mode_damping": modes.damping_ratios.tolist(),
              "hinge_energy_share": modes.hinge_share.tolist(), "linear_cpu_s": time.process_time() - cpu0}
    logger.info("hinge what-if F = %s Hz, zeta = %g: k = %.4g N m/rad, c = %.4g N m s/rad; hinge modes %.3f-%.3f Hz",
                point.stiffness_hz, point.damping_ratio, k, c, modes.frequencies_hz.min(), modes.frequencies_hz.max())
    if closed_loop:
        cpu1 = time.process_time()
        record["metrics"] = _closed_loop(config, point, fe, model_dir, out_dir / "points" / pid, progress,
                                         {**dataclasses.asdict(point), "stiffness_nm_per_rad": k,
                                          "damping_nms_per_rad": c})
        record["closed_loop_cpu_s"] = time.process_time() - cpu1
        record["simulated_s"] = config.history.steps * config.history.step_s
        record["cpu_per_simulated_s"] = record["closed_loop_cpu_s"] / record["simulated_s"]
    record["wall_s"] = time.perf_counter() - wall0
    _atomic_json(done, record)
    return record


def modal_reference(stiffness_hz, config, models_dir, out_dir) -> dict:
    """The same history on the modal engine of the FE model rebuilt with each hinge target (``model build
    --petal-hinge-hz F``: the same hinge stiffness k = (2πF)²J in the deck, a new MYSTRAN run), built or reused
    under ``models_dir``: F [Hz] -> its :data:`~.metrics.METRICS` (an independent second method for the Exudyn
    connector what-if)."""
    out = {}
    for f in stiffness_hz:
        cfg = replace_path(replace_path(config, "model.petal_hinge_hz", float(f)), "name",
                           f"{config.name}_modal_{float(f):g}hz")
        fe = load_model(cfg.model, Path(models_dir), figures=False, reuse=True)
        _, metrics = run_study_metrics(cfg, Path(out_dir) / "modal", plant="modal", fe=fe, progress=False,
                                       model_dir=Path(models_dir))
        out[float(f)] = metrics
    return out


# ------------------------------------------------------------------------------------------ the sweep
def threshold(values, errors_nm, tolerance_nm: float = TOLERANCE_NM) -> dict:
    """Lowest swept value from which on every point meets ``tolerance_nm``, and the crossing interpolated
    (log error, linear in the value) between the last failing and the first meeting point.

    Returns ``{"lowest_meeting": v or None, "crossing": v or None, "met_in_range": bool}``; ``crossing`` is
    None when no failing point precedes the first meeting one (the requirement is met at the lowest value).

    >>> threshold([6, 12, 20, 45], [14990, 1647, 170, 132])["lowest_meeting"]
    20.0
    """
    v = np.asarray(values, float)
    e = np.asarray(errors_nm, float)
    order = np.argsort(v)
    v, e = v[order], e[order]
    ok = e <= tolerance_nm
    tail = np.flatnonzero(~ok)
    first = 0 if tail.size == 0 else int(tail[-1]) + 1
    if first >= v.size:
        return {"lowest_meeting": None, "crossing": None, "met_in_range": False}
    crossing = None
    if first > 0:
        a, b = np.log(e[first - 1]), np.log(e[first])
        crossing = float(v[first - 1] + (np.log(tolerance_nm) - a) / (b - a) * (v[first] - v[first - 1]))
    return {"lowest_meeting": float(v[first]), "crossing": crossing, "met_in_range": True}


def _map(points, fn, workers: int):
    """``fn(point)`` for every point: here one after the other, or on a Dask ``LocalCluster`` of ``workers``."""
    if workers <= 1 or len(points) <= 1:
        return [fn(p) for p in points]
    return dask_map(points, fn, workers)


class _PointRunner:
    """Picklable ``point -> record`` for the workers."""

    def __init__(self, config, model_dir, out_dir, closed_loop):
        self.config, self.model_dir, self.out_dir, self.closed_loop = config, str(model_dir), str(out_dir), closed_loop

    def __call__(self, point):
        try:
            return run_point(point, self.config, self.model_dir, self.out_dir, closed_loop=self.closed_loop)
        except Exception as err:  # noqa: BLE001 - recorded, the sweep goes on
            logger.error("hinge what-if %s failed: %s: %s", point, type(err).__name__, err)
            return {**dataclasses.asdict(point), "status": "failed", "error": f"{type(err).__name__}: {err}"}


def run_whatif(points, config, model_dir, out_dir, *, closed_loop: bool = True, workers: int = 1,
               modal_models_dir=None) -> dict:
    """Run ``points`` (finished ones are read back) and write the summary (module docstring); return it.

    ``modal_models_dir``: also run the stiffness points on the modal engine of rebuilt FE models there
    (:func:`modal_reference`)."""
    out_dir = Path(out_dir)
    (out_dir / "points").mkdir(parents=True, exist_ok=True)
    _atomic_json(out_dir / "whatif.json", {"study": dataclasses.asdict(config), "model_dir": str(model_dir),
                                           "points": [dataclasses.asdict(p) for p in points]})
    records = _map(list(points), _PointRunner(config, model_dir, out_dir, closed_loop), workers)
    modal = {}
    if modal_models_dir is not None and closed_loop:
        modal = modal_reference([p.stiffness_hz for p in points if p.stiffness_hz is not None], config,
                                modal_models_dir, out_dir)
    summary = summarize(records, config, modal)
    _atomic_json(out_dir / "summary.json", summary)
    atomic_write_text(out_dir / "summary.md", summary_markdown(summary))
    _plots(summary, out_dir / "figures")
    return summary


def _row(rec: dict) -> dict:
    m = rec.get("metrics") or {}
    f = rec.get("hinge_modes_hz") or [float("nan")]
    z = rec.get("hinge_mode_damping") or [float("nan")]
    return {"stiffness_hz": rec.get("stiffness_hz"), "damping_ratio": rec.get("damping_ratio"),
            "status": rec.get("status"), "k_nm_per_rad": rec.get("stiffness_nm_per_rad"),
            "c_nms_per_rad": rec.get("damping_nms_per_rad"), "hinge_hz_min": min(f), "hinge_hz_max": max(f),
            "hinge_zeta_min": min(z), "hinge_zeta_max": max(z),
            "max_error_end_nm": m.get("max_error_end_nm"), "settle_fraction_max": m.get("settle_fraction_max"),
            "max_force_n": m.get("max_force_n"), "los_all_nm": m.get("los_all_nm"),
            "cpu_per_simulated_s": rec.get("cpu_per_simulated_s"), "error": rec.get("error", "")}


def summarize(records, config, modal=None) -> dict:
    """Rows of the stiffness sweep and of the damping sweep, their thresholds and the modal-engine comparison
    (``modal``: F -> metrics of :func:`modal_reference`; :data:`MODAL_ENGINE_SWEEP_NM` beside them)."""
    modal = modal or {}
    rows = [_row(r) for r in records]
    stiff = sorted((r for r in rows if r["stiffness_hz"] is not None), key=lambda r: r["stiffness_hz"])
    damp = sorted((r for r in rows if r["stiffness_hz"] is None), key=lambda r: r["damping_ratio"])
    out = {"study": config.name, "history": dataclasses.asdict(config.history), "tolerance_nm": TOLERANCE_NM,
           "stiffness": stiff, "damping": damp}
    for key, sweep, param in (("stiffness_threshold", stiff, "stiffness_hz"), ("damping_threshold", damp,
                                                                                 "damping_ratio")):
        done = [r for r in sweep if r["status"] == "ok" and r["max_error_end_nm"] is not None]
        if done:
            out[key] = threshold([r[param] for r in done], [r["max_error_end_nm"] for r in done])
            if key == "stiffness_threshold" and out[key]["lowest_meeting"] is not None:
                hit = next(r for r in done if r["stiffness_hz"] == out[key]["lowest_meeting"])
                out[key]["lowest_meeting_hinge_hz"] = hit["hinge_hz_min"]
    out["modal_engine_overlap"] = [
        {"stiffness_hz": r["stiffness_hz"], "exudyn_nm": r["max_error_end_nm"],
         "exudyn_settle": r["settle_fraction_max"],
         "modal_rebuilt_nm": modal.get(float(r["stiffness_hz"]), {}).get("max_error_end_nm"),
         "exudyn_vs_modal": _relative(r["max_error_end_nm"],
                                      modal.get(float(r["stiffness_hz"]), {}).get("max_error_end_nm")),
         "modal_rebuilt_settle": modal.get(float(r["stiffness_hz"]), {}).get("settle_fraction_max"),
         "recorded_modal_nm": MODAL_ENGINE_SWEEP_NM.get(float(r["stiffness_hz"]))}
        for r in stiff if float(r["stiffness_hz"]) in MODAL_ENGINE_SWEEP_NM or float(r["stiffness_hz"]) in modal]
    return out


def _relative(value, reference):
    """value / reference − 1, or None when either is missing."""
    if value is None or reference is None or not reference:
        return None
    return float(value) / float(reference) - 1.0


def _cell(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else ("" if v is None else str(v))


def _table(rows, keys) -> list[str]:
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    return lines + ["| " + " | ".join(_cell(r.get(k)) for k in keys) + " |" for r in rows]


def _threshold_line(what: str, t: dict | None, symbol: str, unit: str) -> str:
    if t is None:
        return f"- {what}: no finished closed-loop point."
    if not t["met_in_range"]:
        return f"- {what}: **no swept value meets ±{TOLERANCE_NM:g} nm**."
    text = f"- {what}: ±{TOLERANCE_NM:g} nm met from **{symbol} = {t['lowest_meeting']:g}{unit}** on"
    if t.get("lowest_meeting_hinge_hz") is not None:
        text += f" (linearized hinge modes from {t['lowest_meeting_hinge_hz']:.3g} Hz)"
    if t["crossing"] is not None:
        text += f"; interpolated crossing {symbol} = {t['crossing']:.3g}{unit}"
    return text + "."


def summary_markdown(summary: dict) -> str:
    """The summary as markdown: both tables, the thresholds, the modal-engine comparison."""
    keys = ["stiffness_hz", "damping_ratio", "status", "k_nm_per_rad", "c_nms_per_rad", "hinge_hz_min",
            "hinge_hz_max", "hinge_zeta_min", "hinge_zeta_max", "max_error_end_nm", "settle_fraction_max",
            "max_force_n", "los_all_nm", "cpu_per_simulated_s"]
    h = summary["history"]
    lines = [f"# Hinge what-ifs on the Exudyn FFRF system ({summary['study']})", "",
             f"History: {h['kind']} ±{h['amplitude_m'] * 1e3:g} mm, {h['steps']} command step(s) of {h['step_s']:g} s "
             "(§11 simulation 4, baseline hinges changed as connector parameters). stiffness_hz: single-DOF target "
             "F, k = (2πF)²J; damping_ratio: single-DOF ζ, c = 2ζ√(kJ); hinge_hz / hinge_zeta: the six hinge modes "
             "of the linearized Exudyn system (ζ from the hinge dampers alone).", "",
             _threshold_line("Hinge stiffening", summary.get("stiffness_threshold"), "F", " Hz"),
             _threshold_line("Hinge dampers at baseline stiffness", summary.get("damping_threshold"), "ζ", ""), ""]
    for title, rows in (("Stiffness sweep", summary["stiffness"]), ("Damping sweep", summary["damping"])):
        if rows:
            lines += [f"## {title}", "", *_table(rows, keys), ""]
    if summary["modal_engine_overlap"]:
        lines += ["## Against the modal engine on FE models rebuilt per hinge target", "",
                  "modal_rebuilt: the same history on the modal engine of `model build --petal-hinge-hz F` (same "
                  "hinge stiffness, new MYSTRAN run); recorded_modal: a recorded modal-engine sweep of the same "
                  "kind (coarse, sim04 baseline history, its own step count).", "",
                  *_table(summary["modal_engine_overlap"], ["stiffness_hz", "exudyn_nm", "modal_rebuilt_nm",
                                                            "exudyn_vs_modal", "recorded_modal_nm", "exudyn_settle",
                                                            "modal_rebuilt_settle"]), ""]
        rel = [abs(r["exudyn_vs_modal"]) for r in summary["modal_engine_overlap"] if r["exudyn_vs_modal"] is not None]
        if rel:
            lines += [f"Largest |exudyn / modal_rebuilt − 1| over the points: {max(rel):.3g}.", ""]
    return "\n".join(lines)


#: Axis labels of the summary plots.
_LABELS = {"stiffness_hz": "single-DOF hinge frequency F [Hz] (k = (2πF)²J)",
           "hinge_hz_min": "lowest linearized hinge mode [Hz]",
           "damping_ratio": "single-DOF hinge damping ratio ζ [-] (c = 2ζ√(kJ))",
           "max_error_end_nm": "end-of-step error [nm]", "settle_fraction_max": "settling fraction of the step [-]"}


def _plots(summary: dict, folder: Path) -> None:
    """Metric vs parameter PNGs (the stiffness sweep also vs the lowest linearized hinge mode), atomic."""
    for sweep, params in (("stiffness", ("stiffness_hz", "hinge_hz_min")), ("damping", ("damping_ratio",))):
        rows = [r for r in summary[sweep] if r["status"] == "ok" and r["max_error_end_nm"] is not None]
        for param in params if rows else ():
            for metric, req in (("max_error_end_nm", TOLERANCE_NM), ("settle_fraction_max", 0.8)):
                fig = figures.metric_figure([r[param] for r in rows], [r[metric] for r in rows],
                                            xlabel=_LABELS[param], ylabel=_LABELS[metric],
                                            title=f"hinge what-if on the Exudyn FFRF system: {sweep}", requirement=req)
                if metric == "max_error_end_nm":
                    fig.axes[0].set_yscale("log")
                atomic_write(folder / f"{metric}_vs_{param}.png",
                             lambda tmp, fig=fig: fig.savefig(tmp, dpi=150, bbox_inches="tight", format="png"))
                plt.close(fig)
