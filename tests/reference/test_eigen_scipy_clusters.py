"""Sturm-checked scipy slices on multiple and near-multiple roots (fem_import/reference/eigen_scipy.py).

The model is six uncoupled "petals": copies of one free-free spring chain with random springs (1e3 … 1e7 N/m)
and random lumped masses (0.5 … 2 kg), the stiffness of copy c scaled by (1 + s_c) with
s = (0, 0, 1e-9, 1e-8, 1e-7, 1e-6). Every eigenvalue of the single chain, λ_j, is therefore a cluster of six
roots λ_j (1 + s_c): an exactly double root and four more split from it by 1e-9 … 1e-6 (relative), with the
eigenvectors e_c ⊗ v_j (exact structure of a block-diagonal pencil). Like the six petals of the standard model
with stiffened hinges, where single-vector Lanczos misses a copy now and then.

Reference values: the exact structure (each cluster is λ_j (1 + s_c), so its splits are known without any
solver); the single chain's λ_j and v_j from LAPACK's dense generalized symmetric solver (``scipy.linalg.eigh``,
200 DOFs; at λ_max / λ₁ ≈ 1e7 its normwise error bound, like that of the slices, is about 1e-9 relative at the
lowest elastic root), times (1 + s_c); the Sturm counts of the final slices (independent LDLᵀ factorisations
of K − σM).

Without the deflated restarts the slicing stops on this model with "slices at σ = -1 and … rad²/s²
disagree in their overlap 0.496 … 0.969 Hz (6 vs 5 roots)"
(σ₁ = 71.65 rad²/s²): one slice missed a copy of the double root; ``test_without_restarts_the_missed_copy_is_an_error`` keeps that
failure visible.
"""

import math

import numpy as np
import pytest
import scipy.linalg as sl
import scipy.sparse as sp

from activemirror.errors import SolverRunError
from activemirror.fem_import.reference import eigen_scipy
from activemirror.fem_import.reference.eigen_scipy import sliced_eigsh, sturm_count

SPLITS = (0.0, 0.0, 1e-9, 1e-8, 1e-7, 1e-6)
N_CHAIN = 200
N_CLUSTERS = 40  # cut-off between the 40th and 41st cluster


