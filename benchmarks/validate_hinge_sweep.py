"""Writes docs/validation/hinge-sweep.md: the Exudyn FFRF hinge what-if against the modal engine of rebuilt FE models.

``activemirror hinge-whatif --compare-modal`` (:func:`~activemirror.studies.whatif.hinge_sweep.run_whatif`) with
noise and quantization off: per single-DOF hinge target F (k = (2πF)²J), the §11 simulation 4 history on the
baseline model's FFRF system with the hinge connectors changed, and on the modal engine of the FE model rebuilt
with the same hinge stiffness (``model build --petal-hinge-hz F``). The page gives the end-of-step error of both,
their ratio and the verdict (within 10 %), the linearized FFRF hinge modes against the nearest rebuilt FE modes,
and the metric's sensitivity to those frequencies: the modal engine rerun with the FE modes of the hinge band
(the FFRF hinge modes ±3 %) moved up by ``--shift`` (relative, shapes kept). For each differing point, the
cause: the FFRF run at half its step and without the attitude loop, and the modal engine with the FFRF plant's
linearized modes in place of the FE model's, band by band (``with_plant_modes``) and all together.

The FE models rebuilt per target are built or reused under ``--rebuilt-dir`` as ``model-<preset>-<F>hz`` (any
``femodel.h5`` there is taken as it is). The what-if's points and the cause runs are kept under ``--work``.

Usage: python benchmarks/validate_hinge_sweep.py [--preset coarse|standard] [--model-dir DIR]
       [--rebuilt-dir DIR] [--stiffness-hz 6 12 20 30] [--steps 2] [--step-s 0.5] [--work DIR] [--pair-hz 25]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import inspect
import json
import logging
from pathlib import Path

import numpy as np
from reference_models import reference_folder

from activemirror.atomic import atomic_write_text
from activemirror.exudyn_model.damping import SYSTEM_DAMPING_CUTOFF_HZ, system_damping
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.step_choice import choose_step
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import Recorder, read_results
from activemirror.studies.engine.runner import run_closed_loop
from activemirror.studies.engine.tuning import actuator_modal_plant
from activemirror.studies.setup.config import ModelConfig, model_folder, replace_path
from activemirror.studies.setup.hinges import HingeChange, HingePoint
from activemirror.studies.setup.plants import is_reference_folder, plant_data_key, reduced_structure
from activemirror.studies.setup.study import make_controllers, make_history, run_study_metrics
from activemirror.studies.whatif.compare_plants import ffrf_modal_plant
from activemirror.studies.whatif.hinge_sweep import base_study, run_whatif, whatif_points

PAGE = Path(__file__).resolve().parents[1] / "docs" / "validation" / "hinge-sweep.md"
#: Agreement required between the FFRF what-if and the rebuilt modal engine, |FFRF / modal − 1|.
AGREEMENT = 0.10
#: Hinge band: the FE modes within this relative margin of the FFRF hinge modes.
BAND = 0.03
#: The cause section's split [Hz]: below it the FFRF plant's and the FE model's modes pair one to one at the
#: standard model's 30 Hz point (the same count, in order; the page gives the offsets).
PAIR_HZ = 25.0


def nearest_fe_offset(ffrf_hz, fe_hz) -> float:
    """Largest |f_FFRF / f_FE − 1| of the FFRF hinge modes against their nearest FE modes."""
    fe_hz = np.asarray(fe_hz, float)
    return float(max(abs(f / fe_hz[np.argmin(np.abs(fe_hz - f))] - 1.0) for f in ffrf_hz))


def shifted_modes(fe, band_hz, factor: float):
    """``fe`` with the frequencies of its modes in ``band_hz`` (lo, hi) multiplied by ``factor`` (shapes kept)."""
    f = fe.modes.frequencies_hz
    ev = np.array(fe.modes.eigenvalues, float)
    sel = (f >= band_hz[0]) & (f <= band_hz[1])
    ev[sel] *= factor**2
    return dataclasses.replace(fe, modes=dataclasses.replace(fe.modes, eigenvalues=ev)), int(sel.sum())


def _latest_point(work: Path, f_hz: float) -> dict:
    """The newest finished stiffness point of ``f_hz`` under ``work`` (the points' ids also hash the source of the
    FFRF structure code, so the id is looked up by what it holds)."""
    found = [(p.stat().st_mtime, p) for p in (work / "points").glob("*.json")]
    for _, path in sorted(found, reverse=True):
        rec = json.loads(path.read_text())
        if rec.get("status") == "ok" and rec.get("stiffness_hz") == f_hz and not rec.get("damping_ratio"):
            return rec
    raise FileNotFoundError(f"no finished point of {f_hz:g} Hz under {work / 'points'}")


def sensitivity(config, rebuilt_dir: Path, work: Path, f_hz: float, hinge_hz, shifts) -> dict:
    """End-of-step error [nm] of the modal engine on the FE model rebuilt for ``f_hz`` with the modes of the hinge
    band moved by each relative ``shifts`` value: shift -> (error, modes moved)."""
    cfg = replace_path(config, "model.petal_hinge_hz", float(f_hz))
    folder = model_folder(cfg.model, rebuilt_dir)
    fe = load_femodel(folder / "femodel.h5")
    band = ((1 - BAND) * min(hinge_hz), (1 + BAND) * max(hinge_hz))
    out = {}
    for shift in shifts:
        moved, n = shifted_modes(fe, band, 1.0 + shift)
        run = replace_path(cfg, "name", f"{config.name}_modal_{f_hz:g}hz_shift{shift:g}")
        _, metrics = run_study_metrics(run, work / "shifted", plant="modal", fe=moved, progress=False,
                                       model_dir=rebuilt_dir)
        out[float(shift)] = (metrics["max_error_end_nm"], n)
    return out


def with_plant_modes(model, plant, band_hz, *, own_residual: bool = False):
    """``model`` (a modal model, :func:`~activemirror.fem_import.reduction.modal.modal_model`) with its elastic
    modes of lo ≤ f < hi, ``band_hz`` = (lo, hi) [Hz], replaced by those of ``plant`` (a collocated
    :class:`~activemirror.control.analysis.ModalPlant`: actuator rows X, its damping ratios). The new modes drive
    and move the actuators only (zero attitude and line-of-sight rows: run it with the attitude loop off); the
    residual flexibility D of ``model`` is kept, or (``own_residual``) its actuator block is ``plant``'s.
    Returns (model, modes dropped, modes added)."""
    f, fp = model.omega / (2 * np.pi), plant.omega_rad_s / (2 * np.pi)
    drop = ~model.rigid & (f >= band_hz[0]) & (f < band_hz[1])
    add = (fp >= band_hz[0]) & (fp < band_hz[1])
    rows, cols = model.outputs.slice("actuator_displacement"), model.inputs.slice("actuator_force")
    n = int(add.sum())
    c_new = np.zeros((model.C_q.shape[0], n))
    c_new[rows] = plant.mode_shapes[:, add]
    b_new = np.zeros((n, model.B.shape[1]))
    b_new[:, cols] = plant.mode_shapes[:, add].T
    d = np.array(model.D, float)
    if own_residual:
        d[rows, cols] = plant.residual_flexibility_m_per_n
    keep = ~drop
    out = model.with_(omega=np.r_[model.omega[keep], plant.omega_rad_s[add]],
                      zeta=np.r_[model.zeta[keep], plant.damping_ratio[add]],
                      B=np.vstack([model.B[keep], b_new]), C_q=np.hstack([model.C_q[:, keep], c_new]), D=d,
                      mode_numbers=np.r_[model.mode_numbers[keep], np.zeros(n, np.int64)],
                      rigid=np.r_[model.rigid[keep], np.zeros(n, bool)])
    return out, int(drop.sum()), n


def band_statistics(plant, reference, band_hz) -> dict:
    """Modes of ``plant`` and ``reference`` (ModalPlants) in lo ≤ f < hi [Hz]: their counts, damping ratios
    (min, max), the largest |f / f_ref − 1| of the frequencies paired in order and its signed range (None when
    the counts differ) and the ratio of the band's static actuator flexibility, trace(X ω⁻² Xᵀ)."""
    out = {}
    for key, p in (("plant", plant), ("reference", reference)):
        f = p.omega_rad_s / (2 * np.pi)
        sel = (f >= band_hz[0]) & (f < band_hz[1])
        x, w = p.mode_shapes[:, sel], p.omega_rad_s[sel]
        out[key] = {"n": int(sel.sum()), "f": np.sort(f[sel]), "zeta": (float(p.damping_ratio[sel].min()),
                                                                        float(p.damping_ratio[sel].max())),
                    "flex": float(np.sum(x**2 / w**2))}
    a, b = out["plant"], out["reference"]
    rel = a["f"] / b["f"] - 1.0 if a["n"] == b["n"] and a["n"] else None
    return {"n": a["n"], "n_ref": b["n"], "zeta": a["zeta"], "zeta_ref": b["zeta"],
            "offset": None if rel is None else float(np.abs(rel).max()),
            "offset_range": None if rel is None else (float(rel.min()), float(rel.max())),
            "flex_ratio": a["flex"] / b["flex"] if b["flex"] else None}


