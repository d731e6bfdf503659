"""Sturm-checked shift-invert slices (fem_import/reference/eigen_scipy.py) against closed-form spectra.

Reference: a free-free chain of n equal masses m joined by n − 1 equal springs k has the eigenvalues
λ_j = (4k/m) sin²(jπ / 2n), j = 0 … n − 1 (one rigid-body mode, λ₀ = 0), e.g. Géradin & Rixen, *Mechanical
Vibrations*, 3rd ed., §4.6 (the discrete string / lumped bar; the same formula as the finite-difference
Laplacian with Neumann ends, Strang, *Computational Science and Engineering* §1.5).
"""

import logging
import math

import numpy as np
import pytest
import scipy.sparse as sp

from activemirror.errors import SolverRunError
from activemirror.fem_import.reference import eigen_scipy
from activemirror.fem_import.reference.eigen_scipy import grid_shapes_from_a_set, sliced_eigsh, sturm_count


def _chain(n: int, k: float = 1.0e6, m: float = 1.0):
    """K, M of the free-free chain and its closed-form eigenvalues [rad²/s²]."""
    main = np.full(n, 2.0 * k)
    main[[0, -1]] = k
    stiffness = sp.diags([main, np.full(n - 1, -k), np.full(n - 1, -k)], [0, -1, 1], format="csc")
    lam = 4.0 * k / m * np.sin(np.arange(n) * np.pi / (2 * n)) ** 2
    return stiffness, sp.identity(n, format="csc") * m, lam


def _hz(lam):
    return np.sqrt(np.abs(lam)) / (2 * math.pi)


def test_chain_spectrum_every_root_once_and_mass_normalised():
    """Many slices (40 roots each) to a cut-off inside the spectrum: exactly the closed-form roots below it,
    the rigid mode included (first shift negative), with φᵀMφ = I and small residuals."""
    k, m, lam = _chain(1500)
    cutoff = float(_hz(lam[400]))
    res = sliced_eigsh(k, m, cutoff_hz=cutoff, n_per_slice=40)
    below = lam[lam < (2 * math.pi * cutoff) ** 2]
    assert len(res.slices) >= 10
    np.testing.assert_allclose(res.eigenvalues[:below.size], below, rtol=1e-9, atol=1e-6)
    assert res.complete_to == pytest.approx((2 * math.pi * cutoff) ** 2)
    phi = res.vectors
    np.testing.assert_allclose(phi @ (m @ phi.T), np.eye(phi.shape[0]), atol=1e-8)
    resid = np.linalg.norm(k @ phi.T - (m @ phi.T) * res.eigenvalues, axis=0) / np.linalg.norm(k @ phi.T, axis=0)
    assert resid[1:].max() < 1e-7
    counts = res.sturm_points[:, 1]
    assert np.all(np.diff(counts) >= 0) and counts[-1] == below.size


def test_near_double_roots_across_slices_stay_orthogonal():
    """Two decoupled chains, the second 1e-6 stiffer: every elastic root is a pair 1e-6 apart (relative),
    closer than the cluster tolerance, like the petals' near-double roots. The joined spectrum holds both
    members of each pair once, and the vectors stay M-orthonormal across slice cuts (a pair is never split
    between two slices)."""
    k1, m1, lam1 = _chain(700)
    k2, _, lam2 = _chain(700, k=1.0e6 * (1 + 1e-6))
    k, m = sp.block_diag([k1, k2], format="csc"), sp.block_diag([m1, m1], format="csc")
    cutoff = float(_hz(lam1[150]))
    res = sliced_eigsh(k, m, cutoff_hz=cutoff, n_per_slice=30)
    both = np.sort(np.r_[lam1, lam2])
    below = both[both < (2 * math.pi * cutoff) ** 2]
    assert len(res.slices) >= 6
    np.testing.assert_allclose(res.eigenvalues[:below.size], below, rtol=1e-9, atol=1e-6)
    phi = res.vectors
    np.testing.assert_allclose(phi @ (m @ phi.T), np.eye(phi.shape[0]), atol=1e-7)


@pytest.mark.parametrize("workers", [1, 2])
def test_exact_double_roots_with_the_cutoff_on_one(workers, caplog):
    """Two identical chains: exactly double roots, with the cut-off (and so the last planned shift) exactly on
    one. The near-singular solves there spoil the other Ritz pairs (backward errors up to 1e-4, found by the
    residual check), the shift is moved off the root, and every root below the cut-off is found twice, with
    φᵀMφ = I. (The code before the Rayleigh–Ritz and deflation changes stopped here with "disagree in their
    overlap".) The move is logged in the calling process, also when the slices run in spawned workers (whose
    own log records never reached the build log)."""
    k1, m1, lam1 = _chain(700)
    k, m = sp.block_diag([k1, k1], format="csc"), sp.block_diag([m1, m1], format="csc")
    cutoff = float(_hz(lam1[150]))
    with caplog.at_level(logging.WARNING, logger="activemirror.fem_import.reference.eigen_scipy"):
        res = sliced_eigsh(k, m, cutoff_hz=cutoff, n_per_slice=30, workers=workers)
    assert any("lies on a root: moved by" in r.getMessage() for r in caplog.records)
    both = np.sort(np.r_[lam1, lam1])
    below = both[both < lam1[150] * (1 - 1e-12)]
    np.testing.assert_allclose(res.eigenvalues[:below.size], below, rtol=1e-9, atol=1e-6)
    phi = res.vectors[:below.size]
    np.testing.assert_allclose(phi @ (m @ phi.T), np.eye(below.size), atol=1e-8)
    assert all(abs(s.sigma - lam1[150]) > 1e-9 * lam1[150] for s in res.slices)


