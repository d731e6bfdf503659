"""§11 simulation 9, Fig. 40: the identification-noise comparison with the control at 10 kHz and 3 sub-steps.

§11: "we have set the control frequency to 10 KHz [...] using 3 sub-steps inside each main commanded position.
[...] at the end of commanded step the three responses converge to the same solution in spite of different
stiffness matrices."  The Fig. 39 sweep of :mod:`activemirror.studies.identify.noise_study` runs first,
unchanged; then each level's ``K̄_I`` drives the *operating loop* over the same random ±100 µm history and noise
seed: the mirror controller at ``control_hz`` of :func:`activemirror.control.presets.mirror_preset` with PD²
gains from a stability check (below) or the preset's own (``gains: preset``, unchecked); the incremental static
feedforward updated ``substeps`` times per step (§8, eq. (64)); commands and forces shaped over half a sub-step;
the actuator range widened as in Fig. 39 (:func:`~activemirror.studies.identify.closed_loop.saturation_free_actuator`).
Each level also gets the static floor its identification error leaves, eq. (68) iterated ``n`` times per step,
``e_j = (A⁻¹ΔK)^n (p̄_{j-1} - p_j)`` (:func:`substep_floor`), which tends to zero as eq. (81)–(82) predict.

**Gains** (``gains: stability``; the study gives none for 10 kHz): the Table 2 4 kHz gains ``K_P, K_Da, K_D2a``
(eq. (52)) × the largest ``s`` of ``f_c/4000, f_c/4000/m, …, 1`` (:func:`activemirror.control.analysis.gain_scale_grid`,
``m = gain_margin``) at which the discrete closed loop of :func:`~.control_limit.actuator_modal_plant` (modes
above ``stability_cutoff_hz`` residualized) is stable at ``s`` and ``s × m``
(:func:`activemirror.control.analysis.stable_gain_scale`); a loop unstable at the gains it would run is not
simulated (eigenvalues cached in the model folder's ``stability_cache.json``, so a rerun is not charged again;
why: ``docs/design/noise-substeps.md``).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

import activemirror.control.analysis as analysis
from activemirror.atomic import atomic_write_text
from activemirror.control.presets import mirror_preset, table2
from activemirror.errors import ConfigError
from activemirror.studies.design.control_limit import actuator_modal_plant
from activemirror.studies.engine.feasibility import STABILITY_CACHE, RadiusCache
from activemirror.studies.engine.histories import random_shapes, step_of
from activemirror.studies.identify.closed_loop import closed_loop_precision
from activemirror.studies.identify.noise_study import run_noise_study, write_noise_study
from activemirror.studies.identify.workflow import load_setup

__all__ = ["OperatingLoop", "LoopStability", "GAINS", "substep_floor", "loop_stability", "operating_at_scale",
           "sensor_range_fraction", "precision_at", "noise_study_at"]

logger = logging.getLogger(__name__)


#: Where the operating loop's PD² gains come from (module docstring).
GAINS = ("stability", "preset")


@dataclass(frozen=True)
class OperatingLoop:
    """The operating loop of Fig. 40.

    Attributes
    ----------
    control_hz : float
        Control frequency [Hz] (§11: 10 kHz).
    substeps : int
        Static-feedforward updates per command step (§11: 3).
    shaping_hz : float or None
        Shaping frequency [Hz] of the command and force profiles (default: half a sub-step, ``2 n / step``).
    gains : {"stability", "preset"}
        PD² gains: the Table 2 4 kHz ones × the largest stable scale (module docstring), or
        :func:`~activemirror.control.presets.mirror_preset`'s as they are.
    stability_cutoff_hz : float or None
        Modes above it enter the stability check as static flexibility [Hz] (None: every mode).
    gain_margin : float
        The chosen gains must leave the loop stable at ``gain_margin ×`` them too (>= 1).
    """

    control_hz: float = 10000.0
    substeps: int = 3
    shaping_hz: float | None = None
    gains: str = "stability"
    stability_cutoff_hz: float | None = 400.0
    gain_margin: float = 1.25

    def __post_init__(self):
        if not (isinstance(self.substeps, int) and 1 <= self.substeps <= 1000):
            raise ConfigError(f"noise study: substeps = {self.substeps!r} must be an integer 1..1000 (§8)")
        if self.shaping_hz is not None and not self.shaping_hz > 0:
            raise ConfigError(f"noise study: shaping_hz = {self.shaping_hz} Hz must be > 0")
        if self.gains not in GAINS:
            raise ConfigError(f"noise study: gains = {self.gains!r}; allowed: 'stability' (Table 2 4 kHz gains × the "
                              "largest stable scale) or 'preset' (control.presets.mirror_preset, unchecked)")
        if self.gains == "stability" and not self.control_hz >= 4000.0:
            raise ConfigError(f"noise study: gains = 'stability' scales the 4 kHz Table 2 gains up from 1 and needs "
                              f"control_hz >= 4000 Hz, got {self.control_hz} Hz; use gains: preset below 4 kHz")
        c = self.stability_cutoff_hz
        if c is not None and not (isinstance(c, (int, float)) and math.isfinite(c) and c > 0):
            raise ConfigError(f"noise study: stability_cutoff_hz = {c!r} Hz must be > 0 (or null: every mode)")
        if not (isinstance(self.gain_margin, (int, float)) and math.isfinite(self.gain_margin)
                and 1.0 <= self.gain_margin <= 10.0):
            raise ConfigError(f"noise study: gain_margin = {self.gain_margin!r} must be in [1, 10] (1: no margin)")

    def shaping_for(self, step_s: float) -> float:
        """Shaping frequency [Hz] for command steps of ``step_s`` [s]."""
        return self.shaping_hz if self.shaping_hz is not None else 2.0 * self.substeps / step_s


def substep_floor(k_true: np.ndarray, k_identified: np.ndarray, kp_n_per_m, positions_m: np.ndarray,
                  substeps: int) -> np.ndarray:
    """Settled error [m] at the end of each step with ``substeps`` incremental feedforward updates, (n, n_act).

    Eq. (68) per sub-step, ``p̄_{k+1} - p = (K̄ + K_P)⁻¹(K̄ - K̄_I)(p̄_k - p)``, from rest; one sub-step is
    :func:`activemirror.studies.identify.closed_loop.static_error_prediction`.

    Examples
    --------
    >>> k = np.array([[2e3]])
    >>> e = substep_floor(k, 0.99 * k, np.array([1e3]), np.array([[1e-5]]), 3)
    >>> float(np.round(e[0, 0] * 1e12, 3))           # -(20/3000)^3 × 10 µm = -2.963 pm
    -2.963
    """
    kp = np.broadcast_to(np.asarray(kp_n_per_m, float), (k_true.shape[0],))
    a = np.linalg.matrix_power(np.linalg.solve(k_true + np.diag(kp), k_true - k_identified), substeps)
    previous = np.zeros(positions_m.shape[1])
    out = np.empty_like(np.asarray(positions_m, float))
    for j, target in enumerate(positions_m):
        out[j] = a @ (previous - target)
        previous = target + out[j]
    return out


def _config(loop: OperatingLoop, step_s: float):
    """``(dt [s], MirrorConfig)`` of the preset at ``loop.control_hz`` with the loop's shaping and sub-steps (the
    preset's gains; :func:`loop_stability` gives the gains that run)."""
    preset = mirror_preset(loop.control_hz)
    c = preset.config
    shaping = loop.shaping_for(step_s)
    return preset.dt_s, dataclasses.replace(
        c, command_shaping=dataclasses.replace(c.command_shaping, frequency_hz=shaping),
        force_shaping=dataclasses.replace(c.force_shaping, frequency_hz=shaping),
        static_feedforward=dataclasses.replace(c.static_feedforward, substeps=loop.substeps, command_period_s=step_s))