def loop_error_nm(plant, config, fe) -> float:
    """End-of-step error [nm] of ``config``'s history and controllers (formed from ``fe``, as the study forms
    them) in closed loop on ``plant``: :func:`~activemirror.studies.setup.study.simulate_study`'s loop, without
    its checks, files and figures."""
    history = make_history(config.history, fe)
    mirror, attitude = make_controllers(config.controller, fe, history.step_s)
    recorder = Recorder(plant.n_actuators, mirror.dt, history.step_s, decimate=config.output.decimate,
                        n_los=plant.n_los)
    run_closed_loop(plant, mirror, history, attitude=attitude, recorder=recorder, progress=False)
    return float(recorder.step_metric("max_error_settled_m").max() * 1e9)


def ffrf_structure(fe, model_dir: Path, f_hz: float, zeta: float):
    """The FFRF structure of the what-if point F = ``f_hz`` as its plant forms it
    (:func:`~activemirror.studies.setup.plants.exudyn_plant`): the baseline model's reduced structure, the hinge
    connectors at k = (2πF)²J, the system modal damping ζ."""
    structure = HingeChange(HingePoint(float(f_hz)), str(model_dir))(
        reduced_structure(fe, model_dir, zeta=zeta, stiffened_hinges=True))
    return system_damping(structure, zeta, cutoff_hz=SYSTEM_DAMPING_CUTOFF_HZ)


