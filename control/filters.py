"""Exact discretizations of the controller's small linear filters, vectorized over the actuators.

The capacitive sensor (eq. (17)) is a first-order low-pass, the derivative filters eq. (53)–(54) are the cascade
``(ω_V s/(s + ω_V))²``.  Both act on sampled signals that are continuous in reality, so they are discretized with
the first-order hold (FOH, input linear between samples: exact for piecewise-linear inputs, the same assumption
as :func:`scipy.signal.lsim`).  The zero-order hold (ZOH, exact for piecewise-constant inputs) is available too.
The result has the state-space form of :func:`scipy.signal.cont2discrete` (``x_{k+1} = A x_k + B u_k``,
``y_k = C x_k + D u_k``); one filter object holds the states of all actuators as an array ``(n_x, n_a)``, and
:meth:`VectorFilter.kernel_state` exposes its matrix and (live) state to a compiled loop.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = ["DiscreteSS", "discretize", "lowpass", "derivative_cascade", "VectorFilter", "FilterState",
           "foh_derivative_tf"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class DiscreteSS:
    """A discrete-time state space ``x_{k+1} = a x_k + b u_k``, ``y_k = c x_k + d u_k`` (one scalar input)."""

    a: np.ndarray  # (n_x, n_x)
    b: np.ndarray  # (n_x,)
    c: np.ndarray  # (n_y, n_x)
    d: np.ndarray  # (n_y,)
    dt: float

    def steady_state(self) -> np.ndarray:
        """State ``x`` reached for a constant unit input: ``(I - a)^{-1} b``, shape (n_x,)."""
        return np.linalg.solve(np.eye(self.a.shape[0]) - self.a, self.b)


def discretize(a, b, c, d, dt: float, method: str = "foh") -> DiscreteSS:
    """Exact discretization of a continuous single-input system with a zero- or first-order hold.

    Parameters
    ----------
    a, b, c, d : array_like
        Continuous system ``ẋ = a x + b u``, ``y = c x + d u``; shapes (n,n), (n,), (m,n), (m,).
    dt : float
        Sample period [s].
    method : {"foh", "zoh"}
        Hold assumption on the input between samples.

    Returns
    -------
    DiscreteSS

    Notes
    -----
    With ``M = [[a, b, 0], [0, 0, 1], [0, 0, 0]]``, ``expm(M dt) = [[Φ, Γ₀, Γ₁ dt], ...]`` where
    ``Γ₀ = ∫₀^dt e^{aσ} dσ b`` and ``Γ₁ = ∫₀^dt e^{a(dt-σ)} (σ/dt) dσ b``.  ZOH: ``x_{k+1} = Φ x_k + Γ₀ u_k``.
    FOH: ``x_{k+1} = Φ x_k + (Γ₀ - Γ₁) u_k + Γ₁ u_{k+1}``; the state ``ξ = x - Γ₁ u`` removes the
    ``u_{k+1}`` term, giving ``B = Φ Γ₁ + Γ₀ - Γ₁``, ``C = c``, ``D = d + c Γ₁`` (the form of scipy's 'foh').

    Examples
    --------
    >>> s = discretize([[-2.0]], [2.0], [[1.0]], [0.0], 0.5, "zoh")
    >>> round(float(s.a[0, 0]), 6), round(float(s.b[0]), 6)   # e^{-1}, 1 - e^{-1}
    (0.367879, 0.632121)
    """
    a = np.atleast_2d(np.asarray(a, float))
    b = np.asarray(b, float).reshape(-1)
    c = np.atleast_2d(np.asarray(c, float))
    d = np.asarray(d, float).reshape(-1)
    n = a.shape[0]
    m = np.zeros((n + 2, n + 2))
    m[:n, :n] = a
    m[:n, n] = b
    m[n, n + 1] = 1.0
    e = scipy.linalg.expm(m * dt)
    phi, g0, g1 = e[:n, :n], e[:n, n], e[:n, n + 1] / dt
    if method == "zoh":
        return DiscreteSS(phi, g0, c.copy(), d.copy(), dt)
    if method == "foh":
        return DiscreteSS(phi, phi @ g1 + g0 - g1, c.copy(), d + c @ g1, dt)
    raise ValueError(f"method must be 'foh' or 'zoh', not {method!r}")


def lowpass(omega_rad_s: float):
    """Continuous first-order low-pass ``ω/(s + ω)`` as ``(a, b, c, d)`` (sensor model eq. (17))."""
    w = float(omega_rad_s)
    return [[-w]], [w], [[1.0]], [0.0]


def derivative_cascade(omega_rad_s: float):
    """Continuous cascade of two filtered derivatives eq. (53)–(54), outputs ``[ṗ, p̈]``.

    Notes
    -----
    ``x₁' = -ω x₁ + ω p``, ``ṗ = ω (p - x₁)``; ``x₂' = -ω x₂ + ω ṗ``, ``p̈ = ω (ṗ - x₂)``.  The outputs are the
    state derivatives, so ``c = a`` and ``d = b``.
    """
    w = float(omega_rad_s)
    a = [[-w, 0.0], [-w * w, -w]]
    b = [w, w * w]
    return a, b, a, b


def foh_derivative_tf(omega_rad_s: float, dt: float):
    """Closed form of the FOH-discretized ``ω s/(s + ω)``: ``((1 - e^{-ωdt})/dt) (z - 1)/(z - e^{-ωdt})``.

    Returns ``(num, den)`` coefficient lists in descending powers of ``z`` (used by the analysis tests).
    """
    a = math.exp(-omega_rad_s * dt)
    g = (1.0 - a) / dt
    return [g, -g], [1.0, -a]


@dataclass(frozen=True)
class FilterState:
    """What a compiled loop needs to run :meth:`VectorFilter.step`: ``[y_k; x_{k+1}] = matrix @ [x_k; u_k]``.

    Attributes
    ----------
    matrix : (n_y + n_x, n_x + 1) ndarray
        ``[[c, d], [a, b]]`` (read-only view).
    state : (n_x + 1, n) ndarray
        The filter's own state array, a **live view**: rows ``0 .. n_x - 1`` hold ``x_k`` of every channel, row
        ``n_x`` the last input ``u``. A loop that advances the filter writes ``x_{k+1}`` and ``u_k`` into it in
        place, as :meth:`VectorFilter.step` does; nothing has to be written back.
    n_states, n_outputs : int
        ``n_x`` and ``n_y``.
    """

    matrix: np.ndarray
    state: np.ndarray
    n_states: int
    n_outputs: int


class VectorFilter:
    """One discrete filter applied independently to ``n`` channels (states shape (n_x, n)).

    ``step(u)`` returns the outputs ``(n_y, n)`` for the input samples ``u`` (n,) and advances the states.
    ``prime(u)`` sets the states to the steady state of a constant input ``u``, so a filter started on a
    non-zero signal shows no start-up transient; priming is linear in ``u``.
    """

    def __init__(self, ss: DiscreteSS, n: int):
        self.ss = ss
        self.n = int(n)
        nx, ny = ss.a.shape[0], ss.c.shape[0]
        self._nx, self._ny = nx, ny
        # one product per sample: [y_k; x_{k+1}] = [[c, d], [a, b]] @ [x_k; u_k]
        self._m = np.block([[ss.c, ss.d[:, None]], [ss.a, ss.b[:, None]]])
        self._x_unit = ss.steady_state()[:, None]
        self._z = np.zeros((nx + 1, self.n))

    @property
    def x(self) -> np.ndarray:
        """Current states (n_x, n) (a copy)."""
        return self._z[: self._nx].copy()

    def reset(self) -> None:
        """Zero all states."""
        self._z[:] = 0.0

    def kernel_state(self) -> FilterState:
        """The filter's matrix and its live state array (:class:`FilterState`).

        Examples
        --------
        >>> f = VectorFilter(discretize([[-2.0]], [2.0], [[1.0]], [0.0], 0.5, "zoh"), 2)
        >>> st = f.kernel_state()
        >>> st.matrix.shape, st.state.shape
        ((2, 2), (2, 2))
        >>> _ = f.step(np.array([1.0, 2.0]))   # the live state follows the filter
        >>> st.state[:1].tolist() == f.x.tolist(), st.state[1].tolist()
        (True, [1.0, 2.0])
        """
        matrix = self._m.view()
        matrix.flags.writeable = False
        return FilterState(matrix, self._z, self._nx, self._ny)

    def prime(self, u: np.ndarray) -> None:
        """Set the states to the steady state of the constant input ``u`` (n,)."""
        self._z[: self._nx] = self._x_unit * u[None, :]

    def step(self, u: np.ndarray) -> np.ndarray:
        """Outputs ``c x_k + d u_k`` (n_y, n) for inputs ``u_k`` (n,), then ``x_{k+1} = a x_k + b u_k``."""
        z = self._z
        z[self._nx] = u
        r = self._m @ z
        z[: self._nx] = r[self._ny:]
        return r[: self._ny]
