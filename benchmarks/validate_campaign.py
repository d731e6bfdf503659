"""Writes docs/validation/campaign.md: the campaign's disagreements with the study, each with its verdict.

Reads a campaign result (``OUT/campaign.json`` of ``activemirror campaign --out OUT``, the standard model for
the study's statements) and the verdicts file ``studies/campaign/verdicts.yaml``; reruns the experiments behind
the verdicts (:mod:`activemirror.studies.campaign.experiments`) on the coarse reference model, and those that
need the study's own model on the campaign's standard models (``--models``: model-standard and
model-standard-stiffened), and fills their numbers into the verdicts' text. ``--campaign`` may be given more than
once: a later campaign's studies replace an earlier one's (e.g. a rerun of the stiffened-hinge studies). The page
lists every disagreeing statement with the section that explains it (the anchors the campaign report's "explained
by" column links to), then one section per verdict.

Usage: python benchmarks/validate_campaign.py --campaign OUT/campaign.json [--campaign ...] [--models DIR]
       [--model-dir DIR] [--numbers JSON] [--out PAGE]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
from pathlib import Path

import numpy as np
import yaml

from activemirror.atomic import atomic_write_text
from activemirror.control.mirror import MirrorController
from activemirror.fem_import.model import FEMODEL_FILE, load_femodel
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.fem_import.reference import build_reference_model
from activemirror.fem_import.reference.builder import COMPONENTS
from activemirror.fem_import.reference.components import COMPONENTS_FILE, load_components
from activemirror.fem_import.reference.info import category_of, energy_shares
from activemirror.studies.campaign import experiments
from activemirror.studies.campaign.cases import StudyOutcome
from activemirror.studies.campaign.noise_substeps import OperatingLoop, noise_study_at, operating_at_scale
from activemirror.studies.campaign.report import (
    NOISE_METRICS,
    expected_text,
    format_value,
    load_verdicts,
    verdict_for,
)
from activemirror.studies.engine.feasibility import STABILITY_CACHE
from activemirror.studies.engine.histories import step_of
from activemirror.studies.engine.metrics import METRICS
from activemirror.studies.engine.recorder import read_results
from activemirror.studies.identify.noise_study import NoiseStudyOptions
from activemirror.studies.identify.workflow import IdentifyOptions, load_setup
from activemirror.studies.setup.config import load_study_file
from activemirror.studies.setup.study import los_geometry, make_controllers

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "validation" / "campaign.md"
STUDIES = ROOT / "studies" / "reference"


def _nm(x_m) -> str:
    return f"{float(x_m) * 1e9:.4g}"


def drift_numbers(fe) -> dict:
    """The slow-drift experiment: random ±1 µm commands with 0.1 s steps and the noise on (the case as found), a
    held shape without noise (both forms of the static feedforward), and the held shape with the study's 0.5 s
    steps."""
    rand = experiments.feedforward_drift(fe, step_s=0.1, steps=100, hold=False, noise=True)
    short = experiments.feedforward_drift(fe, step_s=0.1, steps=100)
    study = experiments.feedforward_drift(fe, modes=("incremental",), step_s=0.5, steps=20)

    def nm(x, part):
        return f"{np.median(np.asarray(x)[part]) * 1e9:.3g}"

    first, last = slice(0, 10), slice(-10, None)
    out = {"steps": 100, "step_s": 0.1, "study_steps": 20}
    for key, run in (("rand_inc", rand["incremental"]), ("rand_abs", rand["absolute"]),
                     ("inc", short["incremental"]), ("abs", short["absolute"]), ("study", study["incremental"])):
        e = run["errors_m"]
        out[f"{key}_first_nm"], out[f"{key}_last_nm"] = nm(e, first), nm(e, last)
        out[f"{key}_rate"] = "none" if run["growth"] is None else f"{run['growth'].rate_per_s:.3g} per s"
    return out


def sim08_numbers(model_path: str, out: Path) -> dict:
    """The sim08 experiment: is F3 applied, and what sets the settle fraction."""
    r = experiments.dynamic_feedforward_settling(STUDIES / "sim08_dynamic_feedforward.yaml", model_path, out)
    w, wo = r["with_dynamic"], r["without_dynamic"]
    req = w["request_settle_fraction"]
    gap = max(float(np.max(np.abs(w["settle_fraction"] - req))), float(np.max(np.abs(wo["settle_fraction"] - req))))
    return {"f3_with": f"{w['max_f3_n']:.3g}", "f3_without": f"{wo['max_f3_n']:.3g}",
            "track_with_nm": _nm(w["tracking_rms_m"]), "track_without_nm": _nm(wo["tracking_rms_m"]),
            "request_settle": f"{req.min():.3f}–{req.max():.3f}",
            "settle_with": f"{w['settle_fraction'].min():.3f}–{w['settle_fraction'].max():.3f}",
            "settle_without": f"{wo['settle_fraction'].min():.3f}–{wo['settle_fraction'].max():.3f}",
            "settle_gap": f"{gap:.3f}"}


def sim07_numbers(fe) -> dict:
    """The sim07 experiment: the second ±50 µm mode shape held, its error decay and ringing."""
    r = experiments.mode_shape_hold(fe, index=1, steps=20)
    e = r["errors_m"] * 1e9
    below = np.flatnonzero(e < 200.0)
    return {"first_nm": f"{e[0]:.4g}", "peak_nm": f"{e.max():.4g}", "decay_s": f"{r['decay_s']:.2g}",
            "ringing_hz": f"{r['ringing_hz']:.2g}", "steps": e.size,
            "below_step": "never" if below.size == 0 else f"from step {int(below[0]) + 1}",
            "last_nm": f"{e[-1]:.3g}", "static_rel": f"{experiments.static_consistency(fe):.1g}"}


def sim03_numbers(model_path: str, out: Path) -> dict:
    """The sim03 experiment: the unclipped ±25 µm history with the study's 0.5 s steps, with 2 s steps, and with
    the noise off."""
    study = STUDIES / "sim03_random_25um.yaml"
    runs = {k: experiments.variant_errors(study, "unclipped", model_path, out, o) * 1e9 for k, o in
            (("study", {}), ("long", {"history.step_s": 2.0}),
             ("quiet", {"controller.noise": False, "controller.quantization": False}))}
    return {"first_nm": f"{runs['study'][0]:.3g}", "max_nm": f"{runs['study'].max():.3g}",
            "worst_step": int(np.argmax(runs["study"])) + 1, "steps": runs["study"].size,
            "long_max_nm": f"{runs['long'].max():.3g}", "quiet_max_nm": f"{runs['quiet'].max():.3g}"}


def attitude_numbers(fe) -> dict:
    """The attitude experiment: the null-reference excursion with and without the assumed attitude noise, other
    noise seeds, the attitude channel on the rigid rotations only, and the linear PD loop's noise response."""
    r = experiments.attitude_noise(STUDIES / "attitude.yaml", fe)
    seeds = np.array([r["with_noise_rad"], *r["seed_maxima_rad"]])

    def u(x):
        return f"{x * 1e6:.3g}"

    return {"with_noise_urad": u(r["with_noise_rad"]), "without_noise_urad": u(r["without_noise_rad"]),
            "noise_std_urad": u(r["angle_noise_std_rad"]), "rigid_urad": u(r["rigid_channel_rad"]),
            "seeds": len(seeds), "seed_median_urad": u(float(np.median(seeds))),
            "seed_range_urad": f"{u(seeds.min())}–{u(seeds.max())}", "samples": r["attitude_samples"],
            "mc_median_urad": u(r["monte_carlo_median_rad"]), "mc_p95_urad": u(r["monte_carlo_p95_rad"]),
            "mc_p99_urad": u(r["monte_carlo_p99_rad"]),
            "std_urad": ", ".join(u(x) for x in r["predicted_std_rad"])}


