r"""The Guyan path: the statically condensed model (study §5, eq. (43)) as one Exudyn ``ObjectGenericODE2``.

.. math:: \tilde M\ddot S_d + \tilde C\dot S_d + \tilde K S_d = B_f f + B_\tau \tau, \qquad
          s = C_a S_d, \quad \theta = C_\theta S_d, \quad \dot\theta = C_\theta \dot S_d, \quad
          y_{los} = C_{los} S_d

with the dense M̃, C̃, K̃ of the reductions (stored dense: 4× faster than sparse for these nearly full matrices,
notes §7), one ``forceVector`` update per held interval (:math:`B_f f + B_\tau\tau`) and linear outputs. It is
the same :class:`~activemirror.studies.plant.Plant` as :class:`~.plant.ExudynPlant`, so a study switches
plants without touching the controller. The model is linear: the default settings use Exudyn's linear mode
(one Newton iteration per step, ``newton_tolerance = None``).
"""

from __future__ import annotations

import logging

import numpy as np

from activemirror.errors import ConfigError
from activemirror.studies.plant import Measurement

from . import _exudyn
from .settings import SolverSettings, steps_per
from .stepper import Stepper

__all__ = ["GuyanPlant", "GUYAN_SETTINGS"]

logger = logging.getLogger(__name__)

#: Settings of the linear Guyan path: linear mode, dense LU (dense matrices).
GUYAN_SETTINGS = SolverSettings(newton_tolerance=None, sparse=False)


class GuyanPlant:
    """Linear second-order plant on dense matrices, integrated by Exudyn (module docstring).

    Parameters
    ----------
    M, C, K : (n, n) array_like
        M̃ [kg …], C̃ [N·s/m …], K̃ [N/m …].
    B_force : (n, n_a)
        Generalized force per actuator force [-].
    B_torque : (n, 3)
        Generalized force per attitude torque about the principal axes.
    C_act : (n_a, n)
        Actuator displacement per coordinate.
    C_att : (3, n)
        Attitude angles per coordinate.
    C_los : (6 n_los, n), optional
        Line-of-sight outputs (T1 T2 T3 R1 R2 R3 per point).
    settings : SolverSettings, optional
        Default :data:`GUYAN_SETTINGS`.
    """

    def __init__(self, M, C, K, B_force, B_torque, C_act, C_att, C_los=None, settings: SolverSettings | None = None):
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
        if self.B_force.shape[0] != n or self.B_torque.shape != (n, 3) or self.C_act.shape[1] != n \
                or self.C_att.shape != (3, n) or self.C_los.shape[1] != n:
            raise ConfigError(f"Guyan input/output maps do not match the {n} coordinates")
        self.n_actuators = int(self.B_force.shape[1])
        self.settings = settings or GUYAN_SETTINGS
        self._build()
        self.reset()

    @classmethod
    def from_model(cls, model, settings: SolverSettings | None = None) -> GuyanPlant:
        """From a :class:`~activemirror.fem_import.reduction.GuyanModel` (or any model with M, C, K, B, C_q
        and named ``inputs``/``outputs`` groups ``actuator_force``, ``attitude_torque``,
        ``actuator_displacement``, ``attitude``, ``los_points``)."""
        ins, outs = model.inputs, model.outputs
        c_los = model.C_q[outs.slice("los_points")] if "los_points" in outs.names else None
        return cls(model.M, model.C, model.K, model.B[:, ins.slice("actuator_force")],
                   model.B[:, ins.slice("attitude_torque")], model.C_q[outs.slice("actuator_displacement")],
                   model.C_q[outs.slice("attitude")], c_los, settings)

    def _build(self) -> None:
        from exudyn.itemInterface import NodeGenericODE2, ObjectGenericODE2

        exu = self.exu = _exudyn.load(self.settings.fast_module)
        self.SC = exu.SystemContainer()
        mbs = self.mbs = self.SC.AddSystem()
        n = self.M.shape[0]
        node = mbs.AddNode(NodeGenericODE2(numberOfODE2Coordinates=n, referenceCoordinates=[0.0] * n,
                                           initialCoordinates=[0.0] * n, initialCoordinates_t=[0.0] * n))
        self.obj = mbs.AddObject(ObjectGenericODE2(nodeNumbers=[node], massMatrix=self.M, stiffnessMatrix=self.K,
                                                   dampingMatrix=self.C, forceVector=np.zeros(n)))
        mbs.Assemble()
        self.stepper = Stepper(exu, mbs, self.settings)
        self._u = np.zeros(self.n_actuators + 3)

    def reset(self) -> None:
        """Undeformed and at rest."""
        self._u[:] = 0.0
        self.mbs.SetObjectParameter(self.obj, "forceVector", np.zeros(self.M.shape[0]))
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
        u = np.concatenate([np.asarray(actuator_force, float), np.asarray(attitude_torque, float)])
        if u.shape != self._u.shape:
            raise ConfigError(f"expected {self.n_actuators} actuator forces and 3 torques, got {u.size - 3} and 3")
        if np.any(u != self._u):
            self.mbs.SetObjectParameter(self.obj, "forceVector", self.B_force @ u[:-3] + self.B_torque @ u[-3:])
            self._u = u
        self.stepper.advance(n)

    def measure(self) -> Measurement:
        """Outputs at the current time."""
        sd = self.mbs.systemData
        q = np.asarray(sd.GetODE2Coordinates())
        v = np.asarray(sd.GetODE2Coordinates_t())
        return Measurement(actuator_displacement=self.C_act @ q, attitude=self.C_att @ q,
                           attitude_rate=self.C_att @ v, los_points=(self.C_los @ q).reshape(-1, 6))

    def advance(self, actuator_force: np.ndarray, attitude_torque: np.ndarray, dt: float) -> Measurement:
        """:meth:`step` then :meth:`measure`."""
        self.step(actuator_force, attitude_torque, dt)
        return self.measure()

    def eigenfrequencies_hz(self) -> np.ndarray:
        """Undamped eigenfrequencies [Hz] of the Exudyn system (``mbs.ComputeODE2Eigenvalues``), ascending."""
        ev, _ = self.mbs.ComputeODE2Eigenvalues(self.stepper.simulation_settings, useSparseSolver=False)
        return np.sqrt(np.abs(np.asarray(ev))) / (2 * np.pi)
