"""Relative motion of every joint of an Exudyn FFRF system (the plant's optional joint channels).

For joint k between marker frames :math:`M_a`, :math:`M_b` at points :math:`p_a`, :math:`p_b`:
:math:`u = M_a^T(p_b - p_a)` [m] and θ [rad], the rotation of :math:`M_a^TM_b` — the coordinates the joint's
spring acts on (``Joint.stiffness``, joint frame). Joints run as ``ObjectConnectorRigidBodySpringDamper``
read ``DisplacementLocal`` and ``Rotation``; compiled joints their kernel's coordinates
(:meth:`~.connectors.CompiledJoints.coordinates`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["joint_motion"]


def joint_motion(system, q_total: np.ndarray) -> np.ndarray:
    """(n_j, 6) u1 u2 u3 [m], θ1 θ2 θ3 [rad] of every joint of ``system`` (an ``ExudynSystem``) at ``q_total``,
    in the order of ``system.structure.joints``."""
    out_type = system.exu.OutputVariableType
    compiled = None if system.joints is None else system.joints.coordinates(q_total)
    out = np.zeros((len(system.structure.joints), 6))
    for k, obj in enumerate(system.joint_objects):
        if obj is None:
            out[k] = compiled[k]
        else:
            out[k, :3] = system.mbs.GetObjectOutput(obj, out_type.DisplacementLocal)
            out[k, 3:] = system.mbs.GetObjectOutput(obj, out_type.Rotation)
    return out
