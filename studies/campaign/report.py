"""The campaign report: one markdown file (PNG figures beside it) comparing each result with the study.

The first table lists every statement of the study that a campaign file checks, what the study says, what this
run gives, whether they agree ("yes", "no", or "n/a" when the run failed; "n/a (unstable loop)" when the
loop was found unstable before its run and not simulated) and, for a disagreement, the section of
``docs/validation/campaign.md`` that explains it (:data:`VERDICTS`, :func:`verdict_for`). Then one section per study: its runs (summary rows,
each case's notes: the gains run, the sensor range left, ...) and figures, and the simulations not covered yet.
"""

from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import yaml

from activemirror.atomic import atomic_write_text
from activemirror.studies.engine import figures
from activemirror.studies.engine.metrics import METRICS

__all__ = ["NOISE_METRICS", "write_report", "expected_text", "format_value", "VERDICTS", "VALIDATION_PAGE",
           "load_verdicts", "verdict_for", "explained_by"]

logger = logging.getLogger(__name__)

#: Metrics of an identification-noise level (besides :data:`~.metrics.METRICS` names) [unit, description].
NOISE_METRICS = {
    "stiffness_frobenius_pct": ("%", "‖K̄_I − K̄‖_F / ‖K̄‖_F of the identified stiffness (eq. (102))"),
    "stiffness_diagonal_max_pct": ("%", "largest |error| of a diagonal term of K̄_I"),
    "eq68_floor_nm": ("nm", "static floor that K̄_I's error alone leaves, eq. (68) over the history (n sub-steps: "
                      "iterated n times per step)"),
    "fig39_error_end_nm": ("nm", "max_error_end_nm of the same K̄_I in the Table 2 loop at 4 kHz without sub-steps "
                           "(Fig. 39), beside a run with options control_hz / substeps (Fig. 40)"),
    "gain_scale": ("-", "Fig. 40 loop: its K_P over Table 2's 4 kHz 1000 N/m (× on K_P, K_Da, K_D2a with gains: "
                   "stability; studies.noise_substeps)"),
    "loop_spectral_radius": ("-", "Fig. 40 loop: max |z| of its discrete closed loop at the gains run (< 1: stable)"),
    "loop_pole_hz": ("Hz", "Fig. 40 loop: frequency of the pole with that |z|"),
    "gain_margin_met": ("-", "Fig. 40 loop: also stable at gain_margin × the gains run"),
    "stability_cutoff_hz": ("Hz", "Fig. 40 loop: modes above it residualized in the eigenvalue check"),
}

#: The verdicts on the campaign's disagreements (one entry per section of :data:`VALIDATION_PAGE`).
VERDICTS = Path(__file__).with_name("verdicts.yaml")
#: The validation page those sections are on (written by ``benchmarks/validate_campaign.py``).
VALIDATION_PAGE = "docs/validation/campaign.md"


def load_verdicts(path: Path = VERDICTS) -> list[dict]:
    """The entries of the verdicts file: ``id`` (the page's anchor), ``title``, ``kind``, ``rows`` (``study`` and
    a ``claim`` prefix each), ``experiment``, ``hypothesis``, ``result``, ``verdict``."""
    return list(yaml.safe_load(Path(path).read_text())["verdicts"])


def verdict_for(study: str, claim: str, verdicts: list[dict]) -> dict | None:
    """The first verdict whose rows name ``study`` and a prefix of ``claim``, or None."""
    for v in verdicts:
        for row in v.get("rows") or ():
            if row["study"] == study and claim.startswith(row["claim"]):
                return v
    return None


def explained_by(study: str, claim: str, agree, verdicts: list[dict]) -> str:
    """The "explained by" cell: a link to the verdict's section for a disagreement (or a missing value), else –."""
    v = None if agree is True else verdict_for(study, claim, verdicts)
    return "–" if v is None else f"[{v['title']}]({VALIDATION_PAGE}#{v['id']})"


_FIGURES = (("shape", "commanded mirror shape"), ("response", "response"), ("step_error", "maximum error per step"),
            ("forces", "feedforward vs PD²"), ("control_force", "control force"), ("los", "line of sight"),
            ("surface", "settled mirror-surface error of the worst step, top view"))


def format_value(value) -> str:
    """A metric as text (4 significant digits; booleans as yes/no)."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def _unit(metric: str) -> str:
    """Unit of a check's metric: :data:`~.metrics.METRICS`, else the identification-noise metrics."""
    return METRICS.get(metric, NOISE_METRICS.get(metric, ("-",)))[0]


def expected_text(check) -> str:
    """What the study says, as a test on the metric (e.g. ``<= 200 nm``)."""
    unit = _unit(check.metric)
    unit = "" if unit == "-" else f" {unit}"
    if check.max is not None:
        return f"≤ {check.max:g}{unit}"
    if check.min is not None:
        return f"≥ {check.min:g}{unit}"
    if check.between is not None:
        return f"{check.between[0]:g}–{check.between[1]:g}{unit}"
    if check.is_ is not None:
        return "yes" if check.is_ else "no"
    rel = {"<": "<", ">": ">", "~": "≈"}[check.relation]
    other = f"{check.other_metric}" + (f" of {check.other_variant}" if check.other_variant else "")
    tol = f" (± {check.tolerance:g}{unit})" if check.relation == "~" else ""
    return f"{rel} {other}{tol}"


def _agree(flag, status: str = "ok") -> str:
    if flag is None:
        return "n/a (unstable loop)" if status == "unstable" else "n/a"
    return "**yes**" if flag else "**no**"


def _case_status(outcome, variant: str | None) -> str:
    """Status of the case a check reads (``ok`` when the check reads no single case or the case is absent)."""
    return next((c.status for c in outcome.cases if variant and c.variant == variant), "ok")


