"""The identification workflow behind ``activemirror identify``: model in, K̄_I and F₀ out.

:func:`run_identify` loads a saved FE model, makes the commands, obtains the settled averages by the static
route (eq. (94)–(103)) or the simulated one (closed loop without feedforward), fits eq. (85), compares with the
reference of eq. (108)/(109), optionally checks the closed-loop precision the estimate gives (Fig. 39), and
writes ``stiffness.h5`` (:func:`~activemirror.studies.setup.stiffness_file.load_identified` reads it, for a
study's ``controller.stiffness: path``), ``errors.txt`` and ``figures/*.png``.  It runs the engine, so it lives
in ``studies``; the numerical core ``activemirror.identification`` stays numpy/scipy.

Route ``static``: Table 2 (4 kHz) proportional gains, the residualized flexibility K̄⁻¹ of the FE model
(eq. (99), reference eq. (109)) or the truncated modal one (eq. (100), reference eq. (108)), the eq. (102)
errors of the §11 noise level with eq. (103)'s ``n`` (the level's sensor and actuator ``σ`` plus the 16-bit
``lsb²/12``, or with ``sigma_from_run`` the ``σ_p``, ``σ_F`` of a §9 reference run, :mod:`.closed_loop`).
Route ``simulated``: the closed loop on the modal engine with the Table 2 controller (feedforward off, the noise
and 16-bit quantization of the level, level 0 without either) and the Table 1 attitude loop where the model has
attitude outputs (:mod:`.closed_loop`).  :mod:`.noise_study` runs the Fig. 39 sweep on top of these pieces.

The simulated route's modal cut-off (:data:`SIMULATED_CUTOFF_HZ`, ``--cutoff-hz``) and its settle check (ringing
of soft petal hinges in the averaging window) are explained in ``docs/design/identification-workflow.md``.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from tqdm import tqdm

import activemirror.studies.identify.closed_loop as closed_loop
from activemirror.atomic import atomic_write_text
from activemirror.control.presets import table2
from activemirror.errors import ConfigError, ModelFileError
from activemirror.fem_import.model import FEMODEL_FILE, load_femodel
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.identification.commands import optimized_commands, random_commands
from activemirror.identification.least_squares import StiffnessEstimate, check_command_count, identify_ldl
from activemirror.identification.metrics import (
    StiffnessErrors,
    format_error_table,
    reference_from_flexibility,
    residual_over_noise,
    stiffness_errors,
)
from activemirror.identification.static_response import (
    NoiseModel,
    StaticPlant,
    SteadyData,
    add_averaging_errors,
    n_averaged,
    noise_level,
    steady_response,
)
from activemirror.studies.engine.histories import random_shapes
from activemirror.studies.setup.stiffness_file import save_identified

__all__ = ["IdentifyOptions", "IdentifyResult", "Setup", "load_setup", "identify_static", "run_identify"]

logger = logging.getLogger(__name__)

STROKE_M = 5e-4  # Table 3 actuator stroke / sensor range
CONTROL_HZ = 4000.0  # Table 2 column of the identification and precision runs
REFERENCE_STEPS = 4  # §9 reference run: "a few times the command step length"
FULL_CUTOFF_HZ = 1000.0  # §3: modes kept up to 1000 Hz (static route, precision checks)
#: default modal cut-off of the simulated process [Hz]; the outputs stay residualized (eq. (26)), so the static
#: response is exact at any cut-off, and the modes above it only act quasi-statically on the settled window
#: (docs/design/identification-workflow.md)
SIMULATED_CUTOFF_HZ = 150.0
#: settle check of the simulated process: warn when the fit residual and the averaging noise differ by more than
#: this factor either way (settled runs stay well inside it; docs/design/identification-workflow.md)
SETTLE_RATIO_WARN = 1.2
FORCE_RANGE_N = (0.1, 0.18)  # optimized commands: high but below the 0.2 N saturation (Table 3)


@dataclass(frozen=True)
class IdentifyOptions:
    """Options of one identification run (the CLI flags), SI units."""

    method: str = "static"
    commands: int = 3000
    step_s: float = 0.5
    noise: int = 1
    optimized: bool = False
    amplitude_m: float = 1e-5
    settle_fraction: float = 0.5
    residualized: bool = True
    symmetrize: bool = False
    seed: int = 2007
    progress: bool = True
    precision_steps: int = 0
    precision_amplitude_m: float = 1e-4
    lift_saturation: bool = False
    sigma_from_run: bool = False
    #: elastic modes of the modal engine up to this frequency [Hz]; None: :data:`SIMULATED_CUTOFF_HZ` for the
    #: simulated method, :data:`FULL_CUTOFF_HZ` (§3) for the static one.  The outputs stay residualized
    #: (eq. (26)), so the settled averages keep the exact static response at any cut-off
    cutoff_hz: float | None = None

    def __post_init__(self):
        if self.method not in ("static", "simulated"):
            raise ConfigError(f"method = {self.method!r}; allowed: static, simulated")
        if self.method == "simulated" and not self.residualized:
            raise ConfigError("--no-residualization applies to the static method only (the modal engine of the "
                              "simulated route is the residualized model)")
        noise_level(self.noise)
        for name, ok, need in (("commands", self.commands >= 1, ">= 1 (Table 3: 3000)"),
                               ("step_s", self.step_s > 0, "> 0 [s] (Table 3: 0.5)"),
                               ("amplitude_m", self.amplitude_m > 0, "> 0 [m] (default 1e-5)")):
            if not ok:
                raise ConfigError(f"{name} = {getattr(self, name)!r}; {name} {need} is required")
        if self.precision_steps < 0 or not self.precision_amplitude_m > 0:
            raise ConfigError("precision_steps >= 0 and precision_amplitude_m > 0 [m] are required")
        if self.cutoff_hz is None:  # resolved here, so the stored options say what was used
            default = SIMULATED_CUTOFF_HZ if self.method == "simulated" else FULL_CUTOFF_HZ
            object.__setattr__(self, "cutoff_hz", default)
        samples = self.step_s * CONTROL_HZ
        if abs(samples - round(samples)) > 1e-9 * samples:
            raise ConfigError(f"step_s = {self.step_s} s is not a whole number of {CONTROL_HZ:g} Hz control samples "
                              f"({1e3 / CONTROL_HZ:g} ms); e.g. 0.5 (Table 3)")
        n_averaged(self.step_s, CONTROL_HZ, self.settle_fraction)  # eq. (103): y in [0, 1) and n >= 1
        if not 0.0 < self.cutoff_hz <= 1.0e5:
            raise ConfigError(f"cutoff_hz = {self.cutoff_hz} Hz is out of range; allowed: (0, 1e5] Hz, e.g. 1000")


@dataclass(frozen=True)
class IdentifyResult:
    """What :func:`run_identify` found: the estimate, its Fig. 8 errors, the printed table, and the largest
    settled error per step [m] of the Fig. 39 check (None when not run)."""

    estimate: StiffnessEstimate
    errors: StiffnessErrors
    table: str
    precision_m: np.ndarray | None


def _model_path(model: Path) -> Path:
    path = Path(model)
    if path.is_dir():
        path = path / FEMODEL_FILE
    if not path.is_file():
        raise ModelFileError(f"no FE model at {path} (MODEL_DIR must hold femodel.h5, or name the file)")
    return path


def _flexibilities(fe, modal) -> tuple[np.ndarray, np.ndarray]:
    """Residualized K̄⁻¹ (eq. (99)) and truncated X_l [ω_l²]⁻¹ X_lᵀ (eq. (100), elastic modes) [m/N]."""
    flex = fe.actuator_flexibility()
    a_in, a_out = modal.inputs.slice("actuator_force"), modal.outputs.slice("actuator_displacement")
    el = ~modal.rigid
    trunc = (modal.C_q[a_out][:, el] / modal.omega[el] ** 2) @ modal.B[el][:, a_in]
    return 0.5 * (flex + flex.T), 0.5 * (trunc + trunc.T)


def _commands(opts: IdentifyOptions, plant: StaticPlant, groups, rng) -> tuple[np.ndarray, SteadyData | None]:
    if opts.optimized:
        oc = optimized_commands(rng, plant, opts.commands, *FORCE_RANGE_N, groups, STROKE_M)
        return oc.steady.p_req_m, oc.steady
    p_req = random_commands(rng, opts.commands, plant.n_act, opts.amplitude_m)
    return p_req, None


@dataclass(frozen=True)
class Setup:
    """A loaded model ready for identification: FE model, modal model, static plant and reference.

    ``plant`` holds the Table 2 (4 kHz) proportional gains and the flexibility of eq. (99) (residualized
    ``K̄⁻¹``) or eq. (100) (truncated modal); ``k_ref_n_per_m`` is the matching reference of eq. (109) or
    (108) [N/m]; ``k_true_n_per_m`` is ``K̄`` itself, the stiffness the closed loop (modal engine) sees.
    """

    fe: object
    modal: object
    plant: StaticPlant
    k_ref_n_per_m: np.ndarray
    k_true_n_per_m: np.ndarray
    residualized: bool


def load_setup(model: Path | str, residualized: bool = True, cutoff_hz: float = FULL_CUTOFF_HZ) -> Setup:
    """Load ``MODEL_DIR/femodel.h5`` (or the file) and build the :class:`Setup` of eq. (99) or (100), with the
    modal engine's elastic modes up to ``cutoff_hz`` [Hz]."""
    fe = load_femodel(_model_path(model))
    modal = modal_model(fe, cutoff_hz=cutoff_hz)
    residual, truncated = _flexibilities(fe, modal)
    k_true = np.linalg.inv(residual)
    k_ref = k_true if residualized else reference_from_flexibility(truncated)
    kp = np.full(fe.actuators.count, table2(4000).config.pd2.kp_n_per_m)
    plant = StaticPlant(kp, residual if residualized else truncated, np.zeros(fe.actuators.count))
    return Setup(fe, modal, plant, k_ref, k_true, residualized)


