r"""Hinge what-ifs on the Exudyn FFRF system (issue 9): stiffer petal hinges and hinge dampers as connector
parameters, no new finite-element run.

The reference satellite's petal hinges (study §2) are two CBUSHes per petal, each carrying half the petal's
rotational hinge stiffness about the hinge axis t (the tangent at the petal's centre azimuth); in the FFRF
:class:`~activemirror.exudyn_model.Structure` they are two :class:`~activemirror.exudyn_model.Joint` per petal
whose rotational stiffness block is :math:`\tfrac{k}{2}\,t t^T` (joint frame). A what-if replaces that block
by :math:`\tfrac{k'}{2}\,t t^T` and adds the rotational damper :math:`\tfrac{c}{2}\,t t^T` (:func:`with_hinges`),
so the petal carries k' [N·m/rad] and c [N·m·s/rad] in all.

The swept parameters are those of the single-DOF estimate of a petal rotating rigidly about its hinge line
with the inertia J booked by the deck (``hinge_inertia`` of ``components.h5``), as for ``model build
--petal-hinge-hz``:

.. math:: k = (2\pi F)^2 J, \qquad c = 2\zeta\sqrt{kJ} \qquad (\text{so } F = \sqrt{k/J}/2\pi,\;
          \zeta = c / (2\sqrt{kJ})),

with F the target frequency [Hz] and ζ the target damping ratio [-]. Every point reports the linearized
hinge modes of the Exudyn system (:func:`hinge_modes`): their frequencies (which fall below F as the hinge
stiffness approaches that of the back-plane and payload structure in series with it) and the damping ratio
the hinge dampers give them, :math:`\zeta_i = \varphi_i^T C_h \varphi_i / (2\omega_i\,\varphi_i^T M\varphi_i)`.

The sweeps over these parameters, with closed-loop runs, are :mod:`.hinge_sweep`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from activemirror.errors import ConfigError

__all__ = ["HingeLines", "HingeModes", "hinge_lines", "hinge_lines_of", "with_hinges", "hinge_modes",
           "single_dof_stiffness", "single_dof_frequency", "single_dof_damping", "single_dof_damping_ratio"]

logger = logging.getLogger(__name__)

#: Rotational stiffness below this share of a joint's largest rotational eigenvalue counts as zero.
_RANK_TOL = 1e-9


# ------------------------------------------------------------------------------------------ single-DOF estimate
def single_dof_stiffness(frequency_hz: float, inertia_kgm2: float) -> float:
    """Hinge stiffness k = (2πF)²J [N·m/rad] of a rigid petal (inertia J [kg·m²]) at frequency F [Hz].

    >>> round(single_dof_stiffness(6.0, 6.268667531419815), 1)
    8909.2
    """
    return float((2.0 * np.pi * frequency_hz) ** 2 * inertia_kgm2)


def single_dof_frequency(stiffness_nm_per_rad: float, inertia_kgm2: float) -> float:
    """F = √(k/J)/2π [Hz]."""
    return float(np.sqrt(stiffness_nm_per_rad / inertia_kgm2) / (2.0 * np.pi))


def single_dof_damping(ratio: float, stiffness_nm_per_rad: float, inertia_kgm2: float) -> float:
    """Hinge damping c = 2ζ√(kJ) [N·m·s/rad] for the damping ratio ζ of the single-DOF petal."""
    return float(2.0 * ratio * np.sqrt(stiffness_nm_per_rad * inertia_kgm2))


def single_dof_damping_ratio(damping_nms_per_rad: float, stiffness_nm_per_rad: float, inertia_kgm2: float) -> float:
    """ζ = c / (2√(kJ)) [-]."""
    return float(damping_nms_per_rad / (2.0 * np.sqrt(stiffness_nm_per_rad * inertia_kgm2)))


# ------------------------------------------------------------------------------------------ the hinge joints
@dataclass(frozen=True)
class HingeLines:
    """The petal hinges of a reference Structure.

    Attributes
    ----------
    joints : tuple of str
        Names of the hinge joints (two per petal).
    petal : (n,) int64
        Petal index 1…6 of each joint.
    axis : (n, 3) float64
        Unit hinge axis of each joint in its joint frame.
    stiffness_nm_per_rad : float
        Rotational stiffness of one petal's hinge line in the structure (sum over its joints) [N·m/rad].
    inertia_kgm2 : float
        Petal inertia about its hinge line booked by the deck (single-DOF estimate) [kg·m²].
    """

    joints: tuple
    petal: np.ndarray
    axis: np.ndarray
    stiffness_nm_per_rad: float
    inertia_kgm2: float


def _joint_grids(structure, joint) -> set:
    return {int(structure.bodies[joint.body_a].grid_ids[joint.node_a]),
            int(structure.bodies[joint.body_b].grid_ids[joint.node_b])}


def _hinge_axis(joint) -> tuple[np.ndarray, float]:
    """(unit axis, stiffness) of the rank-1 rotational stiffness block of a hinge joint (joint frame)."""
    w, v = np.linalg.eigh(0.5 * (joint.stiffness[3:, 3:] + joint.stiffness[3:, 3:].T))
    if not w[-1] > 0 or np.abs(w[:2]).max() > _RANK_TOL * w[-1] or np.abs(joint.stiffness[:3, 3:]).max() > 0:
        raise ConfigError(f"joint {joint.name!r}: not a hinge (its rotational stiffness {np.round(w, 3).tolist()} "
                          "N·m/rad should be one positive value about the hinge axis, uncoupled from translation)")
    return v[:, -1], float(w[-1])


def hinge_lines(structure, hinge_pairs, inertia_kgm2: float, hinge_petal=None) -> HingeLines:
    """The hinge joints of ``structure`` given the deck's hinge grid pairs.

    Parameters
    ----------
    structure : Structure
        E.g. :func:`~activemirror.exudyn_model.from_fe.structure_from_reference`.
    hinge_pairs : (n, 2) int
        (central-side grid, petal-side grid) of each hinge CBUSH (``components.h5: interfaces/hinges``).
    inertia_kgm2 : float
        Petal inertia about its hinge line [kg·m²] (``components.h5`` attribute ``hinge_inertia``).
    hinge_petal : (n,) int, optional
        Petal index of each pair (default: two consecutive pairs per petal, 1…6).

    Raises
    ------
    ConfigError
        If a pair has no joint, a joint is not a rank-1 rotational spring, or the petals differ in stiffness.
    """
    pairs = np.asarray(hinge_pairs, dtype=np.int64).reshape(-1, 2)
    petal = (np.repeat(np.arange(1, pairs.shape[0] // 2 + 1), 2) if hinge_petal is None
             else np.asarray(hinge_petal, dtype=np.int64))
    by_grids = {frozenset(_joint_grids(structure, j)): j for j in structure.joints}
    names, axes, per_petal = [], [], {}
    for (g_c, g_p), k in zip(pairs, petal, strict=True):
        joint = by_grids.get(frozenset((int(g_c), int(g_p))))
        if joint is None:
            raise ConfigError(f"hinge grids {int(g_c)}-{int(g_p)} (petal {int(k)}): no joint of the structure "
                              "joins them; is this the structure of the same reference model?")
        axis, k_joint = _hinge_axis(joint)
        names.append(joint.name)
        axes.append(axis)
        per_petal[int(k)] = per_petal.get(int(k), 0.0) + k_joint
    values = np.array(list(per_petal.values()))
    if np.ptp(values) > 1e-6 * values.max():
        raise ConfigError(f"the petal hinge lines differ in stiffness ({values.tolist()} N·m/rad); one value expected")
    return HingeLines(tuple(names), petal, np.array(axes), float(values.mean()), float(inertia_kgm2))


def hinge_lines_of(model_dir, structure) -> HingeLines:
    """:func:`hinge_lines` from the ``components.h5`` of a built reference model folder."""
    from activemirror.fem_import.reference.components import COMPONENTS_FILE, load_components  # noqa: PLC0415

    data = load_components(Path(model_dir) / COMPONENTS_FILE)
    return hinge_lines(structure, data["hinges"], float(data["attrs"]["hinge_inertia"]))


def with_hinges(structure, hinges: HingeLines, stiffness_nm_per_rad: float | None = None,
                damping_nms_per_rad: float = 0.0):
    r"""Copy of ``structure`` with every petal hinge line at ``stiffness_nm_per_rad`` (None: unchanged) and a
    rotational damper ``damping_nms_per_rad`` about the hinge axis, split equally over the petal's joints.

    Only the hinge-axis rotation terms change (:math:`K_{rr} + (k'/n - t^TK_{rr}t)\,tt^T`,
    :math:`D_{rr} + (c/n - t^TD_{rr}t)\,tt^T` with n joints per petal); the translational and the other
    rotational terms of each joint stay as the FE model has them.
    """
    if stiffness_nm_per_rad is not None and not stiffness_nm_per_rad > 0:
        raise ConfigError(f"hinge stiffness {stiffness_nm_per_rad} N·m/rad must be > 0")
    if not damping_nms_per_rad >= 0:
        raise ConfigError(f"hinge damping {damping_nms_per_rad} N·m·s/rad must be >= 0")
    count = {int(k): int(np.sum(hinges.petal == k)) for k in np.unique(hinges.petal)}
    joints = {j.name: j for j in structure.joints}
    for name, k, t in zip(hinges.joints, hinges.petal, hinges.axis, strict=True):
        j = joints[name]
        tt = np.zeros((6, 6))
        tt[3:, 3:] = np.outer(t, t)
        stiff, damp = np.array(j.stiffness, float), np.array(j.damping, float)
        if stiffness_nm_per_rad is not None:
            stiff += (stiffness_nm_per_rad / count[int(k)] - t @ stiff[3:, 3:] @ t) * tt
        damp += (damping_nms_per_rad / count[int(k)] - t @ damp[3:, 3:] @ t) * tt
        structure = structure.with_joint(name, stiffness=stiff, damping=damp)
    return structure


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
    """

    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    hinge_share: np.ndarray


def _linearized(structure):
    from activemirror.exudyn_model.plant import ExudynPlant, linearized_system  # noqa: PLC0415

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
    from activemirror.exudyn_model.modes import strain_energy_shares  # noqa: PLC0415
    from activemirror.exudyn_model.plant import linearized_modes  # noqa: PLC0415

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
    return HingeModes(f[pick], zeta, share[pick])
