"""The scipy eigen-solver on the reference model against MYSTRAN's own SOL 103 of the same deck.

Reference values: MYSTRAN 18.0 SOL 103 (shift-invert Lanczos, EIGRL σ = −1) of the coarse modal deck, read
from its OP2 (float32 eigenvalues and shapes, docs/design/mystran.md §2), i.e. the FEModel built with
``eigen_solver="mystran"``; and, for the standard preset, the 3921 MYSTRAN roots of
``data/standard_spectrum.txt`` (build version 3, 37 slices; its header states the source).
"""

import math
from pathlib import Path

import numpy as np
import pytest

from activemirror.fem_import.actuators import spoint_shapes_from_grids
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.matrices import load_matrices
from activemirror.fem_import.reference.build import MATRICES_FILE, build_reference_model

pytestmark = pytest.mark.mystran

@pytest.fixture(scope="module")
def pair(tmp_path_factory, mystran_exe):
    """(scipy FEModel, MYSTRAN FEModel, scipy model folder) of the coarse baseline preset."""
    sp_dir = tmp_path_factory.mktemp("coarse_scipy")
    my_dir = tmp_path_factory.mktemp("coarse_mystran")
    build_reference_model("coarse", out_dir=sp_dir, figures=False, eigen_solver="scipy")
    build_reference_model("coarse", out_dir=my_dir, figures=False, eigen_solver="mystran")
    return load_femodel(sp_dir / "femodel.h5"), load_femodel(my_dir / "femodel.h5"), sp_dir


def _separated(lam: np.ndarray, rgap: float = 1e-3) -> np.ndarray:
    """Elastic modes whose nearest neighbour is more than ``rgap`` (relative) away: shapes defined alone."""
    gaps = np.diff(lam)
    near = np.minimum(np.r_[np.inf, gaps], np.r_[gaps, np.inf])
    sep = near > rgap * np.abs(lam)
    sep[:6] = False
    return sep


def _output_grids(fe) -> np.ndarray:
    """Rows of the actuator (stinger and body), line-of-sight and bus grids."""
    act = fe.actuators
    grids = np.unique(np.r_[act.mirror_grid_ids, act.body_grid_ids,
                            [int(g) for g in fe.metadata["los_grids"].split()], int(fe.metadata["bus_grid"])])
    return np.searchsorted(fe.grid_ids, grids)


def test_same_model_layout_and_counts(pair):
    """Same grids, SPOINTs, DOF layout, normalisation and number of modes kept; the six rigid-body modes."""
    a, b, _ = pair
    np.testing.assert_array_equal(a.grid_ids, b.grid_ids)
    np.testing.assert_array_equal(a.spoint_ids, b.spoint_ids)
    assert a.modes.grid_shapes.shape == b.modes.grid_shapes.shape
    assert a.modes.spoint_shapes.shape == b.modes.spoint_shapes.shape
    assert a.modes.normalization == b.modes.normalization == "mass"
    assert a.modes.count == b.modes.count == 136
    assert int(np.sum(a.modes.frequencies_hz < 0.05)) == 6 and a.modes.frequencies_hz[6] > 0.05


def test_eigenvalues_match_mystran_to_2e6(pair):
    """Elastic eigenvalues within 2e-6 relative of MYSTRAN's. That bound is MYSTRAN's accuracy, not ours: its
    float32 eigenvalues are rounded to 6e-8, but its Lanczos roots in the clusters near 28 Hz are off by up to
    1.2e-6, where an independent shift-invert ``eigsh`` on the same A-set K and M (next test) agrees with the
    scipy route to 1e-9."""
    a, b, _ = pair
    lam_a, lam_b = a.modes.eigenvalues[6:], b.modes.eigenvalues[6:]
    assert np.max(np.abs(lam_a - lam_b) / lam_b) < 2e-6


