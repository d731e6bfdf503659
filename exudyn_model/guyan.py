r"""The Guyan path: the statically condensed model (study §5, eq. (43)) as one Exudyn ``ObjectGenericODE2``.

.. math:: \tilde M\ddot S_d + \tilde C\dot S_d + \tilde K S_d = B_f f + B_\tau \tau, \qquad
          s = C_a S_d, \quad \theta = C_\theta S_d, \quad \dot\theta = C_\theta \dot S_d, \quad
          y_{los} = C_{los} S_d

with the M̃, C̃, K̃ of the reductions, one ``forceVector`` update per held interval (:math:`B_f f + B_\tau\tau`)
and linear outputs: the same :class:`~activemirror.plant.Plant` as :class:`~.plant.ExudynPlant`, so a study
switches plants without touching the controller. The model is linear: the default settings
(:data:`GUYAN_SETTINGS`) use Exudyn's linear mode (one Newton iteration per step).

By default (``modal``) the system is integrated in its own undamped modes, :math:`S_d = \Phi\eta` with
:math:`\tilde K\Phi = \tilde M\Phi\Omega^2`, :math:`\Phi^T\tilde M\Phi = I`:
:math:`\ddot\eta + \Phi^T\tilde C\Phi\dot\eta + \Omega^2\eta = \Phi^T(B_f f + B_\tau\tau)`, the same linear
system with diagonal M, K (and C for Rayleigh damping), so that a step costs O(n); ``modal=False`` keeps the
physical coordinates with dense matrices. :meth:`GuyanPlant.step_split` advances a whole control sample and
gives the integrator centred node forces (:func:`~.settings.split_pieces`), so that the zero-order hold
arrives without generalized-α's h/2 lag. Why, and how a sample is kept cheap: ``docs/design/exudyn.md`` §9.6.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from activemirror.errors import ConfigError
from activemirror.exudyn_model._exudyn import NodeGenericODE2, ObjectGenericODE2
from activemirror.exudyn_model._exudyn import load as load_exudyn
from activemirror.exudyn_model.settings import SolverSettings, split_pieces, steps_per
from activemirror.exudyn_model.stepper import Stepper
from activemirror.plant import Measurement

__all__ = ["GuyanPlant", "GUYAN_SETTINGS"]

logger = logging.getLogger(__name__)

#: Settings of the linear Guyan path: linear mode, sparse LU (diagonal modal matrices; for ``modal=False``
#: with dense matrices use ``sparse=False``).
GUYAN_SETTINGS = SolverSettings(newton_tolerance=None, sparse=True)


class GuyanPlant:
    """Linear second-order plant on dense matrices, integrated by Exudyn (module docstring).

    Parameters
    ----------
    M, C, K : (n, n) array_like
        M̃ [kg …], C̃ [N·s/m …], K̃ [N/m …].
    B_force : (n, n_a)
        Generalized force per actuator force [-].
    B_torque : (n, 3)
        Generalized force per attitude torque about the attitude axes (``fem_import.model.attitude_axes``;
        the Guyan model spreads it on the bus patch); (n, 0) with ``C_att`` (0, n) for a supported model (no
        rigid rotations: attribute ``has_attitude`` False, the attitude measured is zero).
    C_act : (n_a, n)
        Actuator displacement per coordinate.
    C_att : (3, n)
        Attitude angles about the attitude axes per coordinate.
    C_los : (6 n_los, n), optional
        Line-of-sight outputs (T1 T2 T3 R1 R2 R3 per point).
    settings : SolverSettings, optional
        Default :data:`GUYAN_SETTINGS`.
    modal : bool
        Integrate in the modal coordinates of (K̃, M̃) (default) or in the physical ones (module docstring).

    Attributes
    ----------
    joint_names : tuple of str
        Empty: the Guyan path has no joints (its :attr:`~activemirror.plant.Measurement.joint_motion` is (0, 6)).
    """

    joint_names: tuple[str, ...] = ()

    def __init__(self, M, C, K, B_force, B_torque, C_act, C_att, C_los=None, settings: SolverSettings | None = None,
                 modal: bool = True):
        self.M, self.C, self.K = (np.ascontiguousarray(np.asarray(x, float)) for x in (M, C, K))
        n = self.M.shape[0]
        for name, x in (("C", self.C), ("K", self.K)):
            if x.shape != (n, n):
                raise ConfigError(f"Guyan {name} must be ({n}, {n}) like M, got {x.shape}")
        self.B_force = np.asarray(B_force, float)
        self.B_torque = np.asarray(B_torque, float)
        self.C_act = np.asarray(C_act, float)
        self.C_att = np.asarray(C_att, float)
        self.C_los = np.zeros((0, n)) if C_los is None else np.asarray(C_los, float)
        # a supported model has no attitude groups: zero torque columns and attitude rows stand in
        self.has_attitude = not (self.B_torque.shape == (n, 0) and self.C_att.shape == (0, n))
        if not self.has_attitude:
            self.B_torque, self.C_att = np.zeros((n, 3)), np.zeros((3, n))
        if self.B_force.shape[0] != n or self.B_torque.shape != (n, 3) or self.C_act.shape[1] != n \
                or self.C_att.shape != (3, n) or self.C_los.shape[1] != n:
            raise ConfigError(f"Guyan input/output maps do not match the {n} coordinates")
        self.n_actuators = int(self.B_force.shape[1])
        self.n_los = int(self.C_los.shape[0] // 6)
        self.settings = settings or GUYAN_SETTINGS
        self.modal = bool(modal)
        self._transform()
        self._stack_maps()
        self._build()
        self.reset()

    @classmethod
    def from_model(cls, model, settings: SolverSettings | None = None, modal: bool = True) -> GuyanPlant:
        """From a :class:`~activemirror.fem_import.reduction.GuyanModel` (or any model with M, C, K, B, C_q
        and named ``inputs``/``outputs`` groups ``actuator_force``, ``attitude_torque``,
        ``actuator_displacement``, ``attitude``, ``los_points``)."""
        ins, outs = model.inputs, model.outputs
        c_los = model.C_q[outs.slice("los_points")] if "los_points" in outs.names else None
        return cls(model.M, model.C, model.K, model.B[:, ins.slice("actuator_force")],
                   model.B[:, ins.slice("attitude_torque")], model.C_q[outs.slice("actuator_displacement")],
                   model.C_q[outs.slice("attitude")], c_los, settings, modal)

    def _transform(self) -> None:
        """Integration coordinates x = T⁻¹S_d: T = Φ (modal) or I; the matrices and maps in them."""
        n = self.M.shape[0]
        if not self.modal:
            self._T = None
            self._mats = (self.M, self.C, self.K)
            self._b_force, self._b_torque = self.B_force, self.B_torque
            self._c_act, self._c_att, self._c_los = self.C_act, self.C_att, self.C_los
            return
        w2, phi = sla.eigh(0.5 * (self.K + self.K.T), 0.5 * (self.M + self.M.T))
        w2 = np.where(np.abs(w2) < 1e-9 * max(np.abs(w2).max(), 1e-300), 0.0, w2)   # rigid-body modes: exactly 0
        c = phi.T @ self.C @ phi
        off = c - np.diag(np.diag(c))
        if np.abs(off).max(initial=0.0) > 1e-9 * max(np.abs(c).max(initial=0.0), 1e-300):
            logger.info("Guyan path: the damping is not diagonal in the modes; kept as a full modal matrix")
        else:
            c = np.diag(np.diag(c))
        self._T = phi
        self._mats = (np.eye(n), c, np.diag(w2))
        self._b_force, self._b_torque = phi.T @ self.B_force, phi.T @ self.B_torque
        self._c_act, self._c_att, self._c_los = self.C_act @ phi, self.C_att @ phi, self.C_los @ phi

    def _stack_maps(self) -> None:
        """One output map [C_a; C_θ; C_los] (in the integration coordinates): one product per measurement.

        Collocated actuators (B_f = C_aᵀ, the SPOINT force and its relative displacement: the reference model)
        take the generalized force from the same rows, f C_a = (C_a T)ᵀ f: one 186×n matrix read by both
        products of a sample instead of two copies.
        """
        self._c_all = np.ascontiguousarray(np.vstack([self._c_act, self._c_att, self._c_los]))
        n_a = self._c_act.shape[0]
        self._rows = (slice(0, n_a), slice(n_a, n_a + 3), slice(n_a + 3, None))
        self._collocated = bool(np.array_equal(self.B_force, self.C_act.T))
        self._f_map = self._c_all[:n_a] if self._collocated else np.ascontiguousarray(self._b_force.T)

    def _matrix(self, a):
        """An Exudyn matrix: dense as it is (physical coordinates), sparse triplets of its nonzeros (modal)."""
        if not self.modal:
            return a
        mc = self.exu.MatrixContainer()
        mc.SetWithSparseMatrix(sp.csr_matrix(a), a.shape[0], a.shape[1], useDenseMatrix=False)
        return mc

    def _build(self) -> None:
        exu = self.exu = load_exudyn(self.settings.fast_module)
        self.SC = exu.SystemContainer()
        mbs = self.mbs = self.SC.AddSystem()
        n = self.M.shape[0]
        m, c, k = (self._matrix(a) for a in self._mats)
        node = mbs.AddNode(NodeGenericODE2(numberOfODE2Coordinates=n, referenceCoordinates=[0.0] * n,
                                           initialCoordinates=[0.0] * n, initialCoordinates_t=[0.0] * n))
        self.obj = mbs.AddObject(ObjectGenericODE2(nodeNumbers=[node], massMatrix=m, stiffnessMatrix=k,
                                                   dampingMatrix=c, forceVector=np.zeros(n)))
        mbs.Assemble()
        self.stepper = Stepper(exu, mbs, self.settings)
        self._split_key, self._split_n = None, (0, 0)

    def reset(self) -> None:
        """Undeformed and at rest."""
        g = np.zeros(self.M.shape[0])
        self.mbs.SetObjectParameter(self.obj, "forceVector", g)
        # (input bytes, generalized force) of the setting in force and of the one before
        self._held = ((np.zeros(self.n_actuators + 3).tobytes(), g), (None, None))
        self._torque = (None, None)   # (torque bytes, B_τ τ)
        self.stepper.initialize()

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.stepper.time

    def step(self, actuator_force: np.ndarray, attitude_torque: np.ndarray, dt: float) -> None:
        """Advance ``dt`` [s] (a whole multiple of h) with forces [N] and torques [N·m] held."""
        n = steps_per(dt, self.stepper.h, "plant step dt")
        if n == 0:
            return
        self._hold(actuator_force, attitude_torque)
        self.stepper.advance(n)

    def step_split(self, held_force: np.ndarray, force: np.ndarray, attitude_torque: np.ndarray, tau: float,
                   dt: float, next_force: np.ndarray | None = None) -> None:
        """Advance one sample of ``dt`` [s]: ``held_force`` [N] for the delay ``tau`` [s], then ``force`` (Fig. 4a).

        With ``settings.centred_split`` (default) the integrator gets centred node forces
        (:func:`~.settings.split_pieces`: the step that ends the delay holds ``(held_force + force) / 2``, the
        one that ends the sample ``(force + next_force) / 2``; ``next_force`` [N], the force the next sample
        holds over its delay, default ``force``), so that the zero-order hold reaches the structure without
        the integrator's h/2 lag; otherwise the same as ``step(held_force, attitude_torque, tau)`` then
        ``step(force, attitude_torque, dt − tau)``. An input equal to the one before reuses its generalized
        force (:meth:`_hold`).
        """
        n1, n = self._split_steps(tau, dt)
        for f, steps in split_pieces(held_force, force, n1, n, next_force=next_force,
                                     centred=self.settings.centred_split):
            self._hold(f, attitude_torque)
            self.stepper.advance(steps)

    def _split_steps(self, tau: float, dt: float) -> tuple[int, int]:
        """Integrator steps (delay, sample) of ``tau``, ``dt`` [s], checked once per pair of values."""
        key = (tau, dt)
        if key != self._split_key:
            h = self.stepper.h
            n1, n = steps_per(tau, h, "computational delay"), steps_per(dt, h, "plant step dt")
            if n1 > n:
                raise ConfigError(f"delay {tau} s longer than the sample {dt} s")
            self._split_key, self._split_n = key, (n1, n)
        return self._split_n

    def _hold(self, actuator_force, attitude_torque) -> None:
        """Set the generalized force B_f f + B_τ τ (only when the inputs change).

        The inputs and generalized forces of the last two settings are kept: an input equal bit for bit to
        the one before reuses its vector instead of a new dense product (the delayed force of Fig. 4a without
        an actuator filter; with the filter's lag every input is new).
        """
        f, tq = np.asarray(actuator_force, float), np.asarray(attitude_torque, float)
        if f.shape != (self.n_actuators,) or tq.shape != (3,):
            raise ConfigError(f"expected {self.n_actuators} actuator forces and 3 torques, got {f.size} and {tq.size}")
        key = f.tobytes() + tq.tobytes()
        if key == self._held[0][0]:
            return
        if key == self._held[1][0]:
            g = self._held[1][1]
        else:
            tkey = key[-tq.nbytes:]
            if tkey != self._torque[0]:   # the attitude torque changes at the attitude rate only (4 Hz)
                self._torque = (tkey, self._b_torque @ tq)
            g = f @ self._f_map + self._torque[1]
        self.mbs.SetObjectParameter(self.obj, "forceVector", g)
        self._held = ((key, g), self._held[0])

    def measure(self) -> Measurement:
        """Outputs at the current time."""
        sd = self.mbs.systemData
        y = self._c_all @ np.asarray(sd.GetODE2Coordinates())
        act, att, los = self._rows
        return Measurement(actuator_displacement=y[act], attitude=y[att],
                           attitude_rate=self._c_att @ np.asarray(sd.GetODE2Coordinates_t()),
                           los_points=y[los].reshape(-1, 6))

    def coordinates(self) -> np.ndarray:
        """The physical coordinates S_d of the Guyan model (Φη in modal coordinates)."""
        q = np.asarray(self.mbs.systemData.GetODE2Coordinates())
        return q if self._T is None else self._T @ q

    def advance(self, actuator_force: np.ndarray, attitude_torque: np.ndarray, dt: float) -> Measurement:
        """:meth:`step` then :meth:`measure`."""
        self.step(actuator_force, attitude_torque, dt)
        return self.measure()

    def eigenfrequencies_hz(self) -> np.ndarray:
        """Undamped eigenfrequencies [Hz] of the Exudyn system (``mbs.ComputeODE2Eigenvalues``), ascending."""
        ev, _ = self.mbs.ComputeODE2Eigenvalues(self.stepper.simulation_settings, useSparseSolver=False)
        return np.sqrt(np.abs(np.asarray(ev))) / (2 * np.pi)