#: (study, case) runs of the campaign whose static force the static-force verdict quotes
STATIC_FORCE_RUNS = (("sim02_random_2um", "sim02_random_2um"), ("attitude", "attitude_loop_on"),
                     ("attitude", "attitude_loop_off"), ("sim03_random_25um", "sim03_random_25um_saturated"),
                     ("sim06_chess_square", "sim06_chess_square_saturated"),
                     ("sim05_rigid_deformation", "sim05_rigid_deformation_saturated"))


def static_force_numbers(dirs: dict) -> dict:
    """From the campaign's own result files (``dirs``: the folder each study ran in): the peak static force K̄·p
    of the commands (the check before the run), its command step, and that step's end-of-step error against the
    others' and the saturated steps."""
    values = {}
    for study, case in STATIC_FORCE_RUNS:
        r = _result(dirs, study, case)
        if r is None:
            return {}
        attrs, steps = r["attrs"], r["steps"]
        err = np.asarray(steps["max_error_settled_m"]) * 1e9
        j = int(attrs["feasibility_force_step"])
        other = np.delete(err, j)
        values[case] = {"force_n": f"{attrs['feasibility_peak_static_force_n']:.4g}", "step": j + 1,
                        "steps": err.size, "error_nm": f"{err[j]:.4g}", "worst_other_nm": f"{other.max():.4g}",
                        "worst_other_step": int(np.flatnonzero(err == other.max())[0]) + 1,
                        "saturated_steps": int(np.sum(steps["any_saturated"])),
                        "scale": f"{0.2 / attrs['feasibility_peak_static_force_n']:.3g}"}
    return {f"{k}_{case}": v for case, d in values.items() for k, v in d.items()}


#: The noise switched off in a run (mirror sensor and actuator noise, 16-bit quantization)
QUIET = {"controller.noise": False, "controller.quantization": False}


def _result(dirs: dict, study: str, case: str) -> dict | None:
    """The result file of ``case`` of ``study`` in the campaign folder that ran it, or None."""
    path = dirs.get(study, Path("-")) / study / "results" / f"{case}.h5"
    return read_results(path) if path.is_file() else None


def _span(x_m) -> str:
    return " × ".join(_nm(v) for v in x_m)


def sim02_step_numbers(result: dict, fe) -> dict:
    """The sim02 steps beside their static force K̄ p: which need more than the 0.2 N saturation, which saturate
    in their transients only, and their end-of-step errors."""
    cfg = load_study_file(STUDIES / "sim02_random_2um.yaml").variants[0][1]
    mirror, _ = make_controllers(cfg.controller, fe, cfg.history.step_s)
    r = experiments.step_static_forces(result, mirror.stiffness)
    f, e, settled = r["force_n"], r["error_m"] * 1e9, r["saturated_settled"]
    over, below = f > 0.2, f <= 0.2
    transient = below & (r["last_saturated"] > 0)
    return {"over_steps": "; ".join(f"step {k + 1}: {f[k]:.4g} N, {e[k]:.4g} nm" for k in np.flatnonzero(over)),
            "over_settled": "every one of them" if settled[over].all() else
            f"{int(settled[over].sum())} of them",
            "below_settled": "none" if not settled[below].any() else f"{int(settled[below].sum())}",
            "transient_steps": ", ".join(str(k + 1) for k in np.flatnonzero(transient)),
            "transient_last": f"{r['last_saturated'][transient].max():.2f}" if transient.any() else "–",
            "below_force_n": f"{f[below].max():.4g}", "below_max_nm": f"{e[below].max():.4g}",
            "over_min_nm": f"{e[over].min():.4g}", "over_least_n": f"{f[over].min():.4g}"}


