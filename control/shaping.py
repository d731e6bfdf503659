"""Pre-shaping of command steps and feedforward forces (reference study §7, Fig. 5), with analytic derivatives.

A shaped signal is the superposition of normalized profiles started at each command time,

``r(t) = r₀ + Σ_j Δ_j φ(t - t_j)``,  ``ṙ(t) = Σ_j Δ_j φ'(t - t_j)``,  ``r̈(t) = Σ_j Δ_j φ''(t - t_j)``,

where ``Δ_j`` is the jump of the target at ``t_j`` and ``φ`` rises from 0 to 1.  For the second-order filter
the superposition is exactly the filter's response to the staircase of targets; for the algebraic profiles it
keeps position, velocity and acceleration continuous when a new step starts before the previous one ended.

Profiles (``f`` = shaping frequency, ``τ = f t``):

* ``polynomial``: ``φ = 10τ³ - 15τ⁴ + 6τ⁵`` on ``[0, 1]`` — the polynomial fixed by the six end conditions
  ``φ = 0, 1`` and ``φ' = φ'' = 0`` at both ends (our reading of the study's "sixth-order polynomial");
* ``one_minus_cos``: ``φ = (1 - cos πτ)/2`` on ``[0, 1]`` (velocity continuous, acceleration jumps at the ends);
* ``second_order``: unit-step response of ``ω²/(s² + 2ζωs + ω²)``, ``ω = 2πf`` (never ends exactly);
* ``step``: ``φ = 1`` for ``t >= 0`` (no shaping; derivatives zero).
"""

from __future__ import annotations

import cmath
import logging
import math

import numpy as np

from activemirror.control.config import ShapingConfig

__all__ = ["profile", "Shaper"]

logger = logging.getLogger(__name__)

_FOLD_RESIDUAL = 1e-17  # a second-order step whose remaining motion is below this fraction is folded in


def _polynomial(tau: float, f: float) -> tuple[float, float, float]:
    t2 = tau * tau
    phi = t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2)
    d1 = 30.0 * t2 * (1.0 - tau) ** 2 * f
    d2 = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) * f * f
    return phi, d1, d2


def _one_minus_cos(tau: float, f: float) -> tuple[float, float, float]:
    w = math.pi * f
    return 0.5 * (1.0 - math.cos(math.pi * tau)), 0.5 * w * math.sin(math.pi * tau), 0.5 * w * w * math.cos(
        math.pi * tau)


def _second_order(t: float, f: float, zeta: float) -> tuple[float, float, float]:
    w = 2.0 * math.pi * f
    if abs(zeta - 1.0) < 1e-9:  # repeated pole -w
        e = math.exp(-w * t)
        return 1.0 - (1.0 + w * t) * e, w * w * t * e, w * w * (1.0 - w * t) * e
    r = cmath.sqrt(zeta * zeta - 1.0)
    p1, p2 = w * (-zeta + r), w * (-zeta - r)
    e1, e2 = cmath.exp(p1 * t), cmath.exp(p2 * t)
    k = 1.0 / (p1 - p2)
    phi = 1.0 + (p2 * e1 - p1 * e2) * k
    d1 = p1 * p2 * (e1 - e2) * k
    d2 = p1 * p2 * (p1 * e1 - p2 * e2) * k
    return phi.real, d1.real, d2.real


def profile(config: ShapingConfig, t: float) -> tuple[float, float, float, bool]:
    """Normalized profile ``(φ, φ' [1/s], φ'' [1/s²], finished)`` at time ``t`` [s] after the step.

    ``finished`` is True once ``φ ≡ 1`` from then on (to within 1e-17 of the step for the second-order filter).

    Examples
    --------
    >>> profile(ShapingConfig("polynomial", 4.0), 0.125)[:2]   # half way: φ = 1/2, φ' = 30/16 * f
    (0.5, 7.5)
    """
    if t < 0.0:
        return 0.0, 0.0, 0.0, False
    kind, f = config.kind, config.frequency_hz
    if kind == "step":
        return 1.0, 0.0, 0.0, True
    if kind == "second_order":
        phi, d1, d2 = _second_order(t, f, config.damping_ratio)
        w = 2.0 * math.pi * f
        done = max(abs(1.0 - phi), abs(d1) / w, abs(d2) / (w * w)) < _FOLD_RESIDUAL
        return (1.0, 0.0, 0.0, True) if done else (phi, d1, d2, False)
    tau = t * f
    if tau >= 1.0:
        return 1.0, 0.0, 0.0, True
    phi, d1, d2 = _polynomial(tau, f) if kind == "polynomial" else _one_minus_cos(tau, f)
    return phi, d1, d2, False


class Shaper:
    """Shaped version of a piecewise-constant target vector (n,), see the module docstring.

    Parameters
    ----------
    config : ShapingConfig
    initial : ndarray
        Target (and shaped value) before the first step.
    """

    def __init__(self, config: ShapingConfig, initial: np.ndarray):
        self.config = config
        self._initial = np.array(initial, dtype=float)
        self.reset()

    def reset(self) -> None:
        """Back to the initial target with no step in progress."""
        self.target = self._initial.copy()
        self._times: list[float] = []
        self._jumps = np.empty((0, self._initial.size))
        self._set_base(self._initial.copy())

    def _set_base(self, base: np.ndarray) -> None:
        self.base = base  # sum of the finished steps
        rest = np.zeros((3, base.size))
        rest[0] = base
        rest.flags.writeable = False
        self._rest = rest  # the output while no step is in progress

    @property
    def steps_in_progress(self) -> tuple[tuple[float, ...], np.ndarray]:
        """Start times [s] and jumps ``Δ_j`` (m, n) of the steps not yet folded into :attr:`base` (read-only copies).

        With :attr:`base`, ``evaluate(t) = [base, 0, 0] + Σ_j [φ, φ', φ''](t - t_j) Δ_j`` (module docstring).
        """
        jumps = self._jumps.copy()
        jumps.flags.writeable = False
        return tuple(self._times), jumps

    def restart(self, t: float, target: np.ndarray) -> None:
        """Start shaping towards ``target`` (n,) from time ``t`` [s]."""
        target = np.asarray(target, dtype=float)
        jump = target - self.target
        self.target = target.copy()
        self._times.append(float(t))
        self._jumps = np.vstack([self._jumps, jump[None, :]])

    def evaluate(self, t: float) -> np.ndarray:
        """Shaped value, rate and second derivative at ``t`` [s], shape (3, n) (read-only when at rest).

        Times must not decrease between calls: finished steps are folded into the base.
        """
        if not self._times:
            return self._rest
        coef = np.empty((3, len(self._times)))
        finished = False
        for j, tj in enumerate(self._times):
            phi, d1, d2, done = profile(self.config, t - tj)
            coef[0, j], coef[1, j], coef[2, j] = phi, d1, d2
            finished |= done
        out = coef @ self._jumps
        out[0] += self.base
        if finished:
            self._fold(t)
        return out

    def _fold(self, t: float) -> None:
        """Move the steps whose profile has ended (φ ≡ 1 from ``t`` on) into the base."""
        done = np.array([profile(self.config, t - tj)[3] for tj in self._times])
        self._set_base(self.base + self._jumps[done].sum(axis=0))
        self._jumps = self._jumps[~done]
        self._times = [tj for tj, d in zip(self._times, done, strict=True) if not d]