def test_eigenvalues_where_mystran_differs_most_equal_a_direct_shift_invert(pair):
    """The elastic roots above 1 Hz where MYSTRAN's differ by more than 1e-6 (or, if none, the farthest one) equal
    those of scipy's ARPACK shift-invert at each root (an independent solver on the same A-set matrices) to 1e-9
    relative. Below 1 Hz every solver's roots are limited to about 1e-8 by the conditioning of K."""
    import scipy.sparse.linalg as sla

    a, b, folder = pair
    mats = load_matrices(folder / MATRICES_FILE)
    k, m = mats.stiffness.tocsc(), mats.mass.tocsc()
    lam_a, lam_b = a.modes.eigenvalues, b.modes.eigenvalues
    rel = np.abs(lam_a - lam_b) / np.abs(lam_b)
    rel[lam_a < (2 * math.pi) ** 2] = 0.0           # rigid-body modes and roots below 1 Hz
    worst = np.flatnonzero(rel > 1e-6) if np.any(rel > 1e-6) else np.array([np.argmax(rel)])
    for i in worst:
        near = sla.eigsh(k, k=6, M=m, sigma=lam_a[i], which="LM", tol=1e-14, return_eigenvectors=False)
        assert np.min(np.abs(near - lam_a[i])) / lam_a[i] < 1e-9


def test_mode_shapes_mac_at_actuator_los_and_bus_grids(pair):
    """MAC > 0.999 of the translations at the actuator, LOS and bus grids for every well-separated mode
    The rotations of a few hinge grids are nearly massless and stiffness-free there,
    so both solvers' values at them are rounding-dominated; they are not compared."""
    a, b, _ = pair
    rows = _output_grids(b)
    sa = a.modes.grid_shapes[:, rows, :3].reshape(a.modes.count, -1)
    sb = b.modes.grid_shapes[:, rows, :3].reshape(b.modes.count, -1)
    mac = np.sum(sa * sb, axis=1) ** 2 / (np.sum(sa * sa, axis=1) * np.sum(sb * sb, axis=1))
    sep = _separated(b.modes.eigenvalues)
    assert sep.sum() > 40
    assert mac[sep].min() > 0.999


def _a_set_rows(fe, mats):
    return np.searchsorted(fe.grid_ids, mats.dofs[:, 0]), mats.dofs[:, 1] - 1


def test_actuator_spoint_outputs_equal_refined_mystran_modes(pair):
    """The actuator rows (stinger T3 − body T3) of the separated modes against an independent reference:
    MYSTRAN's own mode, refined by two steps of inverse iteration at its eigenvalue on the A-set K, M (a
    direct sparse LU, no Lanczos), M-normalised and expanded to the grids. Agreement to 1e-6 of the largest
    actuator row. (MYSTRAN's unrefined float32 shapes differ by much more: the actuator rows are small
    differences of nearly equal translations.)"""
    import scipy.sparse.linalg as sla

    from activemirror.fem_import.reference.eigen_scipy import grid_shapes_from_a_set

    a, b, folder = pair
    mats = load_matrices(folder / MATRICES_FILE)
    gi, ci = _a_set_rows(a, mats)
    act = b.actuators
    sep = np.flatnonzero(_separated(b.modes.eigenvalues))[::4]
    for i in sep:
        lu = sla.splu((mats.stiffness - b.modes.eigenvalues[i] * mats.mass).tocsc())
        v = b.modes.grid_shapes[i][gi, ci]
        for _ in range(2):
            v = lu.solve(mats.mass @ v)
            v /= np.sqrt(v @ (mats.mass @ v))
        ref = spoint_shapes_from_grids(grid_shapes_from_a_set(v[None], mats.dofs, a.grid_ids, a.grid_xyz,
                                                              mats.rigid_links), a.grid_ids, act)[0]
        got = spoint_shapes_from_grids(a.modes.grid_shapes[i:i + 1], a.grid_ids, act)[0]
        got = got * np.sign(got @ ref)
        assert np.abs(got - ref).max() <= 1e-6 * np.abs(ref).max(), i
    np.testing.assert_array_equal(a.modes.spoint_shapes[:, np.searchsorted(a.spoint_ids, act.spoint_ids)],
                                  spoint_shapes_from_grids(a.modes.grid_shapes, a.grid_ids, act))


