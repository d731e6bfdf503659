"""Fig. 39: the effect of the identification noise on the closed-loop precision (§11, simulation 9).

For each §11 noise level (0: no noise or quantization; 1–3: ``σ_p`` = 30, 90, 150 nm and ``σ_F`` = 1e-5, 3e-5,
5e-5 N with 16-bit converters, :data:`.NOISE_LEVELS`):

1. a §9 reference run at constant command gives the ``σ_p``, ``σ_F`` of the pre-operational loop at that level
   (:func:`.closed_loop.reference_noise`: sensor and actuator noise, quantization, attitude loop on);
2. the static-response approach identifies ``K̄_I`` (eq. (94)–(101)) from the same commands for every level,
   with the eq. (102) errors of those ``σ`` and eq. (103)'s ``n`` (§11: "all the identifications were performed
   through the static response approach");
3. the operating loop (Table 2 at 4 kHz, level-1 noise, incremental static feedforward with ``K̄_I``) runs the
   same random shapes of ±100 µm (``studies.histories.random_shapes``) with the same noise seed, so the levels
   differ only in ``K̄_I``; the largest settled error per step is the Fig. 39 precision (±200 nm required).

Besides the measured precision each level carries the static floor that its identification error alone leaves,
eq. (68) iterated over the history (:func:`.closed_loop.static_error_prediction`), an independent check of the
closed loop.  The actuator saturation is lifted for step 3 by default (:mod:`.closed_loop`: the study's ±100 µm
forces are beyond 0.2 N as well).  Results, each written atomically: ``noise_study.h5`` (per level ``K̄_I``,
errors, precision, prediction), ``noise_study.json`` (the summary table), ``figures/fig39_noise_study.png``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from dataclasses import dataclass
from pathlib import Path

import h5py
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from tqdm import tqdm

from activemirror.atomic import atomic_write, atomic_write_text
from activemirror.control.requirements import PRECISION_M
from activemirror.errors import ConfigError
from activemirror.identification.metrics import StiffnessErrors, stiffness_errors
from activemirror.identification.static_response import NoiseModel, noise_level
from activemirror.studies.engine.histories import random_shapes
from activemirror.studies.identify.closed_loop import (
    PrecisionRun,
    closed_loop_precision,
    reference_noise,
    static_error_prediction,
)
from activemirror.studies.identify.workflow import (
    IdentifyOptions,
    Setup,
    _commands,
    identify_static,
    load_setup,
)
from activemirror.studies.setup.stiffness_file import SCHEMA, SCHEMA_VERSION

__all__ = ["NoiseStudyOptions", "LevelResult", "NoiseStudyResult", "run_noise_study", "noise_study",
           "write_noise_study", "format_noise_table", "TOLERANCE_M"]

logger = logging.getLogger(__name__)

#: §11: "the controller requested precision at the end of each command step is ±200E-9 m".
TOLERANCE_M = PRECISION_M


@dataclass(frozen=True)
class NoiseStudyOptions:
    """Settings of the Fig. 39 sweep (SI units).

    Attributes
    ----------
    levels : tuple of int
        §11 noise levels of the identification (each 0–3).
    identify : IdentifyOptions
        The static-response identification: ``commands``, ``step_s``, ``amplitude_m``, ``optimized``,
        ``settle_fraction``, ``residualized``, ``symmetrize``, ``seed`` are used (method and noise are set here).
    reference_steps : int
        Command steps of each §9 reference run.
    precision_steps : int
        Command steps (0.5 s, Table 2) of each closed-loop precision run.
    precision_amplitude_m : float
        Half range of the random shapes [m] (§11: ±100 µm).
    lift_saturation : bool
        Widen the actuator range for the precision runs, keeping the 16-bit resolution (:mod:`.closed_loop`).
    progress : bool
        Progress bars.
    """

    levels: tuple[int, ...] = (0, 1, 2, 3)
    identify: IdentifyOptions = IdentifyOptions(progress=False)
    reference_steps: int = 4
    precision_steps: int = 10
    precision_amplitude_m: float = 1e-4
    lift_saturation: bool = True
    progress: bool = True

    def __post_init__(self):
        if not self.levels:
            raise ConfigError("noise study: levels is empty; give some of §11's levels 0, 1, 2, 3")
        for level in self.levels:
            noise_level(level)
        if len(set(self.levels)) != len(self.levels):
            raise ConfigError(f"noise study: levels {self.levels} repeat a level")
        if self.identify.method != "static":
            raise ConfigError("noise study: the identifications use the static-response approach (§11); "
                              f"identify.method = {self.identify.method!r}")
        if self.reference_steps < 1 or self.precision_steps < 1:
            raise ConfigError(f"noise study: reference_steps = {self.reference_steps} and precision_steps = "
                              f"{self.precision_steps} must be >= 1")
        if not 0.0 < self.precision_amplitude_m <= 5e-4:
            raise ConfigError(f"noise study: precision_amplitude_m = {self.precision_amplitude_m} m must be in "
                              "(0, 5e-4] m (the ±0.5 mm sensor range)")


@dataclass(frozen=True)
class LevelResult:
    """One noise level of the sweep.

    Attributes
    ----------
    level : int
    noise : NoiseModel
        ``σ_p`` [m], ``σ_F`` [N] of the §9 reference run (used in eq. (102)).
    n_averaged : int
        Eq. (103)'s ``n``.
    stiffness_n_per_m : ndarray (n_act, n_act)
        ``K̄_I``.
    errors : StiffnessErrors
        Against the reference of eq. (109) (or (108)).
    precision : PrecisionRun
        The closed-loop check with ``K̄_I``.
    predicted_error_m : ndarray (steps, n_act)
        Eq. (68) static floor of ``K̄_I`` over the same history [m].
    """

    level: int
    noise: NoiseModel
    n_averaged: int
    stiffness_n_per_m: np.ndarray
    errors: StiffnessErrors
    precision: PrecisionRun
    predicted_error_m: np.ndarray

    @property
    def max_error_m(self) -> float:
        """Largest settled error over all steps [m]."""
        return float(self.precision.max_error_m.max())

    @property
    def max_predicted_m(self) -> float:
        """Largest eq. (68) floor over all steps and actuators [m]."""
        return float(np.abs(self.predicted_error_m).max())

    def summary(self) -> dict:
        """JSON-ready numbers of this level (SI units, percentages in %)."""
        return {"level": self.level, "sigma_p_m": self.noise.sigma_p_m, "sigma_f_n": self.noise.sigma_f_n,
                "n_averaged": self.n_averaged,
                "diagonal_max_abs_pct": self.errors.max_abs_diagonal_pct,
                "diagonal_rms_pct": self.errors.rms_diagonal_pct,
                "off_diagonal_max_abs_pct": self.errors.max_abs_off_diagonal_pct,
                "frobenius_pct": 100.0 * self.errors.frobenius_rel,
                "max_settled_error_m": self.max_error_m,
                "max_settled_error_per_step_m": self.precision.max_error_m.tolist(),
                "eq68_floor_m": self.max_predicted_m,
                "max_force_n": float(self.precision.max_force_n.max()),
                "meets_200nm": bool(self.max_error_m <= TOLERANCE_M)}


@dataclass(frozen=True)
class NoiseStudyResult:
    """The sweep: one :class:`LevelResult` per level, the reference ``K̄`` [N/m] and the history [m]."""

    levels: tuple[LevelResult, ...]
    k_ref_n_per_m: np.ndarray
    positions_m: np.ndarray
    step_s: float
    force_range_n: float
    model: str

    def level(self, level: int) -> LevelResult:
        """The result of noise ``level``."""
        for item in self.levels:
            if item.level == level:
                return item
        raise KeyError(f"noise level {level} was not run (levels {[r.level for r in self.levels]})")

    def summary(self) -> dict:
        """JSON-ready summary of the sweep."""
        return {"model": self.model, "figure": "Fig. 39 (study §11, simulation 9)", "tolerance_m": TOLERANCE_M,
                "precision_steps": int(self.positions_m.shape[0]), "step_s": self.step_s,
                "precision_amplitude_m": float(np.abs(self.positions_m).max()),
                "force_range_n": self.force_range_n, "levels": [r.summary() for r in self.levels]}


def _level(setup: Setup, opts: NoiseStudyOptions, level: int, p_req, steady, history) -> LevelResult:
    ident = dataclasses.replace(opts.identify, noise=level)
    seed = opts.identify.seed
    noise = reference_noise(setup.fe, setup.modal, level=level, step_s=ident.step_s,
                            settle_fraction=ident.settle_fraction, steps=opts.reference_steps,
                            rng=np.random.default_rng([seed, level, 1]), progress=opts.progress)
    est, n_avg = identify_static(setup, ident, noise, np.random.default_rng([seed, level, 2]), p_req, steady)
    errors: StiffnessErrors = stiffness_errors(est.stiffness_n_per_m, setup.k_ref_n_per_m)
    # the same controller noise for every level: the levels differ only in K̄_I
    run = closed_loop_precision(setup.fe, setup.modal, est.stiffness_n_per_m, history,
                                rng=np.random.default_rng([seed, 3]), lift_saturation=opts.lift_saturation,
                                reference_n_per_m=setup.k_true_n_per_m, progress=opts.progress)
    predicted = static_error_prediction(setup.k_true_n_per_m, est.stiffness_n_per_m, setup.plant.kp_n_per_m,
                                        history.positions_m)
    logger.info("noise level %d: σ_p = %.3g m, σ_F = %.3g N, diagonal error max %.3g %%, settled error %.4g m "
                "(eq. (68) floor %.4g m)", level, noise.sigma_p_m, noise.sigma_f_n, errors.max_abs_diagonal_pct,
                run.max_error_m.max(), np.abs(predicted).max())
    return LevelResult(level, noise, n_avg, est.stiffness_n_per_m, errors, run, predicted)


def run_noise_study(setup: Setup, opts: NoiseStudyOptions) -> NoiseStudyResult:
    """Run the Fig. 39 sweep on a loaded :class:`~.workflow.Setup` (module docstring for the steps)."""
    seed = opts.identify.seed
    p_req, steady = _commands(opts.identify, setup.plant, setup.fe.actuators.group, np.random.default_rng(seed))
    history = random_shapes(np.random.default_rng([seed, 4]), setup.fe.actuators.count, opts.precision_amplitude_m,
                            opts.precision_steps)

    levels = tqdm(opts.levels, desc="noise study", unit="level", disable=not opts.progress, leave=False)
    results = tuple(_level(setup, opts, level, p_req, steady, history) for level in levels)
    return NoiseStudyResult(results, setup.k_ref_n_per_m, history.positions_m, history.step_s,
                            results[0].precision.force_range_n, setup.fe.name)


def format_noise_table(result: NoiseStudyResult) -> str:
    """The sweep as a text table (for the CLI; the library never prints)."""
    lines = [f"Fig. 39 noise study on {result.model}: {result.positions_m.shape[0]} steps of "
             f"±{1e6 * np.abs(result.positions_m).max():.4g} µm, actuator range ±{result.force_range_n:.4g} N",
             "  level  σ_p [nm]  σ_F [N]    diag max [%]  diag RMS [%]  off-diag max [%]  settled max [nm]  "
             "eq.(68) floor [nm]  ±200 nm"]
    for r in result.levels:
        lines.append(f"  {r.level:5d}  {1e9 * r.noise.sigma_p_m:8.3g}  {r.noise.sigma_f_n:9.3g}  "
                     f"{r.errors.max_abs_diagonal_pct:12.4g}  {r.errors.rms_diagonal_pct:12.4g}  "
                     f"{r.errors.max_abs_off_diagonal_pct:16.4g}  {1e9 * r.max_error_m:16.4g}  "
                     f"{1e9 * r.max_predicted_m:18.4g}  {'yes' if r.max_error_m <= TOLERANCE_M else 'no'}")
    return "\n".join(lines)


def write_noise_study(result: NoiseStudyResult, out: Path | str) -> dict[str, Path]:
    """Write ``noise_study.h5``, ``noise_study.json`` and ``figures/fig39_noise_study.png`` under ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    h5_path, json_path = out / "noise_study.h5", out / "noise_study.json"

    def write_h5(tmp: Path) -> None:
        with h5py.File(tmp, "w") as h5:
            h5.attrs.update({"schema": SCHEMA + ".noise_study", "schema_version": SCHEMA_VERSION,
                             "model": result.model, "step_s": result.step_s, "force_range_n": result.force_range_n,
                             "tolerance_m": TOLERANCE_M})
            h5["reference_stiffness_n_per_m"] = result.k_ref_n_per_m
            h5["positions_m"] = result.positions_m
            for r in result.levels:
                g = h5.create_group(f"level_{r.level}")
                g.attrs.update({k: v for k, v in r.summary().items() if np.isscalar(v)})
                g["stiffness_n_per_m"] = r.stiffness_n_per_m
                g["diagonal_error_pct"] = r.errors.diagonal_pct
                g["max_settled_error_m"] = r.precision.max_error_m
                g["max_force_n"] = r.precision.max_force_n
                g["eq68_error_m"] = r.predicted_error_m
                g["time_s"] = r.precision.time_s
                g["error_m"] = r.precision.error_m

    atomic_write(h5_path, write_h5)
    atomic_write_text(json_path, json.dumps(result.summary(), indent=1))
    return {"h5": h5_path, "json": json_path, "figure": _figure(result, out / "figures")}


