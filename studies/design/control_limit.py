"""The control-frequency limit (study §7): the lowest mirror control frequency that meets ±200 nm.

§7: "It has been seen that 2800 Hz represents the lower control frequency limit with a 2 Hz command step, while
1600 Hz is the limit with 1 Hz command step".  This module repeats those tests on the modal engine:

1. **Controller at a trial frequency** ``f``: :func:`activemirror.control.presets.mirror_preset` (the Table 2
   columns and their trend) with the study's options (noise, quantization, delay, feedforward, stiffness).
2. **Stability guide** (lower bracket): :func:`activemirror.control.analysis.lowest_stable_control_frequency`
   on the discrete closed loop of the same modal model (actuator rows of the mode shapes, residual flexibility
   eq. (26), the attitude rotations left out); below it the requirement fails without a simulation.
3. **Bisection** on the grid ``k · resolution_hz`` between the highest unstable grid frequency and ``f_max_hz``:
   a trial runs the study's history with ``1 / command_hz`` steps (fused loop of :mod:`.fast_loop`) and meets
   when every step's largest actuator error over its settled final 20 % is within ±200 nm (§11); meeting is
   assumed monotonic in the frequency, and every trial is recorded.
4. **Trial length**: at least ``LimitSettings.min_duration_s`` of simulated time, since near the stability limit
   a loop can diverge slowly and still meet ±200 nm over a short history; a limit below an approximate guide's
   is flagged (``docs/design/controller-design.md``).

Results (atomic): ``control_limit.json`` (settings, the stability limit, every trial), ``control_limit.md`` and
``control_limit.png`` (largest settled error against the control frequency, per command rate).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from threadpoolctl import threadpool_limits

from activemirror.atomic import atomic_write, atomic_write_text
from activemirror.control.analysis import lowest_stable_control_frequency
from activemirror.errors import ConfigError, UnstableLoopError
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import Recorder
from activemirror.studies.engine.runner import run_closed_loop
from activemirror.studies.engine.tuning import actuator_modal_plant
from activemirror.studies.setup.config import StudyConfig, apply_overrides
from activemirror.studies.setup.study import (
    TOLERANCE_M,  # §11: ±200 nm at the end of each command step
    make_controllers,
    make_history,
)

__all__ = ["LimitSettings", "Trial", "LimitResult", "actuator_modal_plant", "mirror_config_at", "trial_steps", "evaluate",
           "stability_limit", "control_limit", "run_control_limit", "write_control_limit", "TOLERANCE_M"]

logger = logging.getLogger(__name__)



@dataclass(frozen=True)
class LimitSettings:
    """Settings of the control-frequency search (SI units).

    Attributes
    ----------
    command_hz : tuple of float
        Command-step rates [Hz] to find a limit for (study: 2 Hz and 1 Hz).
    f_max_hz : float
        Upper end of the search [Hz]; the requirement must be met there (study: 4000 Hz).
    f_min_hz : float
        Lowest frequency the stability guide looks at [Hz].
    resolution_hz : float
        Grid of trial frequencies [Hz]; trials are whole multiples of it (a multiple of 4 Hz keeps the Table 1
        attitude period and command steps of 0.25 s multiples whole numbers of samples).
    steps : int
        Command steps of each trial run (the study history's ``steps`` otherwise).
    stability_tol_hz : float
        Tolerance of the stability-limit bisection [Hz] (default: ``resolution_hz``).
    stability_grid : int
        Frequencies of the stability guide's logarithmic scan before its bisection (each one eigenvalue
        problem of the whole loop: seconds on the coarse model, minutes on the standard one).
    stability_cutoff_hz : float or None
        Modes above this frequency enter the stability guide as static flexibility only
        (:func:`actuator_modal_plant`), which makes its eigenvalue problem smaller (the standard model's 3812
        modes would need a 9000-state one).  The guide is then approximate, so its lower bracket is simulated
        too, and the search goes on below it if the simulation meets the requirement there.  None: every mode.
        Keep it above the modes that go unstable: on the standard model 100 Hz is too low, as mirror modes near
        140 Hz set the stability limit (``docs/design/controller-design.md``).
    min_duration_s : float or None
        Shortest simulated time of a trial [s] (default 8): a trial runs at least
        ``ceil(min_duration_s · command_hz)`` command steps (:func:`trial_steps`), so that a slowly diverging
        loop shows it (module docstring, step 4).  None: ``steps`` (or the study history's steps) only.
    """

    command_hz: tuple[float, ...] = (2.0, 1.0)
    f_max_hz: float = 4000.0
    f_min_hz: float = 200.0
    resolution_hz: float = 40.0
    steps: int | None = None
    stability_tol_hz: float | None = None
    stability_grid: int = 6
    stability_cutoff_hz: float | None = None
    min_duration_s: float | None = 8.0

    def __post_init__(self):
        if not self.command_hz or any(not (math.isfinite(c) and c > 0) for c in self.command_hz):
            raise ConfigError(f"control-limit: command_hz = {self.command_hz}: give positive command rates [Hz]")
        if not (0 < self.f_min_hz < self.f_max_hz and math.isfinite(self.f_max_hz)):
            raise ConfigError(f"control-limit: need 0 < f_min_hz < f_max_hz [Hz], got {self.f_min_hz}, "
                              f"{self.f_max_hz}")
        if not (0 < self.resolution_hz < self.f_max_hz - self.f_min_hz):
            raise ConfigError(f"control-limit: resolution_hz = {self.resolution_hz} Hz must be > 0 and below "
                              f"f_max_hz - f_min_hz = {self.f_max_hz - self.f_min_hz} Hz")
        if self.steps is not None and self.steps < 1:
            raise ConfigError(f"control-limit: steps = {self.steps} must be >= 1")
        if self.stability_grid < 2:
            raise ConfigError(f"control-limit: stability_grid = {self.stability_grid} must be >= 2")
        if self.stability_cutoff_hz is not None and not self.stability_cutoff_hz > 0:
            raise ConfigError(f"control-limit: stability_cutoff_hz = {self.stability_cutoff_hz} Hz must be > 0")
        if self.min_duration_s is not None and not (math.isfinite(self.min_duration_s) and self.min_duration_s > 0):
            raise ConfigError(f"control-limit: min_duration_s = {self.min_duration_s} s must be > 0 (or None: the "
                              "study's steps only)")


@dataclass(frozen=True)
class Trial:
    """One closed-loop run at one control frequency: ``error_m`` is the largest settled error over the steps [m]
    (``inf`` when the loop diverged or is below the stability limit); ``source`` says which."""

    control_hz: float
    error_m: float
    meets: bool
    source: str  # "simulation", "diverged" or "stability analysis"
    wall_s: float = 0.0
    steps: int = 0  # command steps simulated (0: not simulated)


@dataclass(frozen=True)
class LimitResult:
    """The search for one command rate.

    ``limit_hz`` is the lowest grid frequency meeting ±200 nm (``None`` when even ``f_max_hz`` fails);
    ``below_hz`` the grid frequency under it that fails (the bracket's lower end at the finish);
    ``stable_from_hz`` the stability guide's limit and ``unstable_hz`` the highest grid frequency below it.
    """

    command_hz: float
    limit_hz: float | None
    below_hz: float | None
    stable_from_hz: float
    unstable_hz: float | None
    trials: tuple[Trial, ...] = field(default_factory=tuple)

    def to_json(self) -> dict:
        """Plain data (SI units)."""
        return {**{k: getattr(self, k) for k in ("command_hz", "limit_hz", "below_hz", "stable_from_hz",
                                                  "unstable_hz")},
                "trials": [{**dataclasses.asdict(t), "error_m": t.error_m if math.isfinite(t.error_m) else None}
                           for t in self.trials]}


def mirror_config_at(study: StudyConfig, fe, control_hz: float, step_s: float):
    """The study's mirror controller (:func:`.study.make_controllers`) at ``control_hz`` [Hz], as a MirrorConfig."""
    cfg = dataclasses.replace(study.controller, control_hz=int(round(control_hz)))
    mirror, _ = make_controllers(cfg, fe, step_s)
    return mirror.config


def trial_steps(study: StudyConfig, command_hz: float, settings: LimitSettings) -> int:
    """Command steps of one trial: ``settings.steps`` (else the study history's), raised to cover
    ``settings.min_duration_s`` at ``command_hz`` [Hz].

    Examples
    --------
    >>> from activemirror.studies.setup.config import study_from_dict
    >>> s = study_from_dict({"history": {"kind": "step", "steps": 2}})
    >>> [trial_steps(s, c, LimitSettings()) for c in (2.0, 1.0)]      # 8 s at 2 Hz and at 1 Hz
    [16, 8]
    >>> trial_steps(s, 2.0, LimitSettings(min_duration_s=None))        # the study's two steps
    2
    """
    steps = settings.steps if settings.steps is not None else study.history.steps
    if settings.min_duration_s is not None:
        steps = max(steps, math.ceil(settings.min_duration_s * command_hz - 1e-9))
    return int(steps)


def _study_at(study: StudyConfig, control_hz: float, command_hz: float, steps: int | None) -> StudyConfig:
    over = {"controller.control_hz": int(round(control_hz)), "history.step_s": 1.0 / command_hz}
    if steps is not None:
        over["history.steps"] = steps
    return apply_overrides(study, over, source="control-limit")


def evaluate(study: StudyConfig, fe, model, control_hz: float, command_hz: float, *,
             steps: int | None = None) -> Trial:
    """Run the study's history at ``control_hz`` [Hz] with command steps of ``1/command_hz`` [s] on the modal
    engine of ``model``; the :class:`Trial` with the largest settled error over the steps."""
    cfg = _study_at(study, control_hz, command_hz, steps)
    history = make_history(cfg.history, fe)
    mirror, attitude = make_controllers(cfg.controller, fe, history.step_s)
    engine = ModalEngine(model)
    rec = Recorder(engine.n_actuators, mirror.dt, history.step_s, decimate=max(1, int(control_hz // 50)),
                   tolerance_m=TOLERANCE_M, n_los=engine.n_los)
    start = time.perf_counter()
    try:
        run_closed_loop(engine, mirror, history, attitude=attitude, recorder=rec, progress=False)
    except UnstableLoopError as err:
        logger.info("%g Hz, %g Hz steps: diverged (%s)", control_hz, command_hz, err)
        return Trial(float(control_hz), math.inf, False, "diverged", time.perf_counter() - start, history.n_steps)
    error = float(np.max(rec.step_metric("max_error_settled_m")))
    meets = bool(error <= TOLERANCE_M)
    logger.info("%g Hz, %g Hz steps: largest settled error %.4g nm over %d steps (%s)", control_hz, command_hz,
                error * 1e9, history.n_steps, "meets" if meets else "fails")
    return Trial(float(control_hz), error, meets, "simulation", time.perf_counter() - start, history.n_steps)


def stability_limit(study: StudyConfig, fe, model, settings: LimitSettings) -> float:
    """The stability guide: the lowest stable control frequency [Hz] of the study's controller (module docstring,
    step 2), by :func:`activemirror.control.analysis.lowest_stable_control_frequency`.

    The same for every command rate: the feedforward terms are exogenous to the loop and leave its poles alone.
    """
    plant = actuator_modal_plant(model, settings.stability_cutoff_hz)
    logger.info("stability guide on %d modes, %d actuators", plant.n_modes, plant.n_actuators)
    tol = settings.stability_tol_hz or settings.resolution_hz
    # the study presets use equal gains on every actuator (γ = 0, §7), so no stiffness enters the poles;
    # one BLAS thread: on a shared machine threads slow the dense eigenvalue problem down several times
    with threadpool_limits(limits=1, user_api="blas"):
        return lowest_stable_control_frequency(
            plant, lambda f: mirror_config_at(study, fe, f, study.history.step_s), settings.f_min_hz,
            settings.f_max_hz, tol_hz=tol, n_grid=settings.stability_grid)


def control_limit(study: StudyConfig, fe, model, command_hz: float, settings: LimitSettings,
                  stable_from_hz: float | None = None) -> LimitResult:
    """Bisect the control frequency for one command rate (module docstring, steps 2–3); ``stable_from_hz``: the
    :func:`stability_limit` when already known."""
    res = settings.resolution_hz
    stable_from = stability_limit(study, fe, model, settings) if stable_from_hz is None else stable_from_hz
    k_hi = int(math.floor(settings.f_max_hz / res + 1e-9))
    k_unstable = int(math.ceil(stable_from / res - 1e-9)) - 1  # highest grid point below the stability limit
    trials: list[Trial] = []

    def run(k):
        trial = evaluate(study, fe, model, k * res, command_hz, steps=trial_steps(study, command_hz, settings))
        trials.append(trial)
        return trial.meets

    if not run(k_hi):
        logger.warning("the requirement is not met at f_max = %g Hz with %g Hz command steps", k_hi * res,
                       command_hz)
        return LimitResult(command_hz, None, k_hi * res, stable_from, None, tuple(trials))
    guided = k_unstable * res >= settings.f_min_hz and stable_from > settings.f_min_hz
    if guided and settings.stability_cutoff_hz is None:
        k_lo = k_unstable
        trials.append(Trial(k_lo * res, math.inf, False, "stability analysis"))
        unstable = k_lo * res
    elif guided and not run(k_unstable):  # an approximate guide: its lower bracket is simulated as well
        k_lo, unstable = k_unstable, k_unstable * res
    else:  # stable down to f_min (or the approximate guide's bracket met): the lowest grid point there
        if guided:
            k_hi = k_unstable
        k_lo, unstable = int(math.ceil(settings.f_min_hz / res - 1e-9)), None
        if run(k_lo):
            logger.warning("±200 nm is met down to f_min = %g Hz: the limit is below the search range", k_lo * res)
            return LimitResult(command_hz, k_lo * res, None, stable_from, None, tuple(trials))
    while k_hi - k_lo > 1:
        mid = (k_lo + k_hi) // 2
        k_lo, k_hi = (k_lo, mid) if run(mid) else (mid, k_hi)
    return LimitResult(command_hz, k_hi * res, k_lo * res, stable_from, unstable, tuple(trials))


def run_control_limit(study: StudyConfig, fe, settings: LimitSettings) -> tuple[LimitResult, ...]:
    """:func:`control_limit` for every command rate of ``settings`` on the study's modal engine."""
    if study.plant != "modal":
        raise ConfigError(f"control-limit runs on the modal engine (study plant = {study.plant!r}): the search "
                          "needs dozens of runs and the eigenvalue guide of a linear modal model")
    r = study.reduction
    model = modal_model(fe, cutoff_hz=r.cutoff_hz, damping=r.damping, residualize=r.residualize)
    stable_from = stability_limit(study, fe, model, settings)
    logger.info("stability guide: the loop is stable from %.0f Hz", stable_from)
    return tuple(control_limit(study, fe, model, c, settings, stable_from) for c in settings.command_hz)


def _table(results, study: StudyConfig, settings: LimitSettings) -> str:
    cutoff = "none" if settings.stability_cutoff_hz is None else f"{settings.stability_cutoff_hz:g} Hz"
    duration = ("the study's steps" if settings.min_duration_s is None else
                f"{settings.min_duration_s:g} s of simulated time")
    lines = [f"# Control-frequency limit: {study.name}", "",
             "Lowest mirror control frequency meeting ±200 nm at the end of every command step (study §7: 2800 Hz "
             "for 2 Hz command steps, 1600 Hz for 1 Hz). Controller at each frequency: "
             "control.presets.mirror_preset (Table 2 columns and their trend); lower bracket: the eigenvalue "
             f"stability limit (modes above {cutoff} as static flexibility); grid {settings.resolution_hz:g} Hz; "
             f"each trial at least {duration}.", "",
             "| command rate [Hz] | limit [Hz] | fails at [Hz] | stable from [Hz] | study [Hz] | trials | steps per trial |",
             "|---|---|---|---|---|---|---|"]
    study_values = {2.0: "2800", 1.0: "1600"}
    for r in results:
        limit = "not met at f_max" if r.limit_hz is None else f"{r.limit_hz:g}"
        below = "-" if r.below_hz is None else f"{r.below_hz:g}"
        lines.append(f"| {r.command_hz:g} | {limit} | {below} | {r.stable_from_hz:.0f} | "
                     f"{study_values.get(r.command_hz, '-')} | {len(r.trials)} | "
                     f"{max((t.steps for t in r.trials), default=0)} |")
    lines += [_below_guide_note(r, settings) for r in results if r.limit_hz is not None
              and r.limit_hz < r.stable_from_hz]
    lines += ["", "| command rate [Hz] | control [Hz] | largest settled error [nm] | meets | from |", "|---|---|---|---|---|"]
    for r in results:
        for t in sorted(r.trials, key=lambda t: t.control_hz):
            err = "inf" if math.isinf(t.error_m) else f"{t.error_m * 1e9:.1f}"
            lines.append(f"| {r.command_hz:g} | {t.control_hz:g} | {err} | {'yes' if t.meets else 'no'} | "
                         f"{t.source} |")
    return "\n".join(lines) + "\n"


def _below_guide_note(r: LimitResult, settings: LimitSettings) -> str:
    """A caution line for a limit found below the (approximate) stability guide's limit (module docstring,
    step 4: the trials there may have met only because they stopped before a slow divergence showed)."""
    steps = max((t.steps for t in r.trials), default=0)
    return (f"\n**Caution ({r.command_hz:g} Hz steps):** the limit {r.limit_hz:g} Hz is below the stability guide's "
            f"{r.stable_from_hz:.0f} Hz: its {steps}-step trials met, but the guide's poles outside the unit circle "
            "there mean a slow divergence a longer run may show.")


def _figure(results, path: Path) -> None:
    matplotlib.use("Agg")

    fig, ax = plt.subplots(figsize=(7, 4))
    for r in results:
        sims = sorted((t for t in r.trials if math.isfinite(t.error_m)), key=lambda t: t.control_hz)
        line, = ax.semilogy([t.control_hz for t in sims], [t.error_m * 1e9 for t in sims], "o-",
                            label=f"{r.command_hz:g} Hz command steps")
        ax.axvline(r.stable_from_hz, color=line.get_color(), ls=":", lw=0.8)
        if r.limit_hz is not None:
            ax.axvline(r.limit_hz, color=line.get_color(), ls="--", lw=0.8)
    ax.axhline(TOLERANCE_M * 1e9, color="k", ls="--", lw=0.8, label="±200 nm (§11)")
    ax.set(xlabel="control frequency [Hz]", ylabel="largest settled error [nm]",
           title="control-frequency limit (dashed) and stability limit (dotted)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    plt.close(fig)


def write_control_limit(results, study: StudyConfig, settings: LimitSettings, out_dir: Path) -> dict[str, Path]:
    """Write ``control_limit.json``, ``control_limit.md`` and ``control_limit.png`` under ``out_dir`` (atomic)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"json": out_dir / "control_limit.json", "md": out_dir / "control_limit.md",
             "png": out_dir / "control_limit.png"}
    data = {"study": dataclasses.asdict(study), "settings": dataclasses.asdict(settings),
            "tolerance_m": TOLERANCE_M, "reference": "study §7 (2800 Hz at 2 Hz steps, 1600 Hz at 1 Hz)",
            "results": [r.to_json() for r in results]}
    atomic_write_text(paths["json"], json.dumps(data, indent=1, default=str))
    atomic_write_text(paths["md"], _table(results, study, settings))
    _figure(results, paths["png"])
    return paths