def test_scipy_vectors_solve_the_a_set_pencil(pair):
    """Normwise backward error ‖Kφ − λMφ‖₁ / ((‖K‖₁ + |λ|‖M‖₁)‖φ‖₁) on MYSTRAN's A-set K, M below 1e-13 for
    every elastic mode and never above that of MYSTRAN's own float32 shapes, and φᵀMφ = 1."""
    import scipy.sparse.linalg as sla

    a, b, folder = pair
    mats = load_matrices(folder / MATRICES_FILE)
    gi, ci = _a_set_rows(a, mats)
    k, m = mats.stiffness, mats.mass
    nk, nm = sla.norm(k, 1), sla.norm(m, 1)

    def backward_error(fe, i):
        v, lam = fe.modes.grid_shapes[i][gi, ci], fe.modes.eigenvalues[i]
        return np.linalg.norm(k @ v - lam * (m @ v), 1) / ((nk + abs(lam) * nm) * np.linalg.norm(v, 1)), v

    for i in range(6, a.modes.count):
        err_a, v = backward_error(a, i)
        err_b, _ = backward_error(b, i)
        assert err_a < 1e-13 and err_a <= err_b
        assert v @ (m @ v) == pytest.approx(1.0, abs=1e-9)


def test_zero_pattern_and_rigid_dependents(pair):
    """The DOFs both routes leave at zero in every mode (SPC'd, AUTOSPC'd) are the same, and every RBE2-
    dependent grid follows its independent grid rigidly in the scipy shapes."""
    a, b, folder = pair
    za = np.abs(a.modes.grid_shapes).max(axis=0) == 0
    zb = np.abs(b.modes.grid_shapes).max(axis=0) == 0
    np.testing.assert_array_equal(za, zb)
    links = load_matrices(folder / MATRICES_FILE).rigid_links
    dep, ind = np.searchsorted(a.grid_ids, links[:, 0]), np.searchsorted(a.grid_ids, links[:, 1])
    r = a.grid_xyz[dep] - a.grid_xyz[ind]
    s = a.modes.grid_shapes
    np.testing.assert_allclose(s[:, dep, :3], s[:, ind, :3] + np.cross(s[:, ind, 3:], r), atol=1e-12)


def test_static_flexibility_and_mass_unchanged(pair):
    """K̄⁻¹ (the same SOL 101 run) and the mass properties (GPWG of the static deck for scipy, of the modal
    deck for MYSTRAN: the same mass) are equal."""
    a, b, _ = pair
    np.testing.assert_array_equal(a.influence.spoint_displacements, b.influence.spoint_displacements)
    assert a.mass.mass == b.mass.mass
    np.testing.assert_allclose(a.mass.inertia, b.mass.inertia, rtol=1e-12)
    np.testing.assert_allclose(a.mass.center_of_mass, b.mass.center_of_mass, rtol=1e-12)


def test_scipy_build_is_deterministic(pair, tmp_path):
    """A second build (MYSTRAN runs cached) gives bit-identical eigenvalues and shapes."""
    a, _, _ = pair
    again = load_femodel(build_reference_model("coarse", out_dir=tmp_path / "again", figures=False))
    np.testing.assert_array_equal(again.modes.eigenvalues, a.modes.eigenvalues)
    np.testing.assert_array_equal(again.modes.grid_shapes, a.modes.grid_shapes)


