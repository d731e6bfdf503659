"""Frozen configuration dataclasses of the mirror and attitude controllers, in SI units.

Every field carries its unit in its name (``_hz``, ``_m``, ``_n``, ``_n_per_m``, ...).  Each dataclass checks its
fields in ``__post_init__`` and raises :class:`~activemirror.errors.ConfigError` naming the field, its unit and
the allowed range.  A change returns a copy (:func:`dataclasses.replace`).

Sign convention of the PD² gains (reference study eq. (49), (52), (48))
---------------------------------------------------------------------
The study writes the feedback as ``K_P (p_req - p_mes) + K_Da ṗ_mes + K_D2a p̈_mes`` and lists ``K_Da = 12`` in
Table 2.  With force and displacement both positive along the actuator axis (a positive force increases the
sensed displacement, which is what makes ``K_P (p_req - p_mes)`` a restoring term), ``+K_Da ṗ`` with ``K_Da > 0``
would *inject* energy.  The study's "velocity error" case ``K_Da = -K_Db`` with the positive ``K_Db`` of Table 2
confirms that its ``K_Da`` is negative in the formula and that the table lists magnitudes.  Here every gain is a
non-negative magnitude and the law is written with explicit signs:

``F1 = K_P e^α - K_Da ṗ_mes^β - K_D2a p̈_mes`` and ``F3 = K_Db ṗ_req^β + K_D2b p̈_req``,

so ``K_Da`` adds damping, ``K_D2a`` adds virtual mass, and ``K_Da = K_Db`` (``K_D2a = K_D2b``) is the study's
velocity-error (acceleration-error) control.  The attitude law eq. (48) is read the same way.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

from activemirror.errors import ConfigError

__all__ = [
    "SensorConfig",
    "ActuatorConfig",
    "PD2Gains",
    "ShapingConfig",
    "StaticFeedforwardConfig",
    "DynamicFeedforwardConfig",
    "DelayConfig",
    "MirrorConfig",
    "AttitudeConfig",
    "SHAPING_KINDS",
    "STATIC_MODES",
    "DYNAMIC_FORMS",
]

logger = logging.getLogger(__name__)

SHAPING_KINDS = ("step", "second_order", "polynomial", "one_minus_cos")
STATIC_MODES = ("off", "absolute", "incremental")
DYNAMIC_FORMS = ("constant", "diagonal", "full")


def _check(cls: str, name: str, value, ok: bool, unit: str, allowed: str) -> None:
    """Raise ConfigError naming ``cls.name``, its unit and the allowed range unless ``ok``."""
    if not ok:
        raise ConfigError(f"{cls}.{name} = {value!r} [{unit}] is out of range; allowed: {allowed}")


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _positive_or_none(cls: str, name: str, value, unit: str) -> None:
    _check(cls, name, value, value is None or (_finite(value) and value > 0), unit, "> 0, or None (ideal)")


def _nonnegative(cls: str, name: str, value, unit: str) -> None:
    _check(cls, name, value, _finite(value) and value >= 0, unit, ">= 0 and finite")


def _bits(cls: str, name: str, value) -> None:
    ok = value is None or (isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= 52)
    _check(cls, name, value, ok, "bit", "integer 1..52, or None (no quantization)")


@dataclass(frozen=True)
class SensorConfig:
    """Capacitive position sensor and A/D converter of one actuator (reference study eq. (17), §7).

    Parameters
    ----------
    filter_hz : float or None
        Corner frequency ``b/(2π)`` of the first-order sensor dynamics eq. (17) [Hz]; None for an ideal sensor.
    noise_std_m : float
        Standard deviation of the Gaussian position noise [m] (study: 30e-9 m).
    bits : int or None
        Resolution of the A/D converter [bit]; None disables quantization.
    range_m : float
        Half range of the converter, positions in ``[-range_m, range_m)`` are representable [m]
        (study: 5e-4 m, so a 16-bit step of 15.3 nm).
    """

    filter_hz: float | None = 500.0
    noise_std_m: float = 30e-9
    bits: int | None = 16
    range_m: float = 5e-4

    def __post_init__(self):
        _positive_or_none("SensorConfig", "filter_hz", self.filter_hz, "Hz")
        _nonnegative("SensorConfig", "noise_std_m", self.noise_std_m, "m")
        _bits("SensorConfig", "bits", self.bits)
        _check("SensorConfig", "range_m", self.range_m, _finite(self.range_m) and self.range_m > 0, "m", "> 0")


@dataclass(frozen=True)
class ActuatorConfig:
    """Voice-coil actuator and D/A converter of one actuator (reference study §3, §7).

    Parameters
    ----------
    filter_hz : float or None
        Corner frequency of the first-order actuator dynamics [Hz]; None for an ideal actuator.
    noise_std_n : float
        Standard deviation of the Gaussian force noise [N] (study: 1e-5 N).
    bits : int or None
        Resolution of the D/A converter [bit]; None disables quantization.
    range_n : float
        Half range of the D/A converter [N] (study: 0.2 N, a 16-bit step of 6.1e-6 N).
    saturation_n : float or None
        Largest force magnitude the actuator delivers [N] (study: 0.2 N); None for no saturation.
    coulomb_friction_n : float
        Magnitude of the bearing friction force opposing the stinger velocity [N] (§3; 0 disables it).
    """

    filter_hz: float | None = 500.0
    noise_std_n: float = 1e-5
    bits: int | None = 16
    range_n: float = 0.2
    saturation_n: float | None = 0.2
    coulomb_friction_n: float = 0.0

    def __post_init__(self):
        _positive_or_none("ActuatorConfig", "filter_hz", self.filter_hz, "Hz")
        _nonnegative("ActuatorConfig", "noise_std_n", self.noise_std_n, "N")
        _bits("ActuatorConfig", "bits", self.bits)
        _check("ActuatorConfig", "range_n", self.range_n, _finite(self.range_n) and self.range_n > 0, "N", "> 0")
        _positive_or_none("ActuatorConfig", "saturation_n", self.saturation_n, "N")
        _nonnegative("ActuatorConfig", "coulomb_friction_n", self.coulomb_friction_n, "N")


@dataclass(frozen=True)
class PD2Gains:
    """Gains of the decentralized PD² feedback, eq. (49)–(54) (signs: see the module docstring).

    Parameters
    ----------
    kp_n_per_m : float
        Proportional gain ``K_P`` [N/m] (with ``alpha != 1`` the unit is N/m^alpha).
    kda_n_s_per_m : float
        Derivative gain ``K_Da`` on the measured velocity [N·s/m], a damping magnitude.
    kd2a_n_s2_per_m : float
        Second-derivative gain ``K_D2a`` on the measured acceleration [N·s²/m], a virtual-mass magnitude.
    derivative_filter_hz : float
        Corner frequency ``ω_V/(2π)`` of the derivative filters eq. (53)–(54) [Hz].
    alpha, beta : float
        Exponents of the sign-preserving powers on the position error and on the velocities [-] (1 = linear).
    gamma : float
        Exponent of the stiffness scaling of ``K_P`` and ``K_Da``, eq. (50)–(51) [-] (0 = equal gains).
    """

    kp_n_per_m: float = 1000.0
    kda_n_s_per_m: float = 12.0
    kd2a_n_s2_per_m: float = 0.0008
    derivative_filter_hz: float = 500.0
    alpha: float = 1.0
    beta: float = 1.0
    gamma: float = 0.0

    def __post_init__(self):
        _nonnegative("PD2Gains", "kp_n_per_m", self.kp_n_per_m, "N/m")
        _nonnegative("PD2Gains", "kda_n_s_per_m", self.kda_n_s_per_m, "N*s/m")
        _check("PD2Gains", "kd2a_n_s2_per_m", self.kd2a_n_s2_per_m, _finite(self.kd2a_n_s2_per_m),
               "N*s^2/m", "finite")
        _check("PD2Gains", "derivative_filter_hz", self.derivative_filter_hz,
               _finite(self.derivative_filter_hz) and self.derivative_filter_hz > 0, "Hz", "> 0")
        for name in ("alpha", "beta"):
            v = getattr(self, name)
            _check("PD2Gains", name, v, _finite(v) and 0 < v <= 5, "-", "0 < value <= 5")
        _check("PD2Gains", "gamma", self.gamma, _finite(self.gamma) and -5 <= self.gamma <= 5, "-", "-5..5")

    @property
    def is_linear(self) -> bool:
        """True when ``alpha == beta == 1`` (eq. (52))."""
        return self.alpha == 1.0 and self.beta == 1.0


@dataclass(frozen=True)
class ShapingConfig:
    """Pre-shaping of a step (commanded position or feedforward force), Fig. 5.

    Parameters
    ----------
    kind : str
        ``"step"`` (no shaping), ``"second_order"`` (step response of ``ω²/(s² + 2ζωs + ω²)``, ``ω = 2πf``),
        ``"polynomial"`` (``10τ³ - 15τ⁴ + 6τ⁵``, ``τ = t f``) or ``"one_minus_cos"`` (``(1 - cos πτ)/2``).
    frequency_hz : float
        Shaping frequency ``f`` [Hz]; the algebraic profiles last ``1/f`` (study: 4 Hz, half a 2 Hz command step).
    damping_ratio : float
        ``ζ`` of the second-order filter [-] (1 = critically damped, no overshoot).
    """

    kind: str = "polynomial"
    frequency_hz: float = 4.0
    damping_ratio: float = 1.0

    def __post_init__(self):
        _check("ShapingConfig", "kind", self.kind, self.kind in SHAPING_KINDS, "-", f"one of {SHAPING_KINDS}")
        _check("ShapingConfig", "frequency_hz", self.frequency_hz,
               _finite(self.frequency_hz) and self.frequency_hz > 0, "Hz", "> 0")
        _check("ShapingConfig", "damping_ratio", self.damping_ratio,
               _finite(self.damping_ratio) and 0 < self.damping_ratio <= 10, "-", "0 < value <= 10")


@dataclass(frozen=True)
class StaticFeedforwardConfig:
    """Static feedforward eq. (56)/(57) and sub-stepping (§8).

    Parameters
    ----------
    mode : str
        ``"off"``, ``"absolute"`` (eq. (56), ``F2 = K̄_I p_req``) or ``"incremental"`` (eq. (57),
        ``F2 = f̄ + K̄_I (p_req - p̄)`` with the averages of the settled end of the previous (sub-)step).
    command_period_s : float
        Nominal length of one command step [s] (study: 0.5 s); sets the sub-step and averaging lengths.
    substeps : int
        Number ``n`` of static-feedforward updates within one command step (1 = no sub-stepping).
    averaging_fraction : float
        Final fraction of each sub-step over which force and position are averaged (Fig. 4b) [-].
    """

    mode: str = "incremental"
    command_period_s: float = 0.5
    substeps: int = 1
    averaging_fraction: float = 0.2

    def __post_init__(self):
        _check("StaticFeedforwardConfig", "mode", self.mode, self.mode in STATIC_MODES, "-",
               f"one of {STATIC_MODES}")
        _check("StaticFeedforwardConfig", "command_period_s", self.command_period_s,
               _finite(self.command_period_s) and self.command_period_s > 0, "s", "> 0")
        ok = isinstance(self.substeps, int) and not isinstance(self.substeps, bool) and 1 <= self.substeps <= 1000
        _check("StaticFeedforwardConfig", "substeps", self.substeps, ok, "-", "integer 1..1000")
        _check("StaticFeedforwardConfig", "averaging_fraction", self.averaging_fraction,
               _finite(self.averaging_fraction) and 0 < self.averaging_fraction <= 1, "-", "0 < value <= 1")


@dataclass(frozen=True)
class DynamicFeedforwardConfig:
    """Dynamic (lumped inertia and damping) feedforward, eq. (58)–(61).

    Parameters
    ----------
    form : str
        ``"constant"`` eq. (59), ``"diagonal"`` eq. (60) or ``"full"`` eq. (61).
    kdb_n_s_per_m : tuple of float
        eq. (59): ``K_Db`` per actuator group [N·s/m] (group 0 = central mirror, 1.. = petals; the last
        value repeats for the higher groups, so ``(central, petals)`` covers the reference layout).
    kd2b_n_s2_per_m : tuple of float
        eq. (59): ``K_D2b`` per actuator group [N·s²/m].
    kdb_mass_1_per_s : float
        eq. (60)/(61): ``K_Db^m`` multiplying the lumped mass ``M̄_ii`` [1/s].
    kdb_stiffness_s : float
        eq. (60)/(61): ``K_Db^k`` multiplying ``K̄_I`` (its diagonal in eq. (60)) [s].
    kd2b_mass : float
        eq. (60)/(61): ``K_D2b`` multiplying ``M̄_ii`` [-].
    """

    form: str = "constant"
    kdb_n_s_per_m: tuple[float, ...] = (12.0, 5.0)
    kd2b_n_s2_per_m: tuple[float, ...] = (0.2, 0.12)
    kdb_mass_1_per_s: float = 0.0
    kdb_stiffness_s: float = 0.0
    kd2b_mass: float = 1.0

    def __post_init__(self):
        _check("DynamicFeedforwardConfig", "form", self.form, self.form in DYNAMIC_FORMS, "-",
               f"one of {DYNAMIC_FORMS}")
        for name, unit in (("kdb_n_s_per_m", "N*s/m"), ("kd2b_n_s2_per_m", "N*s^2/m")):
            v = getattr(self, name)
            ok = isinstance(v, tuple) and len(v) >= 1 and all(_finite(x) for x in v)
            _check("DynamicFeedforwardConfig", name, v, ok, unit, "non-empty tuple of finite values, one per group")
        for name, unit in (("kdb_mass_1_per_s", "1/s"), ("kdb_stiffness_s", "s"), ("kd2b_mass", "-")):
            v = getattr(self, name)
            _check("DynamicFeedforwardConfig", name, v, _finite(v), unit, "finite")


@dataclass(frozen=True)
class DelayConfig:
    """A/D/A plus computation delay and its compensation, Fig. 4a and eq. (63).

    Parameters
    ----------
    fraction : float
        Delay as a fraction of the sample period [-] (study §11–12: one half).  During the first
        ``fraction * dt`` of each sample the force of the previous sample is held.
    extrapolation : bool
        Apply the parabolic extrapolation eq. (63) (coefficients: :mod:`activemirror.control.delay`).
    """

    fraction: float = 0.5
    extrapolation: bool = True

    def __post_init__(self):
        _check("DelayConfig", "fraction", self.fraction, _finite(self.fraction) and 0 <= self.fraction < 1,
               "-", "0 <= value < 1")
        _check("DelayConfig", "extrapolation", self.extrapolation, isinstance(self.extrapolation, bool), "-",
               "True or False")


@dataclass(frozen=True)
class MirrorConfig:
    """Everything that defines the decentralized mirror controller except its sample period and model data."""

    sensor: SensorConfig = SensorConfig()
    actuator: ActuatorConfig = ActuatorConfig()
    pd2: PD2Gains = PD2Gains()
    command_shaping: ShapingConfig = ShapingConfig()
    force_shaping: ShapingConfig = ShapingConfig()
    static_feedforward: StaticFeedforwardConfig = StaticFeedforwardConfig()
    dynamic_feedforward: DynamicFeedforwardConfig = DynamicFeedforwardConfig()
    delay: DelayConfig = DelayConfig()

    def __post_init__(self):
        for name, cls in (("sensor", SensorConfig), ("actuator", ActuatorConfig), ("pd2", PD2Gains),
                          ("command_shaping", ShapingConfig), ("force_shaping", ShapingConfig),
                          ("static_feedforward", StaticFeedforwardConfig),
                          ("dynamic_feedforward", DynamicFeedforwardConfig), ("delay", DelayConfig)):
            v = getattr(self, name)
            _check("MirrorConfig", name, type(v).__name__, isinstance(v, cls), "-", f"a {cls.__name__}")


@dataclass(frozen=True)
class AttitudeConfig:
    """PD attitude law eq. (48) and its limits (Table 1, §6).

    Parameters
    ----------
    kp_nm_per_rad : float
        Proportional gain ``K_P^A`` [N·m/rad] (Table 1: 50).
    kd_nm_s_per_rad : float
        Derivative gain magnitude ``K_D^A`` [N·m·s/rad] (Table 1: 700; damping sign as in the module docstring).
    saturation_nm : float or None
        Largest torque magnitude about each axis [N·m] (§6: 0.1).
    angle_noise_std_rad : float
        Gaussian noise on the measured angles [rad] (the study adds noise without a value; ours is an assumption).
    torque_noise_std_nm : float
        Gaussian noise on the applied torques [N·m] (same remark).
    """

    kp_nm_per_rad: float = 50.0
    kd_nm_s_per_rad: float = 700.0
    saturation_nm: float | None = 0.1
    angle_noise_std_rad: float = 1e-6
    torque_noise_std_nm: float = 1e-4

    def __post_init__(self):
        _nonnegative("AttitudeConfig", "kp_nm_per_rad", self.kp_nm_per_rad, "N*m/rad")
        _nonnegative("AttitudeConfig", "kd_nm_s_per_rad", self.kd_nm_s_per_rad, "N*m*s/rad")
        _positive_or_none("AttitudeConfig", "saturation_nm", self.saturation_nm, "N*m")
        _nonnegative("AttitudeConfig", "angle_noise_std_rad", self.angle_noise_std_rad, "rad")
        _nonnegative("AttitudeConfig", "torque_noise_std_nm", self.torque_noise_std_nm, "N*m")
