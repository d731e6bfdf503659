"""The FFRF plant's integrator step and Newton mode, chosen by a measured accuracy check.

The control period and the computational delay must be whole numbers of integrator steps, so the candidate
steps are h_max (the largest such step, :func:`steps_for`) and its halvings. :func:`choose_step` drives the
structure's plant open loop with a seeded random actuator force sequence (held per control sample with the
delay split, study Fig. 4a) and a small attitude torque, at h and at h/2. Generalized-α is second order, so
the error of h is about 4/3 of the difference of the two runs (Richardson); the largest step whose estimated
error, the largest actuator-displacement difference relative to the largest displacement, is below the
tolerance is taken, and halving stops where it no longer shrinks the difference as a second-order method does.
The fast Newton mode, one modified-Newton iteration per step on the Jacobian at rest (``newton_tolerance =
None``), is kept only where it is asked for and the same check shows it finite and within the tolerance of the
converged iteration at the chosen step; otherwise the step is chosen again with the converged iteration
(:data:`CONVERGED_NEWTON_TOLERANCE`). ``docs/design/system-damping.md`` (the integrator step).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from fractions import Fraction

import numpy as np

from activemirror.errors import ConfigError, UnstableLoopError
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings

__all__ = ["StepChoice", "choose_step", "steps_for", "relative_error", "STEP_TOLERANCE",
           "CONVERGED_NEWTON_TOLERANCE"]

logger = logging.getLogger(__name__)

#: Default accuracy of the chosen step: estimated largest actuator-displacement error relative to the largest
#: displacement under random forcing [-].
STEP_TOLERANCE = 0.02
#: Absolute Newton tolerance of the converged iteration (the :class:`SolverSettings` default).
CONVERGED_NEWTON_TOLERANCE = SolverSettings().newton_tolerance
_MAX_SUBSTEPS = 20


@dataclass(frozen=True)
class StepChoice:
    """The chosen settings and the measurements behind them.

    Attributes
    ----------
    settings : SolverSettings
    errors : dict
        Integrator step h [s] -> estimated relative error [-] of each tried step (of the Newton mode taken).
    newton_difference : float or None
        Largest difference of the one-iteration run from the converged run at the chosen step, relative to the
        largest displacement [-] (inf where the one-iteration run is not finite); None where the fast mode was
        not asked for.
    """

    settings: SolverSettings
    errors: dict
    newton_difference: float | None = None


def steps_for(control_dt_s: float, delay_fraction: float) -> float:
    """Largest integrator step h [s] with the control period and the delay whole multiples of h.

    Raises
    ------
    ConfigError
        If ``delay_fraction`` is not k/n of a sample for some n ≤ 20.
    """
    frac = Fraction(float(delay_fraction)).limit_denominator(_MAX_SUBSTEPS)
    if abs(float(frac) - delay_fraction) > 1e-9:
        raise ConfigError(f"controller.delay_fraction = {delay_fraction!r}: the Exudyn plants need the delay as k/n "
                          f"of a sample with n <= {_MAX_SUBSTEPS} (e.g. 0.5, 0.25, 0.2)")
    return control_dt_s / max(frac.denominator, 1)


def _run(structure, settings: SolverSettings, forces: np.ndarray, torque: np.ndarray, dt: float, tau: float):
    """Actuator displacements per control sample; NaN where the one-iteration mode's solver stops (diverged)."""
    plant = ExudynPlant(structure, settings)
    out, held = [], np.zeros(forces.shape[1])
    try:
        for f in forces:
            plant.step_split(held, f, torque, tau, dt)
            held = f
            out.append(plant.measure().actuator_displacement)
    except UnstableLoopError:
        if settings.newton_tolerance is not None:
            raise
        return np.full((forces.shape[0], forces.shape[1]), np.nan)
    return np.array(out)


