"""§11 simulation 9, Fig. 40: the identification-noise comparison with the control at 10 kHz and 3 sub-steps.

§11: "to demonstrate the control capabilities we have set the control frequency to 10 KHz to obtain a very good
dynamic behavior and we have performed the previous simulation using 3 sub-steps inside each main commanded
position. [...] at the end of commanded step the three responses converge to the same solution in spite of
different stiffness matrices. This confirms the convergence demonstration carried out in section 8."

The Fig. 39 sweep of :mod:`activemirror.identification.noise_study` (the §9 reference run, the static-response
``K̄_I`` of every noise level, the precision run at Table 2 / 4 kHz) runs first, unchanged; then each level's
``K̄_I`` drives the *operating loop* of this module over the same random ±100 µm history with the same noise seed:

* the mirror controller at ``control_hz`` from :func:`activemirror.control.presets.mirror_preset` (10 kHz: the
  4 kHz gains × 2.5, "partly due to higher PD2 gains"), level-1 noise and 16-bit converters as in Table 2;
* the incremental static feedforward updated ``substeps`` times per command step (§8, eq. (64));
* commands and feedforward forces shaped over half a sub-step (§7 shapes over half the command step; a profile
  longer than a sub-step would still move during the averaging window the next update reads);
* the actuator range widened at the Table 3 resolution as the Fig. 39 run does
  (:func:`activemirror.identification.closed_loop.saturation_free_actuator`).

Each level also gets the static floor that its identification error leaves with ``n`` sub-steps: eq. (68)
iterated ``n`` times per step, ``e_j = (A⁻¹ΔK)^n (p̄_{j-1} - p_j)`` (:func:`substep_floor`), which the sub-steps
drive towards zero as eq. (81)–(82) predict.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from activemirror.errors import ConfigError

__all__ = ["OperatingLoop", "substep_floor", "precision_at", "noise_study_at"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class OperatingLoop:
    """The operating loop of Fig. 40: ``control_hz`` [Hz] (§11: 10 kHz) and ``substeps`` per command step (§11: 3);
    ``shaping_hz`` [Hz] of the command and force profiles (default: half a sub-step, ``2 n / step``)."""

    control_hz: float = 10000.0
    substeps: int = 3
    shaping_hz: float | None = None

    def __post_init__(self):
        if not (isinstance(self.substeps, int) and 1 <= self.substeps <= 1000):
            raise ConfigError(f"noise study: substeps = {self.substeps!r} must be an integer 1..1000 (§8)")
        if self.shaping_hz is not None and not self.shaping_hz > 0:
            raise ConfigError(f"noise study: shaping_hz = {self.shaping_hz} Hz must be > 0")

    def shaping_for(self, step_s: float) -> float:
        """Shaping frequency [Hz] for command steps of ``step_s`` [s]."""
        return self.shaping_hz if self.shaping_hz is not None else 2.0 * self.substeps / step_s


def substep_floor(k_true: np.ndarray, k_identified: np.ndarray, kp_n_per_m, positions_m: np.ndarray,
                  substeps: int) -> np.ndarray:
    """Settled error [m] at the end of each step with ``substeps`` incremental feedforward updates, (n, n_act).

    Eq. (68) per sub-step, ``p̄_{k+1} - p = (K̄ + K_P)⁻¹(K̄ - K̄_I)(p̄_k - p)``, from rest; one sub-step is
    :func:`activemirror.identification.closed_loop.static_error_prediction`.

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
    from activemirror.control.presets import mirror_preset  # noqa: PLC0415

    preset = mirror_preset(loop.control_hz)
    c = preset.config
    shaping = loop.shaping_for(step_s)
    return preset.dt_s, dataclasses.replace(
        c, command_shaping=dataclasses.replace(c.command_shaping, frequency_hz=shaping),
        force_shaping=dataclasses.replace(c.force_shaping, frequency_hz=shaping),
        static_feedforward=dataclasses.replace(c.static_feedforward, substeps=loop.substeps, command_period_s=step_s))


def precision_at(fe, modal, stiffness_n_per_m: np.ndarray, history, loop: OperatingLoop, *,
                 rng: np.random.Generator, reference_n_per_m: np.ndarray, lift_saturation: bool = True,
                 decimate: int = 50, progress: bool = False):
    """The closed-loop precision with ``K̄_I`` in the feedforward at ``loop``'s rate and sub-steps, as an
    :class:`activemirror.identification.closed_loop.PrecisionRun` (the largest settled error per step, §11)."""
    from activemirror.identification.closed_loop import closed_loop_precision  # noqa: PLC0415

    return closed_loop_precision(fe, modal, stiffness_n_per_m, history, rng=rng, lift_saturation=lift_saturation,
                                 reference_n_per_m=reference_n_per_m, decimate=decimate, progress=progress,
                                 operating=_config(loop, history.step_s))


def noise_study_at(model: Path | str, out: Path | str, opts, loop: OperatingLoop):
    """Run the Fig. 39 sweep (``opts``: :class:`activemirror.identification.noise_study.NoiseStudyOptions`), then
    every level's ``K̄_I`` in ``loop`` (module docstring).  Returns ``(fig40, fig39)`` noise-study results; the
    Fig. 40 one is written under ``out`` (``noise_study.h5/json``, figure), the Fig. 39 one under ``out/fig39``."""
    from activemirror.identification.noise_study import run_noise_study, write_noise_study  # noqa: PLC0415
    from activemirror.identification.workflow import load_setup  # noqa: PLC0415
    from activemirror.studies.histories import random_shapes  # noqa: PLC0415

    setup = load_setup(model, opts.identify.residualized, opts.identify.cutoff_hz)
    fig39 = run_noise_study(setup, opts)
    write_noise_study(fig39, Path(out) / "fig39")
    seed = opts.identify.seed
    # the same history as the Fig. 39 sweep (noise_study.run_noise_study draws it from [seed, 4])
    history = random_shapes(np.random.default_rng([seed, 4]), setup.fe.actuators.count, opts.precision_amplitude_m,
                            opts.precision_steps)
    if not np.array_equal(history.positions_m, fig39.positions_m):
        raise ConfigError("noise study: the Fig. 40 history differs from the Fig. 39 one (noise_study changed its "
                          "seeding); the comparison needs the same commands")
    _, config = _config(loop, history.step_s)
    levels = []
    for r in fig39.levels:
        run = precision_at(setup.fe, setup.modal, r.stiffness_n_per_m, history, loop,
                           rng=np.random.default_rng([seed, 3]), reference_n_per_m=setup.k_true_n_per_m,
                           lift_saturation=opts.lift_saturation, progress=opts.progress)
        floor = substep_floor(setup.k_true_n_per_m, r.stiffness_n_per_m, config.pd2.kp_n_per_m, history.positions_m,
                              loop.substeps)
        logger.info("noise level %d at %g Hz, %d sub-steps: settled error %.4g m (4 kHz: %.4g m), eq. (68) floor "
                    "%.4g m", r.level, loop.control_hz, loop.substeps, run.max_error_m.max(), r.max_error_m,
                    np.abs(floor).max())
        levels.append(dataclasses.replace(r, precision=run, predicted_error_m=floor))
    fig40 = dataclasses.replace(fig39, levels=tuple(levels), force_range_n=levels[0].precision.force_range_n)
    write_noise_study(fig40, out)
    return fig40, fig39