def los_result_numbers(dirs: dict, fe) -> dict:
    """From the campaign's result files: the LOS projections' enclosing radius, span, extent and per-step radii
    of simulations 1, 2, 3 (unclipped) and 4 (stiffened hinges, 2 Hz steps)."""
    los = los_geometry(fe)
    out = {}
    for key, study, case in (("sim01", "sim01_step", "sim01_step"), ("sim02", "sim02_random_2um", "sim02_random_2um"),
                             ("sim03", "sim03_random_25um", "sim03_random_25um_unclipped"),
                             ("sim04", "sim04_rigid_motions", "sim04_rigid_motions_stiffened_2hz")):
        r = _result(dirs, study, case)
        if r is None:
            continue
        x = experiments.los_extent(r, los)
        out.update({f"{key}_radius_nm": _nm(x["radius_m"]), f"{key}_span_nm": _span(x["span_m"]),
                    f"{key}_diameter_nm": _nm(x["diameter_m"]), f"{key}_peak_hz": f"{x['peak_hz']:.3g}",
                    f"{key}_steps_nm": f"{_nm(x['step_radius_m'].min())}–{_nm(x['step_radius_m'].max())}",
                    f"{key}_worst_step": int(np.argmax(x["step_radius_m"])) + 1})
    return out


def los_run_numbers(model_path: str, fe, out: Path) -> dict:
    """Simulation 2 on the standard model with the mirror noise and quantization off, the attitude loop off, and
    both; simulation 3 (unclipped) with the noise off: the LOS radius of each."""
    sim02, sim03 = STUDIES / "sim02_random_2um.yaml", STUDIES / "sim03_random_25um.yaml"
    runs = {"sim02_quiet": (sim02, "", QUIET), "sim02_no_attitude": (sim02, "", {"controller.attitude": False}),
            "sim02_neither": (sim02, "", {**QUIET, "controller.attitude": False}),
            "sim03_quiet": (sim03, "unclipped", QUIET)}
    return {f"{k}_nm": f"{experiments.variant_metrics(f, v, model_path, out / k, o, fe=fe)['los_all_nm']:.3g}"
            for k, (f, v, o) in runs.items()}


def stiffened_run_numbers(model_path: str, fe, out: Path) -> dict:
    """Simulations 4 and 5 on the stiffened standard model: simulation 5 (unclipped) with the noise off, with the
    deformation part at 1 % (nearly rigid motions only), with 1 s steps, and simulation 3's ±25 µm shapes alone;
    simulation 4 (2 Hz steps) with the petal-hinge modes moved onto the spike's bending frequency and to 20 Hz."""
    sim03, sim04, sim05 = (STUDIES / f"{n}.yaml" for n in ("sim03_random_25um", "sim04_rigid_motions",
                                                             "sim05_rigid_deformation"))
    values = {}
    for key, (f, v, o) in {"sim05_quiet": (sim05, "unclipped", QUIET),
                           "sim05_rigid": (sim05, "unclipped", {"history.deformation_fraction": 0.01}),
                           "sim05_long": (sim05, "unclipped", {"history.step_s": 1.0}),
                           "sim03_stiff": (sim03, "unclipped", {})}.items():
        m = experiments.variant_metrics(f, v, model_path, out / key, o, fe=fe)
        values[f"{key}_settle"] = f"{m['settle_fraction_max']:.3g}"
        values[f"{key}_error_nm"] = f"{m['max_error_end_nm']:.3g}"
    info = json.loads((Path(model_path).parent / "info.json").read_text())
    hinge, spike = float(info["petal_hinge_hz"]), float(info["spike_bending_hz"])
    cfg = dict(load_study_file(sim04).variants)["stiffened_2hz"]
    model = modal_model(fe, cutoff_hz=cfg.reduction.cutoff_hz, damping=cfg.reduction.damping,
                        residualize=cfg.reduction.residualize)
    values.update({"hinge_hz": f"{hinge:.3g}", "spike_hz": f"{spike:.3g}"})
    for key, to_hz in (("to_spike", spike), ("to_20", 20.0)):
        moved, idx = experiments.moved_modes(model, (0.999 * hinge, 1.05 * hinge), to_hz)
        r = experiments.modal_variant_los(sim04, "stiffened_2hz", fe, moved)
        values.update({f"{key}_los_nm": _nm(r["los"]["radius_m"]), f"{key}_error_nm": _nm(r["errors_m"].max()),
                       f"{key}_settle": f"{r['settle_fraction'].max():.3g}", f"{key}_peak_hz": f"{r['los']['peak_hz']:.3g}",
                       "moved": len(idx), "moved_hz": ", ".join(f"{w / (2 * np.pi):.2f}" for w in model.omega[idx])})
    return values


