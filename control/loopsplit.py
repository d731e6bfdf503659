"""The mirror loop cut open: plant ``P(z)`` from the commanded forces to the measured displacements, and the
decentralised controller ``K(z) = diag(k_j(z))`` back (reference study eq. (17), (26), (52), (63)).

The loop of :func:`activemirror.control.analysis.closed_loop` is cut at the command ``u_k = F^app_k`` (after
the delay compensation eq. (63), before the actuator lag), so that ``u = K S`` and ``S = P u``.  With the
actuator lag ``[ȳ_held, ȳ_new, y_{k+1}] = L [u_{k-1}, y_k, u_k]`` and the exact per-mode discretization
``(Φ_i, g_held,i, g_new,i)`` of :func:`~activemirror.control.analysis.modal_discretization`, per ``z``

``y(z) = (L₂₀ z⁻¹ + L₂₂) / (z - L₂₁)``,  ``h_held = L₀₀ z⁻¹ + L₀₁ y + L₀₂``,  ``h_new = L₁₀ z⁻¹ + L₁₁ y + L₁₂``,

``P(z) = X diag(m_i(z)) Xᵀ + z⁻¹ h_new(z) D``,  ``m_i(z) = e₁ᵀ (zI - Φ_i)⁻¹ (g_held,i h_held + g_new,i h_new)``.

The controller keeps its own copy of ``u_{k-1}`` (for eq. (63)), the plant its own (for the actuator lag): in
the closed loop the two copies agree, so :func:`split_closed_loop` has the poles of ``closed_loop`` and a few
extra ones at ``z = 0``.  Parts: :class:`StateSpace` (discrete MIMO, with :meth:`StateSpace.response`),
:class:`LoopSplit`, :func:`loop_split`, :func:`plant_response` (the modal form, ``O(n_a² n_m)`` per
frequency), :func:`controller_response`, :func:`loop_response` (``L = -K P`` at the input, ``-P K`` at the
output), :func:`split_closed_loop`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from activemirror.control.actuator import lag_matrix
from activemirror.control.analysis import ModalPlant, controller_matrices, modal_discretization
from activemirror.control.config import MirrorConfig
from activemirror.control.pd2 import scaled_gains
from activemirror.errors import ConfigError

__all__ = ["StateSpace", "LoopSplit", "loop_split", "plant_response", "controller_response", "loop_response",
           "split_closed_loop", "BREAK_POINTS"]

logger = logging.getLogger(__name__)

#: where the loop is cut: at the commanded forces (plant input) or at the measured displacements (output)
BREAK_POINTS = ("input", "output")
_CONTROLLER_STATES = 6  # sensor filter, two derivative states, F^C_{k-1}, F^C_{k-2}, u_{k-1}


@dataclass(frozen=True)
class StateSpace:
    """Discrete MIMO state space ``x_{k+1} = a x_k + b u_k``, ``y_k = c x_k + d u_k`` with sample period ``dt``."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    dt: float

    def response(self, omega_rad_s: np.ndarray) -> np.ndarray:
        """``c (zI - a)⁻¹ b + d`` at ``z = exp(jω dt)``, shape ``(n_w, n_y, n_u)`` (dense solves: small systems)."""
        w = np.atleast_1d(np.asarray(omega_rad_s, float))
        eye = np.eye(self.a.shape[0])
        out = np.empty((w.size, self.c.shape[0], self.b.shape[1]), complex)
        for i, z in enumerate(np.exp(1j * w * self.dt)):
            out[i] = self.c @ np.linalg.solve(z * eye - self.a, self.b) + self.d
        return out


