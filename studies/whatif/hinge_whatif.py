r"""Hinge what-ifs on the Exudyn FFRF system: the linearized petal-hinge modes of a changed structure.

A what-if sets the petal hinges of the FFRF structure from the single-DOF estimate of a petal rotating rigidly
about its hinge line, with the inertia J booked by the deck (``hinge_inertia`` of ``components.h5``), as for
``model build --petal-hinge-hz``; no new finite-element run:

.. math:: k = (2\pi F)^2 J, \qquad c = 2\zeta\sqrt{kJ},

with F the target frequency [Hz] and ζ the target damping ratio [-] (the connector change itself is
:mod:`activemirror.studies.setup.hinges`). :func:`hinge_modes` gives the hinge modes of the Exudyn system
linearized at rest (:class:`HingeModes`): their frequencies, which fall below F as the hinge stiffness
approaches that of the back-plane and payload structure in series with it, and the damping ratio the hinge
dampers give them, :math:`\zeta_i = \varphi_i^T C_h \varphi_i / (2\omega_i\,\varphi_i^T M\varphi_i)`, with
their shapes and each hinge's relative motion in them.

The sweeps over these parameters, with closed-loop runs, are :mod:`.hinge_sweep`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from activemirror.exudyn_model.modes import joint_mode_shapes, strain_energy_shares
from activemirror.exudyn_model.plant import ExudynPlant, linearized_modes, linearized_system
from activemirror.studies.setup.hinges import HingeLines

__all__ = ["HingeModes", "hinge_modes"]

logger = logging.getLogger(__name__)


# ------------------------------------------------------------------------------------------ linear analysis
@dataclass(frozen=True)
class HingeModes:
    """The six petal-hinge modes of the linearized Exudyn system.

    Attributes
    ----------
    frequencies_hz : (6,) float64
        Undamped frequencies [Hz], ascending.
    damping_ratios : (6,) float64
        Damping ratio from the hinge dampers alone, φᵀC_hφ / (2ωφᵀMφ) [-] on the undamped modes (the bodies'
        modal damping, study §3, comes on top). A first-order (light-damping) value: exact for a single DOF,
        an estimate for ζ ≳ 0.3, where the hinge damper also couples the modes.
    hinge_share : (6,) float64
        Share of each mode's strain energy in the hinge joints [-].
    shapes : (n, 6) float64
        The mode shapes (ODE2 coordinates of the linearized system, columns).
    joint_motion : (6, n_h, 6) float64
        Relative motion of each hinge joint (``HingeLines.joints`` order; u [m], θ [rad] in the joint frame)
        per unit mode shape (:func:`~activemirror.exudyn_model.modes.joint_mode_shapes`).
    """

    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    hinge_share: np.ndarray
    shapes: np.ndarray
    joint_motion: np.ndarray


def _linearized(structure):
    plant = ExudynPlant(structure)
    return plant, linearized_system(plant.exu, plant.mbs, plant.stepper.simulation_settings)


def hinge_modes(structure, hinges: HingeLines, n_modes: int = 60) -> HingeModes:
    """Petal-hinge modes of ``structure`` linearized by Exudyn at rest (free floating).

    The lowest ``n_modes`` modes (:func:`~activemirror.exudyn_model.plant.linearized_modes`); the hinge modes are
    the six elastic ones with the largest strain-energy share in the hinge joints
    (:func:`~activemirror.exudyn_model.modes.strain_energy_shares`). The hinge dampers' matrix C_h is formed
    without a damping Jacobian: a ``RigidBodySpringDamper`` at rest is linear in its stiffness and damping
    matrices alike (force K·δ + D·δ̇ on the same relative motion δ), so C_h = K(hinge stiffness + hinge
    damping) − K(hinge stiffness), two Exudyn stiffness Jacobians.
    """
    plant, (m, k, c_ae) = _linearized(structure)
    w2, vec = linearized_modes(plant.exu, plant.mbs, plant.stepper.simulation_settings, n_modes,
                               matrices=(m, k, c_ae))
    f = np.sqrt(np.abs(w2)) / (2.0 * np.pi)
    names, shares = strain_energy_shares(plant, vec)
    cols = [names.index(f"joint:{j}") for j in hinges.joints]
    share = shares[:, cols].sum(axis=1)
    share[f < 0.05] = 0.0   # rigid-body modes
    n_petals = int(np.unique(hinges.petal).size)
    pick = np.sort(np.argsort(-share, kind="stable")[:n_petals])
    damp = {j.name: j.damping for j in structure.joints}
    if any(np.any(damp[name]) for name in hinges.joints):
        as_stiffness = structure
        for name in hinges.joints:
            j = next(x for x in structure.joints if x.name == name)
            as_stiffness = as_stiffness.with_joint(name, stiffness=j.stiffness + j.damping)
        _, (_, k_plus, _) = _linearized(as_stiffness)
        c_h = k_plus - k
        phi = vec[:, pick]
        zeta = np.einsum("ij,ij->j", phi, c_h @ phi) / (2 * 2 * np.pi * f[pick] * np.einsum("ij,ij->j", phi, m @ phi))
    else:
        zeta = np.zeros(pick.size)
    hinge_rows = [[j.name for j in structure.joints].index(name) for name in hinges.joints]
    motion = joint_mode_shapes(plant, vec[:, pick])[:, hinge_rows]
    return HingeModes(f[pick], zeta, share[pick], vec[:, pick], motion)