def noise_study(model: Path | str, out: Path | str, opts: NoiseStudyOptions) -> NoiseStudyResult:
    """Load ``MODEL_DIR``, run the sweep and write its files (the ``identify --noise-study`` command)."""
    setup = load_setup(model, opts.identify.residualized, opts.identify.cutoff_hz)
    result = run_noise_study(setup, opts)
    write_noise_study(result, out)
    return result


def _figure(result: NoiseStudyResult, folder: Path) -> Path:
    """Fig. 39 style: the response of the worst actuator per level, the settled error per step, K̄_I errors."""
    matplotlib.use("Agg")

    folder.mkdir(parents=True, exist_ok=True)
    worst = result.levels[-1]
    act = int(np.argmax(np.abs(worst.precision.error_m[-max(1, worst.precision.time_s.size // 10):]).max(axis=0)))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for r in result.levels:
        axes[0].plot(r.precision.time_s, 1e9 * r.precision.error_m[:, act], lw=0.8, label=f"{r.level} noise")
        axes[1].plot(np.arange(1, r.precision.max_error_m.size + 1), 1e9 * r.precision.max_error_m, "o-",
                     label=f"{r.level} noise")
    for ax in axes[:2]:
        ax.axhline(200.0, color="k", ls="--", lw=0.8)
        ax.legend(fontsize=8)
    axes[0].axhline(-200.0, color="k", ls="--", lw=0.8)
    axes[0].set_yscale("symlog", linthresh=200.0)
    axes[0].set(xlabel="time [s]", ylabel=f"actuator {act}: S − p_req [nm]",
                title="Fig. 39: responses with K̄_I of each noise level")
    axes[1].set(xlabel="command step", ylabel="largest settled error [nm]", yscale="log",
                title="last 20 % of each step (±200 nm, §11)")
    levels = [r.level for r in result.levels]
    for name, marker, label in (("max_abs_diagonal_pct", "o-", "diagonal max"), ("rms_diagonal_pct", "s-",
                                 "diagonal RMS"), ("max_abs_off_diagonal_pct", "^-", "off-diagonal max")):
        axes[2].semilogy(levels, [max(getattr(r.errors, name), 1e-12) for r in result.levels], marker, label=label)
    axes[2].set(xlabel="identification noise level", ylabel="error of K̄_I [%]", xticks=levels,
                title="identification error (eq. (109) reference)")
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    path = folder / "fig39_noise_study.png"
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, bbox_inches="tight", format="png"))
    plt.close(fig)
    return path