def _mirror_masses(fe, model_path: str) -> np.ndarray:
    """Lumped mass per actuator [kg] of each mirror (group 0 the central mirror, 1..6 the petals): the mirror's
    mass in the model's mass budget over its actuators."""
    budget = json.loads((Path(model_path).parent / "info.json").read_text())["mass_budget"]
    counts = np.bincount(fe.actuators.group)
    names = ["central_mirror", *(f"petal_{k}" for k in range(1, counts.size))]
    return np.array([float(budget[n]["mass_kg"]) / c for n, c in zip(names, counts, strict=True)])


def _pole(s: complex) -> dict:
    return {"hz": f"{abs(s.imag) / (2 * np.pi):.3g}", "decay": f"{-s.real:.3g}", "tau_ms": f"{-1e3 / s.real:.3g}",
            "zeta": f"{-s.real / abs(s):.2g}"}


#: Simulation 5 reruns of the tail experiment: key → (overrides, dynamic feedforward or None)
SIM05_TAIL_RUNS = {"noatt": ({"controller.attitude": False}, None),
                   "shape40": ({"controller.shaping_hz": 5.0}, None),
                   "shape35": ({"controller.shaping_hz": 2.0 / 0.35}, None),
                   "shape30": ({"controller.shaping_hz": 2.0 / 0.3}, None)}


def sim05_tail_numbers(model_path: str, fe) -> dict:
    """Simulation 5 (unclipped) on the stiffened standard model's modal engine: the error after the shaped move
    of the worst step and its poles (experiments.shaped_move_tail), the closed-loop pole of the loop nearest the
    dominant one (experiments.loop_poles), one lumped mass per actuator on the loop (our mirrors' and Table 2's
    K_D2b), the settle fraction by other readings, with the attitude loop off, with shorter shaping, and with the
    dynamic feedforward matched to our mirrors."""
    study = STUDIES / "sim05_rigid_deformation.yaml"
    cfg = dict(load_study_file(study).variants)["unclipped"]
    model = modal_model(fe, cutoff_hz=cfg.reduction.cutoff_hz, damping=cfg.reduction.damping,
                        residualize=cfg.reduction.residualize)
    ref = experiments.shaped_move_tail(study, "unclipped", fe, model)
    step_s = cfg.history.step_s
    main, second = ref["poles"][0], ref["poles"][1]
    out = {"tail_settle": f"{ref['settle_fraction'].max():.3g}", "tail_step": ref["worst_step"] + 1,
           "tail_end": f"{ref['shaping_end']:.2g}", "tail_error_end_nm": _nm(ref["error_end_m"]),
           "tail_hz": f"{main.frequency_hz:.3g}", "tail_decay": f"{main.decay_per_s:.3g}",
           "tail_tau_ms": f"{1e3 / main.decay_per_s:.3g}", "tail_zeta": f"{main.damping_ratio:.2f}",
           "tail_amp_nm": _nm(main.amplitude_m),
           "tail_predicted": f"{ref['shaping_end'] + main.time_to(200e-9) / step_s:.3g}",
           "tail_after_ms": f"{(ref['settle_fraction'].max() - ref['shaping_end']) * step_s * 1e3:.3g}",
           "second_hz": f"{second.frequency_hz:.3g}", "second_decay": f"{second.decay_per_s:.3g}",
           "second_amp_nm": _nm(second.amplitude_m),
           **{f"reading_{k}": f"{v:.3g}" for k, v in ref["readings"].items()}}
    mirror, _ = make_controllers(cfg.controller, fe, step_s)
    s, shapes = experiments.loop_poles(model, mirror)
    target = complex(-main.decay_per_s, 2 * np.pi * main.frequency_hz)
    i = int(np.argmin(np.abs(s - target)))
    groups = fe.actuators.group
    share = [float(shapes[groups == k, i].mean()) for k in range(groups.max() + 1)]
    petal = int(np.argmax(share))
    spread = float(np.std(shapes[groups == petal, i]) / np.mean(shapes[groups == petal, i]))
    out.update({f"loop_{k}": v for k, v in _pole(s[i]).items()})
    out.update({"loop_spread": f"{spread:.2g}", "loop_central_share": f"{share[0]:.2g}"})
    masses = _mirror_masses(fe, model_path)
    table = mirror.config.dynamic_feedforward
    out.update({"mass_central_kg": f"{masses[0]:.3g}", "mass_petal_kg": f"{masses[1:].mean():.3g}",
                "kd2b_central": f"{table.kd2b_n_s2_per_m[0]:.3g}", "kd2b_petal": f"{table.kd2b_n_s2_per_m[-1]:.3g}",
                "kdb_petal": f"{table.kdb_n_s_per_m[-1]:.3g}", "kda": f"{mirror.config.pd2.kda_n_s_per_m:.3g}"})
    for key, m in (("lump_ours", masses[1:].mean()), ("lump_table", table.kd2b_n_s2_per_m[-1])):
        out.update({f"{key}_{k}": v for k, v in _pole(experiments.lumped_mass_pole(m, mirror.config,
                                                                                    mirror.dt)).items()})
    runs = {**SIM05_TAIL_RUNS,
            "mass_ff": ({}, (table.kdb_n_s_per_m, (masses[0], masses[1:].mean()))),
            "matched_ff": ({}, ((mirror.config.pd2.kda_n_s_per_m,), (masses[0], masses[1:].mean())))}
    for key, (over, dynamic) in runs.items():
        r = experiments.shaped_move_tail(study, "unclipped", fe, model, overrides=over, dynamic=dynamic)
        out[f"{key}_settle"] = f"{r['settle_fraction'].max():.3g}"
        out[f"{key}_end"] = f"{r['shaping_end']:.2g}"
        out[f"{key}_after_ms"] = f"{(r['settle_fraction'].max() - r['shaping_end']) * step_s * 1e3:.3g}"
    return out


