"""Every real Nastran result set in ``../shared/validation/nastran-examples`` reads, with the README's values.

Reference for every frequency below: the table of ``shared/validation/nastran-examples/README.md`` (the
Nastran/Simcenter values of those runs, also in docs/design/nastran-io.md §9). "Equal to 5 significant digits" means the
value read differs from the reference by at most half a unit in the reference's 5th significant digit.
"""

from __future__ import annotations

import numpy as np
import pytest

from activemirror.fem_import.f06 import read_f06_eigenvalues
from activemirror.fem_import.op2 import mass_normalized, read_op2_eigenvalues, read_op2_modes
from activemirror.fem_import.results import POINT_GRID

#: README: plate_py's rigid-body modes are "< 0.005" Hz; the same bound is used for the other sets' "0".
RIGID_HZ = 0.005


def assert_sig5(values, ref) -> None:
    """|value - ref| <= half a unit in the 5th significant digit of ref, element by element."""
    values, ref = np.asarray(values, dtype=float), np.asarray(ref, dtype=float)
    assert values.shape == ref.shape
    half_unit = 0.5 * 10.0 ** (np.floor(np.log10(np.abs(ref))) - 4)
    bad = np.abs(values - ref) > half_unit
    assert not np.any(bad), f"not equal to 5 significant digits: {values[bad]} vs {ref[bad]}"


def assert_frequencies(freqs, n_rigid: int, elastic_ref) -> None:
    freqs = np.asarray(freqs)
    assert freqs.size == n_rigid + len(elastic_ref)
    assert np.all(freqs[:n_rigid] < RIGID_HZ)
    assert_sig5(freqs[n_rigid:], elastic_ref)


# (relative path, number of rigid modes, README elastic frequencies [Hz]) of OP2s holding eigenvectors.
MODE_SETS = {
    "plate_py": ("plate_py/plate_py.op2", 6, [6333.01, 7495.46, 16238.46, 17161.51]),
    "beam_modes": (
        "beam_modes/beam_modes_m1.op2",
        0,
        [456.660, 456.660, 2674.587, 2674.587, 3554.923, 4507.487, 6626.104, 6626.104, 11111.585, 11111.585],
    ),
    "mode_solid_shell_bar": ("sol_101_elements/mode_solid_shell_bar.op2", 0, [71.2683, 75.9575, 125.7872]),
    "pn_mwe_s-solution_1": ("pn_mwe_s/pn_mwe_s-solution_1.op2", 0, [89.5607, 89.5607, 1044.7596]),
    "sdof_crod": ("sdof_crod/sdof_crod_2014.op2", 0, [1.59155]),
}

# OP2s with LAMA but no eigenvectors (SOL 111 runs): only the eigenvalue table can be read.
LAMA_ONLY_SETS = {
    "pn_mwe_s-sol_111": (
        "pn_mwe_s/pn_mwe_s-sol_111.op2",
        0,
        [63.8038, 63.8038, 750.5609, 5522.7686, 5522.7686, 16707.4785, 16707.4785, 25385.5762],
    ),
    "rms_tri_oesrmx1": ("rms_tri_oesrmx1/rms_tri_oesrmx1.op2", 3, [46.0140, 47.3911, 147.7208, 310.3136]),
    "good_sine": ("good_sine/good_sine.op2", 6, [10.4189, 20.8357, 63.2536, 126.4067, 176.3268]),
}


@pytest.mark.parametrize("name", sorted(MODE_SETS))
def test_op2_modes_frequencies(validation_dir, name):
    rel, n_rigid, ref = MODE_SETS[name]
    modes = read_op2_modes(validation_dir / rel)
    assert_frequencies(modes.frequencies_hz, n_rigid, ref)
    assert modes.shapes.dtype == np.float64
    assert modes.shapes.shape == (modes.eigenvalues.size, modes.point_ids.size, 6)
    assert np.all(np.diff(modes.point_ids) > 0)
    assert modes.frame == "cd"


@pytest.mark.parametrize("name", sorted(MODE_SETS) + sorted(LAMA_ONLY_SETS))
def test_op2_eigenvalue_table(validation_dir, name):
    rel, n_rigid, ref = {**MODE_SETS, **LAMA_ONLY_SETS}[name]
    table = read_op2_eigenvalues(validation_dir / rel)
    assert_frequencies(table.frequencies_hz, n_rigid, ref)