@dataclass(frozen=True)
class LoopSplit:
    """The two halves of the mirror loop (module docstring), as plain arrays.

    Attributes
    ----------
    plant : ModalPlant
        The modal plant at the actuators.
    dt : float
        Sample period [s].
    lag : ndarray (3, 3)
        Actuator lag matrix :func:`~activemirror.control.actuator.lag_matrix`.
    phi, g_held, g_new : ndarray (n_m, 2, 2), (n_m, 2), (n_m, 2)
        Exact per-mode discretization for unit modal forces (held over the delay, then the new force).
    ctrl_a, ctrl_b, ctrl_c, ctrl_d : ndarray (n_a, 6, 6), (n_a, 6), (n_a, 6), (n_a,)
        Per-actuator controller ``z_{k+1} = a z_k + b S_k``, ``u_k = c z_k + d S_k`` [N/m] (its sign included:
        ``u = K S`` with ``K`` close to ``-K_P`` at low frequency).
    """

    plant: ModalPlant
    dt: float
    lag: np.ndarray
    phi: np.ndarray
    g_held: np.ndarray
    g_new: np.ndarray
    ctrl_a: np.ndarray
    ctrl_b: np.ndarray
    ctrl_c: np.ndarray
    ctrl_d: np.ndarray

    @property
    def n_actuators(self) -> int:
        return self.plant.n_actuators

    @property
    def nyquist_rad_s(self) -> float:
        """``π / dt`` [rad/s]."""
        return float(np.pi / self.dt)

    def plant_ss(self) -> StateSpace:
        """``P`` as a state space: modal ``(q, q̇)`` pairs, ``u_{k-1}``, the actuator output ``y``, and the previous
        new force when the plant has a residual flexibility."""
        x = self.plant.mode_shapes
        n_a, n_m = x.shape
        nmod = 2 * n_m
        d = self.plant.residual_flexibility_m_per_n
        nw = 0 if d is None else n_a
        dim = nmod + 2 * n_a + nw
        eye = np.eye(n_a)
        lg = self.lag
        held = np.hstack([lg[0, 0] * eye, lg[0, 1] * eye]), lg[0, 2] * eye  # on [u_{k-1}, y], on u_k
        new = np.hstack([lg[1, 0] * eye, lg[1, 1] * eye]), lg[1, 2] * eye
        gh = (self.g_held[:, :, None] * x.T[:, None, :]).reshape(nmod, n_a)
        gn = (self.g_new[:, :, None] * x.T[:, None, :]).reshape(nmod, n_a)
        a = np.zeros((dim, dim))
        b = np.zeros((dim, n_a))
        idx = np.arange(n_m)
        for r in range(2):
            for col in range(2):
                a[2 * idx + r, 2 * idx + col] = self.phi[:, r, col]
        lagged = slice(nmod, nmod + 2 * n_a)
        a[:nmod, lagged] = gh @ held[0] + gn @ new[0]
        b[:nmod] = gh @ held[1] + gn @ new[1]
        b[nmod:nmod + n_a] = eye                                     # u_{k-1} <- u_k
        a[nmod + n_a:nmod + 2 * n_a, lagged] = np.hstack([lg[2, 0] * eye, lg[2, 1] * eye])
        b[nmod + n_a:nmod + 2 * n_a] = lg[2, 2] * eye
        c = np.zeros((n_a, dim))
        c[:, 0:nmod:2] = x
        if d is not None:
            a[nmod + 2 * n_a:, lagged] = new[0]
            b[nmod + 2 * n_a:] = new[1]
            c[:, nmod + 2 * n_a:] = d
        return StateSpace(a, b, c, np.zeros((n_a, n_a)), self.dt)

    def controller_ss(self) -> StateSpace:
        """``K`` as a block-diagonal state space, six states per actuator."""
        n, k = self.ctrl_b.shape
        a = np.zeros((n * k, n * k))
        b = np.zeros((n * k, n))
        c = np.zeros((n, n * k))
        for j in range(n):
            s = slice(j * k, (j + 1) * k)
            a[s, s], b[s, j], c[j, s] = self.ctrl_a[j], self.ctrl_b[j], self.ctrl_c[j]
        return StateSpace(a, b, c, np.diag(self.ctrl_d), self.dt)