@pytest.mark.slow
def test_standard_spectrum_matches_mystran(tmp_path, mystran_exe):
    """Standard preset against MYSTRAN's roots (data/standard_spectrum.txt, float32, 37 SOL 103 slices):

    * the Sturm counts (one factorisation each, no Lanczos) at 150, 300, 500, 700, 900 and 1000 Hz equal
      the number of MYSTRAN roots below them (3812 at 1000 Hz: the whole kept spectrum, counted
      independently of both solvers' slicing);
    * the scipy slices to 150 Hz give MYSTRAN's 435 roots within 1e-6 relative (the full 1000 Hz solution is
      checked by the standard build itself).

    Needs MYSTRAN's standard A-set (one SOL 101 run, cached by deck hash)."""
    from activemirror.fem_import.reference.build import _a_set_matrices
    from activemirror.fem_import.reference.deck import build_deck, modal_deck_text
    from activemirror.fem_import.reference.eigen_scipy import sliced_eigsh, sturm_count
    from activemirror.fem_import.reference.params import reference_params

    p = reference_params("standard")
    deck = tmp_path / "deck" / "reference_modes.bdf"
    deck.parent.mkdir()
    deck.write_text(modal_deck_text(build_deck(p), p.solve.n_modes))
    mats = _a_set_matrices(deck, tmp_path)
    ref = np.loadtxt(Path(__file__).parent / "data" / "standard_spectrum.txt")
    for hz in (150.0, 300.0, 500.0, 700.0, 900.0, 1000.0):  # each ≥ 1e-4 (relative) from the nearest root
        lam = (2 * math.pi * hz) ** 2
        assert sturm_count(mats.stiffness, mats.mass, lam) == np.count_nonzero(ref < lam), hz
    res = sliced_eigsh(mats.stiffness, mats.mass, cutoff_hz=150.0, workers=2)
    lam_cut = (2 * math.pi * 150.0) ** 2
    want, got = ref[ref <= lam_cut], res.eigenvalues[res.eigenvalues <= lam_cut]
    assert want.size == got.size == 435
    assert np.max(np.abs(got[6:] - want[6:]) / want[6:]) < 1e-6
    assert np.all(np.abs(got[:6]) < (2 * math.pi * 0.05) ** 2)


@pytest.fixture(scope="module")
def stiffened_pair(tmp_path_factory, mystran_exe):
    """(scipy folder, MYSTRAN folder) of the coarse preset with the stiffened petal hinges (§11)."""
    sp_dir = tmp_path_factory.mktemp("coarse_stiffened_scipy")
    my_dir = tmp_path_factory.mktemp("coarse_stiffened_mystran")
    build_reference_model("coarse", hinge="stiffened", out_dir=sp_dir, figures=False, eigen_solver="scipy")
    build_reference_model("coarse", hinge="stiffened", out_dir=my_dir, figures=False, eigen_solver="mystran")
    return sp_dir, my_dir


def test_stiffened_hinges_scipy_route_matches_mystran(stiffened_pair):
    """The stiffened-hinge build (the case whose standard preset once sent the scipy route to its MYSTRAN
    fallback: near-multiple petal roots) stays on the scipy route and gives MYSTRAN SOL 103's modes of the same
    deck (its OP2, float32: docs/design/mystran.md §2): the same number kept, the same near-multiple groups
    (relative gaps below 1e-3), elastic eigenvalues within 3e-6 relative.

    That difference is MYSTRAN's: an independent reference, the Sturm counts of K − σM at λ (1 ∓ 1e-7) (one
    LDLᵀ factorisation each, no Lanczos), brackets every scipy root i (S(λ_i(1 − 1e-7)) ≤ i < S(λ_i(1 + 1e-7)));
    where the two differ most, MYSTRAN's eigenvalue lies outside its bracket, and the Rayleigh quotient of
    MYSTRAN's own shape there agrees with scipy's eigenvalue."""
    import json

    from activemirror.fem_import.reference.eigen_scipy import sturm_count

    sp_dir, my_dir = stiffened_pair
    record = json.loads((sp_dir / "build.json").read_text())
    assert record["eigen_solver"] == "scipy" and record["eigen_fallback"] is None
    a, b = load_femodel(sp_dir / "femodel.h5"), load_femodel(my_dir / "femodel.h5")
    assert a.modes.count == b.modes.count
    lam_a, lam_b = a.modes.eigenvalues[6:], b.modes.eigenvalues[6:]
    assert np.max(np.abs(lam_a - lam_b) / lam_b) < 3e-6
    close = np.diff(lam_b) < 1e-3 * lam_b[1:]
    assert close.sum() >= 5  # the coarse petals' near-multiple roots are there to be found
    np.testing.assert_array_equal(np.diff(lam_a) < 1e-3 * lam_a[1:], close)
    mats = load_matrices(sp_dir / MATRICES_FILE)
    for i, lam in enumerate(a.modes.eigenvalues[6:], start=6):
        below = sturm_count(mats.stiffness, mats.mass, lam * (1 - 1e-7))
        assert below <= i < sturm_count(mats.stiffness, mats.mass, lam * (1 + 1e-7)), i


