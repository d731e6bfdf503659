"""Presets reproducing the reference study's Table 1 (attitude) and the three columns of Table 2 (mirrors).

Table 2 (control / command frequency 4000/2 Hz, 2800/2 Hz, 1600/1 Hz): filters 500/500/300 Hz,
``K_P`` 1000/700/350 N/m, ``K_Da`` 12/10/5 N·s/m, ``K_D2a`` 0.0008/0/0 N·s²/m, ``K_Db`` 12 (central) and
5 (petals) N·s/m, ``K_D2b`` 0.2 (central) and 0.12 (petals) N·s²/m; noise 30 nm and 1e-5 N, 16 bits over
±0.5 mm and ±0.2 N, saturation 0.2 N (§7); 36 actuators on the central mirror (group 0), 25 on each of six
petals (§2).  The gains are magnitudes (sign convention: :mod:`activemirror.control.config`).

Readings of the study: the delay is half the sample period (§11, §12; Table 2 lists ``2/ω_c``); the shaping
lasts half the command step (§7; :func:`command_shaping_hz`), with the polynomial profile.

:func:`mirror_preset` gives a controller at any control frequency: gains proportional to ``f_c`` (interpolated
between the columns, scaled from the nearest one outside them), filter corners interpolated (500 Hz above
4000 Hz, ``300 Hz · f_c / 1600 Hz`` below 1600 Hz), everything else as in the columns.  Extrapolated gains are a
trend, not a stability check.  At the three columns it returns :func:`table2` exactly.  The readings and the
trend in detail: ``docs/design/control-presets.md``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from activemirror.control.config import (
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
from activemirror.errors import ConfigError

__all__ = ["MirrorPreset", "AttitudePreset", "table2", "mirror_preset", "table1", "reference_groups", "TABLE2_COLUMNS",
           "CONTROL_HZ_RANGE", "command_shaping_hz"]

logger = logging.getLogger(__name__)

TABLE2_COLUMNS = (4000, 2800, 1600)

#            control Hz: (command Hz, filters Hz, K_P, K_Da, K_D2a)
_TABLE2 = {4000: (2.0, 500.0, 1000.0, 12.0, 0.0008),
           2800: (2.0, 500.0, 700.0, 10.0, 0.0),
           1600: (1.0, 300.0, 350.0, 5.0, 0.0)}

#: Control frequencies :func:`mirror_preset` accepts [Hz] (the attitude loop runs at 4 Hz below it).
CONTROL_HZ_RANGE = (100.0, 50000.0)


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
    return _preset(float(control_hz), *_TABLE2[control_hz])


def _column_values(control_hz: float) -> tuple[float, float, float, float, float]:
    """``(command Hz, filters Hz, K_P, K_Da, K_D2a)`` at ``control_hz`` by the rule of the module docstring."""
    cols = sorted(_TABLE2)  # 1600, 2800, 4000
    if control_hz in _TABLE2:
        return _TABLE2[control_hz]
    if control_hz > cols[-1] or control_hz < cols[0]:
        col = cols[-1] if control_hz > cols[-1] else cols[0]
        command_hz, filt, kp, kda, kd2a = _TABLE2[col]
        r = control_hz / col
        filt = filt if control_hz > col else filt * r
        return command_hz, filt, kp * r, kda * r, kd2a * r
    hi = next(c for c in cols if c > control_hz)
    lo = cols[cols.index(hi) - 1]
    w = (control_hz - lo) / (hi - lo)
    a, b = _TABLE2[lo], _TABLE2[hi]
    command_hz = 2.0 if control_hz >= 2800 else 1.0
    return (command_hz, *((1.0 - w) * x + w * y for x, y in zip(a[1:], b[1:], strict=True)))


def mirror_preset(control_hz: float) -> MirrorPreset:
    """Mirror controller at any control frequency: a Table 2 column, or the columns' trend (module docstring).

    Gains extrapolated above 4000 Hz are not stability-checked (the trend only: ``K · f_c / 4000``); the Fig. 40
    operating loop (:mod:`activemirror.studies.campaign.noise_substeps`) checks them and, by default, runs the largest
    stable scale of the 4 kHz gains instead.

    Parameters
    ----------
    control_hz : float
        Control (sample) frequency ``f_c`` [Hz], within :data:`CONTROL_HZ_RANGE`.

    Examples
    --------
    >>> mirror_preset(2800).config == table2(2800).config
    True
    >>> p = mirror_preset(10000)               # the trend at 10 kHz: 2.5 × the 4 kHz gains, 500 Hz filters
    >>> p.config.pd2.kp_n_per_m, p.config.pd2.kda_n_s_per_m, p.config.sensor.filter_hz
    (2500.0, 30.0, 500.0)
    >>> mirror_preset(2200).config.pd2.kp_n_per_m          # halfway between 350 (1600 Hz) and 700 (2800 Hz)
    525.0
    """
    f = float(control_hz)
    lo, hi = CONTROL_HZ_RANGE
    if not (isinstance(control_hz, (int, float)) and not isinstance(control_hz, bool) and lo <= f <= hi):
        raise ConfigError(f"control_hz = {control_hz!r} [Hz] is out of range; allowed: {lo:g} to {hi:g} Hz")
    column = int(f) if f.is_integer() and int(f) in _TABLE2 else None
    if column is not None:
        return table2(column)
    return _preset(f, *_column_values(f))


def command_shaping_hz(command_step_s: float) -> float:
    """Shaping frequency f [Hz] of the commands and feedforward forces for command steps of ``command_step_s`` [s]:
    the profile lasts 1/f = half the step (§7: "geometric filters, both at 4 Hz frequencies, i.e. half of
    command step time", for the 0.5 s steps of Table 2's 2 Hz command frequency).

    Examples
    --------
    >>> command_shaping_hz(0.5), command_shaping_hz(1.0)       # Table 2: 2 Hz and 1 Hz command steps
    (4.0, 2.0)
    """
    if not (isinstance(command_step_s, (int, float)) and not isinstance(command_step_s, bool)
            and np.isfinite(command_step_s) and command_step_s > 0):
        raise ConfigError(f"command step {command_step_s!r} [s] must be > 0")
    return 2.0 / float(command_step_s)


def _preset(control_hz: float, command_hz: float, filt: float, kp: float, kda: float, kd2a: float) -> MirrorPreset:
    shaping = ShapingConfig("polynomial", command_shaping_hz(1.0 / command_hz))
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
    return MirrorPreset(control_hz, command_hz, config)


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