def _ffrf_plant(structure, config, model_dir: Path, step_factor: float):
    """The Exudyn plant of ``structure`` at ``step_factor`` times the step its accuracy check chooses."""
    c = config.controller
    settings = choose_step(structure, 1.0 / c.control_hz, c.delay_fraction,
                           one_iteration=is_reference_folder(model_dir)).settings
    h = settings.step_s * step_factor
    return ExudynPlant(structure, settings.with_(step_s=h)), h


def cause(config, folder: Path, rebuilt_dir: Path, f_hz: float, hinge_band_hz, pair_hz: float) -> dict:
    """The experiments of the page's cause section at the point F = ``f_hz``: the FFRF run at the chosen step, at
    half of it and with the attitude loop off; the modal engine (attitude loop off) on the FE model rebuilt for F,
    on it with the FFRF plant's linearized modes in a band in place of its own (below the hinge band, the hinge
    band ``hinge_band_hz``, below and above ``pair_hz``) and on the FFRF plant's modes alone."""
    zeta = config.reduction.damping
    base_fe = load_femodel(folder / "femodel.h5")
    structure = ffrf_structure(base_fe, folder, f_hz, zeta)
    off = replace_path(config, "controller.attitude", False)
    ffrf = []
    for what, cfg, factor in (("the chosen step", config, 1.0), ("half the chosen step", config, 0.5),
                              ("the chosen step", off, 1.0)):
        plant, h = _ffrf_plant(structure, cfg, folder, factor)
        ffrf.append({"run": what, "step_s": h, "attitude": cfg is config, "error_nm": loop_error_nm(plant, cfg, base_fe)})
    cfg = replace_path(off, "model.petal_hinge_hz", float(f_hz))
    fe = load_femodel(model_folder(cfg.model, rebuilt_dir) / "femodel.h5")
    red = cfg.reduction
    model = modal_model(fe, cutoff_hz=red.cutoff_hz, damping=red.damping, residualize=red.residualize)
    linear, reference = ffrf_modal_plant(structure, cutoff_hz=red.cutoff_hz), actuator_modal_plant(model)
    lo, hi = hinge_band_hz
    modal = [{"run": "the FE model", "band": None, "error_nm": loop_error_nm(ModalEngine(model), cfg, fe)}]
    for what, band in (("below the hinge band", (0.0, lo)), ("the hinge band", (lo, hi)),
                       (f"below {pair_hz:g} Hz", (0.0, pair_hz)), (f"above {pair_hz:g} Hz", (pair_hz, np.inf)),
                       ("all", (0.0, np.inf))):
        moved, dropped, added = with_plant_modes(model, linear, band, own_residual=what == "all")
        modal.append({"run": what, "band": band, "dropped": dropped, "added": added,
                      "error_nm": loop_error_nm(ModalEngine(moved), cfg, fe),
                      **band_statistics(linear, reference, band)})
    return {"ffrf": ffrf, "modal": modal, "pair_hz": pair_hz}


