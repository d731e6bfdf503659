"""Exudyn connectors of the satellite: actuator paths, rigid-body spring-damper joints, bus torque.

The actuator-path connectors below are the ``actuator_paths = "connectors"`` alternative; the default
compiled paths (:mod:`.paths`) model the same springs without one connector per actuator.

* **Actuator** (study §2, notes §4): an ``ObjectConnectorCartesianSpringDamper`` between the mirror node and a
  massless virtual back-plane node at the *same* location (so a rigid rotation of the pair leaves no relative
  displacement: the 0.1·φ shear of an offset spring is gone) with zero offset. Its stiffness is
  ``k_transverse`` across and ``k_axial`` along the actuator axis; the controlled axial force u enters
  through the offset, f = k(p₁ − p₀ − offset): offset = (u / k_axial)·axis gives +u on the mirror and −u on
  the back-plane, one parameter call per actuator. Exudyn's Cartesian spring acts along the *global* axes,
  so the axis must be a global axis in the reference configuration; with an attitude φ the stiffness
  directions lag the body by φ (axial stiffness k_axial + k_transverse·φ², valid for small attitude angles).
  The *measured* displacement is formed exactly in the back-plane's body frame (:mod:`.system`).
* **Joint** (hinges, interfaces): ``ObjectConnectorRigidBodySpringDamper`` on two rigid markers whose frames
  coincide at the joint point in the reference configuration (``localHT`` rotations, notes §4: otherwise
  the hinge locks). On a flexible body the marker is either a small virtual-node set (triangle of three
  or triad of six nodes) centred on the joint point and rigidly attached to one FE node (notes §2.3):
  position and rotation of that node, exactly; or, with ``Joint.patch_a/patch_b``, a weighted patch of FE
  nodes (``MarkerSuperElementRigid``, RBE3-like) shifted to the joint point (:mod:`.system`).
* **Attitude torque**: ``LoadTorqueVector`` on the bus node, body-fixed, so the torque about the principal
  axes follows the bus through large attitude motions.
"""

from __future__ import annotations

import logging

import numpy as np

from activemirror.errors import ConfigError

__all__ = ["cartesian_stiffness", "add_actuator", "add_joint", "add_torque", "actuator_offset"]

logger = logging.getLogger(__name__)


def cartesian_stiffness(axis, k_transverse: float, k_axial: float) -> np.ndarray:
    """Global-axis stiffness vector (3,) of an actuator path along ``axis`` [N/m].

    Raises
    ------
    ConfigError
        If ``axis`` is not (±) a global coordinate axis.
    """
    a = np.asarray(axis, float)
    k = int(np.argmax(np.abs(a)))
    if abs(abs(a[k]) - 1.0) > 1e-9 or np.linalg.norm(a) - 1.0 > 1e-9:
        raise ConfigError(f"actuator axis {a.tolist()} is not a global coordinate axis: the Cartesian actuator "
                          "path acts along global axes; rotate the model so that the actuator axes are a global "
                          "axis (the study's are all along the spin axis z)")
    s = np.full(3, float(k_transverse))
    s[k] = k_axial
    return s


def actuator_offset(axis: np.ndarray, force: np.ndarray, k_axial: float) -> np.ndarray:
    """(n_a, 3): spring offsets giving the axial forces ``force`` [N] (+ on the mirror) [m]."""
    return axis * (np.asarray(force, float)[:, None] / k_axial)


def add_actuator(exu, mbs, marker_base: int, marker_mirror: int, axis, k_transverse: float, k_axial: float,
                 c_transverse: float = 0.0, c_axial: float = 0.0) -> int:
    """Add one actuator path between a base (back-plane) and a mirror position marker; return the object."""
    from exudyn.itemInterface import (
        ObjectConnectorCartesianSpringDamper,
        VObjectConnectorCartesianSpringDamper,
    )

    return mbs.AddObject(ObjectConnectorCartesianSpringDamper(
        markerNumbers=[marker_base, marker_mirror],
        stiffness=cartesian_stiffness(axis, k_transverse, k_axial).tolist(),
        damping=cartesian_stiffness(axis, c_transverse, c_axial).tolist() if (c_transverse or c_axial) else [0.0] * 3,
        offset=[0.0, 0.0, 0.0], visualization=VObjectConnectorCartesianSpringDamper(show=False)))


def add_joint(exu, mbs, marker_a: int, marker_b: int, stiffness, damping) -> int:
    """Add a rigid-body spring-damper between two rigid markers with coinciding frames; return the object."""
    from exudyn.itemInterface import (
        ObjectConnectorRigidBodySpringDamper,
        VObjectConnectorRigidBodySpringDamper,
    )

    return mbs.AddObject(ObjectConnectorRigidBodySpringDamper(
        markerNumbers=[marker_a, marker_b], stiffness=np.asarray(stiffness, float).tolist(),
        damping=np.asarray(damping, float).tolist(), visualization=VObjectConnectorRigidBodySpringDamper(show=False)))


def add_torque(exu, mbs, node_rigid: int) -> int:
    """Add a body-fixed torque load on a rigid node (initially zero); return the load."""
    from exudyn.itemInterface import LoadTorqueVector, MarkerNodeRigid

    marker = mbs.AddMarker(MarkerNodeRigid(nodeNumber=node_rigid))
    return mbs.AddLoad(LoadTorqueVector(markerNumber=marker, loadVector=[0.0, 0.0, 0.0], bodyFixed=True))
