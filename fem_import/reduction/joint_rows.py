r"""Joint relative motions as output rows of the modal model: mode-shape rows of each joint's two grids.

A joint joins grid a and grid b at a point p with frame F (columns, basic). Each grid's motion is carried
rigidly to the point, :math:`u_p = u_g + \theta_g \times (p - x_g)`, and the joint's relative motion is

.. math:: \delta = \begin{bmatrix} F^T & 0 \\ 0 & F^T \end{bmatrix}
          \begin{Bmatrix} u_{p,b} - u_{p,a} \\ \theta_b - \theta_a \end{Bmatrix},

so that with the kept mass-normalised shapes (:func:`~.modal.select_modes`) the rows are linear in the modal
coordinates, :math:`\delta = C_j q` — the same six components as a CBUSH-like two-node spring in its frame
(the FFRF plant's ``Joint``). A row that needs a grid component no FE mode moves (e.g. a shell grid's
drilling rotation without stiffness) is not known from the modes and is NaN.
"""

from __future__ import annotations

import logging

import numpy as np

from activemirror.errors import ConfigError
from activemirror.fem_import.reduction.modal import DEFAULT_CUTOFF_HZ, select_modes

__all__ = ["joint_rows"]

logger = logging.getLogger(__name__)

#: Weight of an absent grid component above which a joint row is not measured (NaN).
_UNKNOWN_TOL = 1e-12


def joint_rows(fe, grids_a, grids_b, points, frames, *, cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> np.ndarray:
    """(6·n_j, n_m) rows δ = C_j q of the modal model of ``fe`` at ``cutoff_hz`` (module docstring).

    Parameters
    ----------
    fe : FEModel
        With the modes the modal model is built from.
    grids_a, grids_b : (n_j,) int
        The two grids of each joint.
    points : (n_j, 3) float
        Joint points, basic [m].
    frames : (n_j, 3, 3) float
        Joint frames (columns, basic).
    cutoff_hz : float
        The modal model's cut-off [Hz] (the columns follow its modes).

    Raises
    ------
    ConfigError
        If a grid is not in the model or the shapes do not agree.
    """
    grids_a, grids_b = np.asarray(grids_a, np.int64), np.asarray(grids_b, np.int64)
    missing = sorted(set(np.r_[grids_a, grids_b].tolist()) - set(fe.grid_ids.tolist()))
    if missing:
        raise ConfigError(f"joint grids {missing[:8]} are not in model {fe.name!r}")
    points, frames = np.asarray(points, float).reshape(-1, 3), np.asarray(frames, float).reshape(-1, 3, 3)
    if not grids_a.size == grids_b.size == points.shape[0] == frames.shape[0]:
        raise ConfigError(f"{grids_a.size} and {grids_b.size} joint grids, {points.shape[0]} points and "
                          f"{frames.shape[0]} frames: give one of each per joint")
    shapes = select_modes(fe, cutoff_hz=cutoff_hz).grid_shapes  # (n_m, n_g, 6)
    absent = ~np.any(fe.modes.grid_shapes != 0.0, axis=0)        # (n_g, 6) components no FE mode moves
    rows = np.zeros((grids_a.size, 6, shapes.shape[0]))
    unknown = np.zeros((grids_a.size, 6))
    for sign, grids in ((-1.0, grids_a), (1.0, grids_b)):
        idx = fe.grid_index(grids)
        s = shapes[:, idx, :]                                   # (n_m, n_j, 6)
        arm = points - fe.grid_xyz[idx]                         # (n_j, 3)
        u = s[:, :, :3] + np.cross(s[:, :, 3:], arm[None])      # point motion, basic
        rows[:, :3] += sign * np.einsum("jkc,mjk->jcm", frames, u)
        rows[:, 3:] += sign * np.einsum("jkc,mjk->jcm", frames, s[:, :, 3:])
        miss_t, miss_r = absent[idx, :3].astype(float), absent[idx, 3:].astype(float)
        lever = np.abs(np.cross(np.eye(3)[None, :, :], arm[:, None, :]))      # |S(arm)| columns
        unknown[:, :3] += np.einsum("jkc,jk->jc", np.abs(frames), miss_t + np.einsum("jik,ji->jk", lever, miss_r))
        unknown[:, 3:] += np.einsum("jkc,jk->jc", np.abs(frames), miss_r)
    rows[unknown > _UNKNOWN_TOL] = np.nan
    if np.any(unknown > _UNKNOWN_TOL):
        logger.warning("model %r: joints %s read a grid component that no FE mode moves (e.g. a drilling rotation "
                       "without stiffness); their rows are NaN there", fe.name,
                       np.flatnonzero(np.any(unknown > _UNKNOWN_TOL, axis=1)).tolist()[:8])
    return rows.reshape(-1, shapes.shape[0])
