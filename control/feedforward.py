"""Static (eq. (56)–(57)) and dynamic (eq. (59)–(61)) feedforward, and the steady-state averages (Fig. 4b).

:meth:`SteadyAverager.kernel_state` exposes the averages' ring buffers to a compiled loop.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from activemirror.control.config import DynamicFeedforwardConfig
from activemirror.control.pd2 import signed_power
from activemirror.errors import ConfigError

__all__ = ["static_feedforward", "SteadyAverager", "AveragerState", "lumped_masses", "DynamicFeedforward",
           "group_values"]

logger = logging.getLogger(__name__)


def static_feedforward(mode: str, stiffness_n_per_m: np.ndarray, p_req_m: np.ndarray, f_bar_n: np.ndarray,
                       p_bar_m: np.ndarray) -> np.ndarray:
    """Static feedforward force [N] for the requested positions ``p_req`` [m].

    ``"absolute"``: ``F2 = K̄_I p_req`` (eq. (56)); ``"incremental"``: ``F2 = f̄ + K̄_I (p_req - p̄)``
    (eq. (57)), with ``f̄`` [N] and ``p̄`` [m] the averaged force and position of the settled end of the
    previous (sub-)step; ``"off"``: zeros.

    Examples
    --------
    >>> k = np.array([[2.0, -1.0], [-1.0, 2.0]])
    >>> static_feedforward("incremental", k, np.array([1.0, 0.0]), np.array([0.5, 0.5]),
    ...                    np.array([0.5, 0.5])).tolist()
    [2.0, -1.0]
    """
    if mode == "off":
        return np.zeros_like(p_req_m)
    if mode == "absolute":
        return stiffness_n_per_m @ p_req_m
    return f_bar_n + stiffness_n_per_m @ (p_req_m - p_bar_m)


@dataclass(frozen=True)
class AveragerState:
    """The ring buffers of a :class:`SteadyAverager` and their position.

    Per recorded sample: ``forces[index] ← F``, ``positions[index] ← p``, ``index ← (index + 1) mod window``,
    ``count ← min(count + 1, window)`` (as :meth:`SteadyAverager.record`).

    Attributes
    ----------
    forces, positions : (window, n) ndarray
        The rings [N] and [m], **live views** (a loop records into them in place).
    index : int
        Row the next sample goes to.
    count : int
        Samples recorded, at most ``window``.

    The counters are written back with :meth:`SteadyAverager.set_kernel_state`.
    """

    forces: np.ndarray
    positions: np.ndarray
    index: int
    count: int


class SteadyAverager:
    """Averages of the last ``window`` samples of force and position (the settled end of a step, Fig. 4b).

    A ring buffer keeps the last ``window`` samples; :meth:`average` returns the means of those recorded
    (all of them once the buffer is full, fewer just after a reset).
    """

    def __init__(self, window: int, n: int):
        self.window = int(window)
        self._f = np.zeros((self.window, n))
        self._p = np.zeros((self.window, n))
        self.reset()

    def reset(self) -> None:
        """Forget the recorded samples (keeps the buffers)."""
        self._i = 0
        self._count = 0

    def kernel_state(self) -> AveragerState:
        """The live ring buffers and the counters (:class:`AveragerState`).

        Examples
        --------
        >>> a = SteadyAverager(2, 1)
        >>> st = a.kernel_state()
        >>> st.forces[st.index], st.positions[st.index] = 4.0, 1.0  # what record(4.0, 1.0) writes
        >>> a.set_kernel_state(AveragerState(st.forces, st.positions, 1, 1))
        >>> [v.tolist() for v in a.average()]
        [[4.0], [1.0]]
        """
        return AveragerState(self._f, self._p, self._i, self._count)

    def set_kernel_state(self, state: AveragerState) -> None:
        """Continue from ``state`` (its counters; its buffers are copied in unless they are the live views).

        Raises
        ------
        ValueError
            If the buffers have the wrong shape or a counter is out of range.
        """
        if state.forces.shape != self._f.shape or state.positions.shape != self._p.shape:
            raise ValueError(f"set_kernel_state needs ({self.window}, n) buffers")
        if not (0 <= state.index < self.window and 0 <= state.count <= self.window):
            raise ValueError(f"index {state.index} / count {state.count} out of range for a window of {self.window}")
        if state.forces is not self._f:
            self._f[:] = state.forces
        if state.positions is not self._p:
            self._p[:] = state.positions
        self._i, self._count = int(state.index), int(state.count)

    def record(self, force_n: np.ndarray, position_m: np.ndarray) -> None:
        self._f[self._i] = force_n
        self._p[self._i] = position_m
        self._i = (self._i + 1) % self.window
        self._count = min(self._count + 1, self.window)

    @property
    def count(self) -> int:
        return self._count

    def average(self) -> tuple[np.ndarray, np.ndarray]:
        """``(f̄ [N], p̄ [m])`` over the recorded samples; zeros if none."""
        if self._count == 0:
            n = self._f.shape[1]
            return np.zeros(n), np.zeros(n)
        if self._count < self.window:
            idx = (self._i - 1 - np.arange(self._count)) % self.window
            return self._f[idx].mean(axis=0), self._p[idx].mean(axis=0)
        return self._f.mean(axis=0), self._p.mean(axis=0)


def group_values(values: tuple[float, ...], groups: np.ndarray) -> np.ndarray:
    """Spread per-group values onto the actuators; the last value repeats for the higher groups.

    Examples
    --------
    >>> group_values((12.0, 5.0), np.array([0, 1, 2, 6])).tolist()   # central, then every petal
    [12.0, 5.0, 5.0, 5.0]
    """
    v = np.asarray(values, dtype=float)
    return v[np.minimum(groups, v.size - 1)]


def lumped_masses(groups: np.ndarray, group_masses_kg) -> np.ndarray:
    """Lumped mass per actuator [kg]: the mass of its mirror divided by that mirror's actuator count (§7).

    Examples
    --------
    >>> lumped_masses(np.array([0, 0, 1, 1, 1, 1]), [2.0, 1.0]).tolist()
    [1.0, 1.0, 0.25, 0.25, 0.25, 0.25]
    """
    g = np.asarray(groups, dtype=int)
    m = np.asarray(group_masses_kg, dtype=float)
    if m.ndim != 1 or g.max() >= m.size or np.any(m < 0):
        raise ConfigError(f"group_masses_kg must hold one mass >= 0 [kg] per group 0..{g.max()}, got {m}")
    counts = np.bincount(g, minlength=m.size)
    return m[g] / counts[g]


class DynamicFeedforward:
    """Dynamic feedforward force ``F3`` [N] from the shaped requested velocity and acceleration.

    ``"constant"`` eq. (59): ``F3 = K_Db ṗ_req^β + K_D2b p̈_req`` with per-group gains;
    ``"diagonal"`` eq. (60): ``(K_Db^m M̄_ii + K_Db^k K̄_I^ii) ṗ_req^β + K_D2b M̄_ii p̈_req``;
    ``"full"`` eq. (61): ``K_Db^m M̄_ii ṗ_req^β + K_Db^k K̄_I ṗ_req^β + K_D2b M̄_ii p̈_req`` (a matrix product
    per sample, ``O(n²)``).
    """

    def __init__(self, config: DynamicFeedforwardConfig, groups: np.ndarray, beta: float,
                 masses_kg: np.ndarray | None, stiffness_n_per_m: np.ndarray | None):
        self.config = config
        self.beta = float(beta)
        self._matrix = None
        if config.form == "constant":
            self.gv = group_values(config.kdb_n_s_per_m, groups)
            self.ga = group_values(config.kd2b_n_s2_per_m, groups)
            return
        if masses_kg is None:
            raise ConfigError(f"dynamic feedforward form {config.form!r} needs group_masses_kg [kg]")
        if stiffness_n_per_m is None and config.kdb_stiffness_s != 0.0:
            raise ConfigError(f"dynamic feedforward form {config.form!r} needs the stiffness K̄_I [N/m]")
        self.gv = config.kdb_mass_1_per_s * masses_kg
        self.ga = config.kd2b_mass * masses_kg
        if config.kdb_stiffness_s != 0.0:
            if config.form == "diagonal":
                self.gv = self.gv + config.kdb_stiffness_s * np.diag(stiffness_n_per_m)
            else:
                self._matrix = config.kdb_stiffness_s * np.asarray(stiffness_n_per_m, dtype=float)

    @property
    def coupling_matrix(self) -> np.ndarray | None:
        """``K_Db^k K̄_I`` [N·s/m] of the full form eq. (61) (read-only view), None for the element-wise forms."""
        if self._matrix is None:
            return None
        view = self._matrix.view()
        view.flags.writeable = False
        return view

    def force(self, velocity_req_m_s: np.ndarray, acceleration_req_m_s2: np.ndarray) -> np.ndarray:
        v = signed_power(velocity_req_m_s, self.beta)
        out = self.gv * v + self.ga * acceleration_req_m_s2
        if self._matrix is not None:
            out += self._matrix @ v
        return out