def stiffened_result_numbers(dirs: dict) -> dict:
    """From the campaign's result files: simulation 5's settle fraction per step and simulation 4's per step."""
    out = {}
    for key, study, case in (("sim05", "sim05_rigid_deformation", "sim05_rigid_deformation_unclipped"),
                             ("sim04", "sim04_rigid_motions", "sim04_rigid_motions_stiffened_2hz")):
        r = _result(dirs, study, case)
        if r is None:
            continue
        settle = np.asarray(r["steps"]["settle_fraction"], float)
        out.update({f"{key}_settle_steps": ", ".join(f"{x:.2f}" for x in settle),
                    f"{key}_settle_max": f"{settle.max():.3g}", f"{key}_worst_settle_step": int(np.argmax(settle)) + 1})
    return out


def sim09_numbers(base_path: str, stiff_path: str) -> dict:
    """The Fig. 40 operating loop (10 kHz, 3 sub-steps, the Table 2 4 kHz gains its stability search picks on the
    standard model) with the model's own K̄ over simulation 9's ±100 µm history: the baseline and the stiffened
    hinges, and the baseline without noise."""
    opts = yaml.safe_load((STUDIES / "sim09_identification_noise_10khz.yaml").read_text())["options"]
    loop = OperatingLoop(control_hz=float(opts["control_hz"]), substeps=int(opts["substeps"]),
                         stability_cutoff_hz=float(opts["stability_cutoff_hz"]), gain_margin=float(opts["gain_margin"]))
    kw = {"amplitude_m": float(opts["precision_amplitude_m"]), "steps": int(opts["precision_steps"]),
          "seed": int(opts["seed"])}
    runs = {"stiff": experiments.substep_precision(stiff_path, loop, **kw) * 1e9,
            "base_quiet": experiments.substep_precision(base_path, loop, quiet=True, **kw) * 1e9,
            "base": experiments.substep_precision(base_path, loop, **kw) * 1e9}
    out = {"steps": int(opts["precision_steps"])}
    for k, e in runs.items():
        out.update({f"{k}_max_nm": f"{e.max():.4g}", f"{k}_first_nm": f"{e[0]:.4g}", f"{k}_last_nm": f"{e[-1]:.4g}"})
    return out


#: Fig. 40 loop variants on the stiffened model: key → (shaping [Hz], None: the Fig. 40 loop's; sub-steps)
SIM09_LOOPS = {"one_step_study": (4.0, 1), "one_step_fast": (None, 1), "three_study": (4.0, 3)}
#: The petal-mirror modes damped in the Fig. 40 what-if: band [Hz] and damping ratio
SIM09_DAMPED = ((30.5, 31.0), 0.05)


def _fig40_loop(opts: dict, **changes) -> OperatingLoop:
    loop = OperatingLoop(control_hz=float(opts["control_hz"]), substeps=int(opts["substeps"]),
                         stability_cutoff_hz=float(opts["stability_cutoff_hz"]), gain_margin=float(opts["gain_margin"]))
    return dataclasses.replace(loop, **changes)


def _mirror_share(model_path: str, fe, modes: np.ndarray) -> float:
    """The smallest share of the kinetic energy in the mirrors (central mirror and petals) among the FE
    ``modes`` (0-based), from the model folder's lumped grid masses (``model info``'s energy shares)."""
    comp = load_components(Path(model_path).parent / COMPONENTS_FILE)
    mass = comp["grid_mass"][np.searchsorted(comp["grid_ids"], fe.grid_ids)]
    shares = energy_shares(fe.modes.grid_shapes, mass, fe.grid_component)
    mirrors = [i for i, n in enumerate(COMPONENTS) if category_of(n) == "mirrors"]
    return float(shares[modes][:, mirrors].sum(axis=1).min())