def operating_at_scale(loop: OperatingLoop, step_s: float, scale: float = 1.0):
    """``(dt [s], MirrorConfig)`` of the operating loop with the Table 2 4 kHz PD² gains × ``scale`` (what
    ``gains: stability`` runs once its search has chosen ``scale``; unchecked here)."""
    dt, config = _config(loop, step_s)
    base = table2(4000).config.pd2
    config = dataclasses.replace(config, pd2=dataclasses.replace(
        config.pd2, kp_n_per_m=base.kp_n_per_m, kda_n_s_per_m=base.kda_n_s_per_m, kd2a_n_s2_per_m=base.kd2a_n_s2_per_m))
    return dt, analysis.scale_pd2(config, scale)


@dataclass(frozen=True)
class LoopStability:
    """Which PD² gains the operating loop runs with and what its closed-loop eigenvalues say (module docstring).

    ``scale`` is ``K_P`` over Table 2's 4 kHz 1000 N/m (the factor on all three gains with ``gains: stability``);
    ``spectral_radius`` the ``max |z|`` at those gains and ``pole_hz`` [Hz] that pole's frequency;
    ``margin_radius`` the ``max |z|`` at ``gain_margin ×`` the gains (NaN if not computed); ``tried`` the
    ``(scale, max |z|, f [Hz])`` of every loop computed; ``cpu_s`` the CPU seconds the check took (0: all cached).
    """

    gains: str
    scale: float
    kp_n_per_m: float
    kda_n_s_per_m: float
    kd2a_n_s2_per_m: float
    spectral_radius: float
    pole_hz: float
    cutoff_hz: float | None
    n_modes: int
    gain_margin: float
    margin_radius: float
    tried: tuple[tuple[float, float, float], ...]
    cpu_s: float

    @property
    def stable(self) -> bool:
        """The loop at the gains that would run is stable."""
        return self.spectral_radius < 1.0

    @property
    def margin_met(self) -> bool:
        """Also stable at ``gain_margin ×`` those gains."""
        return self.stable and self.margin_radius < 1.0

    def describe(self) -> str:
        """One line for logs and reports, e.g. ``unstable: max|z| = 1.00057 at 310 Hz (...)``."""
        cut = "every mode" if self.cutoff_hz is None else f"modes above {self.cutoff_hz:g} Hz residualized"
        where = (f"K_P = {self.kp_n_per_m:g} N/m, K_Da = {self.kda_n_s_per_m:g} N·s/m, K_D2a = "
                 f"{self.kd2a_n_s2_per_m:g} N·s²/m ({self.scale:.4g} × Table 2 at 4 kHz, gains: {self.gains}); {cut}")
        if not self.stable:
            return f"unstable: max|z| = {self.spectral_radius:.6g} at {self.pole_hz:.0f} Hz ({where})"
        margin = (f"stable at {self.gain_margin:g} × too (max|z| = {self.margin_radius:.8f})" if self.margin_met else
                  f"NOT stable at {self.gain_margin:g} × (max|z| = {self.margin_radius:.8f}): no gain margin")
        return f"stable: max|z| = {self.spectral_radius:.8f} ({self.pole_hz:.0f} Hz pole), {margin} ({where})"

    def to_json(self) -> dict:
        """Plain data (SI units), with the :meth:`describe` line."""
        def plain(v):
            return None if isinstance(v, float) and math.isnan(v) else v

        return {**{k: plain(v) for k, v in dataclasses.asdict(self).items()}, "stable": self.stable,
                "margin_met": self.margin_met, "describe": self.describe()}


