"""The decentralized PD² feedback, eq. (49)–(52) (signs: :mod:`activemirror.control.config`).

Eq. (49) also holds the terms ``K_Db ṗ_req^β + K_D2b p̈_req`` on the *requested* velocity and acceleration;
they are the dynamic feedforward eq. (58)–(59) and live in :class:`~activemirror.control.feedforward.DynamicFeedforward`
(so they are counted once, and can take the forms (60)–(61)).  ``F1`` here is the feedback on measurements only.
"""

from __future__ import annotations

import logging

import numpy as np

from activemirror.control.config import PD2Gains
from activemirror.control.filters import DiscreteSS
from activemirror.errors import ConfigError

__all__ = ["signed_power", "scaled_gains", "pd2_force", "with_feedback_output"]

logger = logging.getLogger(__name__)


def signed_power(x: np.ndarray, exponent: float) -> np.ndarray:
    """Sign-preserving power ``sign(x) |x|^exponent`` (eq. (49)); ``exponent == 1`` returns ``x`` itself.

    Examples
    --------
    >>> signed_power(np.array([-4.0, 9.0]), 0.5).tolist()
    [-2.0, 3.0]
    """
    if exponent == 1.0:
        return x
    return np.copysign(np.abs(x) ** exponent, x)


def scaled_gains(gains: PD2Gains, stiffness_diagonal_n_per_m: np.ndarray | None, n: int):
    """Per-actuator ``(K_P,i, K_Da,i, K_D2a,i)`` arrays (n,), eq. (50)–(51).

    ``K_P,i = K_P (K̄_I^ii / max K̄_I^jj)^γ`` and the same for ``K_Da``; ``K_D2a`` is not scaled (as in the
    study).  With ``γ = 0`` (the study's choice) the gains are equal and the stiffness is not needed.

    Examples
    --------
    >>> kp, kda, _ = scaled_gains(PD2Gains(kp_n_per_m=100.0, gamma=1.0), np.array([1.0, 4.0]), 2)
    >>> kp.tolist()
    [25.0, 100.0]
    """
    scale = np.ones(n)
    if gains.gamma != 0.0:
        if stiffness_diagonal_n_per_m is None:
            raise ConfigError("PD2Gains.gamma != 0 needs the identified stiffness diagonal K̄_I^ii [N/m]")
        kd = np.asarray(stiffness_diagonal_n_per_m, dtype=float)
        if kd.shape != (n,) or not np.all(kd > 0):
            raise ConfigError(f"stiffness diagonal must be ({n},) and > 0 [N/m] for gamma scaling, got {kd.shape}")
        scale = (kd / kd.max()) ** gains.gamma
    return gains.kp_n_per_m * scale, gains.kda_n_s_per_m * scale, np.full(n, gains.kd2a_n_s2_per_m)


def pd2_force(kp, kda, kd2a, error_m, velocity_m_s, acceleration_m_s2, alpha: float = 1.0,
              beta: float = 1.0) -> np.ndarray:
    """Feedback force ``F1 = K_P e^α - K_Da ṗ^β - K_D2a p̈`` [N], eq. (49) without the ``b`` terms.

    Parameters
    ----------
    kp, kda, kd2a : ndarray or float
        Gains [N/m], [N·s/m], [N·s²/m] (per actuator or scalar).
    error_m : ndarray
        Position error ``p_req - p_mes`` [m].
    velocity_m_s, acceleration_m_s2 : ndarray
        Filtered measured velocity and acceleration, eq. (53)–(54).
    alpha, beta : float
        Exponents of the sign-preserving powers.

    Examples
    --------
    >>> round(float(pd2_force(1000.0, 12.0, 0.0, np.array([1e-6]), np.array([1e-4]), np.array([0.0]))[0]), 12)
    -0.0002
    """
    return kp * signed_power(error_m, alpha) - kda * signed_power(velocity_m_s, beta) - kd2a * acceleration_m_s2


def with_feedback_output(derivative: DiscreteSS, kp: float, kda: float, kd2a: float) -> DiscreteSS:
    """The derivative-cascade filter with a third output ``-K_P p_mes - K_Da ṗ_mes - K_D2a p̈_mes`` [N].

    For equal gains on all actuators and ``α = β = 1`` the feedback of eq. (52) is then
    ``F1 = K_P p_req + (third output)``: the filter's single matrix product per sample computes it.
    """
    row = np.array([-kda, -kd2a])
    c = np.vstack([derivative.c, row @ derivative.c])
    d = np.append(derivative.d, -kp + row @ derivative.d)
    return DiscreteSS(derivative.a, derivative.b, c, d, derivative.dt)
