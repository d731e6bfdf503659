"""The ``tune-gains`` command: the PD² gain tuning of :mod:`activemirror.studies.engine.tuning` on a study.

§7's Ziegler–Nichols start from the ultimate gain, then a seeded Monte Carlo on ``J = e_end / 200 nm + s_max``
(the tuning itself, its objective and its stability check are in :mod:`~activemirror.studies.engine.tuning`);
here the problem is built from a study file (its modal model, controller and history: :func:`problem_from_study`)
and the results are written (atomic): ``tune_gains.json``/``.md``/``.png``, rewritten every 30 s while the
samples run (``complete: false``; ``--resume`` goes on from them).  A study that wants its gains chosen before
its run says ``controller.gains: auto`` (:mod:`activemirror.studies.setup.gains`).  Rationale and limits:
``docs/design/controller-design.md``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import time
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from activemirror.atomic import atomic_write, atomic_write_text
from activemirror.errors import ConfigError
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.studies.engine.tuning import (
    TOLERANCE_M,  # §11: ±200 nm at the end of each command step
    Sample,
    TuneResult,
    TuneSettings,
    TuningProblem,
    objective,
    tune_gains,
    zn_pd_gains,
)
from activemirror.studies.setup.config import apply_overrides
from activemirror.studies.setup.study import attitude_on, make_controllers, make_history

__all__ = ["TuneSettings", "TuningProblem", "Sample", "TuneResult", "zn_pd_gains", "objective", "tune_gains",
           "problem_from_study", "write_tune_gains", "run_tune_gains", "TOLERANCE_M"]

logger = logging.getLogger(__name__)


def problem_from_study(study, fe, *, steps: int | None = None) -> TuningProblem:
    """The tuning problem of a study: its modal engine, its controller (any ``control_hz``), its history."""
    if study.plant != "modal":
        raise ConfigError(f"tune-gains runs on the modal engine (study plant = {study.plant!r})")
    if steps is not None:
        study = apply_overrides(study, {"history.steps": steps}, source="tune-gains")
    r = study.reduction
    model = modal_model(fe, cutoff_hz=r.cutoff_hz, damping=r.damping, residualize=r.residualize)
    history = make_history(study.history, fe)
    mirror, _ = make_controllers(study.controller, fe, history.step_s)
    return TuningProblem(model, mirror.config, mirror.dt, np.asarray(fe.actuators.group), mirror.stiffness, history,
                         study.controller.seed, attitude_on(study.controller, fe))


def _table(result: TuneResult, name: str, settings: TuneSettings) -> str:
    def row(label, s):
        return (f"| {label} | {s.kp:.4g} | {s.kda:.4g} | {s.kd2a:.3g} | {s.error_m * 1e9:.1f} | "
                f"{s.settle_fraction:.3f} | {s.objective:.4g} |")

    done = result.samples[1:]
    accepted = sum(s.accepted for s in done)
    cpu = np.median([s.cpu_s for s in done]) if done else math.nan
    partial = "" if len(done) >= settings.samples else f" (**stopped early**: {len(done)} of {settings.samples} run)"
    own = [] if result.study_gains is None else [row("study gains (Table 2 at 4 kHz)", result.study_gains)]
    return "\n".join([
        f"# PD² gain tuning: {name}", "",
        f"Ziegler–Nichols (§7): ultimate gain K_u = {result.ultimate_kp_n_per_m:.4g} N/m, period T_u = "
        f"{result.ultimate_period_s:.4g} s; PD rule K_P = 0.8 K_u, K_Da = K_P T_u/8. Monte Carlo: "
        f"{len(done)} samples{partial} (seed {settings.seed}, initial σ = {settings.sigma}, one-fifth rule), "
        f"{accepted} accepted, median {cpu:.3g} CPU s per sample. "
        "Objective J = e_end / 200 nm + s_max (lower is better; below 2: every step within ±200 nm).", "",
        "| gains | K_P [N/m] | K_Da [N s/m] | K_D2a [N s²/m] | e_end [nm] | s_max | J |", "|---|---|---|---|---|---|---|",
        *own, row("Ziegler–Nichols start", result.start), row("Monte Carlo best", result.best), ""])


def _figure(result: TuneResult, path: Path) -> None:
    matplotlib.use("Agg")

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    finite = [s for s in result.samples if math.isfinite(s.objective)]
    a.semilogy([s.index for s in finite], [s.objective for s in finite], "o", ms=3, label="sample")
    best = [result.start]
    for s in result.samples[1:]:
        if s.accepted:
            best.append(s)
    a.step([s.index for s in best] + [len(result.samples) - 1], [s.objective for s in best] + [best[-1].objective],
           where="post", label="best so far")
    a.set(xlabel="Monte Carlo sample", ylabel="J = e_end/200 nm + s_max", title="objective")
    a.legend(fontsize=8)
    b.loglog([s.kp for s in finite], [s.kda for s in finite], ".", color="0.6")
    b.loglog([s.kp for s in best], [s.kda for s in best], "o-", label="accepted")
    b.set(xlabel="K_P [N/m]", ylabel="K_Da [N s/m]", title="gains (first point: Ziegler–Nichols)")
    b.legend(fontsize=8)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    plt.close(fig)


def write_tune_gains(result: TuneResult, name: str, settings: TuneSettings, out_dir: Path,
                     extra: dict | None = None, *, figure: bool = True) -> dict[str, Path]:
    """Write ``tune_gains.json``, ``tune_gains.md`` and (``figure``) ``tune_gains.png`` under ``out_dir``
    (atomically); ``complete`` in the JSON says whether every sample of ``settings`` is in."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {k: out_dir / f"tune_gains.{k}" for k in ("json", "md", "png")}
    data = {"name": name, "settings": dataclasses.asdict(settings), "tolerance_m": TOLERANCE_M,
            "objective": "e_end / 200 nm + s_max", "rule": "Ziegler-Nichols PD: K_P = 0.8 K_u, K_Da = K_P T_u / 8",
            "complete": len(result.samples) > settings.samples, **(extra or {}), **result.to_json()}
    atomic_write_text(paths["json"], json.dumps(data, indent=1, default=str))
    atomic_write_text(paths["md"], _table(result, name, settings))
    if figure:
        _figure(result, paths["png"])
    return paths


