"""One closed-loop runner for every plant (study §7, Fig. 4).

Per mirror-control sample t_k (period dt of the mirror controller):

1. at a command-step boundary the mirror controller (and the attitude controller) get the new request;
2. the mirror controller maps the measured actuator displacements to a :class:`MirrorCommand`;
3. every ``ratio`` samples the attitude controller (Table 1: 4 Hz) maps the measured rotations to torques,
   held in between;
4. the plant (:class:`~activemirror.plant.Plant`) advances ``τ`` with the previous force still held, then
   ``dt − τ`` with the new one (Fig. 4a, ``step_split``; ``step`` when τ = 0), τ = the controller's A/D/A plus
   computation delay;
5. a :class:`~.recorder.Recorder` keeps decimated histories and per-step metrics.

A :class:`~.modal_engine.ModalEngine` driven by a ``MirrorController`` runs this sequence in the compiled fused
loop of :mod:`.fast_loop` (the same objects and results, less CPU per sample); any other pair sample by sample.
A response beyond :data:`DIVERGENCE_M` raises :class:`UnstableLoopError` after the recorder has written what was
completed; samples beyond the position sensor's range are counted and stored as recorder attributes
(``sensor_range_m``, ``sensor_range_exceeded``, ``sensor_range_first_s``, ``max_abs_displacement_m``; why:
``docs/design/closed-loop-engine.md``). A run whose end-of-step error grows steadily from step to step
(:func:`error_growth`: a log-linear trend over at least :data:`GROWTH_MIN_STEPS` steps) is named in a warning.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from activemirror import interrupt
from activemirror.errors import ConfigError, UnstableLoopError
from activemirror.plant import Measurement
from activemirror.studies.engine.fast_loop import FusedLoop, fused_unsupported_reason
from activemirror.studies.engine.recorder import Recorder

__all__ = ["CommandHistory", "run_closed_loop", "DIVERGENCE_M", "ErrorGrowth", "error_growth", "GROWTH_MIN_STEPS"]

logger = logging.getLogger(__name__)

#: Actuator displacement [m] beyond which the loop counts as unstable (20× the ±0.5 mm sensor range).
DIVERGENCE_M = 1.0e-2

#: Fewest command steps on which :func:`error_growth` looks for a trend.
GROWTH_MIN_STEPS = 20


@dataclass(frozen=True)
class ErrorGrowth:
    """A steady growth of the end-of-step error (:func:`error_growth`).

    ``first_m``, ``last_m``: medians of the first and the last quarter of the steps [m]; ``rate_per_s``: the
    fitted growth rate of ln(error) per simulated second [1/s]; ``t_value``: that slope over its standard error.
    """

    first_m: float
    last_m: float
    rate_per_s: float
    t_value: float
    steps: int


def error_growth(errors_m, step_s: float, *, factor: float = 2.0, t_min: float = 4.0) -> ErrorGrowth | None:
    """The steady growth of the per-step errors ``errors_m`` [m] (one per command step of ``step_s`` [s]), or None.

    Growth means: the median of the last quarter of the steps at least ``factor`` times that of the first
    quarter, and the least-squares slope of ln(error) against the step index more than ``t_min`` standard errors
    above 0 (a bounded error of random commands has no such trend). Fewer than :data:`GROWTH_MIN_STEPS` finite
    positive errors: None.

    Examples
    --------
    >>> round(error_growth(1e-7 * np.exp(0.05 * np.arange(40)), 0.1).rate_per_s, 6)   # ×e^0.05 per 0.1 s step
    0.5
    >>> error_growth(1e-7 * (1 + 0.3 * np.sin(np.arange(40))), 0.1) is None
    True
    """
    e = np.asarray(errors_m, dtype=float)
    e = e[np.isfinite(e) & (e > 0)]
    n = e.size
    if n < GROWTH_MIN_STEPS:
        return None
    q = n // 4
    first, last = float(np.median(e[:q])), float(np.median(e[-q:]))
    j = np.arange(n, dtype=float)
    y = np.log(e)
    slope, intercept = np.polyfit(j, y, 1)
    resid = y - (slope * j + intercept)
    se = math.sqrt(float(resid @ resid) / (n - 2) / float(((j - j.mean()) ** 2).sum()))
    t = math.inf if se == 0.0 else float(slope / se)
    if last < factor * first or not t > t_min:
        return None
    return ErrorGrowth(first, last, float(slope) / step_s, t, n)


def _warn_growth(recorder, history: CommandHistory, mirror) -> None:
    """A warning when the recorder's end-of-step errors grow steadily (:func:`error_growth`)."""
    metric = getattr(recorder, "step_metric", None)
    if metric is None:
        return
    growth = error_growth(metric("max_error_settled_m"), history.step_s)
    if growth is None:
        return
    sff = getattr(getattr(mirror, "config", None), "static_feedforward", None)
    why = ("" if sff is None or sff.mode != "incremental" else
           f"; with the incremental static feedforward (eq. (57)) each step starts from the force and position "
           f"averaged over the last {100 * sff.averaging_fraction:g} % of the previous one, and modes that have not "
           f"settled by then feed back from step to step: try longer command steps (history.step_s) or "
           f"controller.static_feedforward: absolute (eq. (56))")
    logger.warning("%s: the end-of-step error grows steadily over the run: from %.4g m (median of the first "
                   "quarter of the %d steps) to %.4g m (last quarter), ln(error) rising %.3g per s (%.1f standard "
                   "errors); it is not settling but drifting%s", history.name, growth.first_m, growth.steps,
                   growth.last_m, growth.rate_per_s, growth.t_value, why)


