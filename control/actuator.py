"""The actuator chain of one sample: noise, D/A quantization, saturation, first-order dynamics, friction (§3, §7).

Order: ``u = sat(Q(F^app + w))`` with Gaussian force noise ``w``; ``u`` drives the first-order actuator
``ẏ = ω_a (u(t) - y)`` where ``u(t)`` is the previous ``u_{k-1}`` on ``[t_k, t_k + τ)`` and ``u_k`` on
``[t_k + τ, t_{k+1})`` (delay, Fig. 4a).  The plant receives two piecewise-constant forces per sample, the
*means* of ``y`` over the two pieces, so it gets the exact impulse of the continuous actuator force:

``ȳ_held = u_{k-1} + (y_k - u_{k-1}) (1 - a₁)/(ω_a τ)``,  ``y(t_k + τ) = u_{k-1} + (y_k - u_{k-1}) a₁``,
``ȳ_new  = u_k + (y(t_k + τ) - u_k) (1 - a₂)/(ω_a (dt - τ))``,  ``y_{k+1} = u_k + (y(t_k + τ) - u_k) a₂``,

with ``a₁ = e^{-ω_a τ}``, ``a₂ = e^{-ω_a (dt - τ)}`` (exact ZOH solution on each piece).  Both means are convex
combinations of saturated values, so the saturation is never exceeded.  Coulomb friction ``-F_c sign(v)`` with
``v = (S_k - S_{k-1})/dt`` from the plant's true displacements is added to both pieces (a modelling shortcut:
the controller module hosts the bearing so that plants stay linear; friction is outside the saturation).
:meth:`ActuatorChain.kernel_state` exposes the chain's constants and state to a compiled loop.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from activemirror.control.config import ActuatorConfig
from activemirror.control.quantize import NoiseSource, Quantizer, saturate

__all__ = ["ActuatorChain", "ActuatorState", "lag_coefficients", "lag_matrix"]

logger = logging.getLogger(__name__)


def _mean_factor(x: float) -> float:
    """``(1 - e^{-x})/x`` with its limit 1 at ``x = 0``."""
    return 1.0 if x < 1e-12 else -math.expm1(-x) / x


def lag_coefficients(filter_hz: float | None, dt: float, delay_fraction: float) -> tuple[float, float, float,
                                                                                            float]:
    """``(a₁, c₁, a₂, c₂)`` of the two-piece actuator update (module docstring); ideal actuator: ``(0, 0, 0, 0)``."""
    if filter_hz is None:
        return 0.0, 0.0, 0.0, 0.0
    w = 2.0 * math.pi * filter_hz
    tau, rest = delay_fraction * dt, (1.0 - delay_fraction) * dt
    return math.exp(-w * tau), _mean_factor(w * tau), math.exp(-w * rest), _mean_factor(w * rest)


def lag_matrix(filter_hz: float | None, dt: float, delay_fraction: float) -> np.ndarray:
    """Matrix ``L`` (3, 3) with ``[ȳ_held, ȳ_new, y_{k+1}] = L @ [u_{k-1}, y_k, u_k]`` (module docstring)."""
    if filter_hz is None:
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    a1, c1, a2, c2 = lag_coefficients(filter_hz, dt, delay_fraction)
    y_tau = np.array([1.0 - a1, a1, 0.0])
    u_now = np.array([0.0, 0.0, 1.0])
    return np.array([[1.0 - c1, c1, 0.0], c2 * y_tau + (1.0 - c2) * u_now, a2 * y_tau + (1.0 - a2) * u_now])


@dataclass(frozen=True)
class ActuatorState:
    """What a compiled loop needs to run :meth:`ActuatorChain.step` (with the chain's ``quantizer`` and ``noise``).

    Per sample: ``x = F^app + w``, flag ``|x| > flag_limit_n``, ``u = Q(x)``, clip to ``±saturation_n`` when
    ``saturate``; ``memory[2] ← u``, ``[held, new, y_{k+1}] = lag @ memory``, ``memory[0] ← u``,
    ``memory[1] ← y_{k+1}``; friction ``-friction_n sign(S_k - S_{k-1})`` on both pieces.

    Attributes
    ----------
    lag : (3, 3) ndarray
        :func:`lag_matrix` (read-only view).
    memory : (3, n) ndarray
        Rows ``u_{k-1}, y_k, u_k`` [N], the chain's own array, a **live view** (written in place).
    flag_limit_n : float
        The saturation flag's threshold [N]: the smaller of the saturation and the D/A range (inf if none).
    saturate : bool
        Whether the clip to ``±saturation_n`` can act (not when the D/A range already bounds it).
    saturation_n : float
        Saturation [N] (inf if none).
    friction_n : float
        Coulomb friction force [N] (0: none).
    previous_displacement_m : (n,) ndarray or None
        True displacements ``S_{k-1}`` [m] for the friction (a copy; None before the first step); write the
        advanced value back with :meth:`ActuatorChain.set_kernel_state`.
    primed : bool
        Whether the first step has set the steady start (a loop takes over only a primed chain).
    """

    lag: np.ndarray
    memory: np.ndarray
    flag_limit_n: float
    saturate: bool
    saturation_n: float
    friction_n: float
    previous_displacement_m: np.ndarray | None
    primed: bool


class ActuatorChain:
    """Actuator chain for ``n`` actuators with its state (previous command, filter output, previous S)."""

    def __init__(self, config: ActuatorConfig, dt: float, delay_fraction: float, n: int,
                 rng: np.random.Generator):
        self.config = config
        self.dt = float(dt)
        self.n = int(n)
        self.quantizer = Quantizer(config.bits, config.range_n)
        self.lag = lag_matrix(config.filter_hz, dt, delay_fraction)
        self.noise = NoiseSource(rng, config.noise_std_n, n)
        self._z = np.zeros((3, self.n))  # rows: u_{k-1}, y_k, u_k
        limits = [v for v in (config.saturation_n, config.range_n if config.bits else None) if v is not None]
        self._limit = min(limits) if limits else np.inf
        # the D/A output already lies within ±range_n: a saturation at or above it clips nothing more
        self._saturate = config.saturation_n is not None and not (config.bits and config.saturation_n >= config.range_n)
        self.reset()

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Forget the state; a new generator (for the noise) may be given."""
        if rng is not None:
            self.noise = NoiseSource(rng, self.config.noise_std_n, self.n)
        self._primed = False
        self.s_prev = None  # true displacement at t_{k-1}, for friction

    def step(self, f_app: np.ndarray, s_true: np.ndarray):
        """Return ``(held, new, u, saturated)`` for the applied command ``F^app_k`` and true displacements."""
        x = f_app + self.noise.sample()
        saturated = np.abs(x) > self._limit  # beyond the saturation or the D/A range
        u = self.quantizer(x)
        if self._saturate:
            u, _ = saturate(u, self.config.saturation_n)
        z = self._z
        if not self._primed:  # steady start
            z[:] = u
            self.s_prev = s_true
            self._primed = True
        z[2] = u
        held, new, y_next = self.lag @ z
        z[0] = u
        z[1] = y_next
        if self.config.coulomb_friction_n > 0.0:
            friction = -self.config.coulomb_friction_n * np.sign(s_true - self.s_prev)
            held = held + friction
            new = new + friction
        self.s_prev = s_true
        return held, new, u, saturated

    def kernel_state(self) -> ActuatorState:
        """The chain's constants, its live memory and a copy of the previous displacements (:class:`ActuatorState`)."""
        lag = self.lag.view()
        lag.flags.writeable = False
        sat = self.config.saturation_n
        prev = None if self.s_prev is None else np.array(self.s_prev, dtype=float)
        return ActuatorState(lag, self._z, float(self._limit), bool(self._saturate),
                             float(sat) if sat is not None else math.inf, float(self.config.coulomb_friction_n),
                             prev, self._primed)

    def set_kernel_state(self, state: ActuatorState) -> None:
        """Continue from ``state``: its previous displacements (and its memory, copied in unless it is the live view).

        Raises
        ------
        ValueError
            If ``state`` is not primed or its arrays have the wrong shape.
        """
        prev = state.previous_displacement_m
        if not state.primed or prev is None or prev.shape != (self.n,) or state.memory.shape != self._z.shape:
            raise ValueError(f"set_kernel_state needs a primed state with (3, {self.n}) memory and ({self.n},) "
                             "previous displacements")
        if state.memory is not self._z:
            self._z[:] = state.memory
        self.s_prev = prev
        self._primed = True

    def next_held_force(self) -> np.ndarray | None:
        """The force [N] that the next :meth:`step` returns as ``held`` (n,), known after this one; or None.

        The next sample holds ``ȳ_held = L₀₀ u_k + L₀₁ y_{k+1}`` (first row of :func:`lag_matrix`; ``u_k`` without
        the lag): it does not depend on the next command ``u_{k+1}`` (``L₀₂ = 0``), so neither on the noise drawn
        for it.  None before the first step (the first step primes the state) and with Coulomb friction, which
        depends on the next displacements.
        """
        if not self._primed or self.config.coulomb_friction_n > 0.0:
            return None
        return self.lag[0, :2] @ self._z[:2]
