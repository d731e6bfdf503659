r"""The fast linear modal engine (study §3, eq. (14)–(16)): exact zero-order-hold transition of uncoupled modes.

Each mode of a :class:`~activemirror.fem_import.reduction.ModalModel` obeys

.. math:: \ddot q_i + 2\xi_i\omega_i \dot q_i + \omega_i^2 q_i = f_i, \qquad f = B u,

and with u held over an interval h its exact solution is a 2×2 transition plus a forced term,

.. math:: \begin{Bmatrix} q \\ \dot q \end{Bmatrix}_{k+1} = \Phi_i(h) \begin{Bmatrix} q \\ \dot q \end{Bmatrix}_k
          + \Gamma_i(h) f_{i,k},

with :math:`[\Phi_i\; \Gamma_i]` the top rows of :math:`\exp\left(h\begin{bmatrix} A_i & b \\ 0 & 0\end{bmatrix}\right)`,
:math:`A_i = \begin{bmatrix} 0 & 1 \\ -\omega_i^2 & -2\xi_i\omega_i \end{bmatrix}`, :math:`b = (0, 1)^T`: valid for
rigid (ω = 0), under- and over-damped modes alike. All modes advance together as vectors. Outputs are
:math:`y = C_q q + D u` with the residual flexibility D of eq. (26) on the actuator block.

The actuator and sensor dynamics (eq. (16)–(17)) live in the controller chain (``activemirror.control``), so
the plant stays uncoupled and every plant sees the same actuator model.  Coefficients are cached per interval;
:meth:`ModalEngine.step_split` advances a sample split at the delay (Fig. 4a) with one matrix product.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.linalg

from activemirror.errors import ConfigError
from activemirror.plant import Measurement

__all__ = ["ModalEngine", "transition_coefficients", "dense_discrete_state_space", "dense_from_modal"]

logger = logging.getLogger(__name__)


def transition_coefficients(omega: np.ndarray, zeta: np.ndarray, h: float) -> np.ndarray:
    """Exact ZOH coefficients of every mode for an interval ``h`` [s].

    Returns
    -------
    (6, n_m) ndarray
        Rows a11, a12, a21, a22, g1, g2 with q' = a11 q + a12 q̇ + g1 f and q̇' = a21 q + a22 q̇ + g2 f.
    """
    coef = np.empty((6, omega.size))
    block = np.zeros((3, 3))
    block[0, 1] = 1.0
    block[1, 2] = 1.0
    for i, (w, z) in enumerate(zip(omega, zeta, strict=True)):
        block[1, 0] = -(w**2)
        block[1, 1] = -2.0 * z * w
        e = scipy.linalg.expm(block * h)
        coef[:, i] = e[0, 0], e[0, 1], e[1, 0], e[1, 1], e[0, 2], e[1, 2]
    return coef


class ModalEngine:
    """A :class:`~activemirror.plant.Plant` on a modal model, advanced by exact transition matrices.

    Parameters
    ----------
    model : ModalModel
        With input groups ``actuator_force`` and ``attitude_torque`` and output groups
        ``actuator_displacement``, ``attitude`` and ``los_points``; the attitude groups hold three rows each
        (a free-floating model: angles and torques about the attitude axes) or none (a supported model, e.g.
        clamped: its attitude is zero and it takes no torque).
    joint_rows : (6·n_j, n_m) array_like, optional
        Rows of the joints' relative motions in the modal coordinates
        (:func:`~activemirror.fem_import.reduction.joint_rows.joint_rows`), measured as
        :attr:`~activemirror.plant.Measurement.joint_motion`; default none.
    joint_names : sequence of str
        One name per joint of ``joint_rows``.

    Attributes
    ----------
    n_actuators : int
        Actuator force inputs.
    n_actuator_outputs : int
        Actuator displacement outputs (equal to ``n_actuators`` for the study's models).
    n_los : int
        Line-of-sight grids (rows of :attr:`~activemirror.plant.Measurement.los_points`).
    joint_names : tuple of str
        The joints of :attr:`~activemirror.plant.Measurement.joint_motion` (empty: none measured).
    has_attitude : bool
        Whether the model has rigid rotations an attitude torque drives (False: the measured attitude is zero
        and a non-zero torque is a ConfigError).
    q, v : (n_m,) ndarray
        Modal coordinates and velocities; a compiled loop (:mod:`.fast_loop`) advances them in place, then
        calls :meth:`set_held_input`.
    """

    def __init__(self, model, joint_rows=None, joint_names=()):
        self.model = model
        force = model.inputs.slice("actuator_force")
        torque = model.inputs.slice("attitude_torque")
        rows_a = model.outputs.slice("actuator_displacement")
        rows_t = model.outputs.slice("attitude")
        rows_l = model.outputs.slice("los_points")
        n_torque, n_att = torque.stop - torque.start, rows_t.stop - rows_t.start
        if (n_torque, n_att) not in ((3, 3), (0, 0)):
            raise ConfigError(f"modal model: {n_torque} attitude torques and {n_att} attitude outputs; the engine "
                              "takes three of each (a free-floating model) or none (a supported model)")
        self.has_attitude = n_torque == 3
        self.n_actuators = force.stop - force.start
        n_m = model.omega.size
        # inputs [actuator forces, three torques] and position outputs [actuators, three attitude angles, LOS
        # grids]; a supported model has no attitude: zero torque columns and zero attitude rows stand in
        b_torque = model.B[:, torque] if self.has_attitude else np.zeros((n_m, 3))
        c_att = model.C_q[rows_t] if self.has_attitude else np.zeros((3, n_m))
        na = self.n_actuators
        self._force, self._torque = slice(0, na), slice(na, na + 3)
        self._u = np.zeros(na + 3)
        self._B = np.ascontiguousarray(np.hstack([model.B[:, force], b_torque]))
        self._C = np.ascontiguousarray(np.vstack([model.C_q[rows_a], c_att, model.C_q[rows_l]]))
        self._C_att = np.ascontiguousarray(c_att)
        self._D_act = np.ascontiguousarray(model.D[rows_a, force])
        self.n_actuator_outputs = rows_a.stop - rows_a.start
        self.n_los = (rows_l.stop - rows_l.start) // 6
        self._coefficients: dict = {}
        self._u2 = np.zeros((na + 3, 2))
        self.q = np.zeros(n_m)
        self.v = np.zeros(n_m)
        self.joint_names = tuple(str(n) for n in joint_names)
        self._C_joint = np.zeros((0, n_m)) if joint_rows is None else np.ascontiguousarray(joint_rows, dtype=float)
        if self._C_joint.shape != (6 * len(self.joint_names), n_m):
            raise ConfigError(f"joint_rows of shape {self._C_joint.shape} for {len(self.joint_names)} joint names "
                              f"and {n_m} modes; give (6 n_j, n_m)")

    def reset(self) -> None:
        """Undeformed and at rest."""
        self.q[:] = 0.0
        self.v[:] = 0.0
        self._u[:] = 0.0

    def coefficients(self, dt: float) -> np.ndarray:
        """Cached :func:`transition_coefficients` for ``dt``."""
        key = float(dt)
        coef = self._coefficients.get(key)
        if coef is None:
            coef = transition_coefficients(self.model.omega, self.model.zeta, key)
            self._coefficients[key] = coef
        return coef

    def advance(self, actuator_force: np.ndarray, attitude_torque: np.ndarray, dt: float) -> Measurement:
        """Advance ``dt`` [s] with forces [N] and torques [N·m] held; return the measurement at the end."""
        self.step(actuator_force, attitude_torque, dt)
        return self.measure()

    def step(self, actuator_force: np.ndarray, attitude_torque: np.ndarray, dt: float) -> None:
        """Advance the state only (no output evaluation)."""
        self._check_torque(attitude_torque)
        a11, a12, a21, a22, g1, g2 = self.coefficients(dt)
        u = self._u
        u[self._force] = actuator_force
        u[self._torque] = attitude_torque
        f = self._B @ u
        q, v = self.q, self.v
        q_new = a11 * q + a12 * v + g1 * f
        v *= a22
        v += a21 * q + g2 * f
        self.q = q_new

    def _check_torque(self, attitude_torque: np.ndarray) -> None:
        if not self.has_attitude and np.any(attitude_torque):
            raise ConfigError("attitude torque on a modal model without rigid rotations (a supported model): turn "
                              "the attitude loop off (controller.attitude: false)")

    def split_coefficients(self, tau: float, dt: float) -> np.ndarray:
        """Coefficients of one sample split at ``tau`` (Fig. 4a): input u1 on [0, τ), u2 on [τ, dt).

        Returns (8, n_m): rows a11, a12, a21, a22 of Φ(dt), then h1q, h1v = Φ(dt − τ) Γ(τ) and
        h2q, h2v = Γ(dt − τ), so that x(dt) = Φ(dt) x + h₁ f₁ + h₂ f₂ exactly.
        """
        key = (float(tau), float(dt))
        coef = self._coefficients.get(key)
        if coef is None:
            full, first, second = self.coefficients(dt), self.coefficients(tau), self.coefficients(dt - tau)
            b11, b12, b21, b22 = second[:4]
            g1, g2 = first[4], first[5]
            coef = np.vstack([full[:4], b11 * g1 + b12 * g2, b21 * g1 + b22 * g2, second[4], second[5]])
            self._coefficients[key] = coef
        return coef

    def step_split(self, held_force: np.ndarray, force: np.ndarray, attitude_torque: np.ndarray, tau: float,
                   dt: float, next_force: np.ndarray | None = None) -> None:
        """Advance one sample of ``dt`` [s]: ``held_force`` [N] for the delay ``tau`` [s], then ``force`` (Fig. 4a).

        Equal to ``step(held_force, τ)`` followed by ``step(force, dt − τ)`` (semigroup property), with one
        matrix product for both inputs.  ``next_force`` (the force the next sample holds) is ignored: the
        transition is exact for the held forces.
        """
        self._check_torque(attitude_torque)
        a11, a12, a21, a22, h1q, h1v, h2q, h2v = self.split_coefficients(tau, dt)
        u2 = self._u2
        u2[self._force, 0] = held_force
        u2[self._force, 1] = force
        u2[self._torque, 0] = attitude_torque
        u2[self._torque, 1] = attitude_torque
        f = self._B @ u2
        q, v = self.q, self.v
        q_new = a11 * q + a12 * v + h1q * f[:, 0] + h2q * f[:, 1]
        v *= a22
        v += a21 * q + h1v * f[:, 0] + h2v * f[:, 1]
        self.q = q_new
        self._u[:] = u2[:, 1]

    def operators(self) -> dict:
        """The engine's matrices for a compiled loop (:mod:`.fast_loop`), transposed so that the loops run contiguously.

        Returns
        -------
        dict
            ``b_act_t`` (n_a, n_m) = ``B[:, actuator_force]ᵀ``; ``b_torque`` (n_m, 3) = ``B[:, attitude_torque]``;
            ``c_t`` (n_m, n_a + 3 + 6 n_los) = the position-output rows of :meth:`measure` (actuators, attitude,
            LOS grids) transposed; ``d_act_t`` (n_a, n_a) = the residual flexibility ``Dᵀ`` of eq. (26) on the
            actuator block; ``c_att`` (3, n_m) for the attitude rates.
        """
        return {"b_act_t": np.ascontiguousarray(self._B[:, self._force].T),
                "b_torque": np.ascontiguousarray(self._B[:, self._torque]),
                "c_t": np.ascontiguousarray(self._C.T), "d_act_t": np.ascontiguousarray(self._D_act.T),
                "c_att": self._C_att}

    def set_held_input(self, actuator_force: np.ndarray, attitude_torque: np.ndarray) -> None:
        """Set the last held input (the residual term of :meth:`measure`), as a step with these inputs leaves it."""
        self._check_torque(attitude_torque)
        self._u[self._force] = actuator_force
        self._u[self._torque] = attitude_torque

    def measure(self) -> Measurement:
        """Outputs of the current state, with the last held input in the residual term."""
        y = self._C @ self.q
        na = self.n_actuator_outputs
        displacement = y[:na] + self._D_act @ self._u[self._force]
        return Measurement(actuator_displacement=displacement, attitude=y[na:na + 3],
                           attitude_rate=self._C_att @ self.v, los_points=y[na + 3:].reshape(self.n_los, 6),
                           joint_motion=(self._C_joint @ self.q).reshape(-1, 6))


def dense_from_modal(engine: ModalEngine, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A_d, B_d)`` of :func:`dense_discrete_state_space` assembled as full matrices from the engine's exact 2×2
    mode coefficients (the expm of the block-diagonal system is block-diagonal): the same naive dense loop for
    models too large for one ``expm`` of the whole system (the full standard model)."""
    a11, a12, a21, a22, g1, g2 = engine.coefficients(dt)
    n = a11.size
    a = np.zeros((2 * n, 2 * n))
    i = np.arange(n)
    a[i, i], a[i, n + i], a[n + i, i], a[n + i, n + i] = a11, a12, a21, a22
    b = np.vstack([g1[:, None] * engine.model.B, g2[:, None] * engine.model.B])
    return a, b


def dense_discrete_state_space(model, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The same plant as full matrices x ← A_d x + B_d u (x = [q, q̇]): the naive reference of the benchmark."""
    n = model.omega.size
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -np.diag(model.omega**2)
    a[n:, n:] = -np.diag(2 * model.zeta * model.omega)
    b = np.zeros((2 * n, model.inputs.total))
    b[n:] = model.B
    big = np.zeros((2 * n + b.shape[1],) * 2)
    big[: 2 * n, : 2 * n] = a
    big[: 2 * n, 2 * n:] = b
    e = scipy.linalg.expm(big * dt)
    return e[: 2 * n, : 2 * n], e[: 2 * n, 2 * n:]