def sim09_stiff_numbers(model_path: str, fe, out: Path) -> dict:
    """Simulation 9's Fig. 40 study on the stiffened standard model (noise levels 0-3, the study's options; the
    eigenvalue cache in ``out``), the error at the end of the worst step of level 0's loop decomposed into damped
    oscillations (experiments.substep_residual, experiments.error_poles) beside the loop's nearest closed-loop
    pole, the same loop with the petal-mirror modes of SIM09_DAMPED damped, and with other shaping and
    sub-steps (SIM09_LOOPS)."""
    data = yaml.safe_load((STUDIES / "sim09_identification_noise_10khz.yaml").read_text())
    opts = data["options"]
    ident = IdentifyOptions(progress=False, commands=int(opts["commands"]), seed=int(opts["seed"]))
    study_opts = NoiseStudyOptions(levels=tuple(int(x) for x in opts["levels"]), identify=ident,
                                   reference_steps=int(opts["reference_steps"]),
                                   precision_steps=int(opts["precision_steps"]),
                                   precision_amplitude_m=float(opts["precision_amplitude_m"]), progress=False)
    loop = _fig40_loop(opts)
    fig40, fig39, stability = noise_study_at(model_path, out / "sim09-stiff", study_opts, loop,
                                             cache=out / "sim09-stiff" / STABILITY_CACHE)
    values = {"stiff_scale": f"{stability.scale:g}", "stiff_stable": "stable" if stability.stable else "unstable"}
    for r4, r in zip(fig39.levels, fig40.levels if fig40 is not None else (), strict=False):
        e = np.asarray(r.precision.max_error_m) * 1e9
        values.update({f"level{r.level}_max_nm": f"{e.max():.4g}", f"level{r.level}_first_nm": f"{e[0]:.4g}",
                       f"level{r.level}_last_nm": f"{e[-1]:.4g}", f"level{r.level}_fig39_nm": _nm(np.max(r4.max_error_m))})
    step_s = 0.5   # the command step of simulation 9's precision histories (experiments.substep_precision)
    kw = {"amplitude_m": float(opts["precision_amplitude_m"]), "steps": int(opts["precision_steps"]),
          "seed": int(opts["seed"]), "step_s": step_s}
    run = experiments.substep_residual(model_path, loop, decimate=2, **kw)
    t, e = run.time_s, run.error_m
    j = step_of(t, step_s, run.max_error_m.size)
    k = int(np.argmax(run.max_error_m))
    window = (j == k) & (t - k * step_s >= 0.8 * step_s)
    poles = experiments.error_poles(e[window], t[1] - t[0], order=16, components=6)
    osc = [p for p in poles if p.frequency_hz > 1.0]
    main = osc[0]
    values.update({"worst_step": k + 1, "worst_nm": _nm(run.max_error_m[k]), "worst_actuator": main.actuator,
                   "worst_group": int(fe.actuators.group[int(np.argmax(np.abs(e[window]).max(axis=0)))]),
                   "static_nm": _nm(np.abs(e[window].mean(axis=0)).max()),
                   "ring_hz": f"{main.frequency_hz:.3g}", "ring_decay": f"{main.decay_per_s:.2g}",
                   "ring_amp_nm": _nm(main.amplitude_m),
                   "others": "; ".join(f"{p.frequency_hz:.3g} Hz, {_nm(p.amplitude_m)} nm" for p in osc[1:4])})
    setup = load_setup(model_path)
    dt, config = operating_at_scale(loop, step_s, stability.scale)
    mirror = MirrorController(config, dt, np.random.default_rng(0), fe.actuators.group,
                              stiffness_n_per_m=setup.k_true_n_per_m)
    s, _ = experiments.loop_poles(setup.modal, mirror)
    near = s[int(np.argmin(np.abs(s - complex(-main.decay_per_s, 2 * np.pi * main.frequency_hz))))]
    values.update({f"ring_loop_{key}": v for key, v in _pole(near).items()})
    band, zeta = SIM09_DAMPED
    _, idx = experiments.damped_modes(setup.modal, band, zeta)
    f = setup.modal.omega[idx] / (2 * np.pi)
    fe_modes = setup.modal.mode_numbers[idx] - 1
    damped = experiments.substep_residual(model_path, loop, modal_change=lambda m: experiments.damped_modes(
        m, band, zeta)[0], **kw).max_error_m * 1e9
    values.update({"damped_n": idx.size, "damped_band": f"{f.min():.4g}–{f.max():.4g}", "damped_zeta": f"{zeta:g}",
                   "damped_share": f"{_mirror_share(model_path, fe, fe_modes):.2f}",
                   "damped_max_nm": f"{damped.max():.4g}", "damped_first_nm": f"{damped[0]:.4g}"})
    for key, (shaping, substeps) in SIM09_LOOPS.items():
        other = _fig40_loop(opts, shaping_hz=loop.shaping_for(step_s) if shaping is None else shaping,
                            substeps=substeps)
        r = experiments.substep_precision(model_path, other, scale=stability.scale, **kw) * 1e9
        values.update({f"{key}_max_nm": f"{r.max():.4g}", f"{key}_hz": f"{other.shaping_for(step_s):g}"})
    values["fast_hz"] = f"{loop.shaping_for(step_s):g}"
    return values


#: Control-limit trials: (label, command rate [Hz], control frequency [Hz], overrides)
LATE = {"controller.delay_fraction": 0.99, "controller.extrapolation": False}
LIMIT_TRIALS = (("study_2hz", 2.0, 2800.0, {}), ("study_1hz", 1.0, 1600.0, {}), ("guide_2hz", 2.0, 2080.0, {}),
                ("guide_1hz", 1.0, 2080.0, {}), ("at_2hz", 2.0, 1440.0, {}), ("below_2hz", 2.0, 1400.0, {}),
                ("at_1hz", 1.0, 1520.0, {}), ("below_1hz", 1.0, 1480.0, {}), ("late_2hz", 2.0, 1440.0, LATE),
                ("late_study_2hz", 2.0, 2800.0, LATE))


def control_limit_numbers(fe, done: dict | None = None) -> dict:
    """Control-limit trials of simulation 1's step (8 s each, as the search runs them) on the standard model: the
    study's two limits (Table 2's 2800 Hz column with 2 Hz command steps, its 1600 Hz column with 1 Hz), 2080 Hz
    (above the stability guide's limit) with both, lower frequencies, and 1440 Hz and 2800 Hz with the longest
    delay the model takes (0.99 of a sample, no eq. (63) compensation); ``done``: trials already measured."""
    study = STUDIES / "sim01_step.yaml"
    r = load_study_file(study).variants[0][1].reduction
    model = modal_model(fe, cutoff_hz=r.cutoff_hz, damping=r.damping, residualize=r.residualize)
    out = dict(done or {})
    for label, command_hz, control_hz, over in LIMIT_TRIALS:
        if f"{label}_nm" in out:
            continue
        t = experiments.limit_trial(study, fe, model, control_hz, command_hz, over)
        out.update({f"{label}_hz": f"{control_hz:g}", f"{label}_nm": "diverged" if t.source == "diverged" else
                    f"{t.error_m * 1e9:.4g} nm", f"{label}_meets": "meets" if t.meets else "fails",
                    f"{label}_steps": t.steps})
    return out