@dataclass(frozen=True)
class CommandHistory:
    """Commanded positions, one row per command step.

    Attributes
    ----------
    step_s : float
        Command step length [s] (study: 0.5 s, 2 Hz).
    positions_m : (n_steps, n_a) float64
        Requested actuator positions [m] from the start of each step.
    attitude_rad : (n_steps, 3) float64
        Requested attitude angles [rad] (zeros: hold the null attitude).
    name : str
    """

    step_s: float
    positions_m: np.ndarray
    attitude_rad: np.ndarray
    name: str = "history"

    def __post_init__(self):
        if not (self.step_s > 0 and math.isfinite(self.step_s)):
            raise ConfigError(f"command step = {self.step_s!r} s must be > 0")
        if self.positions_m.ndim != 2 or self.attitude_rad.shape != (self.positions_m.shape[0], 3):
            raise ConfigError("positions_m must be (n_steps, n_a) and attitude_rad (n_steps, 3)")

    @property
    def n_steps(self) -> int:
        """Number of command steps."""
        return int(self.positions_m.shape[0])

    @property
    def duration_s(self) -> float:
        """Total simulated time [s]."""
        return self.n_steps * self.step_s


def _samples_per(period_s: float, dt: float, what: str) -> int:
    n = round(period_s / dt)
    if n < 1 or abs(n * dt - period_s) > 1e-9 * period_s:
        raise ConfigError(f"{what} = {period_s} s is not a whole number of control samples of {dt} s")
    return n