def identify_static(setup: Setup, opts: IdentifyOptions, noise: NoiseModel, rng: np.random.Generator,
                    p_req: np.ndarray, steady: SteadyData | None = None) -> tuple[StiffnessEstimate, int]:
    """Static-response identification (eq. (94)–(103)) with eq. (102) errors of ``noise``; ``(K̄_I, n)``."""
    n_avg = n_averaged(opts.step_s, CONTROL_HZ, opts.settle_fraction)
    clean = steady if steady is not None else steady_response(setup.plant, p_req)
    data = add_averaging_errors(clean, noise, n_avg, rng)
    est = identify_ldl(data.p_bar_m, data.f_bar_n)
    return (est.symmetrized() if opts.symmetrize else est), n_avg


def _noise(setup: Setup, opts: IdentifyOptions, rng: np.random.Generator) -> NoiseModel:
    if not opts.sigma_from_run:
        return noise_level(opts.noise)

    return closed_loop.reference_noise(setup.fe, setup.modal, level=opts.noise, step_s=opts.step_s,
                           settle_fraction=opts.settle_fraction, steps=REFERENCE_STEPS, rng=rng,
                           progress=opts.progress)


def run_identify(model: Path, out: Path, opts: IdentifyOptions) -> IdentifyResult:
    """Identify, compare with the reference, write ``stiffness.h5``, ``errors.txt`` and figures under ``out``.

    With ``opts.precision_steps > 0`` also run :func:`.closed_loop.closed_loop_precision` with the estimate on
    random shapes of ±``opts.precision_amplitude_m`` (``studies.histories.random_shapes``) and add the result
    to the table, the file (``precision_max_error_m``) and a figure.
    """
    bar = tqdm(total=5, desc="identify", unit="phase", disable=not opts.progress, leave=False)
    setup = load_setup(model, opts.residualized, opts.cutoff_hz)
    fe, modal, plant = setup.fe, setup.modal, setup.plant
    check_command_count(opts.commands, fe.actuators.count)  # before any closed-loop run, not after it
    rng = np.random.default_rng(opts.seed)
    bar.update()
    p_req, steady = _commands(opts, plant, fe.actuators.group, rng)
    bar.update()
    settle_ratio = drift_m = None
    if opts.method == "static":
        est, n_avg = identify_static(setup, opts, _noise(setup, opts, rng), rng, p_req, steady)
    else:
        rec = closed_loop.simulated_run(fe, modal, p_req, level=opts.noise, step_s=opts.step_s,
                            settle_fraction=opts.settle_fraction, rng=rng, progress=opts.progress)
        data, n_avg = rec.steady_data(), rec.n_avg
        drift_m = float(np.sqrt(np.mean(rec.window_drift() ** 2)))
        est = identify_ldl(data.p_bar_m, data.f_bar_n)
        settle_ratio = _settle_check(est, data, opts, n_avg)
        est = est.symmetrized() if opts.symmetrize else est
    bar.update()
    errors = stiffness_errors(est.stiffness_n_per_m, setup.k_ref_n_per_m)
    bar.update()
    label = (f"K̄_I ({opts.method}, {opts.commands} commands of {opts.step_s:g} s, noise level {opts.noise}, "
             f"{'optimized' if opts.optimized else 'random'} commands, reference eq. "
             f"{'(109)' if opts.residualized else '(108)'})")
    table = format_error_table(errors, label)
    if settle_ratio is not None:
        table += (f"\n  settle check: fit residual {settle_ratio:.3g} × the eq. (102) noise of the averages "
                  f"(1 when settled; warning outside [{1 / SETTLE_RATIO_WARN:.2f}, {SETTLE_RATIO_WARN:g}])")
    if drift_m is not None:
        table += (f"\n  averaging window: RMS drift between its halves {1e9 * drift_m:.3g} nm (white sensor noise "
                  f"alone: {2e9 * noise_level(opts.noise).std_of_mean(n_avg)[0]:.3g} nm)")
    extra = {"reference_stiffness_n_per_m": setup.k_ref_n_per_m, "diagonal_error_pct": errors.diagonal_pct}
    precision = None
    if opts.precision_steps > 0:
        precision = _precision(setup, est, opts).max_error_m
        extra["precision_max_error_m"] = precision
        table += (f"\n  closed loop with K̄_I, {precision.size} steps of ±{opts.precision_amplitude_m:g} m: largest "
                  f"settled error {1e9 * precision.max():.4g} nm (±200 nm required, §11)")
    out = Path(out)
    attrs = {"model": fe.name, "deck_hash": fe.deck_hash, "n_averaged": n_avg, "kp_n_per_m": plant.kp_n_per_m[0],
             "options": json.dumps(opts.__dict__), **_modal_attrs(modal, opts.cutoff_hz),
             "settle_residual_over_noise": settle_ratio, "window_drift_rms_m": drift_m}
    save_identified(out / "stiffness.h5", est, fe.actuators.spoint_ids, attrs, extra)
    atomic_write_text(out / "errors.txt", table + "\n")
    _figures(out / "figures", est, setup.k_ref_n_per_m, errors, label, precision)
    bar.update()
    bar.close()
    return IdentifyResult(est, errors, table, precision)


