"""Least squares eq. (85)–(93): exact recovery on consistent data, recursive = batch, clear errors.

The reference everywhere is the known truth the data were made from (``F̄ = K̄ p̄ + F₀`` exactly, eq. (85)),
or an independent dense solve (``numpy.linalg.solve``) of the normal equations the recursion must reproduce.
"""

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from activemirror.errors import IdentificationError
from activemirror.identification import (
    PositionScaling,
    RecursiveLDL,
    design_matrix,
    identify_ldl,
    identify_qr,
)


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _consistent(k, f0, n, rng, half_range=1e-5):
    p = rng.uniform(-half_range, half_range, (n, k.shape[0]))
    return p, p @ k.T + f0


@pytest.mark.parametrize("solver", [identify_ldl, identify_qr])
def test_noise_free_recovery_to_1e9(truth, solver):
    """n_act = 30, K̄ ~ 1e3–1e4 N/m, positions ±10 µm: K̄_I to 1e-9 relative, F₀ to 1e-9 of the force scale."""
    k, f0 = truth
    p, f = _consistent(k, f0, 120, np.random.default_rng(1))
    est = solver(p, f)
    assert _rel(est.stiffness_n_per_m, k) < 1e-9
    # F₀'s absolute accuracy is set by the force magnitudes K̄ p̄ (~0.05 N), hence "of the force scale"
    assert np.max(np.abs(est.f0_n - f0)) < 1e-9 * np.sqrt(np.mean(f**2))
    assert est.rank == 31 and est.n_commands == 120
    assert est.residual_rms_n < 1e-12 * np.sqrt(np.mean(f**2))


def test_recursive_noise_free_recovery_to_1e9(truth):
    k, f0 = truth
    p, f = _consistent(k, f0, 120, np.random.default_rng(2))
    rls = RecursiveLDL(30)
    for row_p, row_f in zip(p, f, strict=True):
        rls.update(row_p, row_f)
    est = rls.estimate()
    assert _rel(est.stiffness_n_per_m, k) < 1e-9
    assert np.max(np.abs(est.f0_n - f0)) < 1e-9 * np.sqrt(np.mean(f**2))


def test_large_common_offset_is_harmless(truth):
    """Commands around +0.4 mm (a rigid shift) with ±10 µm spread: centring keeps the 1e-9 recovery."""
    k, f0 = truth
    p, _ = _consistent(k, f0, 120, np.random.default_rng(3))
    p = p + 4e-4
    est = identify_ldl(p, p @ k.T + f0)
    assert _rel(est.stiffness_n_per_m, k) < 1e-9


@settings(derandomize=True, max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_act=st.integers(1, 8), extra=st.integers(0, 24),
       p_exp=st.floats(-7.0, -3.0), k_exp=st.floats(2.0, 5.0))
def test_least_squares_exact_on_consistent_data(seed, n_act, extra, p_exp, k_exp):
    """Any K̄ (not even symmetric), any F₀, n ≥ n_act + 1 rows: both solvers return the truth.

    Bound: consistent data have zero residual, so the normal equations' forward error is about
    ``u κ(Ã)²`` and QR's ``u κ(Ã)`` (Higham, Accuracy and Stability, §20); with ``κ`` the reported condition of
    the scaled design matrix the test asserts ``100 (n_act + 1) u κ²`` plus a floor of 1e-13.
    """
    rng = np.random.default_rng(seed)
    k = rng.standard_normal((n_act, n_act)) * 10**k_exp
    f0 = rng.standard_normal(n_act) * 10**(k_exp + p_exp)
    n = n_act + 1 + extra
    p = rng.uniform(-1, 1, (n, n_act)) * 10**p_exp
    f = p @ k.T + f0
    scale = np.abs(k).max()
    for solver in (identify_ldl, identify_qr):
        est = solver(p, f)
        bound = 100 * (n_act + 1) * np.finfo(float).eps * est.condition**2 + 1e-13
        assert np.max(np.abs(est.stiffness_n_per_m - k)) <= bound * scale
        assert np.max(np.abs(est.f0_n - f0)) <= bound * scale * 10**p_exp


def test_design_matrix_is_eq_88():
    p = np.array([[1e-6, 2e-6], [3e-6, -4e-6], [0.0, 5e-6]])
    assert design_matrix(p).tolist() == [[1e-6, 2e-6, 1.0], [3e-6, -4e-6, 1.0], [0.0, 5e-6, 1.0]]


