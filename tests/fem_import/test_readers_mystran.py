"""The readers on files MYSTRAN writes (OP2 without LAMA, F06, binary OUTPUT4), against hand calculations.

References: a chain of two springs and two masses on SPOINTs, whose K, M, flexibility and eigenvalues are
written by hand below; the lumped mass ρtA/4 per CQUAD4 corner (docs/design/mystran.md §1, CQUAD4) for the grid point
weight table; and, for plate_py, the README statement "mass-normalised" with the NX frequencies, checked with
MYSTRAN's own K and M (the cross-check template of docs/design/nastran-io.md §11).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from activemirror.fem_import._pynastran import new_bdf, pynastran_log, read_bdf
from activemirror.fem_import.deck import deck_text
from activemirror.fem_import.f06 import read_f06_eigenvalues
from activemirror.fem_import.mystran import run_mystran
from activemirror.fem_import.op2 import read_op2_gpwg, read_op2_modes, read_op2_static
from activemirror.fem_import.op4 import read_op4
from activemirror.fem_import.plates import NAFEMS_PLATE, grid_id, modes_case_control, nafems_fv12
from activemirror.fem_import.results import POINT_SPOINT

pytestmark = pytest.mark.mystran

# SPOINT 1 (fixed) --k1-- SPOINT 2 (m2) --k2-- SPOINT 3 (m3)
K1, K2, M2, M3 = 1000.0, 250.0, 2.0, 3.0
KGG_HAND = np.array([[K1, -K1, 0.0], [-K1, K1 + K2, -K2], [0.0, -K2, K2]])
MGG_HAND = np.diag([0.0, M2, M3])
# Flexibility of SPOINTs 2, 3 (columns: unit SLOAD on 2, on 3): u2 = 1/k1 for both, u3 = 1/k1 + 1/k2 for a load on 3.
FLEX_HAND = np.array([[1 / K1, 1 / K1], [1 / K1, 1 / K1 + 1 / K2]])
# det([[k1+k2 - 2λ, -k2], [-k2, k2 - 3λ]]) = 0  ->  6λ² - (3(k1+k2) + 2k2)λ + k1 k2 = 0
_B = 3 * (K1 + K2) + 2 * K2
EIG_HAND = np.array(
    [(_B - math.sqrt(_B**2 - 24 * K1 * K2)) / 12, (_B + math.sqrt(_B**2 - 24 * K1 * K2)) / 12]
)


def spring_chain():
    bulk = new_bdf()
    bulk.add_spoint([1, 2, 3])
    bulk.add_celas2(11, K1, [1, 2], c1=0, c2=0)
    bulk.add_celas2(12, K2, [2, 3], c1=0, c2=0)
    bulk.add_cmass2(21, M2, [2, None], c1=1, c2=None)  # MYSTRAN: SPOINT component 1 (docs/design/mystran.md §1)
    bulk.add_cmass2(22, M3, [3, None], c1=1, c2=None)
    bulk.add_spc1(1, "0", [1])
    bulk.add_sload(1, [2], [1.0])
    bulk.add_sload(2, [3], [1.0])
    bulk.add_param("GRIDSEQ", ["GRID"])
    return bulk


@pytest.fixture(scope="module")
def spring_statics(mystran_exe):
    case = ["SPC = 1", "DISP(PLOT) = ALL", "SUBCASE 1", "  LOAD = 1", "SUBCASE 2", "  LOAD = 2"]
    text = deck_text(spring_chain(), sol=101, case_control=case, executive=["OUTPUT4 KGG,MGG,,,//-1/21 $"])
    return run_mystran(text, name="spring_chain_statics")


def test_output4_kgg_mgg_equal_the_hand_matrices(spring_statics):
    mats = read_op4(spring_statics.output4[21])
    assert set(mats) == {"KGG", "MGG"}
    np.testing.assert_array_equal(mats["KGG"].matrix, KGG_HAND)
    np.testing.assert_array_equal(mats["MGG"].matrix, MGG_HAND)


def test_static_subcases_equal_the_hand_flexibility(spring_statics):
    result = read_op2_static(spring_statics.op2)
    np.testing.assert_array_equal(result.subcase_ids, [1, 2])
    np.testing.assert_array_equal(result.point_ids, [1, 2, 3])
    assert np.all(result.point_types == POINT_SPOINT)
    u = result.displacements[:, :, 0]  # (subcase, point)
    np.testing.assert_allclose(u[:, 0], 0.0, atol=0.0)
    np.testing.assert_allclose(u[:, 1:].T, FLEX_HAND, rtol=1e-6)
    np.testing.assert_array_equal(result.displacements[:, :, 1:], 0.0)


def test_spoint_modes_and_mystran_f06(mystran_exe):
    bulk = spring_chain()
    bulk.add_eigr(1, method="GIV", nd=2)  # tiny model: Givens (docs/design/mystran.md §1, EIGRL)
    run = run_mystran(deck_text(bulk, sol=103, case_control=["SPC = 1", "METHOD = 1", "DISP(PLOT) = ALL"]),
                      name="spring_chain_modes")  # fmt: skip
    modes = read_op2_modes(run.op2)
    np.testing.assert_allclose(modes.eigenvalues, EIG_HAND, rtol=1e-6)
    assert modes.normalization == "mass"  # from the F06 beside the OP2
    phi = modes.shapes[:, :, 0].T  # (3 SPOINTs, 2 modes)
    np.testing.assert_allclose(phi.T @ MGG_HAND @ phi, np.eye(2), atol=1e-6)
    np.testing.assert_allclose(phi.T @ KGG_HAND @ phi, np.diag(EIG_HAND), rtol=1e-5, atol=1e-6 * EIG_HAND[1])
    table = read_f06_eigenvalues(run.f06)
    np.testing.assert_allclose(table.eigenvalues, EIG_HAND, rtol=1e-6)  # F06 prints 7 significant digits


def test_gpwg_of_a_lumped_plate(mystran_exe):
    """FV12 plate 8 x 8 with PARAM,GRDPNT,0: m = ρ t a b, c.g. at the centre; inertia of the nodal masses."""
    n = 8
    bulk = nafems_fv12(n)
    bulk.add_param("GRDPNT", [0])
    run = run_mystran(deck_text(bulk, sol=103, case_control=modes_case_control()), name="fv12_gpwg")
    gpwg = read_op2_gpwg(run.op2)
    p = NAFEMS_PLATE
    mass = p["density"] * p["thickness"] * p["length_x"] * p["length_y"]
    # Nodal masses: each element puts a quarter of its mass on each corner.
    xyz = np.array([bulk.nodes[grid_id(i, j, n)].xyz for j in range(n + 1) for i in range(n + 1)])
    corner = np.zeros(len(xyz))
    for elem in bulk.elements.values():
        corner[np.array(elem.node_ids) - 1] += mass / n**2 / 4
    r = xyz - xyz.T @ corner / mass
    inertia = np.diag([corner @ r[:, 1] ** 2, corner @ r[:, 0] ** 2, corner @ (r[:, 0] ** 2 + r[:, 1] ** 2)])
    assert gpwg.reference_point == 0
    np.testing.assert_allclose(gpwg.mass, mass, rtol=1e-6)
    np.testing.assert_allclose(gpwg.cg, [5.0, 5.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(gpwg.inertia, inertia, rtol=1e-6, atol=1e-6 * inertia.max())
    np.testing.assert_array_equal(gpwg.mo, gpwg.mo.T)
    np.testing.assert_allclose(gpwg.mo[:3, :3], mass * np.eye(3), rtol=1e-6)


def test_plate_py_mass_normalised_with_mystran_mgg(validation_dir, mystran_exe):
    """NX eigenvectors with MYSTRAN's KGG/MGG of the same deck: φᵀMφ = I (README: "Mass-normalised") and
    Rayleigh frequencies within 0.3 % of NX (docs/design/nastran-io.md §11)."""
    bulk = read_bdf(str(validation_dir / "plate_py/plate_py.dat"), skip_cards=["MAT4"], log=pynastran_log())
    bulk.reject_lines.clear()  # the thermal MAT4 is not needed and MYSTRAN does not know it
    for name in ("POST", "GPWG", "LAMA", "OGEOM"):  # NX-only PARAMs
        bulk.params.pop(name, None)
    bulk.add_param("GRIDSEQ", ["GRID"])  # G-set = ascending grid id, as in the OP2 (docs/design/mystran.md §2)
    bulk.methods.clear()
    bulk.add_eigrl(1, v1=1000.0, v2=20000.0, nd=6)  # V1 blank fails on this free-free plate (docs/design/mystran.md §4)
    run = run_mystran(deck_text(bulk, sol=103, case_control=["METHOD = 1"], executive=["OUTPUT4 KGG,MGG,,,//-1/21 $"]),
                      name="plate_py_kgg_mgg")  # fmt: skip
    mats = read_op4(run.output4[21])
    nx = read_op2_modes(validation_dir / "plate_py/plate_py.op2")
    phi = nx.shapes.reshape(nx.shapes.shape[0], -1).T  # (1386, 10), G-set order
    assert mats["MGG"].matrix.shape == (phi.shape[0], phi.shape[0])
    np.testing.assert_allclose(phi.T @ mats["MGG"].matrix @ phi, np.eye(10), atol=1e-6)
    rayleigh = np.sqrt(np.diag(phi.T @ mats["KGG"].matrix @ phi)) / (2 * np.pi)
    np.testing.assert_allclose(rayleigh[6:], [6333.01, 7495.46, 16238.46, 17161.51], rtol=3e-3)