def run_closed_loop(plant, mirror, history: CommandHistory, *, attitude=None, recorder: Recorder | None = None,
                    progress: bool = True, fused: bool | None = None) -> Recorder:
    """Run ``history`` in closed loop and return the recorder holding the results.

    Parameters
    ----------
    plant : activemirror.plant.Plant
        Any plant: ``reset``, ``step``, ``step_split``, ``measure``, ``n_actuators``, ``n_los``; an optional
        ``has_attitude`` False (a supported model: no rigid rotations) refuses an attitude controller.
    mirror : activemirror.control.MirrorController
    history : CommandHistory
    attitude : activemirror.control.AttitudeController, optional
        Attitude loop at its own rate (its ``dt`` a whole multiple of the mirror's); None = attitude loop off.
    recorder : Recorder, optional
        Where results go (default: in memory, every sample).  Any object with ``begin_step``, ``sample``,
        ``end_step`` and ``close``; an optional ``sample_block`` takes the fused loop's blocks at once.
    progress : bool
        Show a progress bar over command steps.
    fused : bool, optional
        Run the compiled fused loop of :mod:`.fast_loop` (same results, faster): None = whenever the plant is a
        :class:`~.modal_engine.ModalEngine` and the controller a ``MirrorController``; False = the generic
        per-sample loop; True = fused or a ConfigError saying why not.

    Raises
    ------
    UnstableLoopError
        If an actuator displacement leaves ±:data:`DIVERGENCE_M` or becomes non-finite.
    """
    dt = mirror.dt
    per_step = _samples_per(history.step_s, dt, "command step")
    ratio = _samples_per(attitude.dt, dt, "attitude sample period") if attitude is not None else 0
    if attitude is not None and not getattr(plant, "has_attitude", True):
        raise ConfigError("an attitude controller on a plant without attitude outputs (has_attitude False: a "
                          "supported model, or no bus grid on the Guyan path): run with attitude=None "
                          "(controller.attitude: false)")
    if history.positions_m.shape[1] != plant.n_actuators:
        raise ConfigError(f"history has {history.positions_m.shape[1]} actuators, the plant {plant.n_actuators}")
    reason = fused_unsupported_reason(plant, mirror)
    if fused and reason is not None:
        raise ConfigError(f"fused = True: {reason}")
    use_fused = reason is None if fused is None else bool(fused)
    recorder = recorder or Recorder(plant.n_actuators, dt, history.step_s, n_los=plant.n_los)
    if hasattr(recorder, "plan"):
        recorder.plan(history.n_steps)
    plant.reset()
    mirror.reset()
    if attitude is not None:
        attitude.reset()
    sampler = _GenericSampler(plant, mirror, attitude, ratio, recorder, _RangeMonitor.of(mirror))
    loop = FusedLoop(plant, mirror, ratio, sampler, DIVERGENCE_M) if use_fused else None
    logger.debug("closed loop %s: %s path", history.name, "fused" if use_fused else "generic")
    bar = tqdm(total=history.n_steps, desc=f"{history.name}", unit="step", disable=not progress, leave=False)
    completed = False
    # one BLAS thread: the per-sample products are small, threads only add overhead (and sweeps run in parallel)
    limits = threadpool_limits(limits=1, user_api="blas")
    # SIGINT/SIGTERM stop at the next sample (the fused loop: its next chunk); finished steps are kept
    with interrupt.deferred():
        try:
            for j in range(history.n_steps):
                interrupt.poll()
                t0 = j * history.step_s
                mirror.command(t0, history.positions_m[j])
                if attitude is not None:
                    attitude.command(t0, history.attitude_rad[j])
                recorder.begin_step(j, t0, history.positions_m[j])
                if loop is not None:
                    loop.run_step(j * per_step, per_step, recorder)
                else:
                    for i in range(per_step):
                        sampler(j * per_step + i)
                        interrupt.poll()
                recorder.end_step()
                bar.update()
            completed = True
            _warn_growth(recorder, history, mirror)
        finally:
            limits.restore_original_limits()
            bar.close()
            sampler.monitor.report(recorder, history.name)
            recorder.close(complete=completed)
    return recorder


class _RangeMonitor:
    """Counts the control samples whose actuator displacement leaves the position sensor's ±range (module
    docstring); ``range_m`` None (a controller without a sensor configuration) counts nothing."""

    def __init__(self, range_m: float | None):
        self.range_m = range_m
        self.samples = self.outside = 0
        self.first_s = math.nan
        self.peak_m = 0.0

    @classmethod
    def of(cls, mirror) -> _RangeMonitor:
        """The monitor of ``mirror``'s position sensor (``mirror.config.sensor.range_m``)."""
        return cls(mirror.config.sensor.range_m)

    def observe(self, displacement: np.ndarray, time_s) -> None:
        """Displacements (m, n_a) or (n_a,) [m] at times (m,) or one time [s]."""
        if self.range_m is None:
            return
        peak = np.abs(np.atleast_2d(displacement)).max(axis=1)
        out = peak > self.range_m
        self.samples += peak.size
        if out.any():
            if self.outside == 0:
                self.first_s = float(np.atleast_1d(time_s)[np.argmax(out)])
            self.outside += int(out.sum())
        finite = peak[np.isfinite(peak)]
        if finite.size:
            self.peak_m = max(self.peak_m, float(finite.max()))

    def report(self, recorder, name: str) -> None:
        """Store the counts as recorder attributes and warn when the range was left."""
        if self.range_m is None:
            return
        fraction = self.outside / self.samples if self.samples else math.nan
        attrs = getattr(recorder, "attrs", None)
        if isinstance(attrs, dict):
            attrs.update({"sensor_range_m": float(self.range_m), "sensor_range_exceeded": fraction,
                          "sensor_range_first_s": self.first_s, "max_abs_displacement_m": self.peak_m})
        if self.outside:
            logger.warning("%s: actuator displacement beyond the ±%.3g m position-sensor range in %.3g %% of the "
                           "samples, first at t = %.4f s (peak %.3g m); the measurement clips there, so the loop "
                           "was blind beyond it", name, self.range_m, 100.0 * fraction, self.first_s, self.peak_m)