def disagreements(campaign: dict, verdicts: list[dict]) -> list[str]:
    """Rows of the disagreeing (or unavailable) statements, each with the section that explains it."""
    lines = ["| study | case | statement (source) | study | we get | agree | explained by |",
             "|---|---|---|---|---|---|---|"]
    for s in campaign["studies"]:
        study = StudyOutcome.from_json(s)
        for check, value, other, agree in study.checks:
            if agree is True:
                continue
            unit = {**NOISE_METRICS, **METRICS}.get(check.metric, ("-",))[0]
            got = format_value(value) + ("" if unit == "-" or not isinstance(value, float) else f" {unit}")
            got += "" if not check.relation else f" vs {format_value(other)}"
            v = verdict_for(study.name, check.claim, verdicts)
            link = "–" if v is None else f"[{v['title']}](#{v['id']})"
            lines.append(f"| {study.name} | {check.variant or '–'} | {check.claim} ({check.source}) | "
                         f"{expected_text(check)} | {got} | {'n/a' if agree is None else 'no'} | {link} |")
    return lines


def page(campaign: dict, verdicts: list[dict], numbers: dict[str, dict]) -> str:
    checks = [c["agree"] for s in campaign["studies"] for c in s["checks"]]
    settings = campaign.get("settings", {})
    lines = [
        "# The campaign's disagreements and their verdicts", "",
        "Written by `python benchmarks/validate_campaign.py --campaign OUT/campaign.json [--campaign "
        "OUT2/campaign.json] --models DIR` (rerun it to regenerate this page) from the result of `activemirror "
        "campaign --model-dir <model folder> --out OUT` (a second campaign's studies replace the first's) and the "
        "verdicts in `studies/campaign/verdicts.yaml`; the experiments behind the verdicts "
        "(`activemirror.studies.campaign.experiments`) rerun on the coarse reference model, and those that need "
        "the study's own model on the campaign's standard models (`--models`: `model-standard` and "
        "`model-standard-stiffened`, built by `activemirror model build --preset standard [--hinge stiffened]`). "
        "The campaign report's \"explained by\" column links each disagreement to its section here.", "",
        f"Campaign: preset {settings.get('preset', '?')}, plant {settings.get('plant', '?')}"
        + (", quick mode (coarse model, few steps: the numbers test the tool)" if settings.get("quick") else "")
        + "".join(f"; {', '.join(m['studies'])} from a campaign run on the model folder's "
                  f"{'baseline and stiffened models' if i else 'models'}"
                  for i, m in enumerate(campaign.get("merged_from", [])) if i)
        + f". Statements checked: {len(checks)}; agree {sum(a is True for a in checks)}, disagree "
        f"{sum(a is False for a in checks)}, not available {sum(a is None for a in checks)}.", "",
        "## Statements that disagree", "", *disagreements(campaign, verdicts), "",
        "Kinds of verdict: *defect fixed* (with its regression test), *defect detected* (the tool now warns), "
        "*model difference* (named and sized), *metric* (the check reads something else than the statement is "
        "about), *what-if* (a row of ours the study does not claim), *open* (not examined yet).", "",
    ]
    for v in verdicts:
        values = numbers.get(v.get("experiment") or "", {})
        if v.get("experiment") and not values:  # its runs are not in this campaign result
            lines += [f'## <a id="{v["id"]}"></a>{v["title"]}', "", f"**Kind:** {v['kind']}.", "",
                      f"**Hypothesis.** {v['hypothesis']}", "", "*This campaign result has not the runs it reads.*", ""]
            continue
        lines += [f'## <a id="{v["id"]}"></a>{v["title"]}', "", f"**Kind:** {v['kind']}.", "",
                  f"**Hypothesis.** {v['hypothesis'].format(**values)}", ""]
        if v.get("result"):
            lines += [f"**Experiment.** {v['result'].format(**values)}", ""]
        lines += [f"**Verdict.** {v['verdict'].format(**values)}", ""]
    return "\n".join(lines)


def merge_campaigns(campaigns: list[tuple[Path, dict]]) -> tuple[dict, dict]:
    """One campaign of several (``(folder, campaign.json data)``, later ones replacing an earlier one's studies)
    and the folder each study ran in."""
    studies, dirs, settings = {}, {}, []
    for folder, data in campaigns:
        for s in data["studies"]:
            studies[s["name"]] = s
            dirs[s["name"]] = folder
        settings.append(data.get("settings", {}))
    merged = dict(campaigns[0][1])
    merged["studies"] = list(studies.values())
    if len(campaigns) > 1:
        merged["merged_from"] = [{"studies": sorted(n for n, d in dirs.items() if d == folder), **st}
                                 for (folder, _), st in zip(campaigns, settings, strict=True)]
    return merged, dirs