def choose_step(structure, control_dt_s: float, delay_fraction: float, *, base: SolverSettings | None = None,
                tolerance: float = STEP_TOLERANCE, samples: int = 40, max_halvings: int = 2,
                seed: int = 0, one_iteration: bool = True) -> StepChoice:
    """The settings of the largest candidate step meeting ``tolerance`` (module docstring).

    Parameters
    ----------
    structure : Structure
    control_dt_s, delay_fraction : float
        Control period [s] and computational delay as a fraction of it (§7).
    base : SolverSettings, optional
        Other settings kept (default :class:`SolverSettings`); ``step_s`` and ``newton_tolerance`` are chosen.
    tolerance : float
        Estimated relative error allowed [-]; also the largest difference of the one-iteration mode from the
        converged iteration.
    samples : int
        Control samples of the check.
    max_halvings : int
        Candidate steps h_max / 2^k, k ≤ this; the smallest is taken when none meets the tolerance (logged).
    seed : int
        Seed of the random forces.
    one_iteration : bool
        Try the one-iteration Newton mode first (kept only where the check passes); False: the converged
        iteration.
    """
    base = base or SolverSettings()
    rng = np.random.default_rng(seed)
    forces = rng.normal(0.0, 0.01, (samples, structure.actuators.n))   # [N], the §7 actuator noise scale
    torque = np.array([1e-3, 0.0, 0.0])                                 # [N·m]
    check = (structure, forces, torque, control_dt_s, delay_fraction * control_dt_s)
    h_max = steps_for(control_dt_s, delay_fraction)
    converged = base.with_(newton_tolerance=CONVERGED_NEWTON_TOLERANCE)
    if not one_iteration:
        return _choose(check, converged, h_max, tolerance, max_halvings)[0]
    choice, fast = _choose(check, base.with_(newton_tolerance=None), h_max, tolerance, max_halvings)
    if choice is not None:
        h = choice.settings.step_s
        reference = _run(structure, converged.with_(step_s=h), *check[1:])
        diff = float(np.abs(fast - reference).max() / max(np.abs(reference).max(), 1e-300))
        logger.info("one Newton iteration per step at h = %.4g s: %.3g from the converged iteration", h, diff)
        if diff <= tolerance:
            return replace(choice, newton_difference=diff)
    else:
        diff = float("inf")
    logger.warning("one Newton iteration per step on the Jacobian at rest does not follow the converged iteration "
                   "on %r (relative difference %.3g, tolerance %g): the plant takes the converged iteration "
                   "(newton_tolerance = %g)", structure.name, diff, tolerance, CONVERGED_NEWTON_TOLERANCE)
    choice = _choose(check, converged, h_max, tolerance, max_halvings)[0]
    return replace(choice, newton_difference=diff)


def _choose(check, base: SolverSettings, h: float, tolerance: float, max_halvings: int):
    """(StepChoice, the run at its step), or (None, None) where a run is not finite."""
    structure, forces, torque, dt, tau = check
    errors, previous = {}, None
    coarse = _run(structure, base.with_(step_s=h), forces, torque, dt, tau)
    for k in range(max_halvings + 1):
        fine = _run(structure, base.with_(step_s=h / 2), forces, torque, dt, tau)
        if not (np.isfinite(coarse).all() and np.isfinite(fine).all()):
            if base.newton_tolerance is None:
                return None, None
            raise ConfigError(f"integrator step check on {structure.name!r}: the converged Newton iteration "
                              f"gives non-finite displacements at h = {h:.4g} s")
        errors[h] = relative_error(coarse, fine)
        logger.info("integrator step h = %.4g s: estimated error %.3g (tolerance %g)", h, errors[h], tolerance)
        if k and not errors[h] <= 0.5 * errors[2 * h]:
            # halving did not shrink the difference as a second-order method does: it comes from modes the
            # steps do not resolve (damped by the integrator's spectral radius), not from the step; keep 2h
            logger.warning("integrator step: halving %.4g s changes the response as much (%.3g, then %.3g): no "
                           "asymptotic error estimate; keeping %.4g s", 2 * h, errors[2 * h], errors[h], 2 * h)
            return StepChoice(base.with_(step_s=2 * h), errors), previous
        if errors[h] <= tolerance or k == max_halvings:
            break
        h, previous, coarse = h / 2, coarse, fine
    if not errors[h] <= tolerance:
        logger.warning("no integrator step down to %.4g s meets the accuracy tolerance %g (%.3g); taking it",
                       h, tolerance, errors[h])
    return StepChoice(base.with_(step_s=h), errors), coarse


def relative_error(coarse: np.ndarray, fine: np.ndarray) -> float:
    """Richardson estimate of the coarse run's error (second order): 4/3 of the largest difference, relative to
    the largest value of the fine run."""
    return float(4.0 / 3.0 * np.abs(coarse - fine).max() / max(np.abs(fine).max(), 1e-300))
