"""Flat rectangular CQUAD4 plate decks for solver verification (NAFEMS FV12 and FV16).

The plate lies in the basic x-y plane with one corner at the origin; grids are numbered row by row,
``id = 1 + i + j (n_x + 1)`` for column ``i`` (along x) and row ``j`` (along y), elements likewise from 1.
The decks carry the bulk data only (GRID, CQUAD4, PSHELL, MAT1, SPC1, EIGRL); the Case Control that selects
them is :func:`modes_case_control`.

References
----------
NAFEMS R0015, "Selected Benchmarks for Natural Frequency Analysis" (1987), tests FV12 (free thin square
plate) and FV16 (cantilevered thin square plate), as reproduced in Altair OptiStruct verification problems
OS-V:0420 and OS-V:0430.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from activemirror.fem_import._pynastran import new_bdf

logger = logging.getLogger(__name__)

__all__ = [
    "EIGRL_ID",
    "SPC_ID",
    "NAFEMS_PLATE",
    "rectangular_plate",
    "nafems_fv12",
    "nafems_fv16",
    "modes_case_control",
    "grid_id",
]

#: Set id of the EIGRL card and of the SPC1 cards written by :func:`rectangular_plate`.
EIGRL_ID = 1
SPC_ID = 1
_PID = 1
_MID = 1

#: NAFEMS FV12/FV16 plate data (R0015): a = b = 10 m, t = 0.05 m, E = 200 GPa, ν = 0.3, ρ = 8000 kg/m³.
NAFEMS_PLATE = {
    "length_x": 10.0,
    "length_y": 10.0,
    "thickness": 0.05,
    "youngs_modulus": 200.0e9,
    "poisson_ratio": 0.3,
    "density": 8000.0,
}

_BOUNDARIES = ("free", "cantilever")


def grid_id(i: int, j: int, n_x: int) -> int:
    """Id of the grid in column ``i`` (0…n_x, along x) and row ``j`` (0…n_y, along y)."""
    return 1 + i + j * (n_x + 1)


def rectangular_plate(
    n_x: int,
    n_y: int,
    *,
    length_x: float,
    length_y: float,
    thickness: float,
    youngs_modulus: float,
    poisson_ratio: float,
    density: float,
    boundary: str = "free",
    n_modes: int = 10,
):
    """Build an ``n_x`` × ``n_y`` CQUAD4 plate for a normal-modes run.

    Parameters
    ----------
    n_x, n_y : int
        Elements along x and y (≥ 1).
    length_x, length_y : float
        Plate size [m].
    thickness : float
        Shell thickness [m] (PSHELL T; MID1 = MID2 = MID3, so transverse shear is included).
    youngs_modulus : float
        E [Pa].
    poisson_ratio : float
        ν [-]; MAT1 G is left blank so the solver uses G = E / (2 (1 + ν)).
    density : float
        ρ [kg/m³].
    boundary : {"free", "cantilever"}
        ``"free"`` (FV12): x, y and θz (components 1, 2, 6) fixed at every grid, so the three out-of-plane
        rigid-body modes remain. ``"cantilever"`` (FV16): x, y, z and θy (1, 2, 3, 5) fixed on the edge
        x = 0 as in NAFEMS R0015, and the drilling rotation θz (6) at every grid, which a flat plate does
        not stiffen.
    n_modes : int
        Number of roots requested on the EIGRL card (set :data:`EIGRL_ID`).

    Returns
    -------
    pyNastran.bdf.bdf.BDF
        Bulk data only; pass it to ``deck.deck_text`` with :func:`modes_case_control`.
    """
    if n_x < 1 or n_y < 1:
        raise ValueError(f"plate mesh needs at least 1 x 1 elements, got n_x={n_x}, n_y={n_y}")
    if boundary not in _BOUNDARIES:
        raise ValueError(f"boundary must be one of {_BOUNDARIES}, got {boundary!r}")
    model = new_bdf()
    xs = np.linspace(0.0, length_x, n_x + 1)
    ys = np.linspace(0.0, length_y, n_y + 1)
    for j, y in enumerate(ys):
        for i, x in enumerate(xs):
            model.add_grid(grid_id(i, j, n_x), [float(x), float(y), 0.0])
    eid = 1
    for j in range(n_y):
        for i in range(n_x):
            nodes = [
                grid_id(i, j, n_x),
                grid_id(i + 1, j, n_x),
                grid_id(i + 1, j + 1, n_x),
                grid_id(i, j + 1, n_x),
            ]
            model.add_cquad4(eid, _PID, nodes)
            eid += 1
    model.add_pshell(_PID, mid1=_MID, t=thickness, mid2=_MID, mid3=_MID)
    model.add_mat1(_MID, youngs_modulus, None, poisson_ratio, rho=density)
    _add_boundary(model, boundary, n_x, n_y)
    model.add_eigrl(EIGRL_ID, nd=n_modes)
    logger.debug("plate %d x %d (%s): %d grids, %d CQUAD4", n_x, n_y, boundary, len(model.nodes), eid - 1)
    return model


def _add_boundary(model, boundary: str, n_x: int, n_y: int) -> None:
    all_grids = sorted(model.nodes)
    if boundary == "free":
        model.add_spc1(SPC_ID, "126", all_grids)
        return
    edge = [grid_id(0, j, n_x) for j in range(n_y + 1)]
    others = sorted(set(all_grids) - set(edge))
    model.add_spc1(SPC_ID, "12356", edge)
    model.add_spc1(SPC_ID, "6", others)


def nafems_fv12(n: int, *, n_modes: int = 10):
    """NAFEMS FV12, free thin square plate, on an ``n`` × ``n`` mesh (see :func:`rectangular_plate`).

    Reference frequencies (R0015): modes 4–9 = 1.622, 2.360, 2.922, 4.233, 4.233, 7.416 Hz; modes 1–3 rigid.
    """
    return rectangular_plate(n, n, boundary="free", n_modes=n_modes, **NAFEMS_PLATE)


def nafems_fv16(n: int, *, n_modes: int = 6):
    """NAFEMS FV16, cantilevered thin square plate, on an ``n`` × ``n`` mesh (see :func:`rectangular_plate`).

    Reference frequencies (R0015): 0.421, 1.029, 2.582, 3.306, 3.753, 6.555 Hz.
    """
    return rectangular_plate(n, n, boundary="cantilever", n_modes=n_modes, **NAFEMS_PLATE)


def modes_case_control(
    *, title: str = "PLATE MODES", output: Sequence[str] = ("DISP(PLOT) = ALL",)
) -> list[str]:
    """Case Control lines selecting the EIGRL and SPC sets of :func:`rectangular_plate`."""
    return [f"TITLE = {title}", f"METHOD = {EIGRL_ID}", f"SPC = {SPC_ID}", *output]
