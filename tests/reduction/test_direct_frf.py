"""The full-model FRF reference of the reduce report by direct sparse solves (``report.direct_frf``).

References: a dense LAPACK solve of the same complex system on the toy satellite (360 DOFs), and, on the coarse
reference satellite (MYSTRAN's A-set K, M), the route the report used before: SuperLU's defaults (COLAMD column
ordering, partial pivoting) on the unscaled matrix. Two backward-stable solves of one system differ by at most
about κ(S)·(η₁ + η₂) relative, with κ(S) the condition number of the Jacobi-scaled matrix and η the measured
backward errors of the two solutions in it (Higham, Accuracy and Stability of Numerical Algorithms, 2nd ed.,
Thm. 7.2); that bound, estimated here with scipy's 1-norm estimator, is the tolerance.
"""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from activemirror.fem_import.reduction.linalg import generalized_eigh
from activemirror.fem_import.reduction.matrices import actuator_output_map
from activemirror.fem_import.reduction.report import DIRECT_BACKWARD_TOL, _backward_error, direct_frf

XI = 0.005


def load_vectors(fe, mats, acts):
    return actuator_output_map(mats.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                               rigid_links=mats.rigid_links)[acts].T.toarray()


def test_toy_against_a_dense_solve(toy, round_off):
    mats = toy.matrices.without_null_dofs()
    ut = load_vectors(toy.fe, mats, [0, 4, 8])
    f_el = toy.fe.modes.frequencies_hz[6:]
    # off resonance, at the first and a high resonance (the structural damping keeps the matrix regular)
    freqs = np.array([0.3, f_el[0], 0.5 * (f_el[2] + f_el[3]), f_el[20], 2e3])
    h = direct_frf(mats.stiffness, mats.mass, ut, freqs, XI)
    K, M = mats.stiffness.toarray(), mats.mass.toarray()
    for i, f in enumerate(freqs):
        x = np.linalg.solve(K * (1 + 2j * XI) - (2 * np.pi * f) ** 2 * M, ut)
        assert np.allclose(h[i], np.einsum("na,na->a", ut, x), rtol=round_off, atol=0.0)


def test_toy_against_the_sum_of_all_modes(toy, round_off):
    """Independent of any linear solve: the dense eigensolution of the toy's K, M (every mode, ΦᵀMΦ = I).

    With structural damping the modal sum is exact, not an approximation:
    (K(1 + 2jξ) − Ω²M)⁻¹ = Σ_m φ_m φ_mᵀ / (ω_m²(1 + 2jξ) − Ω²) (the rigid modes carry no relative actuator motion,
    the massless DOFs are condensed exactly by ``generalized_eigh``, and the loads sit on translations with mass).
    """
    mats = toy.matrices.without_null_dofs()
    ut = load_vectors(toy.fe, mats, [0, 4, 8])
    w2, phi = generalized_eigh(mats.stiffness.toarray(), mats.mass.toarray())
    finite = np.isfinite(w2)
    x = ut.T @ phi[:, finite]
    w2 = np.maximum(w2[finite], 0.0)
    f_el = np.sqrt(w2[6:]) / (2 * np.pi)
    freqs = np.array([0.7, f_el[0], f_el[1] * 1.01, f_el[5], 0.5 * (f_el[8] + f_el[9]), f_el[30], 1e3, 5e4])
    h = direct_frf(mats.stiffness, mats.mass, ut, freqs, XI)
    om2 = (2 * np.pi * freqs[:, None]) ** 2
    ref = np.einsum("am,fm->fa", x**2, 1.0 / (w2 * (1 + 2j * XI) - om2))
    assert np.all(np.abs(x[:, :6]) < 1e-9 * np.abs(x).max())  # self-equilibrated pairs: no rigid-mode load
    assert np.allclose(h, ref, rtol=round_off, atol=0.0)


@pytest.fixture(scope="module")
def coarse(tmp_path_factory, mystran_exe):
    """``(fe, matrices)`` of the coarse baseline reference model (MYSTRAN runs cached by deck hash)."""
    from activemirror.fem_import.model import load_femodel
    from activemirror.fem_import.reduction.nastran import deck_matrices
    from activemirror.fem_import.reference.build import build_reference_model

    out = tmp_path_factory.mktemp("frf_coarse")
    build_reference_model("coarse", hinge="baseline", out_dir=out, figures=False)
    fe = load_femodel(out / "femodel.h5")
    return fe, deck_matrices(out / "deck" / "reference_modes.bdf", out).without_null_dofs()


def scaled_condition(S) -> float:
    """κ₁(S) = ‖S‖₁‖S⁻¹‖₁ (estimated; S is complex symmetric, so S⁻ᴴ x = conj(S⁻¹ conj(x)))."""
    lu = spla.splu(S.tocsc())
    inv = spla.LinearOperator(S.shape, matvec=lu.solve, rmatvec=lambda x: np.conj(lu.solve(np.conj(x))),
                              dtype=complex)
    return float(abs(S).sum(axis=0).max() * spla.onenormest(inv))


@pytest.mark.mystran
@pytest.mark.slow
def test_coarse_against_superlu_defaults(coarse):
    fe, mats = coarse
    n_a = fe.actuators.count
    ut = load_vectors(fe, mats, [0, n_a // 2, n_a - 1])
    f_el = np.sqrt(fe.modes.eigenvalues[6:]) / (2 * np.pi)
    freqs = np.array([1.0, f_el[0], f_el[10], 100.0, 1000.0])
    h = direct_frf(mats.stiffness, mats.mass, ut, freqs, XI)
    K, M = mats.stiffness.tocsc(), mats.mass.tocsc()
    d = sp.diags(1.0 / np.sqrt(K.diagonal()))
    for i, f in enumerate(freqs):
        a = sp.csc_matrix(K * (1 + 2j * XI) - (2 * np.pi * f) ** 2 * M)
        x_old = spla.splu(a).solve(ut.astype(complex))  # the report's route before direct_frf
        h_old = np.einsum("na,na->a", ut, x_old)
        # the bound on |H_new − H_old|: both solutions of S y = D uᵀ (y = D⁻¹x), backward errors measured in S
        S, c = (d @ a @ d).tocsc(), d @ ut
        y_old = x_old / d.diagonal()[:, None]
        # direct_frf guarantees a backward error below DIRECT_BACKWARD_TOL (it re-solves otherwise)
        eta = _backward_error(S, y_old, c) + DIRECT_BACKWARD_TOL
        kappa = scaled_condition(S)
        bound = 2 * kappa * eta * np.abs(c).sum(axis=0) * np.abs(y_old).max(axis=0)
        print(f, np.abs(h[i] / h_old - 1), bound / np.abs(h_old), kappa, eta)
        assert np.all(np.abs(h[i] - h_old) <= bound), (f, np.abs(h[i] / h_old - 1), bound / np.abs(h_old))
