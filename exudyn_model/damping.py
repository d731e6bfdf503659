r"""System modal damping of the FFRF structure: the FE model's damping ratio on every elastic system mode.

The FE modal model damps every mode by ζ (study §3); FFRF bodies damped on their own modes leave the system
modes that live in the joints and actuator paths almost undamped. :func:`system_damping` gives the structure

.. math:: C = \beta K + M\Phi\,\mathrm{diag}\big(2\zeta\omega_i(1 - \omega_i/\omega_c)\big)\,\Phi^TM,
          \qquad \beta = 2\zeta/\omega_c,

with M, K of :func:`~.structure.linearized_matrices` and Φ, ω_i its mass-normalised undamped elastic modes
below the cut-off ω_c. Then :math:`\Phi^TC\Phi = \mathrm{diag}(2\zeta\omega_i)` exactly (K-orthogonality), and
every mode above ω_c keeps the stiffness-proportional tail, ζω/ω_c ≥ ζ. The tail βK is element by element
(bodies βK_ff, joints βK_j, actuator paths βk); the modal part is one system-level damper
(:attr:`~.structure.Structure.modal_damping`, :mod:`.modal_damper` in the Exudyn system). Rigid-body
motion is not damped (Φ is M-orthogonal to it, K annihilates it). The joint and path dampers the structure
already has (a what-if's) are added on top. Method and limits: ``docs/design/system-damping.md``.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
import scipy.linalg as sla

from activemirror.errors import ConfigError
from activemirror.exudyn_model.bodies import FlexibleBody
from activemirror.exudyn_model.plant import massive_basis
from activemirror.exudyn_model.structure import (
    Structure,
    actuator_frame,
    actuator_motion,
    held_coordinates,
    joint_motion,
    linearized_matrices,
    rigid_joint_rows,
)

__all__ = ["system_damping", "undamped_modes", "damping_matrix", "SYSTEM_DAMPING_CUTOFF_HZ", "RIGID_HZ"]

logger = logging.getLogger(__name__)

#: Default cut-off of the system modal damping [Hz]: the FE modal model's cut-off (study §3).
SYSTEM_DAMPING_CUTOFF_HZ = 1000.0
#: Modes below this are rigid-body modes [Hz] (the reference model's lowest elastic mode is near 0.5 Hz).
RIGID_HZ = 0.05
_SHIFT = -1.0


def undamped_modes(mass: np.ndarray, stiffness: np.ndarray, cutoff_hz: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Elastic undamped modes (ω [rad/s] ascending, mass-normalised Φ) of (K, M) between :data:`RIGID_HZ` and
    ``cutoff_hz``.

    Solved as :math:`M\varphi = \mu(K - \sigma M)\varphi` with σ < 0, so that the right-hand matrix is
    positive definite also where M is only semi-definite (massless combinations); :math:`\omega^2 = \sigma + 1/\mu`.
    """
    mu_min = 1.0 / ((2 * np.pi * cutoff_hz) ** 2 - _SHIFT)
    mu, phi = sla.eigh(mass, stiffness - _SHIFT * mass, subset_by_value=(mu_min, np.inf))
    w2 = _SHIFT + 1.0 / mu
    keep = w2 > (2 * np.pi * RIGID_HZ) ** 2
    phi = phi[:, keep] / np.sqrt(np.einsum("ij,ij->j", phi[:, keep], mass @ phi[:, keep]))
    order = np.argsort(w2[keep])
    return np.sqrt(w2[keep][order]), phi[:, order]