class _GenericSampler:
    """One control sample through the generic objects; holds the last measurement and the attitude torque."""

    def __init__(self, plant, mirror, attitude, ratio: int, recorder, monitor: _RangeMonitor):
        self.plant, self.mirror, self.attitude, self.ratio, self.recorder = plant, mirror, attitude, ratio, recorder
        self.monitor = monitor
        self.dt = mirror.dt
        self.meas = plant.measure()
        self.torque = np.zeros(3)

    def __call__(self, k: int) -> None:
        t = k * self.dt
        cmd = self.mirror.step(t, self.meas.actuator_displacement)
        if self.attitude is not None and k % self.ratio == 0:
            self.torque = self.attitude.step(t, self.meas.attitude).torque_nm
        self.meas = self.advance(cmd, self.torque, self.dt)
        self.recorder.sample(t + self.dt, cmd, self.torque, self.meas)
        self.observe(self.meas.actuator_displacement, t + self.dt)
        self.check(self.meas.actuator_displacement, t + self.dt)

    def advance(self, cmd, torque: np.ndarray, dt: float) -> Measurement:
        """Advance the plant over one sample with the delayed force split (Fig. 4a); the measurement at its end.

        ``step_split`` also gets the force the next sample holds over its delay
        (:attr:`~activemirror.control.MirrorCommand.force_next_held_n`, None where not known).
        """
        plant, tau = self.plant, cmd.delay_s
        if tau > 0.0:
            plant.step_split(cmd.force_held_n, cmd.force_n, torque, tau, dt, next_force=cmd.force_next_held_n)
        else:
            plant.step(cmd.force_n, torque, dt)
        return plant.measure()

    def observe(self, displacement: np.ndarray, time_s) -> None:
        """Count displacements [m] beyond the sensor range (one sample or a fused block of them)."""
        self.monitor.observe(displacement, time_s)

    def state(self) -> tuple[Measurement, np.ndarray]:
        """The measurement at the current time and the attitude torque held."""
        return self.meas, self.torque

    def set_state(self, displacement, attitude, attitude_rate, los_points) -> None:
        """Take over the measurement reached by the fused loop."""
        self.meas = Measurement(displacement, attitude, attitude_rate, los_points)

    def check(self, displacement: np.ndarray, t: float) -> None:
        """Raise UnstableLoopError if the loop diverged (``t``: time of ``displacement`` [s])."""
        _check_stable(displacement, t, self.mirror)


def _check_stable(displacement: np.ndarray, t: float, mirror) -> None:
    worst = float(np.max(np.abs(displacement)))
    if not math.isfinite(worst) or worst > DIVERGENCE_M:
        pd2 = mirror.config.pd2
        raise UnstableLoopError(
            f"the closed loop diverged at t = {t:.4f} s (|actuator displacement| = {worst:.3g} m > {DIVERGENCE_M} m). "
            f"Likely cause: PD² gains K_P = {pd2.kp_n_per_m} N/m, K_Da = {pd2.kda_n_s_per_m} N·s/m too high for the "
            f"control rate {1 / mirror.dt:.0f} Hz and delay {mirror.delay_s * 1e6:.0f} µs (check the stability "
            "margin with activemirror.control.analysis), or a wrong sign convention of the gains")

