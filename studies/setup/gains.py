"""``controller.gains: auto``: the PD² gains of a study chosen for its model before the run (study §7).

:func:`choose_gains` runs the tuning of :mod:`~activemirror.studies.engine.tuning` (Ziegler–Nichols start from
the ultimate gain of the proportional loop, or the preset gains when better, then a seeded Monte Carlo on ``J = e_end / 200 nm + s_max``, every
improvement checked stable by the discrete closed-loop eigenvalues) on the run's modal model, controller and
history, with the settings of ``controller.tuning``; then the closed-loop poles of the chosen loop
(:func:`~activemirror.studies.engine.feasibility.loop_spectral_radius`, the pre-run pole check). The choice is
kept in the model folder's :data:`GAIN_CACHE`, keyed by the modal model, the controller, the history and the
settings, written atomically, so a rerun is not tuned again. No stable gain set in the search range is an
:class:`~activemirror.errors.UnstableLoopError` of one line naming what to change.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from activemirror.atomic import atomic_write_text
from activemirror.control.mirror import MirrorController
from activemirror.errors import UnstableLoopError
from activemirror.studies.engine.feasibility import loop_spectral_radius
from activemirror.studies.engine.tuning import TuneSettings, TuningProblem, tune_gains, with_gains

__all__ = ["GAIN_CACHE", "ChosenGains", "tune_settings", "gain_key", "choose_gains"]

logger = logging.getLogger(__name__)

#: File name of the chosen-gains cache in a model folder.
GAIN_CACHE = "gain_cache.json"


@dataclass(frozen=True)
class ChosenGains:
    """The gains ``controller.gains: auto`` chose and what they give.

    Attributes
    ----------
    kp_n_per_m, kda_n_s_per_m, kd2a_n_s2_per_m : float
        ``K_P`` [N/m], ``K_Da`` [N·s/m], ``K_D2a`` [N·s²/m] of eq. (49).
    objective, error_m, settle_fraction : float
        ``J`` of the chosen gains on the tuning history, its ``e_end`` [m] and ``s_max`` [-].
    preset_objective : float
        ``J`` of the preset gains (``inf``: they diverge or are unstable on this model).
    ultimate_kp_n_per_m, ultimate_period_s : float
        Ziegler–Nichols ultimate gain [N/m] and period [s].
    samples : int
        Monte Carlo candidates run.
    radius, pole_hz : float
        Largest closed-loop pole ``|z|`` of the chosen loop and its frequency [Hz] (NaN: not solved).
    min_damping, min_damping_hz : float
        Damping ratio [-] and frequency [Hz] of its least-damped pole.
    cached : bool
        Read from :data:`GAIN_CACHE` instead of tuned by this run.
    """

    kp_n_per_m: float
    kda_n_s_per_m: float
    kd2a_n_s2_per_m: float
    objective: float
    error_m: float
    settle_fraction: float
    preset_objective: float
    ultimate_kp_n_per_m: float
    ultimate_period_s: float
    samples: int
    radius: float
    pole_hz: float
    min_damping: float
    min_damping_hz: float
    cached: bool = False

    def as_attrs(self) -> dict:
        """The values as result-file attributes (``gains_*``, SI units in the names)."""
        return {"gains": "auto", **{f"gains_{k}": v for k, v in dataclasses.asdict(self).items()}}

    def to_json(self) -> dict:
        """The values but ``cached``, ``inf`` as ``"inf"`` and NaN as null (JSON has neither)."""
        return {k: _json_float(v) for k, v in dataclasses.asdict(self).items() if k != "cached"}

    @classmethod
    def from_json(cls, data: dict) -> ChosenGains:
        """The gains :meth:`to_json` wrote, marked ``cached``."""
        values = {k: (math.inf if v == "inf" else math.nan if v is None else v) for k, v in data.items()}
        return cls(**values, cached=True)


def _json_float(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def tune_settings(tuning) -> TuneSettings:
    """The :class:`~activemirror.studies.engine.tuning.TuneSettings` of ``controller.tuning`` (TuningConfig)."""
    return TuneSettings(samples=tuning.samples, sigma=tuning.sigma, seed=tuning.seed,
                        kp_max_n_per_m=tuning.kp_max_n_per_m, kp_min_n_per_m=tuning.kp_min_n_per_m,
                        rel_tol=tuning.rel_tol, stability_cutoff_hz=tuning.stability_cutoff_hz, start=tuning.start)


def _digest(h, *arrays) -> None:
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(repr((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())


def gain_key(problem: TuningProblem, settings: TuneSettings) -> str:
    """The cache key of a tuning: the modal model's arrays, the controller (every part, the preset gains included),
    its period, groups and stiffness, the history, the noise seed, the attitude loop and the settings."""
    m, h = problem.model, hashlib.sha256()
    _digest(h, m.omega, m.zeta, m.B, m.C_q, m.D, np.asarray(problem.groups),
            np.asarray([] if problem.stiffness_n_per_m is None else problem.stiffness_n_per_m, float),
            np.asarray(problem.history.positions_m, float), np.asarray(problem.history.attitude_rad, float))
    h.update(repr((m.inputs, m.outputs, problem.config, float(problem.dt), float(problem.history.step_s),
                   int(problem.seed), bool(problem.attitude), settings)).encode())
    return h.hexdigest()


def _read(path: Path | None) -> dict:
    if path is None or not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        logger.warning("gain cache %s is not readable JSON: tuning again", path)
        return {}
    return data if isinstance(data, dict) else {}


def _write(path: Path | None, key: str, entry: dict) -> None:
    if path is None:
        return
    try:
        atomic_write_text(path, json.dumps({**_read(path), key: entry}, indent=1))
    except OSError as err:
        logger.warning("gain cache %s not written (%s): the gains are kept for this run only", path, err)


def _refuse(name: str, model_name: str, tuning, why: str) -> UnstableLoopError:
    return UnstableLoopError(
        f"{name}: controller.gains: auto found no stable PD² gains on model {model_name!r} with K_P in "
        f"[{tuning.kp_min_n_per_m:.3g}, {tuning.kp_max_n_per_m:.3g}] N/m ({why}); widen that range "
        "(controller.tuning.kp_min_n_per_m, kp_max_n_per_m), give more controller.tuning.samples, or a higher "
        "controller.control_hz")


def choose_gains(problem: TuningProblem, tuning, *, name: str, model_name: str, cache: Path | None = None,
                 stability_cache: Path | None = None) -> ChosenGains:
    """The gains of ``controller.gains: auto`` for ``problem`` (the run's modal model, preset mirror controller
    and history), with ``tuning`` (TuningConfig); from ``cache`` (:data:`GAIN_CACHE`) when it holds this
    :func:`gain_key`, else tuned and stored there. ``stability_cache``: the pole check's file
    (:data:`~activemirror.studies.engine.feasibility.STABILITY_CACHE`), so the run's own check reuses the poles.

    Raises
    ------
    UnstableLoopError
        No stable gain set in the search range (one line naming the model, the range and what to change).
    """
    settings = tune_settings(tuning)
    key = gain_key(problem, settings)
    cache = None if cache is None else Path(cache)
    entry = _read(cache).get(key)
    if isinstance(entry, dict):
        try:
            chosen = ChosenGains.from_json(entry)
        except TypeError:
            logger.warning("gain cache %s: entry %s is not one of this version: tuning again", cache, key[:12])
        else:
            logger.info("%s: controller.gains: auto: the gains chosen for this model and controller before, from %s",
                        name, cache)
            _log(name, chosen)
            return chosen
    try:
        result = tune_gains(problem, settings)
    except UnstableLoopError as err:  # no ultimate point in the range
        raise _refuse(name, model_name, tuning, f"Ziegler-Nichols: {err}") from err
    best = result.best
    if not math.isfinite(best.objective):
        raise _refuse(name, model_name, tuning, f"the Ziegler-Nichols start (K_P = {best.kp:.4g} N/m, K_Da = "
                      f"{best.kda:.4g} N s/m) and {len(result.samples) - 1} Monte Carlo candidates diverge or have "
                      "a closed-loop pole |z| >= 1")
    mirror = MirrorController(with_gains(problem.config, best.kp, best.kda, best.kd2a), problem.dt,
                              np.random.default_rng(problem.seed), np.asarray(problem.groups),
                              stiffness_n_per_m=problem.stiffness_n_per_m)
    with threadpool_limits(limits=1, user_api="blas"):
        poles = loop_spectral_radius(problem.model, mirror, cache=stability_cache)
    if poles is not None and poles.radius >= 1.0:
        raise _refuse(name, model_name, tuning, f"the best candidate, K_P = {best.kp:.4g} N/m, has max |z| = "
                      f"{poles.radius:.6f} at {poles.pole_hz:.1f} Hz in the pre-run pole check")
    own = result.study_gains
    nan = math.nan
    chosen = ChosenGains(best.kp, best.kda, best.kd2a, best.objective, best.error_m, best.settle_fraction,
                         nan if own is None else own.objective, result.ultimate_kp_n_per_m, result.ultimate_period_s,
                         len(result.samples) - 1, *((nan,) * 4 if poles is None else
                                                    (poles.radius, poles.pole_hz, poles.min_damping,
                                                     poles.min_damping_hz)))
    _write(cache, key, chosen.to_json())
    _log(name, chosen)
    return chosen


def _log(name: str, c: ChosenGains) -> None:
    logger.info("%s: controller.gains: auto: K_P = %.4g N/m, K_Da = %.4g N s/m, K_D2a = %.3g N s2/m (J = %.4g, the "
                "preset gains' J = %.4g; Ziegler-Nichols K_u = %.4g N/m, T_u = %.4g s; %d Monte Carlo samples): "
                "closed-loop max |z| = %.6f at %.1f Hz, least-damped pole zeta = %.3g at %.1f Hz", name,
                c.kp_n_per_m, c.kda_n_s_per_m, c.kd2a_n_s2_per_m, c.objective, c.preset_objective,
                c.ultimate_kp_n_per_m, c.ultimate_period_s, c.samples, c.radius, c.pole_hz, c.min_damping,
                c.min_damping_hz)