def test_singular_mass_massless_dofs():
    """Massless DOFs (M positive semi-definite, like the shells' rotations without rotary inertia): a chain
    whose every other node has no mass condenses statically to the chain of the massive nodes with springs
    k/2 (two springs k in series), so λ_j = (4(k/2)/m) sin²(jπ / 2n_mass)."""
    n_mass = 400
    n = 2 * n_mass - 1
    kk = 1.0e6
    main = np.full(n, 2.0 * kk)
    main[[0, -1]] = kk
    stiffness = sp.diags([main, np.full(n - 1, -kk), np.full(n - 1, -kk)], [0, -1, 1], format="csc")
    masses = np.zeros(n)
    masses[::2] = 1.0
    lam = 4.0 * (kk / 2) * np.sin(np.arange(n_mass) * np.pi / (2 * n_mass)) ** 2
    cutoff = float(_hz(lam[120]))
    res = sliced_eigsh(stiffness, sp.diags(masses, format="csc"), cutoff_hz=cutoff, n_per_slice=40)
    below = lam[lam < (2 * math.pi * cutoff) ** 2]
    np.testing.assert_allclose(res.eigenvalues[:below.size], below, rtol=1e-9, atol=1e-6)


def test_same_result_twice_and_with_two_workers():
    """Deterministic: the seeded start vector and the input-only plan give bit-identical modes, whatever the
    number of worker processes."""
    k, m, lam = _chain(900)
    cutoff = float(_hz(lam[200]))
    a = sliced_eigsh(k, m, cutoff_hz=cutoff, n_per_slice=40)
    b = sliced_eigsh(k, m, cutoff_hz=cutoff, n_per_slice=40)
    c = sliced_eigsh(k, m, cutoff_hz=cutoff, n_per_slice=40, workers=2)
    for other in (b, c):
        np.testing.assert_array_equal(a.eigenvalues, other.eigenvalues)
        np.testing.assert_array_equal(a.vectors, other.vectors)
        assert [s.sigma for s in a.slices] == [s.sigma for s in other.slices]


def test_max_roots_returns_the_lowest_roots():
    k, m, lam = _chain(900)
    res = sliced_eigsh(k, m, cutoff_hz=float(_hz(lam[-1])), n_per_slice=40, max_roots=70)
    np.testing.assert_allclose(res.eigenvalues, lam[:70], rtol=1e-9, atol=1e-6)
    assert res.complete_to == res.eigenvalues[-1]


def test_sturm_count_equals_the_closed_form_count():
    k, m, lam = _chain(300)
    for sigma in (-1.0, 0.5 * lam[10] + 0.5 * lam[11], 0.5 * (lam[200] + lam[201])):
        assert sturm_count(k, m, sigma) == np.count_nonzero(lam < sigma)


def test_negative_eigenvalues_are_an_error():
    """An indefinite K (a negative spring, like a spurious mode from singular DOFs) fails with a clear error."""
    k, m, _ = _chain(200)
    k = (k - sp.diags(np.r_[3.0e6, np.zeros(199)])).tocsc()
    with pytest.raises(SolverRunError, match="below σ₀"):
        sliced_eigsh(k, m, cutoff_hz=10.0)


def test_shift_on_an_eigenvalue_is_a_clear_error():
    stiffness, mass = sp.diags([1.0, 4.0, 9.0], format="csc"), sp.identity(3, format="csc")
    with pytest.raises(SolverRunError, match="singular"):
        sturm_count(stiffness, mass, 4.0)


def test_too_many_slices_is_an_error():
    k, m, lam = _chain(600)
    with pytest.raises(SolverRunError, match="max_slices"):
        sliced_eigsh(k, m, cutoff_hz=float(_hz(lam[300])), n_per_slice=20, max_slices=3)


def test_slice_without_roots_is_an_error():
    with pytest.raises(SolverRunError, match="no roots"):
        eigen_scipy._window((1.0, np.zeros(0), np.zeros((3, 0)), 0, 0.0, 0.0, np.zeros(0)), 0)


def test_rbe2_dependent_grid_moves_rigidly():
    """G-set recovery: a dependent grid 1 m along x of its independent grid, which rotates by θ_z = 1e-3 rad
    and translates by (1, 2, 3) mm, moves by u + θ × r = (1, 3, 3) mm and rotates alike; the SPC'd component
    (grid 1, R1 absent from the A-set) is zero."""
    grid_ids = np.array([1, 2])
    xyz = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    dofs = np.array([[1, 1], [1, 2], [1, 3], [1, 5], [1, 6]])
    vec = np.array([[1e-3, 2e-3, 3e-3, 0.0, 1e-3]])
    out = grid_shapes_from_a_set(vec, dofs, grid_ids, xyz, np.array([[2, 1]]))
    np.testing.assert_allclose(out[0, 0], [1e-3, 2e-3, 3e-3, 0.0, 0.0, 1e-3])
    np.testing.assert_allclose(out[0, 1], [1e-3, 3e-3, 3e-3, 0.0, 0.0, 1e-3])


def test_a_set_spoint_is_rejected():
    with pytest.raises(SolverRunError, match="SPOINT"):
        grid_shapes_from_a_set(np.zeros((1, 1)), np.array([[7, 0]]), np.array([1]), np.zeros((1, 3)), None)
