"""Writes docs/validation/campaign.md: the campaign's disagreements with the study, each with its verdict.

Reads a campaign result (``OUT/campaign.json`` of ``activemirror campaign --out OUT``, the standard model for
the study's statements) and the verdicts file ``studies/campaign/verdicts.yaml``; reruns the experiments behind
the verdicts (:mod:`activemirror.studies.campaign.experiments`) on the coarse reference model and fills their
numbers into the verdicts' text. The page lists every disagreeing statement with the section that explains it
(the anchors the campaign report's "explained by" column links to), then one section per verdict.

Usage: python benchmarks/validate_campaign.py --campaign OUT/campaign.json [--model-dir DIR] [--out PAGE]
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import numpy as np

from activemirror.atomic import atomic_write_text
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reference import build_reference_model
from activemirror.studies.campaign import experiments
from activemirror.studies.campaign.cases import StudyOutcome
from activemirror.studies.campaign.report import (
    NOISE_METRICS,
    expected_text,
    format_value,
    load_verdicts,
    verdict_for,
)
from activemirror.studies.engine.metrics import METRICS
from activemirror.studies.engine.recorder import read_results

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
                     ("sim06_chess_square", "sim06_chess_square_saturated"))


def static_force_numbers(out_dir: Path) -> dict:
    """From the campaign's own result files: the peak static force K̄·p of the commands (the check before the
    run), its command step, and that step's end-of-step error against the others' and the saturated steps."""
    values = {}
    for study, case in STATIC_FORCE_RUNS:
        path = out_dir / study / "results" / f"{case}.h5"
        if not path.is_file():
            return {}
        r = read_results(path)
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
        "Written by `python benchmarks/validate_campaign.py --campaign OUT/campaign.json` (rerun it to regenerate "
        "this page) from the result of `activemirror campaign --model-dir <model folder> --out OUT` and the "
        "verdicts in `studies/campaign/verdicts.yaml`; the experiments behind the verdicts "
        "(`activemirror.studies.campaign.experiments`) rerun on the coarse reference model. The campaign report's "
        "\"explained by\" column links each disagreement to its section here.", "",
        f"Campaign: preset {settings.get('preset', '?')}, plant {settings.get('plant', '?')}"
        + (", quick mode (coarse model, few steps: the numbers test the tool)" if settings.get("quick") else "")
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
                  f"**Hypothesis.** {v['hypothesis']}", ""]
        if v.get("result"):
            lines += [f"**Experiment.** {v['result'].format(**values)}", ""]
        lines += [f"**Verdict.** {v['verdict']}", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", type=Path, required=True, metavar="JSON", help="OUT/campaign.json of a campaign")
    ap.add_argument("--model-dir", type=Path, default=Path("results/validation"), metavar="DIR",
                    help="where the coarse reference model is built or reused (default results/validation)")
    ap.add_argument("--out", type=Path, default=PAGE, metavar="PAGE", help="the page to write")
    ap.add_argument("--numbers", type=Path, metavar="JSON",
                    help="keep the experiments' numbers in this file: those it holds are read, the others measured "
                    "and added")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    campaign = json.loads(args.campaign.read_text())
    verdicts = load_verdicts()
    numbers = json.loads(args.numbers.read_text()) if args.numbers is not None and args.numbers.is_file() else {}
    path = build_reference_model("coarse", out_dir=args.model_dir / "model-coarse-baseline", figures=False)
    fe = load_femodel(path)
    measure = {"drift": lambda: drift_numbers(fe),
               "sim08": lambda: sim08_numbers(str(path), args.model_dir / "campaign-sim08"),
               "attitude": lambda: attitude_numbers(fe), "sim07": lambda: sim07_numbers(fe),
               "sim03": lambda: sim03_numbers(str(path), args.model_dir / "campaign-sim03")}
    for key, run in measure.items():  # what the numbers file already holds is kept
        if key not in numbers:
            numbers[key] = run()
    if args.numbers is not None:
        atomic_write_text(args.numbers, json.dumps(numbers, indent=1))
    numbers["static_force"] = numbers["clipped"] = static_force_numbers(args.campaign.parent)
    atomic_write_text(args.out, page(campaign, verdicts, numbers))
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
