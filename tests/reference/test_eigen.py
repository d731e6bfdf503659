"""Spectrum slicing against a known spectrum: the joined slices are exactly the roots up to the cut-off."""

import numpy as np
import pytest

from activemirror.errors import SolverRunError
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
