"""A/D/A plus computation delay (Fig. 4a) and its parabolic-extrapolation compensation, eq. (63).

Timing: the controller samples at ``t_k = k dt``; the force computed from the sample at ``t_k`` reaches the
actuator at ``t_k + τ`` with ``τ = s dt`` (``0 <= s < 1``), the previous force held meanwhile, so ``F_k`` acts on
``[t_k + τ, t_{k+1} + τ)``.

Eq. (63), ``F^app_k = δ F^app_{k-1} + ε F^C_k + ζ F^C_{k-1} + η F^C_{k-2}``, with the weights of the parabola
through the last three computed forces extrapolated to ``t_k + s dt``:

``ε = (1 + s)(2 + s)/2``,  ``ζ = -s (2 + s)``,  ``η = s (1 + s)/2``,  ``δ = 0``

(``ε + ζ + η = 1``: constants pass unchanged; exact for any quadratic history; for ``s = 1/2``:
``ε = 15/8, ζ = -5/4, η = 3/8``).  The applied force is then the undelayed zero-order hold of the computed
history on a grid shifted by ``τ``.  The general form with any ``δ`` is implemented; why ``δ = 0`` and the
derivation: ``docs/design/delay-compensation.md``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

__all__ = ["ExtrapolationCoefficients", "ParabolicExtrapolator", "ExtrapolatorState"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ExtrapolationCoefficients:
    """The four weights of eq. (63) (dimensionless)."""

    delta: float = 0.0
    epsilon: float = 1.0
    zeta: float = 0.0
    eta: float = 0.0

    @classmethod
    def from_delay(cls, fraction: float) -> ExtrapolationCoefficients:
        """Parabolic extrapolation over ``fraction`` of a sample (module docstring).

        Examples
        --------
        >>> ExtrapolationCoefficients.from_delay(0.5)
        ExtrapolationCoefficients(delta=0.0, epsilon=1.875, zeta=-1.25, eta=0.375)
        """
        s = float(fraction)
        return cls(0.0, (1.0 + s) * (2.0 + s) / 2.0, -s * (2.0 + s), s * (1.0 + s) / 2.0)

    @classmethod
    def identity(cls) -> ExtrapolationCoefficients:
        """No compensation: ``F^app_k = F^C_k``."""
        return cls()


@dataclass(frozen=True)
class ExtrapolatorState:
    """What a compiled loop needs to run :meth:`ParabolicExtrapolator.step` (with ``δ = 0``).

    Per sample: ``index ← (index + 1) mod 3``, ``history[index] ← F^C_k``, ``F^app_k = weights[index] @ history``.

    Attributes
    ----------
    identity : bool
        No compensation (``F^app = F^C``); the other fields are then unused.
    weights : (3, 3) ndarray
        Row ``i``: the weights of the three ring rows when the newest force is in row ``i`` (read-only copy).
    history : (3, n) ndarray
        The ring of the last three computed forces, a **live view** (the loop writes the new force into it).
    index : int
        Ring row of the newest force; write the advanced value back with
        :meth:`ParabolicExtrapolator.set_kernel_state`.
    primed : bool
        Whether the first sample has filled the history (a loop takes over only a primed extrapolator).
    """

    identity: bool
    weights: np.ndarray
    history: np.ndarray
    index: int
    primed: bool


class ParabolicExtrapolator:
    """Stateful eq. (63) over ``n`` channels; the first sample primes the history with itself.

    The last three computed forces live in a ring buffer (3, n); one product with the suitably rotated weights
    ``(ε, ζ, η)`` gives the extrapolated force.
    """

    def __init__(self, coefficients: ExtrapolationCoefficients, n: int):
        self.coefficients = coefficients
        self.n = int(n)
        self._identity = coefficients == ExtrapolationCoefficients.identity()
        c = coefficients
        w = np.array([c.epsilon, c.zeta, c.eta])
        # newest force in ring row i: the weights seen by rows (i, i-1, i-2) are (ε, ζ, η)
        self._weights = [np.roll(w[::-1], i + 1) for i in range(3)]
        self._hist = np.zeros((3, self.n))
        self.reset()

    def reset(self) -> None:
        """Forget the force history."""
        self._primed = False
        self._i = 0
        self._app = None  # F^app_{k-1}, only for delta != 0

    def step(self, force: np.ndarray) -> np.ndarray:
        """Applied force ``F^app_k`` (n,) for the computed force ``F^C_k`` (n,)."""
        if self._identity:
            return force
        if not self._primed:  # steady history: a constant passes unchanged (when δ + ε + ζ + η = 1)
            self._hist[:] = force
            self._app = force
            self._primed = True
        i = (self._i + 1) % 3
        self._hist[i] = force
        self._i = i
        out = self._weights[i] @ self._hist
        if self.coefficients.delta != 0.0:
            out += self.coefficients.delta * self._app
            self._app = out
        return out

    def kernel_state(self) -> ExtrapolatorState:
        """The weights, the live history ring and its index (:class:`ExtrapolatorState`).

        Examples
        --------
        >>> e = ParabolicExtrapolator(ExtrapolationCoefficients.from_delay(0.5), 2)
        >>> for f in (1.0, 2.0, 3.0):
        ...     out = e.step(np.full(2, f))
        >>> st = e.kernel_state()
        >>> bool(np.allclose(st.weights[st.index] @ st.history, out)), st.index
        (True, 0)
        """
        weights = np.array(self._weights, dtype=float)
        weights.flags.writeable = False
        return ExtrapolatorState(self._identity, weights, self._hist, self._i, self._primed)

    def set_kernel_state(self, state: ExtrapolatorState) -> None:
        """Continue from ``state`` (its ``index``; its ``history`` is copied in unless it is the live view).

        Raises
        ------
        ValueError
            If ``state`` is not primed or its history has the wrong shape.
        """
        if not state.primed or state.history.shape != self._hist.shape:
            raise ValueError("set_kernel_state needs a primed state with a (3, n) history")
        if state.history is not self._hist:
            self._hist[:] = state.history
        self._i = int(state.index) % 3
        self._primed = True