def _resume_key(study, settings: TuneSettings, steps: int | None) -> str:
    """What a previous run must share to be continued: the study, the settings but ``samples``, the steps."""
    text = json.dumps({"study": dataclasses.asdict(study), "steps": steps,
                       "settings": dataclasses.asdict(dataclasses.replace(settings, samples=0))},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _previous(path: Path, key: str) -> TuneResult | None:
    """The result in ``path`` (``tune_gains.json``) when there is one of the same :func:`_resume_key`.

    Raises
    ------
    ConfigError
        ``path`` is unreadable, or belongs to another study, other settings or other steps.
    """
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
        found = data.get("resume_key")
        result = TuneResult.from_json(data)
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ConfigError(f"tune-gains --resume: {path} is not a readable tune_gains.json ({err})") from err
    if found != key:
        raise ConfigError(f"tune-gains --resume: {path} has resume_key {found!r}, this run {key!r}: another study, "
                          "other settings (all but --samples) or other --steps; start a new --out")
    return result


def run_tune_gains(study, fe, settings: TuneSettings, out_dir: Path, *, steps: int | None = None,
                   resume: bool = False, write_every_s: float = 30.0) -> TuneResult:
    """:func:`tune_gains` on a study and its files (the ``tune-gains`` command).

    The partial result is written to ``out_dir`` at most every ``write_every_s`` seconds while the samples run, so
    a run that stops keeps what it finished; ``resume``: go on from the ``tune_gains.json`` of a run of the same
    study and settings there (with more ``samples``, or after it stopped), as one uninterrupted run would.
    """
    start = time.perf_counter()
    key = _resume_key(study, settings, steps)
    previous = _previous(Path(out_dir) / "tune_gains.json", key) if resume else None
    spent = 0.0 if previous is None else float(json.loads((Path(out_dir) / "tune_gains.json").read_text())
                                               .get("wall_s", 0.0))
    extra = {"study": dataclasses.asdict(study), "steps": steps, "resume_key": key}
    last = [time.perf_counter()]

    def checkpoint(partial: TuneResult) -> None:
        if time.perf_counter() - last[0] >= write_every_s:
            write_tune_gains(partial, study.name, settings, out_dir,
                             {**extra, "wall_s": spent + time.perf_counter() - start}, figure=False)
            last[0] = time.perf_counter()

    result = tune_gains(problem_from_study(study, fe, steps=steps), settings, previous=previous, on_sample=checkpoint)
    write_tune_gains(result, study.name, settings, out_dir, {**extra, "wall_s": spent + time.perf_counter() - start})
    return result