def _settle_check(est: StiffnessEstimate, data: SteadyData, opts: IdentifyOptions, n_avg: int) -> float | None:
    """Fit residual over the averaging noise (:func:`.metrics.residual_over_noise`); a warning above
    :data:`SETTLE_RATIO_WARN` or below its inverse.  None (not checked) at noise level 0 or with fewer than
    ``n_act + 2`` commands."""
    noise = noise_level(opts.noise)
    if opts.noise == 0 or est.n_commands < data.p_bar_m.shape[1] + 2:
        return None
    ratio = residual_over_noise(est.stiffness_n_per_m, est.f0_n, data.p_bar_m, data.f_bar_n, noise, n_avg)
    if ratio < 1.0 / SETTLE_RATIO_WARN:
        logger.warning("settle check failed: the fit residual is only %.3g times the eq. (102) noise of the averages, "
                       "so the loop does not behave as the noise model says (a --cutoff-hz below the modes the "
                       "controller moves does this); raise --cutoff-hz", ratio)
    elif ratio > SETTLE_RATIO_WARN:
        logger.warning("settle check failed: the fit residual is %.3g times the eq. (102) noise of the averages, so "
                       "the averaging window (last %.0f %% of each %g s step) still holds ringing and K̄_I is worse "
                       "than the noise allows; lengthen --step-s (1 s or more on 6 Hz petal hinges) or average "
                       "over a whole number of periods of the ringing mode (--settle-fraction)",
                       ratio, 100 * (1 - opts.settle_fraction), opts.step_s)
    return ratio