def _check_rows(outcomes, verdicts: list[dict] | None = None) -> list[str]:
    verdicts = load_verdicts() if verdicts is None else verdicts
    lines = ["| study | case | statement (source) | study | we get | agree | explained by |",
             "|---|---|---|---|---|---|---|"]
    for o in outcomes:
        for check, value, other, agree in o.checks:
            unit = _unit(check.metric)
            status = _case_status(o, check.variant)
            got = format_value(value) + ("" if unit == "-" or value is None or isinstance(value, bool) else f" {unit}")
            if status == "unstable" and value is None:
                got = "not simulated: the loop is unstable"
            if check.relation:
                got += f" vs {format_value(other)}"
            lines.append(f"| {o.name} | {check.variant or '–'} | {check.claim} ({check.source}) | "
                         f"{expected_text(check)} | {got} | {_agree(agree, status)} | "
                         f"{explained_by(o.name, check.claim, agree, verdicts)} |")
    return lines


_CASE_COLUMNS = ("max_error_end_nm", "surface_rms_nm", "surface_pv_nm", "wavefront_rms_nm", "strehl_min",
                 "max_error_unsaturated_nm", "settle_fraction_max", "max_force_n", "saturated", "force_central_n",
                 "force_outer_petal_n", "tracking_rms_nm", "los_all_nm", "los_settled_nm", "attitude_max_rad",
                 "torque_max_nm", "command_steps", "wall_per_simulated_s")


def _case_table(outcome) -> list[str]:
    head = "| case | status | " + " | ".join(f"{c} [{METRICS[c][0]}]" for c in _CASE_COLUMNS) + " |"
    lines = [head, "|" + "---|" * (len(_CASE_COLUMNS) + 2)]
    for c in outcome.cases:
        cells = [format_value(c.metrics.get(k)) for k in _CASE_COLUMNS] if c.status == "ok" else [""] * len(_CASE_COLUMNS)
        lines.append(f"| {c.name} | {c.status} | " + " | ".join(cells) + " |")
    for c in outcome.cases:
        if c.status != "ok":
            lines.append(f"\n**{c.name} {c.status}:** {c.error}")
        elif c.notes:
            lines.append(f"\n*{c.name}:* {c.notes}")
    return lines


def _figure_links(out_dir: Path, outcome) -> list[str]:
    lines = []
    for c in outcome.cases:
        for stem, what in _FIGURES:
            path = out_dir / outcome.name / "figures" / f"{c.name}_{stem}.png"
            if path.is_file():
                lines.append(f"![{c.name}: {what}]({path.relative_to(out_dir).as_posix()})")
    return lines


def _precision_figure(out_dir: Path, outcomes) -> str | None:
    names, values = [], []
    for o in outcomes:
        for c in o.cases:
            if c.status == "ok" and not math.isnan(c.metrics.get("max_error_end_nm", float("nan"))):
                names.append(c.name)
                values.append(c.metrics["max_error_end_nm"])
    if not names:
        return None
    fig, ax = plt.subplots(figsize=(7, 0.3 * len(names) + 1.2))
    y = np.arange(len(names))
    ax.barh(y, values, color=["C2" if v <= 200 else "C3" for v in values])
    ax.axvline(200, color="k", ls=":", label="±200 nm (§11)")
    ax.set_xscale("log")
    ax.set(yticks=y, yticklabels=names, xlabel="max end-of-step error [nm]", title="precision per case")
    ax.invert_yaxis()
    ax.legend(fontsize=7)
    fig.tight_layout()
    figures.save(fig, out_dir / "figures" / "precision.png")
    return "figures/precision.png"


def write_report(out_dir: Path, outcomes, *, settings: dict, not_yet: dict, wall_s: float) -> Path:
    """Write ``report.md`` and ``campaign.json`` (atomically) for the studies done so far; return the report path."""
    out_dir = Path(out_dir)
    n = [a for o in outcomes for *_, a in o.checks]
    lines = [
        "# activemirror reference campaign (study §11)", "",
        f"Generated {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}; "
        + ", ".join(f"{k}: {v}" for k, v in settings.items()) + f"; wall time {wall_s:.0f} s.", "",
        f"Statements checked: {len(n)}; agree {sum(a is True for a in n)}, disagree {sum(a is False for a in n)}, "
        f"not available {sum(a is None for a in n)}.", "",
    ]
    if settings.get("quick"):
        lines += ["**Quick mode**: coarse model, few command steps. The numbers test the tool; they are not the "
                  "study's conditions, so disagreements here say little about the design.", ""]
    lines += ["## The study's statements against our results", "", *_check_rows(outcomes), ""]
    fig = _precision_figure(out_dir, outcomes)
    if fig:
        lines += [f"![precision per case]({fig})", ""]
    for o in outcomes:
        lines += [f"## {o.title or o.name}", "", f"Reference: {o.reference}. Results in `{o.name}/`.", "",
                  *_case_table(o), "", *_figure_links(out_dir, o), ""]
    if not_yet:
        lines += ["## Not yet in the campaign", ""] + [f"- **{k}**: {v}" for k, v in not_yet.items()] + [""]
    lines += ["## Metrics", ""] + [f"- `{k}` [{u}]: {d}" for k, (u, d) in METRICS.items()] + [""]
    path = out_dir / "report.md"
    atomic_write_text(path, "\n".join(lines))
    atomic_write_text(out_dir / "campaign.json", json.dumps({"settings": settings, "wall_s": wall_s,
                                                         "studies": [o.to_json() for o in outcomes],
                                                         "not_yet": not_yet}, indent=1, default=str))
    logger.info("campaign report %s (%d studies)", path, len(outcomes))
    return path