def _chain(n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    springs = 10 ** rng.uniform(3.0, 7.0, n - 1)
    main = np.zeros(n)
    main[:-1] += springs
    main[1:] += springs
    return (sp.diags([main, -springs, -springs], [0, -1, 1], format="csc"),
            sp.diags(rng.uniform(0.5, 2.0, n), format="csc"))


@pytest.fixture(scope="module")
def petals():
    """(K, M, reference λ ascending with its cluster index and copy, chain eigenvectors (n, n), cut-off [Hz])."""
    k0, m0 = _chain(N_CHAIN)
    lam0, v0 = sl.eigh(k0.toarray(), m0.toarray())
    lam0[0] = 0.0  # the rigid-body mode
    stiffness = sp.block_diag([k0 * (1.0 + s) for s in SPLITS], format="csc")
    mass = sp.block_diag([m0] * len(SPLITS), format="csc")
    ref = np.array([(lam * (1.0 + s), j, c) for j, lam in enumerate(lam0) for c, s in enumerate(SPLITS)])
    ref = ref[np.argsort(ref[:, 0], kind="stable")]
    cutoff_hz = math.sqrt(0.5 * (lam0[N_CLUSTERS - 1] + lam0[N_CLUSTERS])) / (2.0 * math.pi)
    return stiffness, mass, ref, v0, cutoff_hz


@pytest.fixture(scope="module")
def solved(petals):
    stiffness, mass, _, _, cutoff_hz = petals
    return sliced_eigsh(stiffness, mass, cutoff_hz=cutoff_hz, n_per_slice=30)


def test_every_copy_of_every_cluster_once(petals, solved):
    """All 6 × 40 roots below the cut-off (the double and the 1e-9 … 1e-6 splits) within 1e-9 of LAPACK's
    (both solvers' error bound), each cluster's splits λ_{j,c} / λ_{j,0} − 1 equal to s_c within 1e-10 (so even
    the 1e-9 split is resolved), found by a solution that needed deflated restarts (ARPACK missed copies in the
    first runs)."""
    _, _, ref, _, _ = petals
    n = len(SPLITS) * N_CLUSTERS
    lam = solved.eigenvalues
    assert np.count_nonzero(lam < solved.complete_to) == n
    np.testing.assert_allclose(lam[6:n], ref[6:n, 0], rtol=1e-9)
    assert np.all(np.abs(lam[:6]) < 1e-6)
    clusters = lam[:n].reshape(N_CLUSTERS, len(SPLITS))[1:]
    np.testing.assert_allclose(clusters / clusters[:, :1] - 1.0, np.broadcast_to(SPLITS, clusters.shape), rtol=0,
                               atol=1e-10)
    assert sum(s.restarts for s in solved.slices) >= 1
    assert len(solved.slices) >= 6  # the clusters straddle several overlaps


def test_sturm_counts_hold_at_every_point(petals, solved):
    """At every shift and cut the result was checked against, a fresh factorisation's count equals the number
    of returned roots below it and the number of reference roots below it."""
    stiffness, mass, ref, _, _ = petals
    for sigma, count in solved.sturm_points:
        assert count == np.count_nonzero(ref[:, 0] < sigma)
        if sigma < solved.complete_to:
            assert count == np.count_nonzero(solved.eigenvalues < sigma)
    mid = 0.5 * (ref[6 * 20 - 1, 0] + ref[6 * 20, 0])
    assert sturm_count(stiffness, mass, mid) == 6 * 20


def test_vectors_mass_orthonormal_and_cluster_subspaces_exact(petals, solved):
    """ΦᵀMΦ = I across all slices, and each cluster's six computed vectors span the exact subspace
    {e_c ⊗ v_j} (largest principal-angle sine below 1e-6); the single vectors of the 1e-9 split are not
    defined alone, only the subspace is."""
    _, mass, _, v0, _ = petals
    n = len(SPLITS) * N_CLUSTERS
    phi = solved.vectors[:n].T
    np.testing.assert_allclose(phi.T @ (mass @ phi), np.eye(n), atol=1e-9)
    m0 = mass[:N_CHAIN, :N_CHAIN]
    for j in range(1, N_CLUSTERS):
        exact = sp.kron(sp.identity(len(SPLITS)), v0[:, j:j + 1] / math.sqrt(v0[:, j] @ (m0 @ v0[:, j]))).toarray()
        got = phi[:, 6 * j:6 * j + 6]
        cos = np.linalg.svd(exact.T @ (mass @ got), compute_uv=False)
        assert math.sqrt(max(0.0, 1.0 - cos.min() ** 2)) < 1e-6, j


def test_without_restarts_the_missed_copy_is_an_error(petals, monkeypatch):
    """With the deflated restarts switched off the same slices report the missed copy (never a short
    spectrum): the Sturm / overlap checks stay the independent check."""
    stiffness, mass, _, _, cutoff_hz = petals
    monkeypatch.setattr(eigen_scipy, "MAX_RESTARTS", 0)
    with pytest.raises(SolverRunError, match="deflated restarts"):
        sliced_eigsh(stiffness, mass, cutoff_hz=cutoff_hz, n_per_slice=30)


def test_rayleigh_ritz_drops_repeated_directions():
    """A basis with a column repeated (as a deflated restart that finds a known vector again) gives each
    eigenpair once: diag(1, 4, 9) with e₁, e₂, e₂ → λ = 1, 4."""
    k, m = sp.diags([1.0, 4.0, 9.0], format="csc"), sp.identity(3, format="csc")
    phi = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0 + 1e-12], [0.0, 0.0, 0.0]])
    lam, vec = eigen_scipy._rayleigh_ritz(k, m, phi)
    np.testing.assert_allclose(lam, [1.0, 4.0], rtol=1e-12)
    np.testing.assert_allclose(np.abs(vec), [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]], atol=1e-12)


def test_overlap_subspaces_agree_and_a_different_subspace_is_an_error(solved):
    """The solution's overlaps agree in subspace (largest principal-angle sine of a cluster well below
    ``SUBSPACE_SIN_TOL``); two windows with the same roots but another vector for one of them are reported."""
    assert 0.0 <= solved.overlap_sine < 1e-6
    m = sp.identity(8, format="csc")
    lam = np.array([1.0, 2.0, 3.0, 4.0])
    rec = eigen_scipy.ScipySlice(2.5, 4, 1, 0.0, 1.0, 0, 0.0, 0.0)
    a = eigen_scipy._Window(2.5, lam, np.eye(8)[:, :4], 1, 10.0, rec)
    b = eigen_scipy._Window(2.6, lam, np.eye(8)[:, [0, 1, 6, 3]], 1, 10.0, rec)  # root 3 with another vector
    with pytest.raises(SolverRunError, match="subspaces of the cluster at"):
        eigen_scipy._check_overlap(a, b, m)
    assert eigen_scipy._check_overlap(a, a, m) == ([], 0.0)