def test_plate_py_layout(validation_dir):
    """README: 20 x 10 CQUAD4 -> 21 x 11 = 231 grids, 10 modes, OUGV1 only (no LAMA): eigenvalues from the header."""
    modes = read_op2_modes(validation_dir / "plate_py/plate_py.op2")
    assert modes.shapes.shape == (10, 231, 6)
    assert np.all(modes.point_types == POINT_GRID)
    np.testing.assert_array_equal(modes.point_ids, np.arange(1, 232))
    assert modes.generalized_mass is None
    # Mass-normalised per the README, but nothing in the OP2 alone shows it: the mass check against
    # MYSTRAN's MGG is in test_readers_mystran.py::test_plate_py_mass_normalised_with_mystran_mgg.
    assert modes.normalization == "unknown"


def test_beam_modes_is_max_normalised(validation_dir):
    """README: beam_modes uses EIGRL NORM=MAX, "not mass-normalised: LAMA genmass 0.0087..."."""
    modes = read_op2_modes(validation_dir / "beam_modes/beam_modes_m1.op2")
    assert modes.normalization == "max"
    assert f"{modes.generalized_mass[0]:.2g}" == "0.0087"
    unit = mass_normalized(modes)
    assert unit.normalization == "mass"
    peaks = np.abs(unit.shapes).reshape(10, -1).max(axis=1)
    np.testing.assert_allclose(peaks, 1.0 / np.sqrt(modes.generalized_mass), rtol=1e-6)


@pytest.mark.parametrize(
    "rel",
    ["pn_mwe_s/pn_mwe_s-solution_1.op2", "sol_101_elements/mode_solid_shell_bar.op2"],
)
def test_mass_normalisation_from_lama_or_f06(validation_dir, rel):
    """README: "Most sets here are MASS-normalised"; pn_mwe_s has LAMA, mode_solid_shell_bar an F06 beside."""
    modes = read_op2_modes(validation_dir / rel)
    assert modes.normalization == "mass"
    np.testing.assert_allclose(modes.generalized_mass, 1.0, atol=1e-6)


def test_sdof_crod_mass_normalised(validation_dir):
    """sdof_crod.bdf: CONM2 of 100 on grid 7, free only in T3 (SPC1 12456): a unit-mass mode has phi = 1/sqrt(100)."""
    modes = read_op2_modes(validation_dir / "sdof_crod/sdof_crod_2014.op2")
    np.testing.assert_array_equal(modes.point_ids, [7, 8])
    assert modes.shapes[0, 0, 2] == pytest.approx(0.1, rel=1e-6)
    assert np.count_nonzero(modes.shapes) == 1


@pytest.mark.parametrize(
    ("rel", "ref"),
    [
        (
            "beam_modes/beam_modes.f06",
            [
                456.660,
                456.660,
                2674.587,
                2674.587,
                3554.923,
                4507.487,
                6626.104,
                6626.104,
                11111.585,
                11111.585,
            ],
        ),
        ("sol_101_elements/mode_solid_shell_bar.f06", [71.2683, 75.9575, 125.7872]),
    ],
)
def test_f06_eigenvalue_table(validation_dir, rel, ref):
    table = read_f06_eigenvalues(validation_dir / rel)
    np.testing.assert_array_equal(table.modes, np.arange(1, len(ref) + 1))
    assert_sig5(table.cycles, ref)
    assert_sig5(table.frequencies_hz, ref)


def test_beam_modes_f06_generalized_mass(validation_dir):
    """beam_modes.f06 (Simcenter 2019.2) prints generalized mass 8.801022E-03 for modes 1-2 (NORM=MAX run)."""
    table = read_f06_eigenvalues(validation_dir / "beam_modes/beam_modes.f06")
    np.testing.assert_allclose(table.generalized_mass[:2], 8.801022e-03, rtol=1e-7)
    np.testing.assert_allclose(table.generalized_stiffness[:2], 7.245685e04, rtol=1e-7)


def test_gpwg_of_beam_modes_equals_the_f06_printout(validation_dir):
    """beam_modes.f06 (Simcenter run of the same deck) prints the GPWG: mass 2.610514E-02, X-C.G. 5.496071,
    I(S) diagonal 3.765757E-03, 2.607945E-01, 2.607945E-01, MO(2,6) = 1.434757E-01."""
    from activemirror.fem_import.op2 import read_op2_gpwg

    gpwg = read_op2_gpwg(validation_dir / "beam_modes/beam_modes_m1.op2")
    assert gpwg.reference_point == 0
    np.testing.assert_allclose(gpwg.mass, 2.610514e-02, rtol=5e-7)
    np.testing.assert_allclose(gpwg.cg, [5.496071, 0.0, 0.0], rtol=5e-7, atol=1e-12)
    np.testing.assert_allclose(np.diag(gpwg.inertia), [3.765757e-03, 2.607945e-01, 2.607945e-01], rtol=5e-7)
    np.testing.assert_allclose(gpwg.mo[1, 5], 1.434757e-01, rtol=5e-7)
    np.testing.assert_array_equal(gpwg.mo, gpwg.mo.T)
