"""PD² gain tuning on the modal engine (study §7): Ziegler–Nichols start, then Monte Carlo.

§7: "First standard Ziegler-Nichols tuning rules have been used to obtain a starting value of the PD terms.
Then an optimization of these gains has been performed via a MonteCarlo method."  Here:

1. **Ziegler–Nichols**: the ultimate gain ``K_u`` and period ``T_u`` of the proportional-only mirror loop
   (:func:`activemirror.control.analysis.ultimate_gain`, discrete closed-loop eigenvalues of the modal model
   with the whole sensor/filter/delay/actuator chain); ``K_P = 0.8 K_u``, ``K_Da = K_P T_u / 8``, ``K_D2a = 0``.
2. **Objective** ``J = e_end / 200 nm + s_max`` of one closed-loop run of the history on the modal engine (one
   noise seed for all): ``e_end`` the largest actuator error over the settled final 20 % of any step (§11),
   ``s_max`` the largest fraction of a step after which every actuator stays within ±200 nm; ``J = inf`` for
   a diverging run or an unstable discrete loop (eigenvalues, checked for every would-be improvement).
3. **Monte Carlo**, a seeded (1+1) evolution strategy: each candidate is the best so far times log-normal
   factors ``exp(σ N(0, 1))`` on ``K_P``, ``K_Da``, with ``K_D2a`` moved by ``σ N(0, 1) · K_Da / ω_V`` (``ω_V``
   the derivative filter of eq. (53)-(54)) and kept ``>= 0``; the best is replaced only by a lower ``J``, and
   ``σ`` adapts by Rechenberg's one-fifth rule.  The controller's own gains are judged beside the result (and
   with ``start = "better"`` they are the first best when their ``J`` is lower than the start's).

Run by ``tune-gains`` (:mod:`~activemirror.studies.design.gain_tuning`) and ``controller.gains: auto``
(:mod:`~activemirror.studies.setup.gains`).  Rationale, limits: ``docs/design/controller-design.md``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from activemirror.control.analysis import ModalPlant, closed_loop_eigenvalues, stability_margin, ultimate_gain
from activemirror.control.attitude import AttitudeController
from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table1
from activemirror.control.requirements import PRECISION_M
from activemirror.errors import ConfigError, UnstableLoopError
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import Recorder
from activemirror.studies.engine.runner import run_closed_loop

__all__ = ["TuneSettings", "TuningProblem", "Sample", "TuneResult", "zn_pd_gains", "with_gains", "objective",
           "tune_gains", "actuator_modal_plant", "TOLERANCE_M"]

logger = logging.getLogger(__name__)

TOLERANCE_M = PRECISION_M  # §11: ±200 nm at the end of each command step


def actuator_modal_plant(model, cutoff_hz: float | None = None) -> ModalPlant:
    """The modal model as seen by the mirror loop: :class:`activemirror.control.analysis.ModalPlant`.

    Actuator rows of the mode shapes ``X = C_q[actuators]``, the residual flexibility block ``D`` (eq. (26)), and
    only the modes with a non-zero actuator row (the attitude rotations move no actuator: their poles stay at
    ``z = 1`` whatever the mirror gains, they belong to the attitude loop).  The model must be collocated
    (``B[:, actuators] = Xᵀ``), as :func:`~activemirror.fem_import.reduction.modal.modal_model` builds it.
    With ``cutoff_hz`` the elastic modes above it are residualized too, ``D + Σ x_i x_iᵀ / ω_i²`` (eq. (26): the
    same static flexibility, without their dynamics).
    """
    rows, cols = model.outputs.slice("actuator_displacement"), model.inputs.slice("actuator_force")
    x, b = np.asarray(model.C_q[rows]), np.asarray(model.B[:, cols])
    if not np.allclose(b, x.T, rtol=1e-9, atol=1e-12 * max(np.abs(x).max(), 1e-300)):
        raise ConfigError("the eigenvalue analysis of the mirror loop needs a collocated modal model (B = C_qᵀ on "
                          "the actuators), as fem_import.reduction.modal.modal_model builds it")
    seen = np.abs(x).max(axis=0) > 1e-12 * np.abs(x).max()
    d = np.array(model.D[rows, cols], dtype=float)
    if cutoff_hz is not None:
        high = seen & (model.omega > 2.0 * math.pi * cutoff_hz)
        d += (x[:, high] / model.omega[high] ** 2) @ x[:, high].T
        seen &= ~high
    return ModalPlant(model.omega[seen], model.zeta[seen], x[:, seen], d)


@dataclass(frozen=True)
class TuneSettings:
    """Settings of the tuning (SI units).

    Attributes
    ----------
    samples : int
        Monte Carlo candidates.
    sigma : float
        Initial spread of the multiplicative log-normal steps on ``K_P`` and ``K_Da`` [-] (natural log).
    seed : int
        Seed of the candidate generator.
    kp_max_n_per_m : float
        Upper end of the ultimate-gain search [N/m].
    kp_min_n_per_m : float
        Lower end of the ultimate-gain search [N/m] (the proportional loop must be stable there).
    rel_tol : float
        Relative tolerance of the ultimate gain [-].
    stability_cutoff_hz : float or None
        Modes above it enter the eigenvalue analyses (ultimate point, stability of improving candidates) as
        static flexibility only (:func:`actuator_modal_plant`): an approximation that keeps the
        standard model's eigenvalue problems small; the closed-loop runs keep every mode.  None: every mode.
    start : str
        Where the Monte Carlo starts: ``"ziegler-nichols"`` (§7), or ``"better"``: the controller's own gains
        instead when their ``J`` is lower (finite, so their loop was checked stable).
    """

    samples: int = 30
    sigma: float = 0.5
    seed: int = 2007
    kp_max_n_per_m: float = 1e6
    kp_min_n_per_m: float = 1e-3
    rel_tol: float = 1e-2
    stability_cutoff_hz: float | None = None
    start: str = "ziegler-nichols"

    def __post_init__(self):
        if not (isinstance(self.samples, int) and self.samples >= 0):
            raise ConfigError(f"tune-gains: samples = {self.samples!r} must be an integer >= 0")
        if not (math.isfinite(self.sigma) and 0.0 < self.sigma <= 3.0):
            raise ConfigError(f"tune-gains: sigma = {self.sigma} must be in (0, 3] (log-normal spread)")
        if not (0.0 < self.kp_min_n_per_m < self.kp_max_n_per_m):
            raise ConfigError(f"tune-gains: need 0 < kp_min_n_per_m < kp_max_n_per_m [N/m], got "
                              f"{self.kp_min_n_per_m}, {self.kp_max_n_per_m}")
        if not 0.0 < self.rel_tol < 1.0:
            raise ConfigError(f"tune-gains: rel_tol = {self.rel_tol} must be in (0, 1)")
        if self.stability_cutoff_hz is not None and not self.stability_cutoff_hz > 0:
            raise ConfigError(f"tune-gains: stability_cutoff_hz = {self.stability_cutoff_hz} Hz must be > 0")
        if self.start not in ("ziegler-nichols", "better"):
            raise ConfigError(f"tune-gains: start = {self.start!r} must be 'ziegler-nichols' or 'better'")


@dataclass(frozen=True)
class TuningProblem:
    """What a gain set is judged on: a modal model, the controller around the gains, and the commanded history.

    Attributes
    ----------
    model : ModalModel
        The modal engine's model (collocated; see :func:`actuator_modal_plant`).
    config : MirrorConfig
        The mirror controller; only its ``pd2`` gains change.
    dt : float
        Control sample period [s].
    groups : ndarray of int
        Mirror of each actuator.
    stiffness_n_per_m : ndarray or None
        ``K̄_I`` of the static feedforward [N/m].
    history : CommandHistory
    seed : int
        Noise seed of every run (common random numbers).
    attitude : bool
        Run the Table 1 attitude loop too.
    engine : ModalEngine or None
        The modal engine of ``model``, reset before every run, so that its exact transition coefficients (one
        ``expm`` per mode, the same for every gain set: most of a run's CPU time on large models) are
        computed once; None: a new engine per run.
    """

    model: object
    config: object
    dt: float
    groups: np.ndarray
    stiffness_n_per_m: np.ndarray | None
    history: object
    seed: int = 0
    attitude: bool = False
    engine: object = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Sample:
    """One evaluated gain set: ``kp`` [N/m], ``kda`` [N·s/m], ``kd2a`` [N·s²/m], the objective and its parts."""

    index: int
    kp: float
    kda: float
    kd2a: float
    objective: float
    error_m: float
    settle_fraction: float
    accepted: bool
    note: str = ""
    cpu_s: float = field(default=0.0, compare=False)

    def to_json(self) -> dict:
        """The fields, ``inf`` written as ``"inf"`` and NaN as null (JSON has neither; :meth:`from_json` reads them)."""
        return {k: _json_float(v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_json(cls, data: dict) -> Sample:
        return cls(**{k: (math.inf if v == "inf" else math.nan if v is None else v) for k, v in data.items()})


@dataclass(frozen=True)
class TuneResult:
    """The ultimate point, the Ziegler–Nichols start, the best gain set and every sample (the start is index 0);
    ``study_gains``: the study's own gains (Table 2 for the 4 kHz preset) judged by the same objective."""

    ultimate_kp_n_per_m: float
    ultimate_period_s: float
    start: Sample
    best: Sample
    samples: tuple[Sample, ...] = field(default_factory=tuple)
    study_gains: Sample | None = None

    def to_json(self) -> dict:
        return {"ultimate_kp_n_per_m": self.ultimate_kp_n_per_m,
                "ultimate_period_s": _json_float(self.ultimate_period_s),
                "start": self.start.to_json(), "best": self.best.to_json(),
                "study_gains": None if self.study_gains is None else self.study_gains.to_json(),
                "samples": [s.to_json() for s in self.samples]}

    @classmethod
    def from_json(cls, data: dict) -> TuneResult:
        """The result written by :meth:`to_json` (a finished or a partial ``tune_gains.json``)."""
        study = data.get("study_gains")
        period = data["ultimate_period_s"]
        return cls(float(data["ultimate_kp_n_per_m"]), math.inf if period == "inf" else float(period),
                   Sample.from_json(data["start"]), Sample.from_json(data["best"]),
                   tuple(Sample.from_json(s) for s in data["samples"]),
                   None if study is None else Sample.from_json(study))


def _json_float(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def zn_pd_gains(ultimate_kp_n_per_m: float, ultimate_period_s: float) -> tuple[float, float, float]:
    """Ziegler–Nichols PD rule: ``(K_P, K_Da, K_D2a) = (0.8 K_u, 0.8 K_u T_u / 8, 0)``.

    Examples
    --------
    >>> zn_pd_gains(1000.0, 0.008)
    (800.0, 0.8, 0.0)
    """
    kp = 0.8 * ultimate_kp_n_per_m
    return kp, kp * ultimate_period_s / 8.0, 0.0


def with_gains(config, kp: float, kda: float, kd2a: float):
    """``config`` (MirrorConfig) with the PD² gains ``K_P`` [N/m], ``K_Da`` [N·s/m], ``K_D2a`` [N·s²/m]."""
    return dataclasses.replace(config, pd2=dataclasses.replace(config.pd2, kp_n_per_m=float(kp),
                                                                kda_n_s_per_m=float(kda),
                                                                kd2a_n_s2_per_m=float(kd2a)))


def _stable(problem: TuningProblem, kp: float, kda: float, kd2a: float, cutoff_hz: float | None = None) -> bool:
    with threadpool_limits(limits=1, user_api="blas"):
        z = closed_loop_eigenvalues(actuator_modal_plant(problem.model, cutoff_hz),
                                    with_gains(problem.config, kp, kda, kd2a), problem.dt)
    return stability_margin(z) > 0.0


def objective(problem: TuningProblem, kp: float, kda: float, kd2a: float) -> tuple[float, float, float]:
    """``(J, e_end [m], s_max)`` of one gain set (module docstring, step 2); ``J = inf`` when the run diverges."""
    rng = np.random.default_rng(problem.seed)
    mirror = MirrorController(with_gains(problem.config, kp, kda, kd2a), problem.dt, rng, problem.groups,
                              stiffness_n_per_m=problem.stiffness_n_per_m)
    attitude = AttitudeController(table1().config, table1().dt_s, rng) if problem.attitude else None
    engine = ModalEngine(problem.model) if problem.engine is None else problem.engine
    engine.reset()
    rec = Recorder(engine.n_actuators, problem.dt, problem.history.step_s, decimate=max(1, int(1 / problem.dt) // 50),
                   tolerance_m=TOLERANCE_M, n_los=engine.n_los)
    try:
        run_closed_loop(engine, mirror, problem.history, attitude=attitude, recorder=rec, progress=False)
    except UnstableLoopError:
        return math.inf, math.inf, 1.0
    error = float(np.max(rec.step_metric("max_error_settled_m")))
    settle = float(np.max(rec.step_metric("settle_fraction")))
    return error / TOLERANCE_M + settle, error, settle


def _evaluate(problem, index, kp, kda, kd2a, best_j: float, note: str = "", cutoff_hz: float | None = None) -> Sample:
    cpu0 = time.process_time()
    j, e, s = objective(problem, kp, kda, kd2a)
    if j < best_j and not _stable(problem, kp, kda, kd2a, cutoff_hz):
        return Sample(index, kp, kda, kd2a, math.inf, e, s, False, "unstable (eigenvalues)",
                      time.process_time() - cpu0)
    return Sample(index, kp, kda, kd2a, j, e, s, j < best_j, note, time.process_time() - cpu0)


def _start(problem: TuningProblem, settings: TuneSettings) -> tuple[float, float, Sample, Sample]:
    """The ultimate point ``(K_u, T_u)``, the Ziegler–Nichols start and the study's own gains, evaluated."""
    with threadpool_limits(limits=1, user_api="blas"):
        u = ultimate_gain(actuator_modal_plant(problem.model, settings.stability_cutoff_hz), problem.config, problem.dt,
                          kp_max_n_per_m=settings.kp_max_n_per_m, kp_min_n_per_m=settings.kp_min_n_per_m,
                          rel_tol=settings.rel_tol)
    kp, kda, kd2a = zn_pd_gains(u.kp_n_per_m, u.period_s)
    logger.info("Ziegler-Nichols: K_u = %.4g N/m, T_u = %.4g s -> K_P = %.4g N/m, K_Da = %.4g N s/m", u.kp_n_per_m,
                u.period_s, kp, kda)
    cutoff = settings.stability_cutoff_hz
    start = _evaluate(problem, 0, kp, kda, kd2a, math.inf, "Ziegler-Nichols start", cutoff)
    if not math.isfinite(start.objective):
        logger.warning("the Ziegler-Nichols start diverges or is unstable: J = inf")
    g = problem.config.pd2
    own = _evaluate(problem, -1, g.kp_n_per_m, g.kda_n_s_per_m, g.kd2a_n_s2_per_m, math.inf, "study gains", cutoff)
    logger.info("study gains (K_P = %.4g, K_Da = %.4g, K_D2a = %.3g): J = %.4g", g.kp_n_per_m, g.kda_n_s_per_m,
                g.kd2a_n_s2_per_m, own.objective)
    return u.kp_n_per_m, u.period_s, start, dataclasses.replace(own, accepted=False)


def _first_best(start: Sample, own: Sample | None, settings: TuneSettings) -> Sample:
    """The best before the first Monte Carlo candidate: the start, or (``settings.start == "better"``) the
    controller's own gains when their ``J`` is lower."""
    if settings.start == "better" and own is not None and own.objective < start.objective:
        return own
    return start


def _candidate(best: Sample, sigma: float, z: np.ndarray, omega_v: float) -> tuple[float, float, float]:
    """Step 3 of the module docstring: log-normal on ``K_P``, ``K_Da``; additive on ``K_D2a`` with the scale
    ``K_Da / ω_V`` of the best so far (``ω_V`` [rad/s]: the derivative filter, eq. (53)-(54)), kept ``>= 0``."""
    return (best.kp * math.exp(sigma * z[0]), best.kda * math.exp(sigma * z[1]),
            max(0.0, best.kd2a + sigma * z[2] * best.kda / omega_v))


def _next_sigma(sigma: float, accepted: bool) -> float:
    """Rechenberg's one-fifth rule within ``[0.02, 2]``."""
    return min(2.0, max(0.02, sigma * math.exp(1.0 / 3.0 if accepted else -1.0 / 12.0)))


def _replay(previous: TuneResult, settings: TuneSettings, rng, omega_v: float) -> tuple[Sample, float]:
    """Advance ``rng`` over the samples of ``previous`` (same seed) and return its best and the spread to go on
    with; every candidate must come out as recorded, else the settings or the code differ.

    Raises
    ------
    ConfigError
        A recorded candidate differs from the one this seed gives.
    """
    best, sigma = _first_best(previous.start, previous.study_gains, settings), settings.sigma
    for s in previous.samples[1:]:
        cand = _candidate(best, sigma, rng.standard_normal(3), omega_v)
        if cand != (s.kp, s.kda, s.kd2a):
            raise ConfigError(f"tune-gains --resume: sample {s.index} of the previous run has gains "
                              f"{(s.kp, s.kda, s.kd2a)}, but seed {settings.seed} gives {cand}: the previous run used "
                              "other settings or code; start a new --out")
        sigma = _next_sigma(sigma, s.accepted)
        best = s if s.accepted else best
    return best, sigma


def tune_gains(problem: TuningProblem, settings: TuneSettings, *, previous: TuneResult | None = None,
               on_sample=None) -> TuneResult:
    """Ziegler–Nichols start then Monte Carlo (module docstring).

    Parameters
    ----------
    previous : TuneResult, optional
        A run of the same problem and settings that stopped early (fewer samples): its ultimate point, start and
        samples are kept and the Monte Carlo goes on from its last sample, so the result equals one
        uninterrupted run of ``settings.samples``.
    on_sample : callable, optional
        Called with the partial :class:`TuneResult` after every sample (e.g. to write it, so that a long run
        that stops keeps what it finished).
    """
    if problem.engine is None:
        problem = dataclasses.replace(problem, engine=ModalEngine(problem.model))
    if previous is None:
        ku, tu, start, own = _start(problem, settings)
        samples = [start]
    else:
        ku, tu, start, own = (previous.ultimate_kp_n_per_m, previous.ultimate_period_s, previous.start,
                              previous.study_gains)
        samples = list(previous.samples[:settings.samples + 1])
        previous = dataclasses.replace(previous, samples=tuple(samples))
    rng = np.random.default_rng(settings.seed)
    omega_v = 2.0 * math.pi * problem.config.pd2.derivative_filter_hz
    best, sigma = ((_first_best(start, own, settings), settings.sigma) if previous is None
                   else _replay(previous, settings, rng, omega_v))
    cutoff = settings.stability_cutoff_hz
    for i in range(len(samples), settings.samples + 1):
        cand = _candidate(best, sigma, rng.standard_normal(3), omega_v)
        sample = _evaluate(problem, i, *cand, best.objective, f"sigma {sigma:.3g}", cutoff)
        samples.append(sample)
        sigma = _next_sigma(sigma, sample.accepted)
        if sample.accepted:
            best = sample
            logger.info("Monte Carlo %d: J = %.4g (K_P = %.4g, K_Da = %.4g, K_D2a = %.3g)", i, sample.objective,
                        *cand)
        if on_sample is not None:
            on_sample(TuneResult(ku, tu, start, best, tuple(samples), own))
    return TuneResult(ku, tu, start, best, tuple(samples), own)