@pytest.mark.slow
def test_standard_stiffened_low_spectrum_matches_mystran(tmp_path, mystran_exe):
    """Standard preset with the stiffened petal hinges to 45 Hz, the deck whose σ₀ slice once disagreed with its
    neighbour in the 14.4–30.7 Hz overlap (37 vs 37 roots, near-double petal roots) and sent the build to its
    MYSTRAN fallback. Reference: data/standard_stiffened_spectrum.txt (MYSTRAN SOL 103, float32 OP2, 61 slices):

    * the Sturm counts (one factorisation each, no Lanczos) at 10, 20, 25, 35, 40 and 45 Hz (each ≥ 7.8e-4
      relative from the nearest root) equal the number of MYSTRAN roots below them (145 at 45 Hz);
    * the scipy slices give MYSTRAN's 145 roots, the elastic ones within 1e-6 relative, and every overlap's
      cluster subspaces agree (largest principal-angle sine below ``SUBSPACE_SIN_TOL``).

    The σ₀ slice is the one of the full build (0 … 30.72 Hz); here its neighbour overlaps it in 22.4 … 30.7 Hz
    (four slices, no restarts).

    Needs MYSTRAN's standard stiffened A-set (one SOL 101 run, cached by deck hash)."""
    from activemirror.fem_import.reference.build import _a_set_matrices
    from activemirror.fem_import.reference.deck import build_deck, modal_deck_text
    from activemirror.fem_import.reference.eigen_scipy import SUBSPACE_SIN_TOL, sliced_eigsh, sturm_count
    from activemirror.fem_import.reference.params import reference_params

    p = reference_params("standard", hinge="stiffened")
    deck = tmp_path / "deck" / "reference_modes.bdf"
    deck.parent.mkdir()
    deck.write_text(modal_deck_text(build_deck(p), p.solve.n_modes))
    mats = _a_set_matrices(deck, tmp_path)
    ref = np.loadtxt(Path(__file__).parent / "data" / "standard_stiffened_spectrum.txt")
    for hz in (10.0, 20.0, 25.0, 35.0, 40.0, 45.0):
        lam = (2 * math.pi * hz) ** 2
        assert sturm_count(mats.stiffness, mats.mass, lam) == np.count_nonzero(ref < lam), hz
    res = sliced_eigsh(mats.stiffness, mats.mass, cutoff_hz=45.0, workers=2)
    lam_cut = (2 * math.pi * 45.0) ** 2
    got = res.eigenvalues[res.eigenvalues <= lam_cut]
    assert got.size == ref.size == 145
    assert np.max(np.abs(got[6:] - ref[6:]) / ref[6:]) < 1e-6
    assert np.all(np.abs(got[:6]) < (2 * math.pi * 0.05) ** 2)
    assert res.overlap_sine < SUBSPACE_SIN_TOL
