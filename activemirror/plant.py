"""The plant protocol: what every simulated structure offers the closed-loop runner.

A plant advances one interval with the actuator forces and attitude torques held constant (zero-order hold)
and returns what the sensors see at its end::

    measurement(t + dt) = plant.advance(actuator_force, attitude_torque, dt)

Three plants implement it: the linear modal engine (:mod:`.modal_engine`), the Exudyn FFRF system and the
Exudyn Guyan path (``activemirror.exudyn_model``). The runner cannot tell them apart.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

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
        Satellite rotations about the principal axes [rad].
    attitude_rate : (3,) float64
        Their rates [rad/s].
    los_points : (n_los, 6) float64
        Motion of the line-of-sight grids (three secondary-mirror grids, then the image-sensor grid):
        T1 T2 T3 [m], R1 R2 R3 [rad].
    """

    actuator_displacement: np.ndarray
    attitude: np.ndarray
    attitude_rate: np.ndarray
    los_points: np.ndarray


class Plant(Protocol):
    """A structure advanced one zero-order-hold interval at a time."""

    n_actuators: int
    n_los: int

    def advance(self, actuator_force: np.ndarray, attitude_torque: np.ndarray, dt: float) -> Measurement:
        """Advance by ``dt`` [s] with forces [N] and torques [N·m] held; return the measurement at the end."""
        ...

    def reset(self) -> None:
        """Return to the initial (undeformed, at rest) state."""
        ...