def test_scaling_is_a_reparametrization(truth):
    """scale_unknowns followed by unscale is the identity, and the scaled model predicts the same forces."""
    k, f0 = truth
    rng = np.random.default_rng(4)
    sc = PositionScaling(rng.uniform(-1e-4, 1e-4, 30), rng.uniform(1e-6, 1e-4, 30))
    x = sc.scale_unknowns(k, f0)
    k2, f02 = sc.unscale(x)
    assert _rel(k2, k) < 1e-14 and _rel(f02, f0) < 1e-12
    p = rng.uniform(-1e-5, 1e-5, (5, 30))
    assert _rel(sc.columns(p) @ x, p @ k.T + f0) < 1e-13


@pytest.mark.parametrize("epsilon", [1e-12, 1e-3])
def test_recursive_equals_batch_of_the_same_problem_after_k_updates(truth, epsilon):
    """After k rank-1 updates the recursion solves (εI + ÃᵀÃ) K̃ = ÃᵀB exactly (dense solve as reference)."""
    k, f0 = truth
    rng = np.random.default_rng(5)
    p, f = _consistent(k, f0, 150, rng)
    f = f + 1e-4 * rng.standard_normal(f.shape)  # inconsistent data: the prior matters
    rls = RecursiveLDL(30, epsilon=epsilon)
    done = 0
    for kk in (31, 60, 150):
        rls.update(p[done:kk], f[done:kk])
        done = kk
        a = rls.scaling.columns(p[:kk])
        r = epsilon * np.eye(31) + a.T @ a
        x_ref = np.linalg.solve(r, a.T @ f[:kk])
        est = rls.estimate()
        assert rls.n_updates == kk
        # two backward-stable solves of one SPD system differ by at most ~ 2 (n + 1) u κ(R) (Higham §10)
        bound = 2 * 31 * np.finfo(float).eps * np.linalg.cond(r)
        x_rec = rls.scaling.scale_unknowns(est.stiffness_n_per_m, est.f0_n)
        assert np.linalg.norm(x_rec - x_ref, 2) <= bound * np.linalg.norm(x_ref, 2)
        lower, d = rls.factors()
        assert _rel(lower @ np.diag(d) @ lower.T, epsilon * np.eye(31) + a.T @ a) < 1e-13


def test_recursive_approaches_unregularized_batch_within_the_epsilon_bound(truth):
    """(εI + R)⁻¹Z - R⁻¹Z = -ε (εI + R)⁻¹ X: relative gap at most ε / (ε + λ_min(R)) in scaled unknowns."""
    k, f0 = truth
    rng = np.random.default_rng(6)
    p, f = _consistent(k, f0, 62, rng)
    f = f + 1e-4 * rng.standard_normal(f.shape)
    eps = 1e-6
    rls = RecursiveLDL(30, epsilon=eps)
    rls.update(p, f)
    rec, batch = rls.estimate(), identify_ldl(p, f)
    a = rls.scaling.columns(p)
    lam_min = np.linalg.eigvalsh(a.T @ a)[0]
    x_rec = rls.scaling.scale_unknowns(rec.stiffness_n_per_m, rec.f0_n)
    x_bat = rls.scaling.scale_unknowns(batch.stiffness_n_per_m, batch.f0_n)
    gap = np.linalg.norm(x_rec - x_bat, 2) / np.linalg.norm(x_bat, 2)
    assert 0 < gap <= eps / (eps + lam_min) * (1 + 1e-6)


def test_recursive_block_update_equals_row_updates(truth):
    k, f0 = truth
    p, f = _consistent(k, f0, 40, np.random.default_rng(8))
    a, b = RecursiveLDL(30), RecursiveLDL(30)
    a.update(p, f)
    for i in range(40):
        b.update(p[i], f[i])
    la, da = a.factors()
    lb, db = b.factors()
    np.testing.assert_array_equal(da, db)
    np.testing.assert_array_equal(la, lb)


def test_recursive_prior_is_the_initial_estimate():
    """With K̃₀ given, a heavily weighted prior returns it (ε → ∞ limit of the Notes' objective)."""
    k0 = np.array([[1e4, 0.0], [0.0, 1e4]])
    rls = RecursiveLDL(2, epsilon=1e12, prior_stiffness_n_per_m=k0, prior_f0_n=np.array([1e-3, 0.0]))
    rng = np.random.default_rng(9)
    p = rng.uniform(-1e-5, 1e-5, (5, 2))
    rls.update(p, p @ np.array([[3e3, -1e3], [-1e3, 2e3]]).T)
    est = rls.estimate()
    assert _rel(est.stiffness_n_per_m, k0) < 1e-9


