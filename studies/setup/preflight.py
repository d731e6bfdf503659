"""Checks before a closed-loop run: does the study fit its model, and can the loop hold its commands?

* :func:`check_model_fit`: an attitude loop or commanded attitude needs rigid rotations (a free-floating model);
  errors name the study file and the key;
* :func:`static_feasibility`: the static force K̄·p of the commands vs the actuator saturation and the commands
  vs the sensor range (:mod:`~activemirror.studies.engine.feasibility`), warnings naming the actuator;
* :func:`loop_stability`, :func:`attitude_stability`: the largest closed-loop pole |z| of the linear mirror loop
  on the modal model (highest modes residualized on large models) and of the attitude PD on the rigid
  rotations, a warning when >= 1 or, for the mirror loop, when it takes the structure's damping out.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from activemirror.errors import ConfigError, NastranImportError
from activemirror.fem_import.reduction.modal import find_rigid_modes, modal_model
from activemirror.studies.engine.feasibility import (
    MAX_LOOP_STATES,
    attitude_spectral_radius,
    feasibility,
    loop_spectral_radius,
)
from activemirror.studies.engine.runner import CommandHistory
from activemirror.studies.setup.config import StudyConfig

__all__ = ["RIGID_TOL", "NEAR_UNSTABLE_DAMPING", "has_rigid_rotations", "check_model_fit", "static_feasibility",
           "loop_stability", "attitude_stability"]

logger = logging.getLogger(__name__)

#: Relative residual below which an FE mode counts as a rigid-body field (the modal model's default).
RIGID_TOL = 1e-4

#: A stable loop is "nearly unstable" when its least-damped pole keeps less than this fraction of the smallest
#: modal damping ratio of the structure (the loop removes damping instead of adding it).
NEAR_UNSTABLE_DAMPING = 0.5


def has_rigid_rotations(fe) -> bool:
    """Whether ``fe`` floats freely: six of its FE modes are rigid-body fields (a supported model has none).

    Only the twelve modes of smallest |ω²| are tested: rigid-body modes are the lowest.
    """
    if fe.modes is None:
        return False
    m = fe.modes
    low = np.sort(np.argsort(np.abs(m.eigenvalues), kind="stable")[:12])
    lowest = dataclasses.replace(m, eigenvalues=m.eigenvalues[low], grid_shapes=m.grid_shapes[low],
                                 spoint_shapes=m.spoint_shapes[low])
    return find_rigid_modes(fe.with_(modes=lowest), RIGID_TOL).size == 6


def check_model_fit(config: StudyConfig, fe, *, source: str = "") -> None:
    """Raise if ``config`` asks for what model ``fe`` does not have: an attitude loop or commanded attitude
    (``controller.attitude``, ``history.attitude_rad``) on a model without rigid rotations (a supported one).
    Every plant measures the attitude of a free model, at its bus grids or, without any, as the mean-axis
    rigid rotation.

    Raises
    ------
    ConfigError
        Naming ``source`` (the study file), the key and the setting that would fit.
    """
    where = f"{source}: " if source else ""
    if has_rigid_rotations(fe):
        return
    what = f"model {fe.name!r}{f' ({config.model.path})' if config.model.path else ''} has no rigid rotations " \
           "(a supported model)"
    if config.controller.attitude:
        raise ConfigError(f"{where}controller.attitude = true: {what}, so there is no attitude to control; set "
                          "controller.attitude: false")
    if any(config.history.attitude_rad):
        raise ConfigError(f"{where}history.attitude_rad = {list(config.history.attitude_rad)}: {what}; leave it at "
                          "[0, 0, 0]")


def static_feasibility(mirror, history: CommandHistory):
    """The :func:`~.feasibility.feasibility` of ``history``'s commands for ``mirror`` (MirrorController): its K̄
    against its actuator's saturation (the D/A range when saturation is off) and its sensor's range; None
    without a stiffness."""
    if mirror.stiffness is None:
        return None
    act = mirror.config.actuator
    return feasibility(history.positions_m, mirror.stiffness,
                       force_limit_n=act.saturation_n if act.saturation_n is not None else act.range_n,
                       sensor_range_m=mirror.config.sensor.range_m)


def loop_stability(fe, reduction, mirror, name: str, model=None, cache: Path | None = None) -> float:
    """The largest closed-loop pole |z| of the linear mirror loop on the modal model (``model``, else that of
    ``fe`` with ``reduction``; :func:`~.feasibility.loop_spectral_radius`, its highest modes residualized
    above :data:`~.feasibility.MAX_LOOP_STATES`, said at INFO), logged: a WARNING when >= 1 (unstable) or
    when the least-damped pole keeps less than :data:`NEAR_UNSTABLE_DAMPING` of the structure's damping
    (nearly unstable), naming max |z|, the pole's frequency and what to try; NaN, at INFO, when not checked.
    ``cache``: the model folder's :data:`~.feasibility.STABILITY_CACHE`."""
    if model is None:
        if fe.modes is None or fe.influence is None:
            logger.info("%s: mirror-loop stability not checked before the run (activemirror margins does)", name)
            return math.nan
        try:
            model = modal_model(fe, cutoff_hz=reduction.cutoff_hz, damping=reduction.damping,
                                residualize=reduction.residualize)
        except (ConfigError, NastranImportError) as err:
            logger.info("%s: mirror-loop stability not checked before the run (no modal model: %s)", name, err)
            return math.nan
    with threadpool_limits(limits=1, user_api="blas"):  # a shared machine: threads slow the dense eigenproblem
        poles = loop_spectral_radius(model, mirror, cache=cache)
    if poles is None:
        logger.info("%s: mirror-loop stability not checked before the run (more than %d closed-loop states even "
                    "without modes; activemirror margins does)", name, MAX_LOOP_STATES)
        return math.nan
    if poles.residualized:
        logger.info("%s: mirror-loop poles on the lowest %d modes (to %.1f Hz), the %d above residualized (static "
                    "flexibility) to keep the check within %d states", name, poles.n_modes, poles.cutoff_hz,
                    poles.residualized, MAX_LOOP_STATES)
    rate = 1.0 / mirror.dt
    try_this = ("retune (controller.gains: auto chooses gains for this model before the run; `activemirror "
                f"tune-gains`), or a higher control rate (controller.control_hz, now "
                f"{rate:.0f} Hz; `activemirror control-limit` finds the lowest stable one); see `activemirror margins`")
    near = poles.min_damping < NEAR_UNSTABLE_DAMPING * poles.structural_damping
    if poles.radius >= 1.0:
        logger.warning("%s: the linear mirror loop is unstable on this model: closed-loop pole |z| = %.6f at %.1f "
                       "Hz (controller at %.0f Hz): the run will diverge or ring at the saturation; %s", name,
                       poles.radius, poles.pole_hz, rate, try_this)
    elif near:
        logger.warning("%s: the linear mirror loop is nearly unstable on this model: its least-damped closed-loop "
                       "pole at %.1f Hz has a damping ratio of %.3g, below %.0f %% of the structure's %.3g (max |z| = "
                       "%.6f at %.1f Hz, controller at %.0f Hz): the loop takes damping out, so the error rings "
                       "long after each step; %s", name, poles.min_damping_hz, poles.min_damping,
                       100 * NEAR_UNSTABLE_DAMPING, poles.structural_damping, poles.radius, poles.pole_hz, rate,
                       try_this)
    else:
        logger.info("%s: mirror loop stable, largest closed-loop pole |z| = %.6f at %.1f Hz; least-damped pole "
                    "ζ = %.3g at %.1f Hz", name, poles.radius, poles.pole_hz, poles.min_damping,
                    poles.min_damping_hz)
    return poles.radius


def attitude_stability(model, attitude, name: str) -> float:
    """The attitude loop's largest closed-loop pole |z| on the rigid rotations of the modal ``model``
    (:func:`~.feasibility.attitude_spectral_radius`), logged: a WARNING when >= 1; NaN without a model or an
    attitude loop."""
    radius = None if model is None or attitude is None else attitude_spectral_radius(model, attitude)
    if radius is None:
        return math.nan
    if radius >= 1.0:
        logger.warning("%s: the attitude loop (Table 1 PD at %.4g Hz) is unstable on this model's rigid rotations: "
                       "closed-loop pole |z| = %.4g; its gains suit the reference satellite's inertia, not this "
                       "model's (controller.attitude: false runs without it)", name, 1.0 / attitude.dt, radius)
    return radius
