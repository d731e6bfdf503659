r"""Petal-hinge connector what-ifs on the FFRF structure: the single-DOF estimate, the hinge joints, the change.

The petal hinges (study §2) are two joints per petal whose rotational stiffness block is
:math:`\tfrac{k}{2}\,t t^T` about the hinge axis t (joint frame). A what-if replaces it by
:math:`\tfrac{k'}{2}\,t t^T` and adds the damper :math:`\tfrac{c}{2}\,t t^T` (:func:`with_hinges`), with k' and c
from the single-DOF estimate of a rigid petal of inertia J about its hinge line:

.. math:: k = (2\pi F)^2 J, \qquad c = 2\zeta\sqrt{kJ}.

Parts: the single-DOF relations (``single_dof_*``); :class:`HingeLines` and :func:`hinge_lines` /
:func:`hinge_lines_of` (the hinge joints of a structure); :func:`with_hinges`; :class:`HingePoint` (F, ζ) and
:class:`HingeChange`; :class:`JointChange`, the same what-if on any named joint
(:mod:`activemirror.exudyn_model.joints`), and :class:`StructureChanges`, several in a row: the picklable
``Structure -> Structure`` that a study's ``structure`` section applies (:func:`~.plants.structure_change_of`).
The linearized hinge modes are :mod:`~activemirror.studies.whatif.hinge_whatif`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from activemirror.errors import ConfigError
from activemirror.exudyn_model.joints import joint_line, with_joint_line
from activemirror.fem_import.reference.components import COMPONENTS_FILE, load_components

__all__ = ["HingeLines", "HingePoint", "HingeChange", "JointChange", "StructureChanges", "PETAL_HINGES",
           "hinge_lines", "hinge_lines_of", "with_hinges",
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



#: The name of the reference model's petal hinges in ``structure.joints``.
PETAL_HINGES = "petal_hinges"


@dataclass(frozen=True)
class HingePoint:
    """One what-if: the single-DOF target frequency F [Hz] (None: the model's hinges) and damping ratio ζ [-];
    or ``stiffness_scale``, a factor on the model's hinge stiffness instead of F."""

    stiffness_hz: float | None = None
    damping_ratio: float = 0.0
    stiffness_scale: float | None = None

    def __post_init__(self):
        if self.stiffness_hz is not None and not 0.5 <= self.stiffness_hz <= 200.0:
            raise ConfigError(f"--stiffness-hz {self.stiffness_hz}: allowed 0.5 … 200 Hz")
        if not 0.0 <= self.damping_ratio <= 2.0:
            raise ConfigError(f"--damping-ratio {self.damping_ratio}: allowed 0 … 2 (single-DOF damping ratio)")

    def connector(self, hinges: HingeLines) -> tuple[float, float]:
        """(k [N·m/rad], c [N·m·s/rad]) per petal hinge line."""
        k = (hinges.stiffness_nm_per_rad * (self.stiffness_scale or 1.0) if self.stiffness_hz is None
             else single_dof_stiffness(self.stiffness_hz, hinges.inertia_kgm2))
        return k, single_dof_damping(self.damping_ratio, k, hinges.inertia_kgm2)


@dataclass(frozen=True)
class HingeChange:
    """``Structure -> Structure``: the petal hinges of a reference model's FFRF structure set to ``point``, the
    hinge lines read from ``model_dir``'s ``components.h5`` — a ``structure_change`` for
    :func:`~.plants.exudyn_plant` / :func:`~.plants.study_plant` (picklable, for Dask workers)."""

    point: HingePoint
    model_dir: str

    def __call__(self, structure):
        hinges = hinge_lines_of(self.model_dir, structure)
        k, c = self.point.connector(hinges)
        return with_hinges(structure, hinges, k, c)


@dataclass(frozen=True)
class JointChange:
    """``Structure -> Structure``: the named joint ``name`` (:func:`~activemirror.exudyn_model.joints.joint_line`)
    at the single-DOF frequency ``stiffness_hz`` [Hz] or times ``stiffness_scale``, with the single-DOF damping
    ratio ``damping_ratio`` of a rotational damper about its axis (picklable, for Dask workers)."""

    name: str
    stiffness_hz: float | None = None
    stiffness_scale: float | None = None
    damping_ratio: float = 0.0

    def __call__(self, structure):
        line = joint_line(structure, self.name)
        if (self.stiffness_hz is not None or self.damping_ratio) and line.inertia_kgm2 is None:
            raise ConfigError(f"structure.joints.{self.name}: the single-DOF estimate does not apply to this joint "
                              f"({line.no_estimate}); set stiffness_scale instead of stiffness_hz and damping_ratio")
        if self.stiffness_hz is not None:
            k = single_dof_stiffness(self.stiffness_hz, line.inertia_kgm2)
        else:
            k = line.stiffness_nm_per_rad * (self.stiffness_scale or 1.0)
        c = single_dof_damping(self.damping_ratio, k, line.inertia_kgm2) if self.damping_ratio else 0.0
        logger.info("joint %r: k = %.4g N·m/rad, c = %.4g N·m·s/rad about %s", self.name, k, c,
                    np.round(line.axis, 6).tolist())
        return with_joint_line(structure, line, k if self.stiffness_hz is not None else None, c,
                               stiffness_scale=self.stiffness_scale)


@dataclass(frozen=True)
class StructureChanges:
    """``Structure -> Structure``: the ``changes`` applied one after the other (picklable)."""

    changes: tuple

    def __call__(self, structure):
        for change in self.changes:
            structure = change(structure)
        return structure
