"""Presets reproducing the reference study's Table 1 (attitude) and the three columns of Table 2 (mirrors).

Table 2 (control / command frequency 4000/2 Hz, 2800/2 Hz, 1600/1 Hz): filters 500/500/300 Hz,
``K_P`` 1000/700/350 N/m, ``K_Da`` 12/10/5 N·s/m, ``K_D2a`` 0.0008/0/0 N·s²/m, ``K_Db`` 12 (central) and
5 (petals) N·s/m, ``K_D2b`` 0.2 (central) and 0.12 (petals) N·s²/m.

Readings of the study that a reviewer should know:

* Table 2 lists the force-application delay as ``2/ω_c``; §11 and §12 state that every simulation used an
  A/D/A plus computation delay of *half* the sample period.  The presets use ``fraction = 0.5``.
* The gains are magnitudes (see :mod:`activemirror.control.config` for the sign convention).
* The shaping is "geometric filters at 4 Hz, half of the command step" for both the commands and the
  feedforward forces (§7); the profile kind is not stated for the reported runs, the presets use the
  polynomial.  The shaping frequency is kept at 4 Hz in all columns (the study gives no other value).
* Noise and quantization (§7): 30 nm and 1e-5 N, 16 bits over ±0.5 mm and ±0.2 N; saturation 0.2 N.
* Reference actuator layout (§2): 36 actuators on the central mirror (group 0), 25 on each of six petals.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from activemirror.errors import ConfigError

from .config import (
    ActuatorConfig,
    AttitudeConfig,
    DelayConfig,
    DynamicFeedforwardConfig,
    MirrorConfig,
    PD2Gains,
    SensorConfig,
    ShapingConfig,
    StaticFeedforwardConfig,
)

__all__ = ["MirrorPreset", "AttitudePreset", "table2", "table1", "reference_groups", "TABLE2_COLUMNS"]

logger = logging.getLogger(__name__)

TABLE2_COLUMNS = (4000, 2800, 1600)

#            control Hz: (command Hz, filters Hz, K_P, K_Da, K_D2a)
_TABLE2 = {4000: (2.0, 500.0, 1000.0, 12.0, 0.0008),
           2800: (2.0, 500.0, 700.0, 10.0, 0.0),
           1600: (1.0, 300.0, 350.0, 5.0, 0.0)}


@dataclass(frozen=True)
class MirrorPreset:
    """A Table 2 column: the controller configuration and its rates."""

    control_hz: float
    command_hz: float
    config: MirrorConfig

    @property
    def dt_s(self) -> float:
        """Control sample period [s]."""
        return 1.0 / self.control_hz


@dataclass(frozen=True)
class AttitudePreset:
    """Table 1: the attitude controller configuration and its rate."""

    control_hz: float
    config: AttitudeConfig

    @property
    def dt_s(self) -> float:
        return 1.0 / self.control_hz


def table2(control_hz: int = 4000) -> MirrorPreset:
    """Mirror controller of one Table 2 column (4000, 2800 or 1600 Hz).

    Examples
    --------
    >>> p = table2(2800)
    >>> p.config.pd2.kp_n_per_m, p.command_hz, p.dt_s == 1 / 2800
    (700.0, 2.0, True)
    """
    if control_hz not in _TABLE2:
        raise ConfigError(f"control_hz = {control_hz!r} [Hz] is not a Table 2 column; allowed: {TABLE2_COLUMNS}")
    command_hz, filt, kp, kda, kd2a = _TABLE2[control_hz]
    shaping = ShapingConfig("polynomial", 4.0)
    config = MirrorConfig(
        sensor=SensorConfig(filter_hz=filt, noise_std_m=30e-9, bits=16, range_m=5e-4),
        actuator=ActuatorConfig(filter_hz=filt, noise_std_n=1e-5, bits=16, range_n=0.2, saturation_n=0.2),
        pd2=PD2Gains(kp_n_per_m=kp, kda_n_s_per_m=kda, kd2a_n_s2_per_m=kd2a, derivative_filter_hz=filt),
        command_shaping=shaping,
        force_shaping=shaping,
        static_feedforward=StaticFeedforwardConfig("incremental", command_period_s=1.0 / command_hz),
        dynamic_feedforward=DynamicFeedforwardConfig("constant", kdb_n_s_per_m=(12.0, 5.0),
                                                     kd2b_n_s2_per_m=(0.2, 0.12)),
        delay=DelayConfig(fraction=0.5, extrapolation=True),
    )
    return MirrorPreset(float(control_hz), command_hz, config)


def table1() -> AttitudePreset:
    """Attitude controller of Table 1: 4 Hz, ``K_P^A = 50`` N·m/rad, ``K_D^A = 700`` N·m·s/rad, 0.1 N·m."""
    return AttitudePreset(4.0, AttitudeConfig(kp_nm_per_rad=50.0, kd_nm_s_per_rad=700.0, saturation_nm=0.1))


def reference_groups(central: int = 36, petals: int = 6, per_petal: int = 25) -> np.ndarray:
    """Group index per actuator of the reference mirror: ``central`` zeros, then ``per_petal`` of each petal.

    Examples
    --------
    >>> g = reference_groups()
    >>> g.size, int((g == 0).sum()), int(g.max())
    (186, 36, 6)
    """
    return np.concatenate([np.zeros(central, int)] + [np.full(per_petal, i + 1) for i in range(petals)])
