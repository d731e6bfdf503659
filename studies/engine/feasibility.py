r"""Before a run: can the actuators hold the commanded shapes, and can the sensors see them?

A commanded position vector p of a command step needs, once the mirror has settled, the static force of
eq. (56) at every actuator,

.. math:: F = \bar K\, p ,

whatever part of the controller supplies it (the static feedforward, or the PD² error when it is off). If
:math:`\max_{j,i}|F_{ji}|` exceeds the actuator saturation (Table 3: 0.2 N) the mirror cannot reach that
shape; if :math:`\max|p|` exceeds the position sensor's range (±0.5 mm) the loop is blind there.
:func:`feasibility` evaluates both for a :class:`~.runner.CommandHistory`; :func:`log_feasibility` logs one
warning per limit exceeded (naming the worst actuator, its command step and the values) and an INFO line
otherwise. :func:`loop_spectral_radius` is the linear mirror loop's largest closed-loop pole |z| on the
modal model (:mod:`activemirror.control.analysis`), for models small enough to solve it at once;
:func:`attitude_spectral_radius` that of the attitude PD (eq. (48)) on the rigid rotations θ̈ = J⁻¹T.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from activemirror.control.analysis import ModalPlant, spectral_radius

__all__ = ["Feasibility", "feasibility", "log_feasibility", "loop_spectral_radius", "attitude_spectral_radius",
           "MAX_LOOP_STATES"]

logger = logging.getLogger(__name__)

#: Largest closed-loop state count :func:`loop_spectral_radius` solves before a run (a dense eigenvalue
#: problem; the reference models are larger: ``activemirror margins`` analyses them on request).
MAX_LOOP_STATES = 1200


@dataclass(frozen=True)
class Feasibility:
    """The static demands of a command history against the actuator and sensor limits.

    Attributes
    ----------
    peak_force_n : float
        Largest |K̄ p| over the command steps and actuators [N].
    force_actuator : int
        Index (actuator order) of that largest force; ``force_step`` its command step (0-based).
    force_limit_n : float or None
        The actuator's force limit [N] (the saturation, else the D/A range; None: no limit).
    peak_command_m : float
        Largest |p| [m]; ``command_actuator``, ``command_step`` where.
    sensor_range_m : float or None
        The position sensor's half range [m] (None: no sensor model).
    """

    peak_force_n: float
    force_actuator: int
    force_step: int
    force_limit_n: float | None
    peak_command_m: float
    command_actuator: int
    command_step: int
    sensor_range_m: float | None

    @property
    def force_exceeded(self) -> bool:
        """Whether the static force of some command exceeds the actuator's force limit."""
        return self.force_limit_n is not None and self.peak_force_n > self.force_limit_n

    @property
    def range_exceeded(self) -> bool:
        """Whether some command lies beyond the position sensor's range."""
        return self.sensor_range_m is not None and self.peak_command_m > self.sensor_range_m

    def as_attrs(self) -> dict:
        """The values as result-file attributes (``feasibility_*``, SI units in the names)."""
        return {"feasibility_peak_static_force_n": self.peak_force_n,
                "feasibility_force_actuator": self.force_actuator, "feasibility_force_step": self.force_step,
                "feasibility_peak_command_m": self.peak_command_m,
                "feasibility_command_actuator": self.command_actuator}


def feasibility(positions_m: np.ndarray, stiffness_n_per_m: np.ndarray, *, force_limit_n: float | None,
                sensor_range_m: float | None) -> Feasibility:
    """Static force K̄ p and command magnitude of every command step against the limits (module docstring).

    Parameters
    ----------
    positions_m : (n_steps, n_a) array
        Commanded actuator positions [m], one row per command step.
    stiffness_n_per_m : (n_a, n_a) array
        K̄ [N/m], the stiffness the static feedforward uses.
    force_limit_n, sensor_range_m : float or None
        Actuator force limit [N] and sensor half range [m]; None: no limit.

    Examples
    --------
    >>> f = feasibility(np.array([[1e-6, -2e-6]]), np.array([[2e5, -5e4], [-5e4, 1e5]]), force_limit_n=0.2,
    ...                 sensor_range_m=5e-4)
    >>> round(f.peak_force_n, 6), f.force_actuator, f.force_exceeded
    (0.3, 0, True)
    """
    p = np.atleast_2d(np.asarray(positions_m, dtype=float))
    force = np.abs(p @ np.asarray(stiffness_n_per_m, dtype=float).T)
    fs, fa = np.unravel_index(int(np.argmax(force)), force.shape)
    cs, ca = np.unravel_index(int(np.argmax(np.abs(p))), p.shape)
    return Feasibility(peak_force_n=float(force[fs, fa]), force_actuator=int(fa), force_step=int(fs),
                       force_limit_n=None if force_limit_n is None else float(force_limit_n),
                       peak_command_m=float(abs(p[cs, ca])), command_actuator=int(ca), command_step=int(cs),
                       sensor_range_m=None if sensor_range_m is None else float(sensor_range_m))


