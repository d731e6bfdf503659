"""Spectrum slicing against a known spectrum: the joined slices are exactly the roots up to the cut-off."""

import numpy as np
import pytest

from activemirror.errors import SolverRunError
from activemirror.fem_import.mystran import MystranRun
from activemirror.fem_import.reference import eigen
from activemirror.fem_import.reference.eigen import sliced_modes
from activemirror.fem_import.results import ModalResult


def _spectrum(seed: int = 3) -> np.ndarray:
    """Six rigid-body roots, then a plate-like spectrum (density rising with frequency) with close pairs."""
    rng = np.random.default_rng(seed)
    f = np.sort(np.concatenate([rng.uniform(0.5, 400.0, 900), 100.0 + rng.uniform(0, 1e-3, 40)]))
    pairs = f[::7] * (1 + 1e-7)  # near-repeated roots (symmetric petals)
    lam = np.sort(np.concatenate([np.zeros(6), (2 * np.pi * np.concatenate([f, pairs])) ** 2]))
    return lam


def _fake_solver(lam: np.ndarray):
    """The n roots nearest σ (σ = −1 when None), with the root value as a one-point 'shape'."""

    def solve(n, sigma, index):
        s = -1.0 if sigma is None else sigma
        pick = np.sort(np.argsort(np.abs(lam - s), kind="stable")[:n])
        shapes = np.zeros((pick.size, 1, 6))
        shapes[:, 0, 0] = pick
        return ModalResult(eigenvalues=lam[pick], point_ids=np.array([1]), point_types=np.array([1], dtype=np.int8),
                           shapes=shapes, normalization="mass", generalized_mass=None, frame="basic",
                           source=f"slice{index}"), None

    return solve


def test_slices_join_to_the_exact_spectrum():
    lam = _spectrum()
    joined, runs = sliced_modes(_fake_solver(lam), cutoff_hz=300.0, n_per_slice=120, max_slices=40, budget_s=1e9)
    assert len(runs) > 3
    cut = joined.eigenvalues.max()
    expected = np.flatnonzero(lam <= cut)
    assert cut >= (2 * np.pi * 300.0) ** 2
    np.testing.assert_array_equal(joined.shapes[:, 0, 0].astype(int), expected)  # every root once, in order


def test_disagreeing_overlap_is_reported():
    """A solver that loses roots inside the overlap of two windows must not be stitched silently."""
    lam = _spectrum()
    good = _fake_solver(lam)
    _, runs = sliced_modes(good, cutoff_hz=300.0, n_per_slice=120, max_slices=3, budget_s=1e9)
    lo1, hi0 = (2 * np.pi * runs[1].lowest_hz) ** 2, (2 * np.pi * runs[0].highest_hz) ** 2

    def lossy(n, sigma, index):
        result, run = good(n, sigma, index)
        if index == 1:  # keep the overlap's outermost roots, lose those strictly inside it
            ev = result.eigenvalues
            keep = ~((ev > lo1 * (1 + 1e-9)) & (ev < hi0 * (1 - 1e-9)))
            result = ModalResult(ev[keep], result.point_ids, result.point_types, result.shapes[keep],
                                 "mass", None, "basic", result.source)
        return result, run

    with pytest.raises(SolverRunError, match="disagree"):
        sliced_modes(lossy, cutoff_hz=300.0, n_per_slice=120, max_slices=3, budget_s=1e9)


def _window(lam: np.ndarray, index: np.ndarray, source: str) -> ModalResult:
    """A sorted window whose 'shape' is the root's index in the true spectrum (to count each root once)."""
    shapes = np.zeros((lam.size, 1, 6))
    shapes[:, 0, 0] = index
    return ModalResult(eigenvalues=np.asarray(lam, dtype=float), point_ids=np.array([1]),
                       point_types=np.array([1], dtype=np.int8), shapes=shapes, normalization="mass",
                       generalized_mass=None, frame="basic", source=source)


def _two_windows(lam, k_hi_old, k_lo_new, k_hi_new, noise=0.0):
    kept = _window(lam[:k_hi_old + 1], np.arange(k_hi_old + 1), "kept")
    idx = np.arange(k_lo_new, k_hi_new + 1)
    return kept, _window(lam[idx] * (1.0 + noise * np.where(idx % 2, -1.0, 1.0)), idx, "new")


def test_near_double_root_split_by_a_window_edge_joins():
    """A window may start on the upper member of a near-double root (the petals' 6-fold symmetry gives
    near-double pairs on the standard spectrum): the lower member, found only by the lower
    window, is no disagreement, and each root is kept once."""
    lam = (2 * np.pi * np.arange(1.0, 201.0)) ** 2
    lam[100] = lam[99] * (1 + 2e-7)  # roots 99 and 100: a near-double pair
    lam = np.sort(lam)
    kept, new = _two_windows(lam, 120, 100, 180)
    joined = eigen._join(kept, new)
    np.testing.assert_array_equal(joined.shapes[:, 0, 0].astype(int), np.arange(181))


def test_roots_found_twice_agree_within_float32_noise():
    """The same root from two shifts differs by float32 noise (OP2 eigenvalues; 4e-7 relative here): no false
    disagreement, and a root lost inside the overlap is still reported."""
    lam = (2 * np.pi * np.linspace(10.0, 500.0, 300)) ** 2
    kept, new = _two_windows(lam, 150, 120, 250, noise=4e-7)
    joined = eigen._join(kept, new)
    np.testing.assert_array_equal(joined.shapes[:, 0, 0].astype(int), np.arange(251))
    keep = np.ones(new.eigenvalues.size, bool)
    keep[10] = False  # root 130, inside the overlap 120…150
    lossy = _window(new.eigenvalues[keep], new.shapes[keep, 0, 0], "lossy")
    with pytest.raises(SolverRunError, match="disagree"):
        eigen._join(kept, lossy)


def test_window_inside_the_joined_modes_is_checked_not_joined():
    lam = (2 * np.pi * np.linspace(10.0, 500.0, 300)) ** 2
    kept, new = _two_windows(lam, 200, 50, 150)
    assert eigen._join(kept, new) is kept
    keep = np.ones(new.eigenvalues.size, bool)
    keep[40] = False
    with pytest.raises(SolverRunError, match="disagrees"):
        eigen._join(kept, _window(new.eigenvalues[keep], new.shapes[keep, 0, 0], "lossy"))


def test_mystran_cpu_time_read_from_its_standard_output(tmp_path):
    """MYSTRAN ends its standard output with its total CPU time (line copied from a standard slice run)."""
    (tmp_path / "mystran.stdout").write_text(" MYSTRAN terminated normally. Total CPU time =  1.52E+01 seconds\n")
    run = MystranRun(folder=tmp_path, deck=tmp_path / "m.dat", f06=tmp_path / "m.F06", op2=None, output4={},
                     wall_s=15.4, from_cache=False, warnings=())
    assert eigen.mystran_cpu_s(run) == pytest.approx(15.2)
    assert np.isnan(eigen.mystran_cpu_s(None))