def system_damping(structure: Structure, zeta: float, *, cutoff_hz: float = SYSTEM_DAMPING_CUTOFF_HZ) -> Structure:
    """Copy of ``structure`` with the damping of the module docstring: ratio ``zeta`` on every elastic system
    mode below ``cutoff_hz``; the joint and path dampers it already has are added on top, the bodies' own
    damping is replaced.

    Parameters
    ----------
    structure : Structure
    zeta : float
        Modal damping ratio [-] (study §3: 0.005).
    cutoff_hz : float
        ω_c / 2π [Hz].

    Raises
    ------
    ConfigError
        For a negative ``zeta`` or a non-positive ``cutoff_hz``.
    """
    if not zeta >= 0 or not cutoff_hz > 0:
        raise ConfigError(f"system damping: zeta = {zeta!r} must be >= 0 and cutoff_hz = {cutoff_hz!r} Hz > 0")
    m, k, blocks = linearized_matrices(structure)
    held = held_coordinates(structure, blocks)
    free = np.setdiff1d(np.arange(m.shape[0]), held)
    basis = np.eye(m.shape[0])[:, free]
    g = rigid_joint_rows(structure, blocks)[:, free]
    if g.shape[0]:          # rigid joints (RBE2s between bodies): modes in the null space of their constraints
        basis = basis @ sla.null_space(g)
    basis = basis @ massive_basis(basis.T @ m @ basis, basis.T @ k @ basis)   # no direction without mass
    w, phi = undamped_modes(basis.T @ m @ basis, basis.T @ k @ basis, cutoff_hz)
    wc = 2 * np.pi * cutoff_hz
    beta = 2 * zeta / wc
    u = m @ (basis @ phi)
    u[held] = 0.0
    if w.size:
        logger.info("system damping: ζ = %g on %d elastic modes from %.3g to %.4g Hz, stiffness-proportional above "
                    "%.0f Hz", zeta, w.size, w[0] / 2 / np.pi, w[-1] / 2 / np.pi, cutoff_hz)
    bodies = tuple(replace(b, damping_reduced=beta * np.asarray(b.stiffness_reduced, float))
                   if isinstance(b, FlexibleBody) else b for b in structure.bodies)
    joints = tuple(j.with_(damping=np.asarray(j.damping, float) + beta * np.asarray(j.stiffness, float))
                   for j in structure.joints)
    acts = structure.actuators
    c_t, c_a = acts.damping_of()
    acts = acts.with_(c_transverse=c_t + beta * acts.k_transverse, c_axial=c_a + beta * acts.k_axial)
    modal = (u, 2 * zeta * w * (1.0 - w / wc)) if w.size and zeta > 0 else ()
    return structure.with_(bodies=bodies, joints=joints, actuators=acts, modal_damping=modal)


def damping_matrix(structure: Structure) -> np.ndarray:
    """Damping matrix at rest [N·s/m …] on the coordinates of :func:`~.structure.linearized_matrices`: the
    bodies' ``damping_reduced``, each joint's damper on its relative motion, each actuator path's transverse and
    axial dampers and :attr:`~.structure.Structure.modal_damping` (numpy, as the stiffness there)."""
    sizes = [6 + b.n_modes for b in structure.bodies]
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    blocks = [slice(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:], strict=True)]
    c = np.zeros((starts[-1], starts[-1]))
    for b, body in enumerate(structure.bodies):
        if isinstance(body, FlexibleBody) and body.n_modes:
            c[starts[b] + 6:starts[b + 1], starts[b] + 6:starts[b + 1]] += body.damping_reduced
    for j in structure.joints:
        if np.any(j.damping):
            g = joint_motion(structure, j, blocks)
            c += g.T @ np.asarray(j.damping, float) @ g
    acts = structure.actuators
    c_t, c_a = acts.damping_of()
    for i in np.flatnonzero((c_t > 0) | (c_a > 0)):
        f = actuator_frame(acts.axis[i])
        g = actuator_motion(structure, int(i), blocks)
        c += g.T @ (f @ np.diag([c_t[i], c_t[i], c_a[i]]) @ f.T) @ g
    if structure.modal_damping:
        u, coef = structure.modal_damping
        c += (np.asarray(u, float) * np.asarray(coef, float)) @ np.asarray(u, float).T
    return 0.5 * (c + c.T)