def loop_stability(modal, loop: OperatingLoop, step_s: float, *, cache: Path | None = None):
    """The operating loop's gains and their stability (module docstring): ``(LoopStability, (dt [s], MirrorConfig))``.

    ``modal`` is the operating modal model (the engine's); ``cache`` a JSON file for the eigenvalue problems.
    """
    dt, config = _config(loop, step_s)
    plant = actuator_modal_plant(modal, loop.stability_cutoff_hz)
    radius = RadiusCache(None if cache is None else Path(cache), plant, dt)
    base = table2(4000).config.pd2
    start = time.process_time()
    # one BLAS thread: on a shared machine threads slow the dense eigenvalue problem down (control_limit does the same)
    with threadpool_limits(limits=1, user_api="blas"):
        if loop.gains == "stability":
            config = dataclasses.replace(config, pd2=dataclasses.replace(
                config.pd2, kp_n_per_m=base.kp_n_per_m, kda_n_s_per_m=base.kda_n_s_per_m,
                kd2a_n_s2_per_m=base.kd2a_n_s2_per_m))
            start_cfg = config
            choice = analysis.stable_gain_scale(lambda s: radius(analysis.scale_pd2(start_cfg, s)),
                                                analysis.gain_scale_grid(loop.control_hz / 4000.0, loop.gain_margin),
                                                loop.gain_margin)
            config = analysis.scale_pd2(config, choice.scale)
            r, f, r_margin, tried = choice.spectral_radius, choice.pole_hz, choice.margin_radius, choice.tried
        else:
            r, f = radius(config)
            r_margin = radius(analysis.scale_pd2(config, loop.gain_margin))[0] if r < 1.0 else float("nan")
            tried = ((config.pd2.kp_n_per_m / base.kp_n_per_m, r, f),)
    g = config.pd2
    result = LoopStability(loop.gains, g.kp_n_per_m / base.kp_n_per_m, g.kp_n_per_m, g.kda_n_s_per_m, g.kd2a_n_s2_per_m,
                           r, f, loop.stability_cutoff_hz, plant.n_modes, loop.gain_margin, r_margin, tried,
                           time.process_time() - start)
    log = logger.info if result.margin_met else logger.warning
    log("Fig. 40 loop at %g Hz on %d modes: %s (check %.1f CPU s)", loop.control_hz, plant.n_modes,
        result.describe(), result.cpu_s)
    return result, (dt, config)


def sensor_range_fraction(run, positions_m: np.ndarray, step_s: float, range_m: float) -> float:
    """Fraction of the stored samples of a :class:`~activemirror.studies.identify.closed_loop.PrecisionRun` at which
    some actuator displacement lies beyond the position sensor's ±``range_m`` [m] (Table 2: ±0.5 mm).

    The run keeps every ``decimate``-th sample (its ``error_m`` against each step's target), so this is a
    sampled estimate of the full-rate fraction.
    """
    step = step_of(run.time_s, step_s, positions_m.shape[0])
    displacement = run.error_m + positions_m[step]
    return float(np.mean(np.abs(displacement).max(axis=1) > range_m)) if displacement.size else float("nan")


