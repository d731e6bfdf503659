r"""The attitude channel of the reduced models: angles read, and torques spread, over a rigid patch of the bus.

The attitude angles are rotations about the attitude axes of the FE mass properties
(:func:`~activemirror.fem_import.model.attitude_axes`, columns :math:`A`). They are read as the least-squares
rigid rotation of the bus grids' translations (an RBE3-like patch of equal weights w about its centroid c),

.. math:: \theta = A^T J_w^{-1} \sum_i w_i\, r_i \times u_i, \qquad
          J_w = \sum_i w_i (r_i^T r_i\, 1 - r_i r_i^T), \quad r_i = x_i - c,

and the torque :math:`\tau` about the attitude axes acts as the transposed map, forces
:math:`f_i = w_i\, (J_w^{-1} A\tau) \times r_i` on the same grids: no net force, moment :math:`A\tau`, and
collocated with the angles (B = Cᵀ). A rigid rotation of the patch reads exactly, and no single grid's local
compliance enters. The patch is the bus grid's component (``FEModel.grid_component``) less the grids that do not
move with it (held by an SPC, or absent from the matrix set, as a dummy grid); a model without one,
or whose component's grids are collinear, reads the bus grid's own rotations about the attitude axes; a free
model without a bus grid reads the mean-axis rigid rotation (:func:`mean_axis_map`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from activemirror.fem_import.model import attitude_axes

__all__ = ["AttitudePatch", "attitude_patch", "inertia_about_cg", "mean_axis_map"]

logger = logging.getLogger(__name__)

#: Smallest eigenvalue of the patch's J_w relative to its largest for the patch to read all three rotations.
_PATCH_RCOND = 1e-6


@dataclass(frozen=True)
class AttitudePatch:
    """Where and about which axes the attitude of a reduced model is read and its torque acts.

    Attributes
    ----------
    grid_ids : (n_p,) int64
        The patch's grids (the bus component), or the bus grid alone.
    gain : (3, 6·n_p) float64
        θ [rad] about the attitude axes per basic motion T1 T2 T3 R1 R2 R3 of each patch grid; its transpose
        maps a torque [N·m] about the attitude axes to forces [N] and moments [N·m] on the grids.
    axes : (3, 3) float64
        Attitude axes (columns, basic).
    moments : (3,) float64
        Moment of inertia about each attitude axis [kg·m²].
    """

    grid_ids: np.ndarray
    gain: np.ndarray
    axes: np.ndarray
    moments: np.ndarray


def attitude_patch(fe, bus_grid: int, inertia: np.ndarray, *, exclude=None) -> AttitudePatch:
    """The attitude patch of ``fe`` around ``bus_grid`` (see the module docstring).

    Parameters
    ----------
    fe : FEModel
        Geometry and component map.
    bus_grid : int
        A grid of the bus.
    inertia : (3, 3) array_like
        Inertia tensor about the centre of mass, basic [kg·m²] (the attitude axes).
    exclude : sequence of int, optional
        Grids left out of the patch: those held in all six components or without DOFs in the matrix set (a
        held grid reads zero, so a rigid rotation of the patch would not read exactly).
    """
    moments, axes = attitude_axes(inertia)
    comp = int(fe.grid_component[fe.grid_index(bus_grid)[0]])
    grids = fe.grid_ids[fe.grid_component == comp] if comp >= 0 else np.array([bus_grid])
    if exclude is not None and comp >= 0:
        grids = grids[~np.isin(grids, np.asarray(exclude, dtype=np.int64))]
    x = fe.grid_xyz[fe.grid_index(grids)]
    r = x - x.mean(axis=0)
    jw = (np.einsum("ij,ij->i", r, r)[:, None, None] * np.eye(3) - np.einsum("ij,ik->ijk", r, r)).sum(axis=0)
    ev = np.linalg.eigvalsh(jw) if grids.size >= 3 else np.zeros(3)
    if ev.min() <= _PATCH_RCOND * max(ev.max(), np.finfo(float).tiny):
        logger.info("model %r: attitude read at bus grid %d alone (no patch of non-collinear bus grids)",
                    fe.name, bus_grid)
        gain = np.zeros((3, 6))
        gain[:, 3:] = axes.T
        return AttitudePatch(np.array([int(bus_grid)], dtype=np.int64), gain, axes, moments)
    skew = np.zeros((r.shape[0], 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -r[:, 2], r[:, 1], -r[:, 0]
    skew -= skew.transpose(0, 2, 1)
    per_grid = np.einsum("ab,bc,gcd->gad", axes.T, np.linalg.inv(jw), skew)  # Aᵀ J_w⁻¹ S(r_i)
    gain = np.zeros((3, r.shape[0], 6))
    gain[:, :, :3] = per_grid.transpose(1, 0, 2)
    return AttitudePatch(np.asarray(grids, dtype=np.int64), gain.reshape(3, -1), axes, moments)


def inertia_about_cg(rigid_mass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass [m] and inertia about it [kg·m²] from the 6×6 rigid-body mass RᵀMR of the geometric
    fields about the origin (translations, then rotations about basic x, y, z): c from the
    translation–rotation block, ``J_c = J_0 + m S(c)²``."""
    mrr = 0.5 * (rigid_mass + rigid_mass.T)
    mass = float(np.trace(mrr[:3, :3]) / 3.0)
    cg = np.array([mrr[1, 5], mrr[2, 3], mrr[0, 4]]) / mass
    sc = np.array([[0, -cg[2], cg[1]], [cg[2], 0, -cg[0]], [-cg[1], cg[0], 0]])
    return cg, mrr[3:, 3:] + mass * sc @ sc


def mean_axis_map(rotations: np.ndarray, mass, inertia: np.ndarray) -> np.ndarray:
    """(3, n) attitude angles about the attitude axes as the mean-axis rigid rotation of a free model,
    θ = Aᵀ J_c⁻¹ R_cᵀ M x, with ``rotations`` R_c (n, 3) the rigid rotation fields about the centre of mass and
    M the mass matrix (n, n). Exact for rigid motions (R_cᵀMR_c = J_c, translations mass-orthogonal); its
    transpose is the torque as the inertial load M R_c J_c⁻¹ A τ, which does no work on any elastic mode."""
    axes = attitude_axes(inertia)[1]
    jc = rotations.T @ (mass @ rotations)
    return axes.T @ np.linalg.solve(0.5 * (jc + jc.T), np.asarray(mass @ rotations).T)