def _cached_cause(config, folder: Path, rebuilt_dir: Path, work: Path, f_hz: float, band, pair_hz: float) -> dict:
    """:func:`cause`, kept under ``work/cause`` by a hash of its inputs, the FFRF structure code and its own code
    (re-running the page reads it back)."""
    code = "".join(inspect.getsource(fn) for fn in (cause, with_plant_modes, band_statistics, loop_error_nm,
                                                    ffrf_structure, _ffrf_plant))
    key = hashlib.sha256(json.dumps({"study": dataclasses.asdict(config), "f": f_hz, "band": list(band),
                                     "pair": pair_hz, "model": str(folder), "structure": plant_data_key(),
                                     "code": code}, sort_keys=True, default=str).encode()).hexdigest()[:12]
    path = work / "cause" / f"{f_hz:g}hz-{key}.json"
    if path.is_file():
        return json.loads(path.read_text())
    result = cause(config, folder, rebuilt_dir, f_hz, band, pair_hz)
    atomic_write_text(path, json.dumps(result, indent=1, default=float))
    return json.loads(path.read_text())


def rows_of(summary: dict, fe_hinge_hz: dict, fe_offset: dict | None = None) -> list[dict]:
    """One row per stiffness point: the FFRF and modal end-of-step errors [nm], their ratio and verdict, the
    lowest FFRF hinge mode, the rebuilt FE model's lowest petal-hinge mode (``fe_hinge_hz``: F -> Hz, from
    ``model info``) and the FFRF hinge modes' largest offset to their nearest FE modes (``fe_offset``: F -> -)."""
    ffrf = {float(r["stiffness_hz"]): r for r in summary["stiffness"]}
    out = []
    for r in summary["modal_engine_overlap"]:
        f = float(r["stiffness_hz"])
        a, b = r["exudyn_nm"], r["modal_rebuilt_nm"]
        ratio = None if a is None or not b else float(a) / float(b)
        verdict = "—" if ratio is None else ("agree" if abs(ratio - 1.0) <= AGREEMENT else "differ")
        out.append({"stiffness_hz": f, "ffrf_nm": a, "modal_nm": b, "ratio": ratio, "verdict": verdict,
                    "ffrf_settle": r["exudyn_settle"], "modal_settle": r["modal_rebuilt_settle"],
                    "ffrf_hinge_hz": ffrf[f]["hinge_hz_min"], "fe_hinge_hz": fe_hinge_hz.get(f),
                    "fe_offset": (fe_offset or {}).get(f)})
    return out


def _num(v, fmt: str = ".4g") -> str:
    return "—" if v is None else format(v, fmt)


