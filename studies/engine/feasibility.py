r"""Before a run: can the actuators hold the commanded shapes, and can the sensors see them?

A commanded position vector p of a command step needs, once the mirror has settled, the static force of
eq. (56) at every actuator,

.. math:: F = \bar K\, p ,

whatever part of the controller supplies it (the static feedforward, or the PD² error when it is off). If
:math:`\max_{j,i}|F_{ji}|` exceeds the actuator saturation (Table 3: 0.2 N) the mirror cannot reach that
shape; if :math:`\max|p|` exceeds the position sensor's range (±0.5 mm) the loop is blind there.
:func:`feasibility` evaluates both for a :class:`~.runner.CommandHistory`; :func:`log_feasibility` logs one
warning per limit exceeded (naming the worst actuator, its command step and the values) and an INFO line
otherwise. :func:`loop_spectral_radius` gives the linear mirror loop's closed-loop poles on the modal model
(:mod:`activemirror.control.analysis`): the largest |z| and the least-damped pole, with the highest modes
residualized when the loop would exceed :data:`MAX_LOOP_STATES` (:class:`LoopPoles`; :class:`RadiusCache` keeps
them in a model folder's :data:`STABILITY_CACHE`); :func:`attitude_spectral_radius` that of the attitude PD
(eq. (48)) on the rigid rotations θ̈ = J⁻¹T.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from activemirror.atomic import atomic_write_text
from activemirror.control.analysis import ModalPlant, closed_loop_eigenvalues

__all__ = ["Feasibility", "feasibility", "log_feasibility", "loop_spectral_radius", "loop_plant", "attitude_spectral_radius",
           "MAX_LOOP_STATES", "LoopPoles", "RadiusCache", "STABILITY_CACHE", "pole_summary"]

logger = logging.getLogger(__name__)

#: Largest closed-loop state count :func:`loop_spectral_radius` solves before a run (a dense eigenvalue
#: problem); a larger loop is solved with its highest modes residualized until it fits.
MAX_LOOP_STATES = 2000

#: File name of the closed-loop eigenvalue cache in a model folder (:class:`RadiusCache`).
STABILITY_CACHE = "stability_cache.json"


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


def loop_plant(model, *, max_states: int = MAX_LOOP_STATES):
    """The mirror loop's plant of :func:`loop_spectral_radius`: ``(plant, keep, high)``, the ModalPlant of the
    modal ``model``'s actuator rows and residual flexibility with the modes ``keep`` (indices, sorted) and the
    modes ``high`` residualized (eq. (26): ``D + Σ x xᵀ/ω²``) to fit ``max_states``; modes no actuator moves are
    left out. None when even no mode fits or a mode to residualize is rigid."""
    rows, cols = model.outputs.slice("actuator_displacement"), model.inputs.slice("actuator_force")
    x = np.asarray(model.C_q[rows])
    # initial=0: a model whose modes all lie above the cut-off has only its residual flexibility (no columns)
    seen = np.abs(x).max(axis=0, initial=0.0) > 1e-12 * max(np.abs(x).max(initial=0.0), np.finfo(float).tiny)
    room = (max_states - 8 * x.shape[0]) // 2
    if room < 0:
        return None
    idx = np.flatnonzero(seen)
    idx = idx[np.argsort(model.omega[idx], kind="stable")]
    keep, high = idx[:room], idx[room:]
    d = np.array(model.D[rows, cols], float)
    if high.size:
        if np.any(model.omega[high] <= 0.0):
            return None
        d += (x[:, high] / model.omega[high] ** 2) @ x[:, high].T
    keep = np.sort(keep)
    return ModalPlant(model.omega[keep], model.zeta[keep], x[:, keep], d), keep, high


def loop_spectral_radius(model, mirror, *, max_states: int = MAX_LOOP_STATES,
                         cache: Path | None = None) -> LoopPoles | None:
    """The closed-loop poles (:class:`LoopPoles`) of the mirror loop of ``mirror`` (MirrorController) on the modal
    ``model``: its actuator rows and residual flexibility; modes no actuator moves are left out (their poles
    are the attitude loop's). When the loop's states would exceed ``max_states`` the highest modes are
    residualized (eq. (26): ``D + Σ x xᵀ/ω²``, the same static flexibility without their dynamics) until it
    fits (:func:`loop_plant`); None when even no mode fits. ``cache``: a :data:`STABILITY_CACHE` file
    (:class:`RadiusCache`).
    """
    built = loop_plant(model, max_states=max_states)
    if built is None:
        return None
    plant, keep, high = built
    cutoff = None
    if high.size:
        cutoff = float(model.omega[keep].max() / (2.0 * math.pi)) if keep.size else 0.0
    p = RadiusCache(cache, plant, mirror.dt, mirror.stiffness).poles(mirror.config)
    elastic = model.omega[keep] > 0
    return LoopPoles(p["radius"], p["pole_hz"], p["min_damping"], p["min_damping_hz"], int(keep.size),
                     int(high.size), cutoff, float(model.zeta[keep][elastic].min()) if elastic.any() else math.nan)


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


def pole_summary(z: np.ndarray, dt: float) -> dict:
    """``radius`` (max |z|) and ``pole_hz`` (its ``|arg z| / (2π dt)``), ``min_damping`` and ``min_damping_hz``:
    the least-damped oscillating pole's damping ratio ``-Re s / |s|`` with ``s = ln z / dt`` (poles at z = 0
    and real poles are left out; NaN when none oscillates)."""
    z = np.asarray(z, complex)
    i = int(np.argmax(np.abs(z)))
    out = {"radius": float(abs(z[i])), "pole_hz": float(abs(np.angle(z[i])) / (2.0 * math.pi * dt)),
           "min_damping": math.nan, "min_damping_hz": math.nan}
    osc = z[(np.abs(z) > 1e-12) & (np.abs(z.imag) > 1e-12 * np.abs(z))]
    if osc.size:
        sv = np.log(osc) / dt
        zeta = -sv.real / np.abs(sv)
        j = int(np.argmin(zeta))
        out["min_damping"], out["min_damping_hz"] = float(zeta[j]), float(abs(sv[j].imag) / (2.0 * math.pi))
    return out


def _hash(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        if a is not None:
            h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


class RadiusCache:
    """The closed-loop poles (:func:`pole_summary`) of mirror loops on one plant, kept in a JSON file.

    Keyed by what they depend on: the plant's arrays (``ModalPlant``: frequencies, damping, actuator rows,
    residual flexibility; so the model file and the reduction), ``dt``, the stiffness diagonal (gains scaled
    with γ) and the controller parts that set the poles (sensor, actuator, PD², delay; not the feedforward,
    shaping or sub-steps). Written atomically, merged with what another process wrote meanwhile; a folder that
    cannot be written is logged once and the poles kept in memory. ``path`` None: memory only. ``computed``
    counts the eigenvalue problems solved.
    """

    def __init__(self, path: Path | None, plant: ModalPlant, dt: float, stiffness_n_per_m: np.ndarray | None = None):
        self.path, self.plant, self.dt = (None if path is None else Path(path)), plant, float(dt)
        self.stiffness = stiffness_n_per_m
        kdiag = None if stiffness_n_per_m is None else np.diag(np.asarray(stiffness_n_per_m, float))
        self.prefix = (f"{_hash(plant.omega_rad_s, plant.damping_ratio, plant.mode_shapes, plant.residual_flexibility_m_per_n)}"
                       f"|{self.dt!r}|{'' if kdiag is None else _hash(kdiag)}|")
        self.computed = 0
        self.data = self._read()

    def _read(self) -> dict:
        if self.path is None or not self.path.is_file():
            return {}
        try:
            data = json.loads(self.path.read_text())
        except (OSError, ValueError):
            logger.warning("stability cache %s is not readable JSON: recomputing", self.path)
            return {}
        return data if isinstance(data, dict) else {}

    def key(self, config) -> str:
        """The cache key of ``config`` (MirrorConfig) on this plant."""
        parts = (config.sensor, config.actuator, config.pd2, config.delay)
        return hashlib.sha256((self.prefix + repr(parts)).encode()).hexdigest()

    def poles(self, config) -> dict:
        """:func:`pole_summary` of the loop of ``config`` on the plant, from the cache or solved and stored."""
        key = self.key(config)
        entry = self.data.get(key)
        if not isinstance(entry, dict):
            z = closed_loop_eigenvalues(self.plant, config, self.dt, stiffness_n_per_m=self.stiffness)
            self.computed += 1
            entry = self.data[key] = pole_summary(z, self.dt)
            self._write(key, entry)
        return entry

    def __call__(self, config) -> tuple[float, float]:
        """``(max |z|, f [Hz])`` of the loop of ``config``."""
        p = self.poles(config)
        return p["radius"], p["pole_hz"]

    def _write(self, key: str, entry: dict) -> None:
        if self.path is None:
            return
        try:
            data = {**self._read(), key: entry}
            atomic_write_text(self.path, json.dumps(data, indent=0))
            self.data.update(data)
        except OSError as err:
            logger.warning("stability cache %s not written (%s): the poles are kept for this run only", self.path, err)
            self.path = None


@dataclass(frozen=True)
class LoopPoles:
    """What :func:`loop_spectral_radius` found: ``radius`` (max |z|; >= 1 unstable) and ``pole_hz`` [Hz] its
    frequency; ``min_damping`` and ``min_damping_hz`` the least-damped oscillating pole; ``n_modes`` the modes
    kept with their dynamics and ``residualized`` those above ``cutoff_hz`` [Hz] kept as static flexibility to
    fit :data:`MAX_LOOP_STATES` (0 and None: every mode); ``structural_damping`` the smallest damping ratio of
    the modes kept."""

    radius: float
    pole_hz: float
    min_damping: float
    min_damping_hz: float
    n_modes: int
    residualized: int
    cutoff_hz: float | None
    structural_damping: float