def precision_at(fe, modal, stiffness_n_per_m: np.ndarray, history, operating: tuple, *,
                 rng: np.random.Generator, reference_n_per_m: np.ndarray, lift_saturation: bool = True,
                 decimate: int = 50, progress: bool = False):
    """The closed-loop precision with ``K̄_I`` in the feedforward of the ``operating = (dt [s], MirrorConfig)``
    loop (:func:`loop_stability`), as an :class:`activemirror.studies.identify.closed_loop.PrecisionRun` (the
    largest settled error per step, §11)."""
    return closed_loop_precision(fe, modal, stiffness_n_per_m, history, rng=rng, lift_saturation=lift_saturation,
                                 reference_n_per_m=reference_n_per_m, decimate=decimate, progress=progress,
                                 operating=operating)


def noise_study_at(model: Path | str, out: Path | str, opts, loop: OperatingLoop, *, cache: Path | str | None = None):
    """Run the Fig. 39 sweep (``opts``: :class:`activemirror.studies.identify.noise_study.NoiseStudyOptions`), then
    every level's ``K̄_I`` in ``loop`` (module docstring).

    Returns ``(fig40, fig39, stability)``: the noise-study results and the :class:`LoopStability` of the gains.
    ``fig40`` is written under ``out`` (``noise_study.h5/json`` with ``operating_loop`` in the JSON, figure), the
    Fig. 39 one under ``out/fig39``; ``fig40`` is None, and not simulated, when the loop is unstable at its gains
    (``out/operating_loop.json`` says so).  ``cache``: the eigenvalue cache (default the model folder's
    :data:`~activemirror.studies.engine.feasibility.STABILITY_CACHE`).
    """
    out = Path(out)
    model_dir = Path(model) if Path(model).is_dir() else Path(model).parent
    setup = load_setup(model, opts.identify.residualized, opts.identify.cutoff_hz)
    seed = opts.identify.seed
    # the same history as the Fig. 39 sweep (noise_study.run_noise_study draws it from [seed, 4])
    history = random_shapes(np.random.default_rng([seed, 4]), setup.fe.actuators.count, opts.precision_amplitude_m,
                            opts.precision_steps)
    stability, operating = loop_stability(setup.modal, loop, history.step_s,
                                          cache=model_dir / STABILITY_CACHE if cache is None else Path(cache))
    fig39 = run_noise_study(setup, opts)
    write_noise_study(fig39, out / "fig39")
    _write_json(out / "operating_loop.json", {"control_hz": loop.control_hz, "substeps": loop.substeps,
                                              **stability.to_json()})
    if not np.array_equal(history.positions_m, fig39.positions_m):
        raise ConfigError("noise study: the Fig. 40 history differs from the Fig. 39 one (noise_study changed its "
                          "seeding); the comparison needs the same commands")
    if not stability.stable:
        logger.error("Fig. 40 loop %s: the runs are skipped (a run would report the sensor-bounded limit cycle as a "
                     "precision)", stability.describe())
        return None, fig39, stability
    _, config = operating
    levels = []
    for r in fig39.levels:
        run = precision_at(setup.fe, setup.modal, r.stiffness_n_per_m, history, operating,
                           rng=np.random.default_rng([seed, 3]), reference_n_per_m=setup.k_true_n_per_m,
                           lift_saturation=opts.lift_saturation, progress=opts.progress)
        floor = substep_floor(setup.k_true_n_per_m, r.stiffness_n_per_m, config.pd2.kp_n_per_m, history.positions_m,
                              loop.substeps)
        logger.info("noise level %d at %g Hz, %d sub-steps: settled error %.4g m (4 kHz: %.4g m), eq. (68) floor "
                    "%.4g m", r.level, loop.control_hz, loop.substeps, run.max_error_m.max(), r.max_error_m,
                    np.abs(floor).max())
        levels.append(dataclasses.replace(r, precision=run, predicted_error_m=floor))
    fig40 = dataclasses.replace(fig39, levels=tuple(levels), force_range_n=levels[0].precision.force_range_n)
    paths = write_noise_study(fig40, out)
    summary = json.loads(paths["json"].read_text())
    summary["operating_loop"] = {"control_hz": loop.control_hz, "substeps": loop.substeps, **stability.to_json()}
    _write_json(paths["json"], summary)
    return fig40, fig39, stability


def _write_json(path: Path, data) -> None:
    atomic_write_text(path, json.dumps(data, indent=1))