def loop_split(plant: ModalPlant, config: MirrorConfig, dt: float, *,
               stiffness_n_per_m: np.ndarray | None = None) -> LoopSplit:
    """Cut the linear mirror loop of :func:`~activemirror.control.analysis.closed_loop` at the commanded forces.

    ``stiffness_n_per_m`` (its diagonal) is needed only for gains scaled with ``γ != 0`` (eq. (50)–(51)).
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ConfigError(f"loop_split: dt = {dt} s must be > 0")
    n_a = plant.n_actuators
    kdiag = None if stiffness_n_per_m is None else np.diag(np.asarray(stiffness_n_per_m, float))
    kp, kda, kd2a = scaled_gains(config.pd2, kdiag, n_a)
    a7, b7, _, _ = controller_matrices(config, dt, kp, kda, kd2a)
    k = _CONTROLLER_STATES
    if np.any(a7[:, :k, k] != 0):
        raise ConfigError("loop_split: a controller state reads the actuator output; the cut at u_k needs a "
                          "controller that sees only the measured displacement")
    phi, g_held, g_new = modal_discretization(plant, dt, config.delay.fraction)
    return LoopSplit(plant=plant, dt=float(dt), lag=lag_matrix(config.actuator.filter_hz, dt, config.delay.fraction),
                     phi=phi, g_held=g_held, g_new=g_new, ctrl_a=a7[:, :k, :k].copy(), ctrl_b=b7[:, :k].copy(),
                     ctrl_c=a7[:, 5, :k].copy(), ctrl_d=b7[:, 5].copy())


def _z(split: LoopSplit, omega_rad_s) -> np.ndarray:
    return np.exp(1j * np.atleast_1d(np.asarray(omega_rad_s, float)) * split.dt)


def _lag_transfers(lag: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    zi = 1.0 / z
    y = (lag[2, 0] * zi + lag[2, 2]) / (z - lag[2, 1])
    return lag[0, 0] * zi + lag[0, 1] * y + lag[0, 2], lag[1, 0] * zi + lag[1, 1] * y + lag[1, 2]


def modal_response(split: LoopSplit, omega_rad_s) -> np.ndarray:
    """``m_i(z)`` (n_w, n_m): the modal coordinate per unit modal command force (module docstring)."""
    z = _z(split, omega_rad_s)
    h_held, h_new = _lag_transfers(split.lag, z)
    p = split.phi
    g = (split.g_held[None] * h_held[:, None, None] + split.g_new[None] * h_new[:, None, None])  # (n_w, n_m, 2)
    zz = z[:, None]
    det = (zz - p[None, :, 0, 0]) * (zz - p[None, :, 1, 1]) - p[None, :, 0, 1] * p[None, :, 1, 0]
    return ((zz - p[None, :, 1, 1]) * g[..., 0] + p[None, :, 0, 1] * g[..., 1]) / det


def plant_response(split: LoopSplit, omega_rad_s) -> np.ndarray:
    """``P(e^{jω dt})`` (n_w, n_a, n_a) [m/N] in the modal form of the module docstring."""
    z = _z(split, omega_rad_s)
    m = modal_response(split, omega_rad_s)
    x = split.plant.mode_shapes
    n_a, n_m = x.shape
    # X diag(m) Xᵀ as two real matrix products over all frequencies at once (half the arithmetic of a complex one)
    out = ((x[None] * m.real[:, None, :]).reshape(-1, n_m) @ x.T).reshape(-1, n_a, n_a) + 1j * (
        (x[None] * m.imag[:, None, :]).reshape(-1, n_m) @ x.T).reshape(-1, n_a, n_a)
    d = split.plant.residual_flexibility_m_per_n
    if d is not None:
        _, h_new = _lag_transfers(split.lag, z)
        out += (h_new / z)[:, None, None] * d[None]
    return out


def controller_response(split: LoopSplit, omega_rad_s) -> np.ndarray:
    """``k_j(e^{jω dt})`` (n_w, n_a) [N/m] of the decentralised controller (equal rows computed once)."""
    z = _z(split, omega_rad_s)
    rows = np.concatenate([split.ctrl_a.reshape(split.n_actuators, -1), split.ctrl_b, split.ctrl_c,
                           split.ctrl_d[:, None]], axis=1)
    uniq, inverse = np.unique(rows, axis=0, return_inverse=True)
    eye = np.eye(split.ctrl_b.shape[1])
    out = np.empty((z.size, uniq.shape[0]), complex)
    for r in range(uniq.shape[0]):
        j = int(np.flatnonzero(inverse.ravel() == r)[0])
        mats = z[:, None, None] * eye[None] - split.ctrl_a[j][None]
        out[:, r] = np.linalg.solve(mats, np.broadcast_to(split.ctrl_b[j], (z.size, eye.shape[0]))[..., None]
                                    )[..., 0] @ split.ctrl_c[j] + split.ctrl_d[j]
    return out[:, inverse.ravel()]


def loop_response(split: LoopSplit, omega_rad_s, at: str = "input") -> np.ndarray:
    """Negative-feedback loop gain ``L(e^{jω dt})`` (n_w, n_a, n_a): ``-K P`` at the input, ``-P K`` at the output
    (``S = (I + L)⁻¹`` is then the sensitivity at that point)."""
    if at not in BREAK_POINTS:
        raise ConfigError(f"loop break point {at!r}: choose one of {BREAK_POINTS}")
    p = plant_response(split, omega_rad_s)
    k = controller_response(split, omega_rad_s)
    return -(k[:, :, None] * p) if at == "input" else -(p * k[:, None, :])


def split_closed_loop(split: LoopSplit) -> np.ndarray:
    """State matrix of ``P`` and ``K`` closed again (``u = K S``): the poles of ``closed_loop`` plus extra ``z = 0``."""
    p, k = split.plant_ss(), split.controller_ss()
    np_, nk = p.a.shape[0], k.a.shape[0]
    a = np.zeros((np_ + nk, np_ + nk))
    a[:np_, :np_] = p.a + p.b @ k.d @ p.c
    a[:np_, np_:] = p.b @ k.c
    a[np_:, :np_] = k.b @ p.c
    a[np_:, np_:] = k.a
    return a