def log_feasibility(check: Feasibility, name: str, spoint_ids=None) -> None:
    """One WARNING per limit ``check`` exceeds, else an INFO line; ``spoint_ids`` names the actuators."""
    def actuator(i: int) -> str:
        return f"actuator {i}" + ("" if spoint_ids is None else f" (SPOINT {int(spoint_ids[i])})")

    if check.force_exceeded:
        scale = check.force_limit_n / check.peak_force_n
        logger.warning("%s: the static force K̄·p of the commands reaches %.4g N at %s in command step %d, beyond "
                       "the ±%.4g N actuator saturation: the mirror cannot hold that shape (commands at most %.3g "
                       "times as large would fit, e.g. a smaller history.amplitude_m)", name, check.peak_force_n,
                       actuator(check.force_actuator), check.force_step + 1, check.force_limit_n, scale)
    if check.range_exceeded:
        logger.warning("%s: the command reaches %.4g m at %s in command step %d, beyond the ±%.4g m range of the "
                       "position sensor: the loop cannot measure the actuator there", name, check.peak_command_m,
                       actuator(check.command_actuator), check.command_step + 1, check.sensor_range_m)
    if not (check.force_exceeded or check.range_exceeded):
        logger.info("%s: peak static force K̄·p %.4g N at %s (limit %s N), peak command %.4g m (sensor range %s m)",
                    name, check.peak_force_n, actuator(check.force_actuator), check.force_limit_n,
                    check.peak_command_m, check.sensor_range_m)


def loop_spectral_radius(model, mirror, *, max_states: int = MAX_LOOP_STATES) -> tuple[float, float] | None:
    """``(max |z|, f [Hz])`` of the closed mirror loop of ``mirror`` (MirrorController) on the modal ``model``
    (its actuator rows and residual flexibility; modes no actuator moves are left out, their poles are the
    attitude loop's), or None when its states would exceed ``max_states``. A radius >= 1: unstable.
    """
    rows, cols = model.outputs.slice("actuator_displacement"), model.inputs.slice("actuator_force")
    x = np.asarray(model.C_q[rows])
    # initial=0: a model whose modes all lie above the cut-off has only its residual flexibility (no columns)
    seen = np.abs(x).max(axis=0, initial=0.0) > 1e-12 * max(np.abs(x).max(initial=0.0), np.finfo(float).tiny)
    n_a = x.shape[0]
    if 2 * int(seen.sum()) + 8 * n_a > max_states:
        return None
    plant = ModalPlant(model.omega[seen], model.zeta[seen], x[:, seen], np.array(model.D[rows, cols], float))
    return spectral_radius(plant, mirror.config, mirror.dt, stiffness_n_per_m=mirror.stiffness)


def attitude_spectral_radius(model, attitude) -> float | None:
    r"""Largest closed-loop pole |z| of the attitude PD of eq. (48) (``attitude``: AttitudeController; rate by
    backward difference, torque held over its period h) on the rigid rotations of the modal ``model``,
    :math:`\ddot\theta = G T` with :math:`G = C_\theta B_\tau` over the rigid modes (J⁻¹ about the c.g.);
    None without rigid rotations. Per sample, with :math:`T_k = -(K_P + K_D/h)\theta_k + (K_D/h)\theta_{k-1}`:
    :math:`\theta_{k+1} = \theta_k + h\dot\theta_k + \tfrac{h^2}{2} G T_k`,
    :math:`\dot\theta_{k+1} = \dot\theta_k + h G T_k`.
    """
    rigid = np.asarray(model.rigid, bool)
    rows, cols = model.outputs.slice("attitude"), model.inputs.slice("attitude_torque")
    if not rigid.any() or rows.stop == rows.start:
        return None
    g = np.asarray(model.C_q[rows][:, rigid]) @ np.asarray(model.B[rigid][:, cols])
    h, c = attitude.dt, attitude.config
    d = c.kd_nm_s_per_rad / h
    p = c.kp_nm_per_rad + d
    eye, zero = np.eye(3), np.zeros((3, 3))
    a = np.block([[eye - 0.5 * h * h * p * g, h * eye, 0.5 * h * h * d * g],
                  [-h * p * g, eye, h * d * g],
                  [eye, zero, zero]])
    return float(np.abs(np.linalg.eigvals(a)).max())