def test_symmetrized_is_explicit_and_keeps_the_fit_at_the_centroid(truth):
    k, f0 = truth
    rng = np.random.default_rng(10)
    p, f = _consistent(k, f0, 80, rng)
    est = identify_ldl(p, f + 1e-4 * rng.standard_normal(f.shape))
    assert est.asymmetry > 0  # least squares does not return a symmetric matrix by itself
    sym = est.symmetrized()
    assert sym.asymmetry == 0.0 and sym.method == "ldl+sym"
    c = p.mean(axis=0)
    assert _rel(sym.stiffness_n_per_m @ c + sym.f0_n, est.stiffness_n_per_m @ c + est.f0_n) < 1e-12


# ---------------------------------------------------------------- clear errors instead of garbage matrices


@pytest.mark.parametrize("solver", [identify_ldl, identify_qr])
def test_too_few_commands(truth, solver):
    k, f0 = truth
    p, f = _consistent(k, f0, 30, np.random.default_rng(11))
    with pytest.raises(IdentificationError, match=r"30 commands for n_act = 30 .* n_act \+ 1 = 31"):
        solver(p, f)


def test_recursive_too_few_commands(truth):
    k, f0 = truth
    p, f = _consistent(k, f0, 30, np.random.default_rng(12))
    rls = RecursiveLDL(30)
    rls.update(p, f)
    with pytest.raises(IdentificationError, match=r"30 commands for n_act = 30"):
        rls.estimate()


def _actuator_never_moves(p):
    p[:, 7] = 2e-6
    return p


def _two_actuators_always_equal(p):
    p[:, 3] = p[:, 4]
    return p


def _shared_pattern(p):
    p[:, 10:] = np.outer(p[:, 0], np.linspace(1, 2, 20))  # 20 actuators slaved to one
    return p


@pytest.mark.parametrize("damage, rank", [(_actuator_never_moves, 30), (_two_actuators_always_equal, 30),
                                          (_shared_pattern, 11)])
@pytest.mark.parametrize("solver", ["ldl", "qr", "recursive"])
def test_rank_deficient_data(truth, damage, rank, solver):
    """Rank 30 (one direction lost) and rank 11 (twenty lost) of 31 unknowns: the error names n, n_act, rank."""
    k, f0 = truth
    rng = np.random.default_rng(13)
    p = damage(rng.uniform(-1e-5, 1e-5, (200, 30)))
    f = p @ k.T + f0 + 1e-6 * rng.standard_normal((200, 30))
    pattern = rf"n = 200 commands has numerical rank {rank} < n_act \+ 1 = 31"
    with pytest.raises(IdentificationError, match=pattern):
        if solver == "recursive":
            rls = RecursiveLDL(30)
            rls.update(p, f)
            rls.estimate()
        else:
            {"ldl": identify_ldl, "qr": identify_qr}[solver](p, f)


def test_mismatched_and_nonfinite_data():
    with pytest.raises(IdentificationError, match="must both be"):
        identify_ldl(np.zeros((5, 2)), np.zeros((5, 3)))
    p = np.random.default_rng(14).uniform(size=(5, 2))
    p[2, 1] = np.nan
    with pytest.raises(IdentificationError, match="NaN"):
        identify_qr(p, p)
    with pytest.raises(IdentificationError, match="epsilon"):
        RecursiveLDL(3, epsilon=0.0)


def test_ldl_solve_handles_two_by_two_pivots():
    """The Bunch–Kaufman path with 2×2 blocks (a symmetric indefinite matrix) against numpy.linalg.solve."""
    from activemirror.identification.least_squares import _ldl_solve

    a = np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 3.0], [2.0, 3.0, 0.0]])  # zero diagonal forces 2×2 pivots
    _, d, _ = scipy.linalg.ldl(a)
    assert np.count_nonzero(np.diag(d, 1)) > 0
    rhs = np.arange(6.0).reshape(3, 2)
    np.testing.assert_allclose(_ldl_solve(a, rhs), np.linalg.solve(a, rhs), rtol=1e-13, atol=1e-13)