def page(name: str, summary: dict, rows: list[dict], command: str, shifted: dict | None = None,
         causes: dict | None = None) -> str:
    """The validation page (markdown)."""
    h = summary["history"]
    lines = ["# Hinge sweep: the FFRF what-if against the modal engine of rebuilt FE models", "",
             f"Written by `{command}` (rerun it to regenerate this page). Method: "
             "[hinge what-ifs](../design/hinge-whatif.md); tests: `tests/studies/test_hinge_sweep_compare.py`, "
             "`tests/studies/test_hinge_whatif.py`.", "",
             f"Model `{name}`. History: §11 simulation 4 ({h['kind']} ±{h['amplitude_m'] * 1e3:g} mm, "
             f"{h['steps']} command step(s) of {h['step_s']:g} s, Table 2 at 4 kHz, attitude loop on), sensor and "
             "actuator noise and quantization off. FFRF: the baseline model's Exudyn system with the hinge "
             "connectors set to k = (2πF)²J; modal: the modal engine of the FE model rebuilt with the same k. "
             "Metric: the end-of-step error (largest |actuator error| over the last 20 % of any step). Verdict: "
             f"agree when |FFRF / modal − 1| ≤ {AGREEMENT:g}.", "",
             "| F [Hz] | FFRF [nm] | modal [nm] | FFRF / modal | verdict | settling FFRF / modal | lowest FFRF "
             "hinge mode [Hz] | FE petal-hinge mode, `model info` [Hz] | FFRF hinge modes against the nearest FE "
             "modes, max \\|Δf/f\\| |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['stiffness_hz']:g} | {_num(r['ffrf_nm'])} | {_num(r['modal_nm'])} | "
                     f"{_num(r['ratio'], '.3f')} | {r['verdict']} | {_num(r['ffrf_settle'], '.3f')} / "
                     f"{_num(r['modal_settle'], '.3f')} | {_num(r['ffrf_hinge_hz'])} | {_num(r['fe_hinge_hz'])} | "
                     f"{_num(r.get('fe_offset'), '.2%')} |")
    if shifted:
        shifts = sorted({s for v in shifted.values() for s in v})
        lines += ["", "## The metric's sensitivity to the hinge-mode frequencies", "",
                  "The modal engine rerun on each rebuilt FE model with the frequencies of its modes in the hinge "
                  f"band (the FFRF hinge modes ±{BAND:.0%}) raised by a relative shift, shapes and everything else "
                  "kept: its end-of-step error, and the FFRF error over it.", "",
                  "| F [Hz] | modes moved | " + " | ".join(f"modal, +{s:.1%} [nm] | FFRF / it" for s in shifts) + " |",
                  "|---|---|" + "---|---|" * len(shifts)]
        ffrf = {r["stiffness_hz"]: r["ffrf_nm"] for r in rows}
        for f, v in sorted(shifted.items()):
            cells = [f"{_num(v[s][0])} | {_num(None if not v[s][0] else ffrf.get(f) / v[s][0], '.3f')}"
                     for s in shifts]
            lines.append(f"| {f:g} | {v[shifts[0]][1]} | " + " | ".join(cells) + " |")
        lines += [""] + [_explained(r, shifted.get(r["stiffness_hz"], {}), r["stiffness_hz"] in (causes or {}))
                         for r in rows if r["verdict"] == "differ"]
    for r in rows:
        if r["stiffness_hz"] in (causes or {}):
            lines += _cause_section(r, causes[r["stiffness_hz"]])
    return "\n".join(lines) + "\n"


def _explained(row: dict, shifted: dict, cause_follows: bool = False) -> str:
    """Whether a differing point comes within the agreement once the modal engine's hinge band is moved by no more
    than the FFRF hinge modes' measured offset to the FE modes, with the part of the difference that leaves."""
    f, offset = row["stiffness_hz"], row.get("fe_offset")
    within = [(s, err) for s, (err, _) in sorted(shifted.items()) if err and offset is not None
              and s <= offset + 1e-12 and abs(row["ffrf_nm"] / err - 1.0) <= AGREEMENT]
    if within:
        s, err = within[0]
        return (f"- {f:g} Hz: FFRF / modal = {row['ratio']:.3f}. The FFRF hinge modes lie up to {offset:.2%} from the "
                f"nearest FE modes; with the FE hinge band raised by {s:.1%} the modal engine's error falls from "
                f"{row['modal_nm']:.4g} to {err:.4g} nm and FFRF / modal = {row['ffrf_nm'] / err:.3f}, within "
                f"{AGREEMENT:.0%}: that much of the difference is the FFRF reduction's hinge-mode frequencies; the "
                f"rest, {abs(row['ffrf_nm'] / err - 1.0):.1%}, is not explained by a uniform shift"
                + (" (the cause: next section)." if cause_follows else "."))
    return (f"- {f:g} Hz: FFRF / modal = {row['ratio']:.3f}; moving the FE hinge band by up to the FFRF hinge modes' "
            f"offset ({_num(offset, '.2%')}) does not bring the two within {AGREEMENT:.0%}: not explained by the "
            "hinge-mode frequencies.")


