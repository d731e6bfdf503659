"""Plain containers for what Nastran result files hold, as read by :mod:`.op2`, :mod:`.f06`, :mod:`.op4`.

Point-based arrays follow the Nastran G-set convention: points sorted by external id, GRIDs with six
components (T1 T2 T3 R1 R2 R3, in each grid's output (CD) frame unless ``frame == "basic"``), SPOINTs with one
(stored in column 0 of the six).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

__all__ = ["POINT_GRID", "POINT_SPOINT", "ModalResult", "StaticResult", "LabeledMatrix"]

logger = logging.getLogger(__name__)

POINT_GRID = 1
POINT_SPOINT = 2


@dataclass(frozen=True)
class ModalResult:
    """Real normal modes.

    Attributes
    ----------
    eigenvalues : (n_modes,) float64
        ω² [rad²/s²]; slightly negative values are rigid-body modes.
    point_ids : (n_points,) int64
        External ids, ascending.
    point_types : (n_points,) int8
        :data:`POINT_GRID` or :data:`POINT_SPOINT`.
    shapes : (n_modes, n_points, 6) float64
        Mode shapes; SPOINT values in column 0, other columns zero.
    normalization : {"mass", "max", "unknown"}
        How the shapes are scaled: unit generalized mass, unit largest component, or not determinable
        from the file alone.
    generalized_mass : (n_modes,) float64 or None
        From LAMA or the F06 table when the file has it.
    frame : {"cd", "basic"}
        Output frame of the grid components (OUGV1 = each grid's CD frame, BOUGV1 = basic).
    source : str
        File the data came from.
    """

    eigenvalues: np.ndarray
    point_ids: np.ndarray
    point_types: np.ndarray
    shapes: np.ndarray
    normalization: str
    generalized_mass: np.ndarray | None
    frame: str
    source: str

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Natural frequencies f = √|ω²| / 2π [Hz] (rigid-body modes give ≈ 0)."""
        return np.sqrt(np.abs(self.eigenvalues)) / (2.0 * np.pi)


@dataclass(frozen=True)
class StaticResult:
    """Static displacements of several subcases (e.g. influence functions of unit loads).

    Attributes
    ----------
    subcase_ids : (n_subcases,) int64
    point_ids, point_types : as in :class:`ModalResult`
    displacements : (n_subcases, n_points, 6) float64 [m, rad]
    frame : {"cd", "basic"}
    source : str
    """

    subcase_ids: np.ndarray
    point_ids: np.ndarray
    point_types: np.ndarray
    displacements: np.ndarray
    frame: str
    source: str


@dataclass(frozen=True)
class LabeledMatrix:
    """A matrix with Nastran DOF labels.

    Attributes
    ----------
    matrix : ndarray or scipy.sparse matrix
    row_labels, col_labels : (n, 2) int64 or None
        (point id, component) per row/column, component 0 for SPOINTs; None when the file carries none (OP4).
    form : int
        Nastran matrix form (1 square, 2 rectangular, 6 symmetric, 9 DMIG rectangular).
    name : str
    """

    matrix: object
    row_labels: np.ndarray | None
    col_labels: np.ndarray | None
    form: int
    name: str
