r"""All actuator forces through one vectorized Exudyn call per update (issue 5: "one vectorized call").

The controlled force u_i of actuator i acts along the back-plane's body-fixed axis a_i (base-frame unit
vector), +u_i on the mirror point and −u_i on the coincident back-plane point (study §2). Instead of one
connector-offset update per actuator (186 Python-side calls per control sample), the generalized forces of
all force pairs are formed in numpy from the current configuration and written into the ``forceVector`` of a
single ``ObjectGenericODE2`` that spans the rigid-body and modal nodes of the bodies concerned and has no
mass, stiffness or damping of its own (shared/notes/exudyn.md §5, "one-call load APIs").

For a body with frame (R, A), rotation parameters θ with :math:`\omega_{local} = \bar G(\theta)\dot\theta`
and a point at body-frame position :math:`x + \Psi\zeta` loaded by the global force F, the virtual work
:math:`\delta W = F^T\delta p` with :math:`p = R + A(x + \Psi\zeta)` gives

.. math:: Q_R = F, \qquad Q_\theta = \bar G^T \big((x + \Psi\zeta) \times A^T F\big), \qquad
          Q_\zeta = \Psi^T A^T F,

with :math:`F = A_b a_i u_i` on the mirror point and −F on the back-plane point: the axis is body-fixed, so
at any attitude the force stays along the back-plane's actuator axis. The forces are evaluated at the
configuration of the update and held (zero-order hold) until the next one; over a control sample (250 µs)
attitude and lever arms change by about ω·T (1e-7 relative at 1 mrad/s), far below the force resolution.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp

from .bodies import FlexibleBody

__all__ = ["ActuatorLoads", "local_g_matrix"]

logger = logging.getLogger(__name__)


def local_g_matrix(params: np.ndarray) -> np.ndarray:
    r"""Ḡ with :math:`\omega_{local} = \bar G\dot\theta`: Euler parameters (3 × 4) or Rxyz angles (3 × 3).

    Euler parameters (e0, e1, e2, e3): :math:`\bar G = 2[-e,\; e_0 I - S(e)]`, e = (e1, e2, e3) (Shabana,
    *Dynamics of Multibody Systems*, eq. 2.112; Exudyn's ``EP2Glocal``). Tait–Bryan xyz angles with
    :math:`A = A_x A_y A_z`: :math:`\omega = e_x\dot\theta_x + A_x e_y\dot\theta_y + A_xA_y e_z\dot\theta_z`
    in the global frame, :math:`\bar G = A^T G`.
    """
    p = np.asarray(params, float)
    if p.size == 4:
        e0, e1, e2, e3 = p
        return 2.0 * np.array([[-e1, e0, e3, -e2], [-e2, -e3, e0, e1], [-e3, e2, -e1, e0]])
    cx, cy, cz = np.cos(p)
    sx, sy, sz = np.sin(p)
    ax = np.array([[1.0, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ay = np.array([[cy, 0, sy], [0, 1.0, 0], [-sy, 0, cy]])
    az = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1.0]])
    g = np.column_stack([[1.0, 0, 0], ax[:, 1], (ax @ ay)[:, 2]])
    return (ax @ ay @ az).T @ g


def add_load_object(exu, mbs, structure, handles, n_rotation: int):
    """Add the force-carrying ``ObjectGenericODE2`` (before ``Assemble``); return it, or None without actuators.

    It spans the rigid-body node (``n_rotation`` + 3 coordinates) and the modal node of every body an
    actuator acts on, with an empty (sparse, all-zero) mass matrix and no stiffness or damping.
    """
    from exudyn.itemInterface import ObjectGenericODE2, VObjectGenericODE2

    acts = structure.actuators
    if acts.n == 0:
        return None
    nodes, n = [], 0
    for b in sorted(set(np.r_[acts.mirror_body, acts.base_body].astype(int).tolist())):
        h = handles[b]
        nodes.append(h.node_rigid)
        n += 3 + n_rotation
        if h.flexible:
            nodes.append(h.node_modal)
            n += structure.bodies[b].n_modes
    empty = exu.MatrixContainer()
    empty.SetWithSparseMatrix(sp.csr_matrix((n, n)), useDenseMatrix=False)
    return mbs.AddObject(ObjectGenericODE2(nodeNumbers=nodes, massMatrix=empty, forceVector=[0.0] * n,
                                           visualization=VObjectGenericODE2(show=False)))


class ActuatorLoads:
    """Generalized forces of all actuator force pairs, written with one ``SetObjectParameter`` call.

    Parameters
    ----------
    system : ExudynSystem
        Assembled, with the load object (:func:`add_load_object`) and the output point sets.
    """

    def __init__(self, system):
        self.system = system
        self.obj = system.load_object
        mbs = system.mbs
        self._ltg = np.asarray(mbs.systemData.GetObjectLTGODE2(self.obj), dtype=np.int64)
        self._n = int(mbs.systemData.ODE2Size())
        acts = system.structure.actuators
        self._groups = []
        for (mb, bb), (idx, axis_local) in system._out["act_groups"].items():
            self._groups.append((mb, bb, idx, axis_local, system._out[f"act_m{mb}_{bb}"],
                                 system._out[f"act_b{mb}_{bb}"]))
        self._flexible = [isinstance(b, FlexibleBody) for b in system.structure.bodies]
        self.n_actuators = acts.n

    def generalized_force(self, q_total: np.ndarray, force: np.ndarray) -> np.ndarray:
        """(n_obj,) generalized forces of the axial forces ``force`` [N] (+ on the mirror) at ``q_total``."""
        sy = self.system
        r, a = sy.frames(q_total)
        q = np.zeros(self._n)
        for mb, bb, idx, axis_local, m_set, b_set in self._groups:
            u = force[idx]
            if not np.any(u):
                continue
            f_b = axis_local * u[:, None]           # force on the mirror, base frame (k, 3)
            f_glob = f_b @ a[bb].T
            f_m = f_glob @ a[mb]                     # the same force in the mirror frame
            self._add(q, q_total, mb, m_set, f_m, f_glob.sum(axis=0))
            self._add(q, q_total, bb, b_set, -f_b, -f_glob.sum(axis=0))
        return q[self._ltg]

    def _add(self, q, q_total, body, point_set, f_local, f_sum_global):
        h = self.system.bodies[body]
        _, x, psi = point_set
        coords = h.rigid_coords
        q[coords[:3]] += f_sum_global
        if psi is not None:
            zeta = q_total[h.modal_coords]
            x = x + (psi @ zeta).reshape(-1, 3)
            q[h.modal_coords] += psi.T @ f_local.ravel()
        q[coords[3:]] += local_g_matrix(q_total[coords[3:]]).T @ np.cross(x, f_local).sum(axis=0)

    def apply(self, force: np.ndarray, q_total: np.ndarray | None = None) -> None:
        """Write the generalized forces of ``force`` [N] at ``q_total`` (default: the current state)."""
        sy = self.system
        qt = sy.q_total() if q_total is None else q_total
        sy.mbs.SetObjectParameter(self.obj, "forceVector", self.generalized_force(qt, np.asarray(force, float)))
