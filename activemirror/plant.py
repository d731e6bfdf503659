"""The plant protocol: what every simulated structure offers the closed-loop runner.

A plant advances one interval with the actuator forces and attitude torques held constant (zero-order hold)
and returns what the sensors see at its end::

    measurement(t + dt) = plant.advance(actuator_force, attitude_torque, dt)

Within one control sample the force changes after the computational delay τ (study Fig. 4a):
``step_split(held_force, force, torque, τ, dt, next_force=None)``. Three plants implement the protocol: the
linear modal engine (``activemirror.studies.engine.modal_engine``), the Exudyn FFRF system and the Exudyn Guyan
path (``activemirror.exudyn_model``). The closed-loop runner cannot tell them apart.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Measurement", "Plant"]


@dataclass(frozen=True)
class Measurement:
    """Plant outputs at one instant (SI units, basic frame).

    Attributes
    ----------
    actuator_displacement : (n_a,) float64
        Relative axial displacement of every actuator (the SPOINTs) [m].
    attitude : (3,) float64
        Satellite rotations [rad] about the attitude axes: the principal axes of the FE mass properties in the
        order and sense of basic x, y, z (``activemirror.fem_import.model.attitude_axes``; columns of
        ``Structure.principal_axes``, rows of ``principal_axes`` in ``model info --json``). The attitude
        torques of :meth:`Plant.step` are about the same axes.
    attitude_rate : (3,) float64
        Their rates [rad/s].
    los_points : (n_los, 6) float64
        Motion of the line-of-sight grids (three secondary-mirror grids, then the image-sensor grid):
        T1 T2 T3 [m], R1 R2 R3 [rad].
    joint_motion : (n_j, 6) float64
        Relative motion of each joint's side b to its side a in the joint frame, u1 u2 u3 [m], θ1 θ2 θ3 [rad],
        in the order of the plant's ``joint_names``; (0, 6) when the plant measures no joints.
    """

    actuator_displacement: np.ndarray
    attitude: np.ndarray
    attitude_rate: np.ndarray
    los_points: np.ndarray
    joint_motion: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))


@runtime_checkable
class Plant(Protocol):
    """A structure advanced one zero-order-hold interval at a time (SI units: N, N·m, s, m, rad).

    Every plant (modal engine, Exudyn FFRF system, Exudyn Guyan path) implements all of it; the runner uses
    nothing else.
    """

    n_actuators: int
    n_los: int

    def reset(self) -> None:
        """Return to the initial (undeformed, at rest) state."""
        ...

    def step(self, actuator_force: np.ndarray, attitude_torque: np.ndarray, dt: float) -> None:
        """Advance the state by ``dt`` [s] with forces [N] and torques [N·m] held."""
        ...

    def step_split(self, held_force: np.ndarray, force: np.ndarray, attitude_torque: np.ndarray, tau: float,
                   dt: float, next_force: np.ndarray | None = None) -> None:
        """Advance one sample of ``dt`` [s]: ``held_force`` [N] over the delay ``tau`` [s], then ``force``
        (study Fig. 4a). ``next_force`` [N] is the force the next sample holds over its delay (None: not known);
        a plant that integrates exactly over the hold ignores it."""
        ...

    def measure(self) -> Measurement:
        """The outputs at the current time."""
        ...

    def advance(self, actuator_force: np.ndarray, attitude_torque: np.ndarray, dt: float) -> Measurement:
        """:meth:`step`, then :meth:`measure`."""
        ...
