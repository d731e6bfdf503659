"""Satellite attitude controller: PD on the three rotations about the attitude axes, eq. (48), Table 1.

``T = sat(K_P^A (θ_req - θ_mes) - K_D^A θ̇_mes + w_T)``,  ``θ_mes = θ + w_θ``,
``θ̇_mes = (θ_mes,k - θ_mes,k-1)/dt``,

with Gaussian noises ``w_θ`` on the measured angles and ``w_T`` on the torques, and the saturation of §6
(0.1 N·m).  The axes are the plants' attitude axes (principal axes of the FE mass properties, ordered after
basic x, y, z: ``fem_import.model.attitude_axes``).  As in the study, the sensors and actuators have no
dynamics and the axes are collocated; the rate is the backward difference of the measured angles (the study
does not say how it obtains ``ṗ``; this is the exact derivative of the piecewise-linear interpolation of the
samples).  The damping sign follows
:mod:`activemirror.control.config`.  The controller runs at its own rate (Table 1: 4 Hz); see
:mod:`activemirror.control.multirate` to run it beside the 4 kHz mirror loop.
"""

from __future__ import annotations

import copy
import logging
import math
from dataclasses import dataclass

import numpy as np

from activemirror.control.config import AttitudeConfig
from activemirror.control.quantize import NoiseSource, saturate
from activemirror.errors import ConfigError

__all__ = ["AttitudeCommand", "AttitudeController"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class AttitudeCommand:
    """Torques about the attitude axes to hold until the next attitude sample, and diagnostics."""

    torque_nm: np.ndarray  # (n_axes,) [N·m]
    saturated: np.ndarray  # (n_axes,) bool
    measured_rad: np.ndarray  # (n_axes,) noisy measured angles [rad]


class AttitudeController:
    """PD attitude law eq. (48) for ``n_axes`` rotations (3 in the reference model).

    Parameters
    ----------
    config : AttitudeConfig
    dt : float
        Sample period [s] (Table 1: 0.25 s).
    rng : numpy.random.Generator
        Parent generator; a child stream is spawned from it (as for the mirror controller).
    n_axes : int
        Number of controlled rotations.

    Examples
    --------
    >>> from activemirror.control.config import AttitudeConfig
    >>> cfg = AttitudeConfig(angle_noise_std_rad=0.0, torque_noise_std_nm=0.0)
    >>> c = AttitudeController(cfg, 0.25, np.random.default_rng(0))
    >>> c.command(0.0, np.array([1e-3, 0.0, 0.0]))
    >>> c.step(0.0, np.zeros(3)).torque_nm.tolist()   # K_P 1e-3 = 0.05 N·m, below the 0.1 N·m limit
    [0.05, 0.0, 0.0]
    """

    def __init__(self, config: AttitudeConfig, dt: float, rng: np.random.Generator, n_axes: int = 3):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt = {dt!r} [s] must be > 0")
        self.config = config
        self.dt = float(dt)
        self.n_axes = int(n_axes)
        self._rng0 = copy.deepcopy(rng.spawn(1)[0])
        self.reset()

    def reset(self) -> None:
        """Return to the state right after construction (noise streams included)."""
        rng = copy.deepcopy(self._rng0)
        self._angle_noise = NoiseSource(rng, self.config.angle_noise_std_rad, self.n_axes)
        self._torque_noise = NoiseSource(rng, self.config.torque_noise_std_nm, self.n_axes)
        self.request = np.zeros(self.n_axes)
        self._prev = None

    def command(self, t: float, angles_req_rad: np.ndarray) -> None:
        """Requested angles [rad] from ``t`` on (no shaping)."""
        a = np.asarray(angles_req_rad, dtype=float)
        if a.shape != (self.n_axes,):
            raise ValueError(f"angles_req_rad must have shape ({self.n_axes},), got {a.shape}")
        self.request = a.copy()

    def step(self, t: float, measured: np.ndarray) -> AttitudeCommand:
        """Measured rotations [rad] in, :class:`AttitudeCommand` out."""
        theta = np.asarray(measured, dtype=float)
        if theta.shape != (self.n_axes,):
            raise ValueError(f"measured must have shape ({self.n_axes},), got {theta.shape}")
        m = theta + self._angle_noise.sample()
        rate = np.zeros(self.n_axes) if self._prev is None else (m - self._prev) / self.dt
        self._prev = m
        c = self.config
        torque = c.kp_nm_per_rad * (self.request - m) - c.kd_nm_s_per_rad * rate + self._torque_noise.sample()
        torque, sat = saturate(torque, c.saturation_nm)
        return AttitudeCommand(torque, sat, m)