def _modal_attrs(modal, cutoff_hz: float) -> dict:
    """HDF5 attributes of the modal engine behind the closed-loop runs: cut-off asked [Hz], modes, highest [Hz]."""
    elastic = modal.omega[~modal.rigid]
    return {"modal_cutoff_hz": float(cutoff_hz), "modal_modes": int(modal.omega.size),
            "modal_highest_hz": float(elastic.max() / (2 * np.pi)) if elastic.size else 0.0}


def _precision(setup: Setup, est: StiffnessEstimate, opts: IdentifyOptions):
    rng = np.random.default_rng(opts.seed + 1)
    history = random_shapes(rng, setup.fe.actuators.count, opts.precision_amplitude_m, opts.precision_steps)
    # an operating run (fast ±100 µm steps, §11): the modes of §3, not the identification's cut-off
    modal = setup.modal if opts.cutoff_hz >= FULL_CUTOFF_HZ else modal_model(setup.fe, cutoff_hz=FULL_CUTOFF_HZ)
    return closed_loop.closed_loop_precision(setup.fe, modal, est.stiffness_n_per_m, history, rng=rng,
                                 lift_saturation=opts.lift_saturation, reference_n_per_m=setup.k_true_n_per_m,
                                 progress=opts.progress)


def _figures(folder: Path, est: StiffnessEstimate, k_ref: np.ndarray, errors: StiffnessErrors, label: str,
             precision: np.ndarray | None = None):
    matplotlib.use("Agg")

    folder.mkdir(parents=True, exist_ok=True)
    idx = np.arange(k_ref.shape[0])
    fig, ax = plt.subplots(figsize=(8, 3.5))  # Fig. 7a style: identified vs reference diagonal
    ax.plot(idx, np.diag(k_ref), "k-", lw=1, label="reference")
    ax.plot(idx, np.diag(est.stiffness_n_per_m), "r.", ms=3, label="identified")
    ax.set(xlabel="actuator", ylabel="diagonal stiffness [N/m]", title=label)
    ax.legend()
    fig.savefig(folder / "diagonal_elements.png", dpi=150, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(8, 3.5))  # Fig. 8a
    ax.bar(idx, errors.diagonal_pct, width=1.0)
    ax.set(xlabel="actuator", ylabel="diagonal error [%]", title="Fig. 8a: percentage error of K̄_I,ii")
    fig.savefig(folder / "diagonal_error.png", dpi=150, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 4.5))  # Fig. 8b, relative to sqrt(K_ii K_jj) (metrics Notes)
    im = ax.imshow(np.abs(errors.off_diagonal_pct), cmap="viridis")
    fig.colorbar(im, ax=ax, label="|error| [% of sqrt(K_ii K_jj)]")
    ax.set(xlabel="actuator j", ylabel="actuator i", title="Fig. 8b: off-diagonal errors")
    fig.savefig(folder / "off_diagonal_error.png", dpi=150, bbox_inches="tight")
    plt.close(fig)
    if precision is not None:  # Fig. 39 style
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot(np.arange(1, precision.size + 1), 1e9 * precision, "o-")
        ax.axhline(200.0, color="k", ls="--", lw=1, label="±200 nm (§11)")
        ax.set(xlabel="command step", ylabel="largest settled error [nm]", title="Fig. 39: precision with K̄_I")
        ax.legend()
        fig.savefig(folder / "precision.png", dpi=150, bbox_inches="tight")
        plt.close(fig)