def _band_cell(band) -> str:
    lo, hi = band
    return f"{lo:.4g}–{hi:.4g}" if np.isfinite(hi) else f"≥ {lo:.4g}"


def _range_cell(lo_hi, fmt: str = ".3g") -> str:
    lo, hi = lo_hi
    return format(lo, fmt) if format(lo, fmt) == format(hi, fmt) else f"{lo:{fmt}}–{hi:{fmt}}"


def _offsets(r: dict) -> str:
    """The FFRF frequencies of a band against the FE ones paired in order, in words."""
    lo, hi = r["offset_range"]
    return f"FFRF {lo:+.2%} to {hi:+.2%} from the FE frequencies"


def _cause_section(row: dict, c: dict) -> list[str]:
    """The section on what makes the difference at a differing point (:func:`cause`)."""
    f = row["stiffness_hz"]
    ffrf = {(r["run"], r["attitude"]): r for r in c["ffrf"]}
    chosen, half = ffrf[("the chosen step", True)], ffrf[("half the chosen step", True)]
    ffrf_off = ffrf[("the chosen step", False)]["error_nm"]
    modal = {r["run"]: r for r in c["modal"]}
    fe_off, pair = modal["the FE model"]["error_nm"], c["pair_hz"]
    lines = ["", f"## What makes the difference at {f:g} Hz", "",
             "What it measures: which part of the plants makes FFRF / modal — the FFRF run's integrator step and "
             "attitude loop, then the same closed loop on the modal engine of the rebuilt FE model with the FFRF "
             "plant's linearized modes (its undamped modes below the modal engine's cut-off, their damping ratios "
             "φᵀCφ / 2ω and actuator rows, `ffrf_modal_plant`) in place of its own, band by band and all together.",
             "", "| FFRF run | integrator step h [s] | attitude loop | end-of-step error [nm] | over the what-if point |",
             "|---|---|---|---|---|"]
    for r in c["ffrf"]:
        lines.append(f"| {r['run']} | {r['step_s']:.3g} | {'on' if r['attitude'] else 'off'} | {r['error_nm']:.4g} | "
                     f"{r['error_nm'] / row['ffrf_nm']:.4f} |")
    lines += ["", "Modal engine, attitude loop off (the FFRF modes carry actuator rows only); FFRF / it: the FFRF run "
              f"with the attitude loop off ({ffrf_off:.4g} nm) over it. ζ: the damping ratios of the band's modes; "
              "Δf/f: the FFRF modes against the FE modes paired in order (— where the counts differ); flexibility: "
              "the band's static actuator flexibility trace(X ω⁻² Xᵀ), FFRF over FE.", "",
              "| FE model with the FFRF modes of | band [Hz] | modes FE → FFRF | ζ FE | ζ FFRF | Δf/f | "
              "flexibility FFRF / FE | end-of-step error [nm] | FFRF / it |", "|---|---|---|---|---|---|---|---|---|"]
    for r in c["modal"]:
        if r["band"] is None:
            lines.append(f"| none (the FE model) | — | — | — | — | — | — | {r['error_nm']:.4g} | "
                         f"{ffrf_off / r['error_nm']:.3f} |")
            continue
        shift = "—" if r["offset_range"] is None else _range_cell(r["offset_range"], "+.2%")
        lines.append(f"| {r['run']} | {_band_cell(r['band'])} | {r['dropped']} → {r['added']} | "
                     f"{_range_cell(r['zeta_ref'])} | {_range_cell(r['zeta'])} | {shift} | "
                     f"{_num(r['flex_ratio'], '.3f')} | {r['error_nm']:.4g} | {ffrf_off / r['error_nm']:.3f} |")
    below, above, hinge = modal[f"below {pair:g} Hz"], modal[f"above {pair:g} Hz"], modal["the hinge band"]
    every = modal["all"]
    zetas = [z for r in c["modal"] if r["band"] is not None for z in (*r["zeta"], *r["zeta_ref"])]
    part_below, part_above, part_hinge = (fe_off - r["error_nm"] for r in (below, above, hinge))
    lines += ["", f"- Ruled out: the integrator step (at h = {half['step_s']:.3g} s the FFRF error is "
              f"{half['error_nm']:.4g} nm against {chosen['error_nm']:.4g} nm at {chosen['step_s']:.3g} s, "
              f"{half['error_nm'] / chosen['error_nm'] - 1:+.2%}), the attitude loop (without it FFRF / modal = "
              f"{ffrf_off / fe_off:.3f}, {ffrf_off:.4g} / {fe_off:.4g} nm; with it {row['ratio']:.3f}) and the "
              f"damping (ζ = {_range_cell((min(zetas), max(zetas)))} on every mode of the bands, in both plants).",
              f"- The cause is the FFRF plant's linear modes: the modal engine on them alone gives "
              f"{every['error_nm']:.4g} nm, the FFRF run {ffrf_off:.4g} nm ({ffrf_off / every['error_nm'] - 1:+.2%}), "
              f"so the Exudyn time integration and its nonlinear terms add nothing measurable, against "
              f"{fe_off:.4g} nm on the FE model's modes. Of the {fe_off - every['error_nm']:.3g} nm between them, the "
              f"FFRF modes below {pair:g} Hz ({below['dropped']} → {below['added']}, {_offsets(below)}) take "
              f"{part_below:.3g} nm, {part_hinge:.3g} nm of it in the hinge band ({hinge['added']} modes, "
              f"{_offsets(hinge)}, their actuator flexibility {hinge['flex_ratio']:.3f} of the FE modes'); the FFRF "
              f"modes above {pair:g} Hz ({above['added']} for the FE model's {above['dropped']}, the FFRF body "
              "reduction's fixed-interface and interface modes, holding "
              f"{above['flex_ratio']:.3f} of their actuator flexibility) take {part_above:.3g} nm; the two parts "
              f"add to {part_below + part_above:.3g} nm.",
              ]
    if c.get("windows"):
        a, b = c["windows"]["ffrf"], c["windows"]["modal"]
        when = ("at its first recorded sample in both runs" if all(x[0] == 0.0 for x in a + b) else
                f"{', '.join(f'{x[0]:.3g}' for x in a)} s (FFRF) and {', '.join(f'{x[0]:.3g}' for x in b)} s (modal) "
                "after it opens")
        lines.append("- Why modes this close move the metric this much: the largest error of each step's window is "
                     f"{when}, where the step's transient is still decaying, so the metric weighs that transient at "
                     "one instant; over the whole window the RMS actuator error is FFRF / modal = "
                     f"{', '.join(f'{x[1] / y[1]:.3f}' for x, y in zip(a, b, strict=True))} (step by step), against "
                     f"{row['ratio']:.3f} for the largest.")
    return lines