def _standard_model(models: Path, tag: str) -> str | None:
    """``models/model-<tag>/femodel.h5`` (or ``models/femodel.h5`` for the baseline) if it is there."""
    for path in (models / f"model-{tag}" / FEMODEL_FILE, models / FEMODEL_FILE if tag == "standard" else None):
        if path is not None and path.is_file():
            return str(path)
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", type=Path, required=True, action="append", metavar="JSON",
                    help="OUT/campaign.json of a campaign; repeat it to merge campaigns (later studies replace "
                    "earlier ones)")
    ap.add_argument("--model-dir", type=Path, default=Path("results/validation"), metavar="DIR",
                    help="where the coarse reference model is built or reused (default results/validation)")
    ap.add_argument("--models", type=Path, metavar="DIR",
                    help="the campaign's standard models, model-standard and model-standard-stiffened (default: the "
                    "first campaign's --model-dir); the experiments on them are left out where a model is missing")
    ap.add_argument("--out", type=Path, default=PAGE, metavar="PAGE", help="the page to write")
    ap.add_argument("--numbers", type=Path, metavar="JSON",
                    help="keep the experiments' numbers in this file: those it holds are read, the others measured "
                    "and added")
    ap.add_argument("--only", nargs="+", metavar="KEY",
                    help="measure only these experiments (those the numbers file lacks are then left out)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    campaign, dirs = merge_campaigns([(c.parent, json.loads(c.read_text())) for c in args.campaign])
    verdicts = load_verdicts()
    numbers = json.loads(args.numbers.read_text()) if args.numbers is not None and args.numbers.is_file() else {}
    path = build_reference_model("coarse", out_dir=args.model_dir / "model-coarse-baseline", figures=False)
    fe = load_femodel(path)
    models = args.models or Path(campaign.get("settings", {}).get("model_dir", "-"))
    base, stiff = _standard_model(models, "standard"), _standard_model(models, "standard-stiffened")
    loaded = {}

    def standard(p):
        if p not in loaded:
            loaded[p] = load_femodel(p)
        return loaded[p]

    measure = {"drift": lambda: drift_numbers(fe),
               "sim08": lambda: sim08_numbers(str(path), args.model_dir / "campaign-sim08"),
               "attitude": lambda: attitude_numbers(fe), "sim07": lambda: sim07_numbers(fe),
               "sim03": lambda: sim03_numbers(str(path), args.model_dir / "campaign-sim03")}
    if stiff is not None:
        measure["stiffened"] = lambda: stiffened_run_numbers(stiff, standard(stiff), args.model_dir / "campaign-stiff")
        measure["sim05_tail"] = lambda: sim05_tail_numbers(stiff, standard(stiff))
    if base is not None:
        measure["los"] = lambda: los_run_numbers(base, standard(base), args.model_dir / "campaign-los")
    if base is not None and stiff is not None:
        measure["sim09_10khz"] = lambda: sim09_numbers(base, stiff)
    if stiff is not None:
        measure["sim09_stiff"] = lambda: sim09_stiff_numbers(stiff, standard(stiff), args.model_dir / "campaign-sim09")
    if base is not None:
        measure["control_limit"] = lambda: control_limit_numbers(standard(base))
    if "control_limit" in numbers and any(f"{t[0]}_nm" not in numbers["control_limit"] for t in LIMIT_TRIALS):
        done = numbers.pop("control_limit")  # trials added since: the others are kept
        measure["control_limit"] = lambda: control_limit_numbers(standard(base), done)
    for key, run in measure.items():  # what the numbers file already holds is kept
        if key not in numbers and (args.only is None or key in args.only):
            numbers[key] = run()
            if args.numbers is not None:  # kept as each experiment finishes
                atomic_write_text(args.numbers, json.dumps(numbers, indent=1))
    numbers["static_force"] = numbers["clipped"] = static_force_numbers(dirs)
    if base is not None:
        sim02 = _result(dirs, "sim02_random_2um", "sim02_random_2um")
        if sim02 is not None:
            numbers["static_force"].update(sim02_step_numbers(sim02, standard(base)))
        if "los" in numbers:
            numbers["los"] = {**numbers["los"], **los_result_numbers(dirs, standard(base))}
    if "stiffened" in numbers:
        numbers["stiffened"] = {**numbers["stiffened"], **stiffened_result_numbers(dirs),
                                **(los_result_numbers(dirs, standard(base)) if base is not None else {})}
    if "stiffened" not in numbers:  # the sim05 verdict reads both experiments
        numbers.pop("sim05_tail", None)
    if "sim05_tail" in numbers:
        n5 = {**numbers["stiffened"], **numbers["sim05_tail"]}
        n5["tail_after_frac"] = f"{float(n5['tail_settle']) - float(n5['tail_end']):.2g}"
        numbers["sim05_tail"] = n5
    if "sim09_stiff" not in numbers:  # the sim09 verdict reads both experiments
        numbers.pop("sim09_10khz", None)
    if "sim09_10khz" in numbers:
        n9 = numbers["sim09_10khz"]
        n9["ratio"] = f"{float(n9['base_max_nm']) / float(n9['stiff_max_nm']):.2g}"
        numbers["sim09_10khz"] = n9 = {**n9, **numbers.get("sim09_stiff", {})}
        if "level3_max_nm" in n9:
            n9["level_gap_nm"] = f"{float(n9['level3_max_nm']) - float(n9['level0_max_nm']):.3g}"
    atomic_write_text(args.out, page(campaign, verdicts, numbers))
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
