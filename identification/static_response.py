"""Static-response simulation of the pre-operational identification (eq. (94)–(103)).

Without feedforward each command step settles where the proportional feedback balances the structure
(eq. (94)); the dynamics need not be integrated.  With ``G`` the flexibility at the actuator points [m/N] —
either the residualized ``K̄⁻¹`` of eq. (99) or the truncated modal ``X_l [ω_l²]⁻¹ X_lᵀ`` of eq. (100) — and
``K_P = diag(k_p)`` the proportional gains [N/m], the steady position of a command ``p_req`` solves

.. math:: (I + G K_P) \\bar p = G (K_P p^{req} - F_0), \\qquad \\bar F = K_P (p^{req} - \\bar p),

one LU factorization of ``I + G K_P`` serving every command (eq. (101)).

``F₀`` is the constant of eq. (85), ``F̄ = K̄_I p̄ + F₀`` (an external static load gives ``F₀ = -F_ext``; the
study's eq. (94)/(99) use the opposite convention).  The averaging errors of eq. (102)–(103) are drawn as the
mean of ``n`` samples directly (Gaussian, ``σ/√n``); the noise levels 1–3 of §11 include the quantization as
uniform noise of variance ``lsb²/12``, level 0 has neither.  Why: ``docs/design/identification.md``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from activemirror.errors import ConfigError, IdentificationError

__all__ = [
    "StaticPlant",
    "SteadyData",
    "NoiseModel",
    "noise_level",
    "NOISE_LEVELS",
    "n_averaged",
    "steady_response",
    "add_averaging_errors",
    "sigma_from_run",
]

logger = logging.getLogger(__name__)

#: 16-bit converters over ±0.5 mm (position) and ±0.2 N (force), Table 3 / §7.
_LSB_P_M = 2 * 5e-4 / 2**16
_LSB_F_N = 2 * 0.2 / 2**16


@dataclass(frozen=True)
class NoiseModel:
    """Per-sample errors of the averaged positions and forces (eq. (102)).

    Attributes
    ----------
    sigma_p_m, sigma_f_n : float
        Standard deviation of one position sample [m] and one force sample [N] in steady state.
    lsb_p_m, lsb_f_n : float
        Quantization steps [m], [N] whose ``lsb²/12`` is added to the variances (0: none).  Set them to 0 when
        ``σ`` were measured on a run that already quantized (:func:`sigma_from_run`).
    """

    sigma_p_m: float
    sigma_f_n: float
    lsb_p_m: float = 0.0
    lsb_f_n: float = 0.0

    def __post_init__(self):
        for name in ("sigma_p_m", "sigma_f_n", "lsb_p_m", "lsb_f_n"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"NoiseModel.{name} = {value!r} must be finite and >= 0")
        for sigma, lsb, name in ((self.sigma_p_m, self.lsb_p_m, "p"), (self.sigma_f_n, self.lsb_f_n, "f")):
            if lsb > 0.0 and sigma < 0.5 * lsb:
                logger.warning("NoiseModel: sigma_%s = %g below lsb/2 = %g: the lsb²/12 quantization variance "
                               "is only approximate there", name, sigma, 0.5 * lsb)

    def std_of_mean(self, n: int) -> tuple[float, float]:
        """Standard deviations ``(σ_p̄ [m], σ_F̄ [N])`` of the mean of ``n`` samples."""
        vp = self.sigma_p_m**2 + self.lsb_p_m**2 / 12.0
        vf = self.sigma_f_n**2 + self.lsb_f_n**2 / 12.0
        return math.sqrt(vp / n), math.sqrt(vf / n)


#: §11 "noise 0–3" (Fig. 39): σ_p = 0, 30, 90, 150 nm; σ_F = 0, 1e-5, 3e-5, 5e-5 N; 16-bit quantization
#: from level 1 on (level 0 is "without quantization errors and Gaussian noises").
NOISE_LEVELS = {
    0: NoiseModel(0.0, 0.0),
    1: NoiseModel(30e-9, 1e-5, _LSB_P_M, _LSB_F_N),
    2: NoiseModel(90e-9, 3e-5, _LSB_P_M, _LSB_F_N),
    3: NoiseModel(150e-9, 5e-5, _LSB_P_M, _LSB_F_N),
}


def noise_level(level: int) -> NoiseModel:
    """The §11 noise preset ``level`` (0–3).

    Examples
    --------
    >>> noise_level(2).sigma_p_m
    9e-08
    """
    if level not in NOISE_LEVELS:
        raise ConfigError(f"noise level = {level!r} is not one of §11's levels {sorted(NOISE_LEVELS)}")
    return NOISE_LEVELS[level]


def n_averaged(dt_cmd_s: float, control_hz: float, settle_fraction: float) -> int:
    """Number of averaged samples per step, eq. (103): ``n = (1 - y)·dt_cmd·f_c`` (rounded down).

    Parameters
    ----------
    dt_cmd_s : float
        Command step length [s].
    control_hz : float
        Control (sampling) frequency [Hz].
    settle_fraction : float
        ``y``, the fraction of the step spent settling, in [0, 1).

    Examples
    --------
    >>> n_averaged(0.5, 4000.0, 0.5)   # Table 3 with the second half of each step averaged
    1000
    """
    if not (0.0 <= settle_fraction < 1.0):
        raise ConfigError(f"settle_fraction = {settle_fraction!r} must be in [0, 1)")
    n = int(math.floor((1.0 - settle_fraction) * dt_cmd_s * control_hz + 1e-9))
    if n < 1:
        raise ConfigError(f"eq. (103) gives n = {n} samples for dt_cmd = {dt_cmd_s} s at {control_hz} Hz "
                          f"with settle fraction {settle_fraction}: nothing left to average")
    return n


@dataclass(frozen=True)
class StaticPlant:
    """What the static-response approach needs: gains, flexibility and offset at the actuator points.

    Attributes
    ----------
    kp_n_per_m : ndarray (n_act,)
        Proportional gains ``K_P`` [N/m] (positive).
    flexibility_m_per_n : ndarray (n_act, n_act)
        ``G`` [m/N]: ``K̄⁻¹`` (eq. (99), residualized) or ``X_l [ω_l²]⁻¹ X_lᵀ`` (eq. (100)); symmetric PSD.
    f0_n : ndarray (n_act,)
        ``F₀`` of eq. (85) [N] (module Notes for the sign).
    """

    kp_n_per_m: np.ndarray
    flexibility_m_per_n: np.ndarray
    f0_n: np.ndarray

    def __post_init__(self):
        kp, g, f0 = self.kp_n_per_m, self.flexibility_m_per_n, self.f0_n
        n = kp.shape[0] if kp.ndim == 1 else -1
        if n < 1 or g.shape != (n, n) or f0.shape != (n,):
            raise ConfigError(f"StaticPlant needs kp (n,), flexibility (n, n), f0 (n,); got {kp.shape}, "
                              f"{g.shape}, {f0.shape}")
        if np.any(kp <= 0.0):
            raise ConfigError("StaticPlant.kp_n_per_m [N/m] must be positive (no feedforward: K_P alone holds "
                              "the mirrors)")

    @property
    def n_act(self) -> int:
        return self.kp_n_per_m.shape[0]

    @classmethod
    def from_modes(cls, kp_n_per_m, shapes, omega_rad_s, f0_n) -> StaticPlant:
        """Plant of eq. (100) from ``X_l`` (n_act, l) and ``ω_l`` [rad/s] (no rigid modes: ``ω > 0``)."""
        omega = np.asarray(omega_rad_s, dtype=float)
        if np.any(omega <= 0.0):
            raise ConfigError("eq. (95) uses the modes without free motions: every ω_l must be > 0")
        x = np.asarray(shapes, dtype=float)
        return cls(np.asarray(kp_n_per_m, float), (x / omega**2) @ x.T, np.asarray(f0_n, float))


@dataclass(frozen=True)
class SteadyData:
    """Averaged steady data of ``n`` command steps (input of the least squares, eq. (88)).

    ``p_req_m`` (n, n_act) the commands [m], ``p_bar_m`` the steady positions [m], ``f_bar_n`` the steady
    controller forces [N].  The simulated-process route produces the same object.
    """

    p_req_m: np.ndarray
    p_bar_m: np.ndarray
    f_bar_n: np.ndarray


def steady_response(plant: StaticPlant, p_req_m: np.ndarray) -> SteadyData:
    """Steady positions and forces of many commands with one LU factorization (eq. (99)–(101), (94)).

    Parameters
    ----------
    plant : StaticPlant
    p_req_m : ndarray (n, n_act)
        Requested positions [m], one command per row.

    Returns
    -------
    SteadyData
        Noise-free ``p̄`` and ``F̄ = K_P (p_req - p̄)``.

    Examples
    --------
    >>> plant = StaticPlant(np.array([1e3]), np.array([[1e-3]]), np.array([0.0]))
    >>> d = steady_response(plant, np.array([[2e-6]]))   # K̄ = K_P = 1e3 N/m: halfway
    >>> float(d.p_bar_m[0, 0]), float(d.f_bar_n[0, 0])
    (1e-06, 0.001)
    """
    p_req = np.atleast_2d(np.asarray(p_req_m, dtype=float))
    if p_req.shape[1] != plant.n_act:
        raise ConfigError(f"commands have {p_req.shape[1]} columns for n_act = {plant.n_act}")
    g, kp = plant.flexibility_m_per_n, plant.kp_n_per_m
    lu = sla.lu_factor(np.eye(plant.n_act) + g * kp)  # G K_P scales the columns of G
    rhs = g @ (kp[:, None] * p_req.T - plant.f0_n[:, None])
    p_bar = sla.lu_solve(lu, rhs).T
    return SteadyData(p_req, p_bar, (p_req - p_bar) * kp)


def add_averaging_errors(data: SteadyData, noise: NoiseModel, n_avg: int,
                         rng: np.random.Generator) -> SteadyData:
    """Eq. (102): the averages of ``n_avg`` noisy samples, drawn as ``N(0, σ²/n_avg)`` (module Notes).

    Returns a copy; ``noise`` with zero ``σ`` and ``lsb`` returns the data unchanged (and draws nothing).
    """
    if n_avg < 1:
        raise ConfigError(f"n_avg = {n_avg!r} must be >= 1 (eq. (103))")
    sp, sf = noise.std_of_mean(n_avg)
    shape = data.p_bar_m.shape
    p = data.p_bar_m + sp * rng.standard_normal(shape) if sp > 0.0 else data.p_bar_m
    f = data.f_bar_n + sf * rng.standard_normal(shape) if sf > 0.0 else data.f_bar_n
    return SteadyData(data.p_req_m, p, f)


def sigma_from_run(position_m: np.ndarray, force_n: np.ndarray, settled: np.ndarray) -> NoiseModel:
    """``σ_p``, ``σ_F`` of a reference dynamic run at constant command (§9, first two bullets).

    Parameters
    ----------
    position_m, force_n : ndarray (T, n_act)
        Measured positions [m] and commanded forces [N] per sample of a run without feedforward, with the
        realistic noise, quantization and the attitude loop on.
    settled : ndarray (T,) of bool
        Samples in steady state.

    Returns
    -------
    NoiseModel
        RMS over actuators of the per-actuator standard deviations; ``lsb = 0`` (quantization is in the run).
    """
    mask = np.asarray(settled, dtype=bool)
    if mask.sum() < 2:
        raise IdentificationError(f"only {int(mask.sum())} settled samples: cannot estimate σ_p, σ_F")
    sp = np.sqrt(np.mean(np.var(np.asarray(position_m)[mask], axis=0, ddof=1)))
    sf = np.sqrt(np.mean(np.var(np.asarray(force_n)[mask], axis=0, ddof=1)))
    return NoiseModel(float(sp), float(sf))