def window_errors(path: Path, fraction: float = 0.2) -> list[tuple[float, float]]:
    """Per command step of the results file ``path``: when the largest |actuator error| of the step's last
    ``fraction`` falls, relative to the window's start [s], and the RMS error over that window and every actuator
    [nm] (from the recorded history)."""
    res = read_results(path)
    t, h = res["history"]["time_s"], res["history"]
    err = h["displacement_m"] - h["requested_m"]
    step_s = float(json.loads(res["attrs"]["study"])["history"]["step_s"])
    out = []
    for t0 in res["steps"]["step_start_s"]:
        w = (t >= t0 + (1 - fraction) * step_s - 1e-9) & (t < t0 + step_s - 1e-9)
        i = np.unravel_index(np.argmax(np.abs(err[w])), err[w].shape)[0]
        out.append((float(t[w][i] - t[w][0]), float(np.sqrt(np.mean(err[w] ** 2)) * 1e9)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=("coarse", "standard"), default="coarse")
    ap.add_argument("--model-dir", type=Path, default=Path("results/validation"), metavar="DIR",
                    help="the baseline reference model folder (read only), or where the preset's is built or reused")
    ap.add_argument("--rebuilt-dir", type=Path, default=Path("results/validation"), metavar="DIR",
                    help="where the FE models rebuilt per hinge target are built or reused (model-<preset>-<F>hz)")
    ap.add_argument("--stiffness-hz", type=float, nargs="+", default=[6.0, 12.0, 20.0, 30.0], metavar="F",
                    help="single-DOF hinge targets [Hz]")
    ap.add_argument("--steps", type=int, default=2, help="command steps per point")
    ap.add_argument("--step-s", type=float, default=0.5, help="command step [s] (the study's 0.5 s)")
    ap.add_argument("--shift", type=float, nargs="*", default=[0.005, 0.01], metavar="S",
                    help="relative shifts of the FE hinge-band frequencies for the sensitivity runs (none: skip them)")
    ap.add_argument("--work", type=Path, default=None, metavar="DIR",
                    help="the what-if's output folder (default results/validation/hinge-sweep-<preset>)")
    ap.add_argument("--pair-hz", type=float, default=PAIR_HZ, metavar="F",
                    help="the cause section's split [Hz]: below it the FFRF and FE modes pair one to one")
    ap.add_argument("--no-cause", action="store_true", help="skip the cause section of the differing points")
    ap.add_argument("--out", type=Path, default=PAGE, metavar="PAGE", help="the page to write")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    folder = reference_folder(args.model_dir, args.preset)
    work = args.work or Path("results/validation") / f"hinge-sweep-{args.preset}"
    config = base_study(args.steps, args.step_s, preset=args.preset, noise=False)
    summary = run_whatif(whatif_points(args.stiffness_hz), config, folder, work, modal_models_dir=args.rebuilt_dir)
    fe_hinge, offset, shifted = {}, {}, {}
    ffrf = {float(r["stiffness_hz"]): r for r in summary["stiffness"]}
    for f in map(float, args.stiffness_hz):
        rebuilt = model_folder(ModelConfig(preset=args.preset, petal_hinge_hz=f), args.rebuilt_dir)
        info = rebuilt / "info.json"
        fe_hinge[f] = json.loads(info.read_text()).get("petal_hinge_hz") if info.is_file() else None
        hinge_hz = (ffrf[f]["hinge_hz_min"], ffrf[f]["hinge_hz_max"])
        if (rebuilt / "femodel.h5").is_file() and None not in hinge_hz:
            point = _latest_point(work, f)
            offset[f] = nearest_fe_offset(point["hinge_modes_hz"], load_femodel(rebuilt / "femodel.h5").modes.frequencies_hz)
            if args.shift:
                shifted[f] = sensitivity(config, args.rebuilt_dir, work, f, hinge_hz, args.shift)
    command = ("python benchmarks/validate_hinge_sweep.py" + ("" if args.preset == "coarse" else
               f" --preset {args.preset}") + f" --stiffness-hz {' '.join(f'{f:g}' for f in args.stiffness_hz)}"
               f" --steps {args.steps}" + ("" if args.step_s == 0.5 else f" --step-s {args.step_s:g}")
               + ("" if args.shift == [0.005, 0.01] else f" --shift {' '.join(f'{x:g}' for x in args.shift)}")
               + ("" if args.pair_hz == PAIR_HZ else f" --pair-hz {args.pair_hz:g}"))
    name = json.loads((folder / "info.json").read_text()).get("name", args.preset)
    rows = rows_of(summary, fe_hinge, offset)
    causes = {}
    for r in rows if not args.no_cause else ():
        f = r["stiffness_hz"]
        if r["verdict"] == "differ" and f in shifted:
            band = ((1 - BAND) * ffrf[f]["hinge_hz_min"], (1 + BAND) * ffrf[f]["hinge_hz_max"])
            causes[f] = _cached_cause(config, folder, args.rebuilt_dir, work, f, band, args.pair_hz)
            point = work / "points" / _latest_point(work, f)["id"] / "results"
            causes[f]["windows"] = {"ffrf": window_errors(next(point.glob("*.h5"))),
                                    "modal": window_errors(next((work / "modal" / "results").glob(f"*_modal_{f:g}hz.h5")))}
    atomic_write_text(args.out, page(name, summary, rows, command, shifted, causes))
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
