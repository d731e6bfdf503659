"""NAFEMS FV12 (free thin square plate) and FV16 (cantilevered thin square plate), built by
:mod:`activemirror.fem_import.plates`, solved with MYSTRAN and read back with :func:`read_op2_modes`.

References
----------
* NAFEMS R0015 (1987) target frequencies, as reproduced in Altair OptiStruct verification problems OS-V:0420
  (FV12, modes 4–9) and OS-V:0430 (FV16, modes 1–6); also docs/design/nastran-io.md §10.
* Converged thin-plate (Kirchhoff) values, docs/design/nastran-io.md §10 (Leissa 1973 coefficients re-checked by a
  converged Rayleigh–Ritz solution, f = 0.120406 λ Hz): the NAFEMS targets are 0.5–1 % above them.

Measured with MYSTRAN 18.0.0 (why the NAFEMS 1.5 % check uses MITC4+): the default CQUAD4 (MIN4, lumped
mass, docs/design/mystran.md §1) converges from below to the thin-plate values, and at 20 × 20 it is 2.3 % under NAFEMS for
FV12 modes 7–8 (4.137 vs 4.233 Hz) and 1.8 % under for FV16 modes 4 and 6. MITC4+ (consistent mass in SOL 103)
converges from above and is within 0.7 % of NAFEMS at 20 × 20.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from activemirror.fem_import.deck import deck_text
from activemirror.fem_import.mystran import run_mystran
from activemirror.fem_import.op2 import read_op2_modes
from activemirror.fem_import.plates import modes_case_control, nafems_fv12, nafems_fv16

pytestmark = pytest.mark.mystran

NAFEMS = {
    "FV12": np.array([1.622, 2.360, 2.922, 4.233, 4.233, 7.416]),  # modes 4-9, R0015 via OS-V:0420
    "FV16": np.array([0.421, 1.029, 2.582, 3.306, 3.753, 6.555]),  # modes 1-6, R0015 via OS-V:0430
}
THIN_PLATE = {  # converged Kirchhoff values, docs/design/nastran-io.md §10
    "FV12": np.array([1.6217, 2.3595, 2.9223, 4.1902, 4.1902, 7.356]),
    "FV16": np.array([0.4179, 1.0242, 2.5628, 3.2749, 3.7272, 6.5242]),
}
N_RIGID = {"FV12": 3, "FV16": 0}  # FV12: in-plane DOFs fixed, so z, θx, θy rigid
BUILDERS = {"FV12": nafems_fv12, "FV16": nafems_fv16}
TOLERANCE = 0.015  # the acceptance bound at 20 x 20
MESHES = (
    5,
    10,
    20,
)  # refinement study; 20 x 20 is shared with the tolerance tests (total MYSTRAN time ~1.5 s)


@cache
def frequencies(case: str, n: int, element: str = "MIN4") -> np.ndarray:
    """All frequencies [Hz] of the ``case`` plate on an n x n mesh, read from MYSTRAN's OP2."""
    bulk = BUILDERS[case](n)
    if element == "MITC4+":  # deck_text allows it on homogeneous PSHELLs (12I/T**3 = 1, MID3 set) like this one
        bulk.add_param("QUAD4TYP", ["MITC4+"])
    text = deck_text(bulk, sol=103, case_control=modes_case_control(title=f"NAFEMS {case}"))
    run = run_mystran(text, name=f"nafems_{case.lower()}_{n}_{element.replace('+', 'p')}")
    modes = read_op2_modes(run.op2)
    assert modes.normalization == "mass"
    return modes.frequencies_hz


def elastic(case: str, n: int, element: str = "MIN4") -> np.ndarray:
    f = frequencies(case, n, element)
    assert np.all(f[: N_RIGID[case]] < 0.005)  # rigid-body modes
    return f[N_RIGID[case] : N_RIGID[case] + 6]


@pytest.mark.parametrize("case", ["FV12", "FV16"])
def test_20x20_mitc4_within_tolerance_of_nafems(mystran_exe, case):
    rel = elastic(case, 20, "MITC4+") / NAFEMS[case] - 1.0
    assert np.all(np.abs(rel) <= TOLERANCE), f"{case} MITC4+ 20x20 relative errors {np.round(rel, 4)}"


@pytest.mark.parametrize("element", ["MIN4", "MITC4+"])
@pytest.mark.parametrize("case", ["FV12", "FV16"])
def test_20x20_within_tolerance_of_converged_thin_plate(mystran_exe, case, element):
    rel = elastic(case, 20, element) / THIN_PLATE[case] - 1.0
    assert np.all(np.abs(rel) <= TOLERANCE), f"{case} {element} 20x20 relative errors {np.round(rel, 4)}"


@pytest.mark.parametrize("element", ["MIN4", "MITC4+"])
@pytest.mark.parametrize("case", ["FV12", "FV16"])
def test_converges_with_refinement(mystran_exe, case, element):
    """5 x 5 -> 10 x 10 -> 20 x 20: every mode's error against the converged thin-plate value shrinks."""
    errors = np.array([np.abs(elastic(case, n, element) - THIN_PLATE[case]) for n in MESHES])
    assert np.all(errors[1] < errors[0]), f"{case} {element} errors 5->10: {errors[:2]}"
    assert np.all(errors[2] < errors[1]), f"{case} {element} errors 10->20: {errors[1:]}"
