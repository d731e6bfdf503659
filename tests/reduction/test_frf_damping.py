"""FRFs of the reduce report with one damping model for the reference and the reduced models (``report.py``).

With the same damping model on both sides the FRF error is the reduction's alone, and it has closed-form
bounds (derived in each test's docstring) checked here on the toy satellite (exact K, M, every mode):

* residualized modal model below the first truncated mode ω_c: the truncated modes' dynamic part,
  at most :math:`D_{aa}\\,\\rho/(1 - \\rho)` (structural) or :math:`D_{aa}(\\rho + 2\\xi\\sqrt\\rho)/(1 - \\rho)`
  (modal damping), :math:`\\rho = (\\Omega/\\omega_c)^2`;
* Guyan and Craig–Bampton: exact in statics and in the Ω² term, so their error starts at Ω⁴ with the
  coefficient :math:`v^T M (F - T\tilde F T^T) M v` of the fixed-interface flexibility they leave out
  (derived in :func:`check_error_series` from the Neumann series of the dynamic flexibility; the reductions:
  Guyan, AIAA J. 3(2), 1965; Craig & Bampton, AIAA J. 6(7), 1968), shrinking as Craig–Bampton keeps more
  fixed-interface modes.

References are independent of the report's code: dense LAPACK solves of :math:`K(1 + 2j\\xi) - \\Omega^2 M` and
scipy's dense eigensolution of the toy's K, M.
"""

import numpy as np
import pytest

from activemirror.errors import ConfigError
from activemirror.fem_import.reduction.craig_bampton import (
    assemble_components,
    component_models,
    split_components,
)
from activemirror.fem_import.reduction.guyan import guyan_model
from activemirror.fem_import.reduction.linalg import constrained_static, free_rigid_modes, generalized_eigh
from activemirror.fem_import.reduction.matrices import actuator_output_map, rigid_body_modes
from activemirror.fem_import.reduction.report import STRUCTURAL, reduction_report

XI = 0.005
CUTOFF_HZ = 300.0


@pytest.fixture(scope="module")
def toy_modes(toy):
    """Load vectors Uᵀ (n, 3) of actuators 0, 4, 8 and all finite modes of the toy: (ut, ω², x = UΦ)."""
    mats = toy.matrices.without_null_dofs()
    ut = actuator_output_map(mats.dofs, toy.fe.actuators, grid_ids=toy.fe.grid_ids, grid_xyz=toy.fe.grid_xyz,
                             rigid_links=mats.rigid_links)[[0, 4, 8]].T.toarray()
    w2, phi = generalized_eigh(mats.stiffness.toarray(), mats.mass.toarray())
    finite = np.isfinite(w2)
    return ut, w2[finite], ut.T @ phi[:, finite]


def split_at_cutoff(w2, x):
    """(ω_c², D_aa): the first truncated eigenvalue and the truncated modes' static sum Σ_l x_al²/ω_l² [m/N]."""
    trunc = w2 > (2 * np.pi * CUTOFF_HZ) ** 2
    return w2[trunc].min(), np.einsum("al,l->a", x[:, trunc] ** 2, 1.0 / w2[trunc])


def report_below_cutoff(toy, damping_model, n_frf=40):
    w_c_hz = np.sqrt(toy.fe.modes.eigenvalues[toy.fe.modes.eigenvalues > (2 * np.pi * CUTOFF_HZ) ** 2].min()) / (
        2 * np.pi)
    return reduction_report(toy.fe, toy.matrices, cutoff_hz=CUTOFF_HZ, frf_actuators=[0, 4, 8], n_frf=n_frf,
                            frf_max_hz=0.8 * w_c_hz, craig_bampton=False, frf_damping=damping_model)


def test_residualized_structural_within_the_truncated_modes_dynamic_part(toy, toy_modes, round_off):
    r"""Structural damping, reference: a dense solve of (K(1 + 2jξ) − Ω²M) u = Uᵀ at every frequency.

    Bound: with s = 1 + 2jξ and a_l = ω_l² s, the exact truncated part is Σ_l x_l²/(a_l − Ω²), the model's
    Σ_l x_l²/a_l = D/s; their difference is Σ_l (x_l²/a_l)·r_l/(1 − r_l), r_l = Ω²/a_l, and since |a_l| ≥ ω_l²
    and |1 − r_l| ≥ 1 − Ω²/ω_l² (Re a_l = ω_l²), it is at most D_aa ρ/(1 − ρ), ρ = (Ω/ω_c)². The comparison
    adds the round-off of the eigensolution behind the model (``round_off``, relative).
    """
    rep = report_below_cutoff(toy, STRUCTURAL)
    assert rep.frf_damping == STRUCTURAL
    ut, w2, x = toy_modes
    w2_c, d_aa = split_at_cutoff(w2, x)
    mats = toy.matrices.without_null_dofs()
    K, M = mats.stiffness.toarray(), mats.mass.toarray()
    f = np.asarray(rep.frf_frequencies_hz)
    ref = np.array([np.einsum("na,na->a", ut, np.linalg.solve(K * (1 + 2j * XI) - (2 * np.pi * fi) ** 2 * M, ut))
                    for fi in f])
    assert np.allclose(rep.frf_full, ref, rtol=round_off, atol=0.0)
    rho = (2 * np.pi * f[:, None]) ** 2 / w2_c
    bound = d_aa * rho / (1 - rho) + round_off * np.abs(ref)
    err = np.abs(rep.frf_methods["modal, residualized"] - ref)
    assert np.all(err <= bound), (err / bound).max()
    # sharper: the leading term Ω² Σ_l x_l²/a_l² is the error, to within the next term's bound:
    # 1/(a − Ω²) − 1/a − Ω²/a² = Ω⁴/(a²(a − Ω²)), at most ρ_l²/(1 − ρ_l)/ω_l² in modulus
    trunc_modes = w2 > (2 * np.pi * CUTOFF_HZ) ** 2
    a_l = w2[trunc_modes] * (1 + 2j * XI)
    leading = np.einsum("al,fl->fa", x[:, trunc_modes] ** 2, (2 * np.pi * f[:, None]) ** 2 / a_l**2)
    diff = rep.frf_methods["modal, residualized"] - ref
    assert np.all(np.abs(-diff - leading) <= d_aa * rho**2 / (1 - rho) + round_off * np.abs(ref))
    # the truncated model misses D/s itself: its error is at least |D/s| less the residualized bound
    trunc = np.abs(rep.frf_methods["modal, truncated"] - ref)
    assert np.all(trunc >= d_aa / abs(1 + 2j * XI) - bound)
    assert np.all(bound[f < 0.5 * np.sqrt(w2_c) / (2 * np.pi)] < 0.5 * d_aa)  # ... which is not vacuous there


def test_residualized_modal_damping_within_its_bound(toy, toy_modes, round_off):
    r"""Modal damping (the toy's default: it is small enough for all its modes), reference: scipy's modes.

    Bound: the exact truncated part Σ_l x_l²/(ω_l² − Ω² + 2jξω_lΩ) against the real D = Σ_l x_l²/ω_l² differs
    by Σ_l (x_l²/ω_l²)(ρ_l − 2jξ√ρ_l)/(1 − ρ_l + 2jξ√ρ_l), at most D_aa (ρ + 2ξ√ρ)/(1 − ρ): the 2ξ√ρ part is the
    truncated modes' damping, which a real residual cannot carry.
    """
    rep = report_below_cutoff(toy, None)
    assert rep.frf_damping == "modal"
    ut, w2, x = toy_modes
    w2_c, d_aa = split_at_cutoff(w2, x)
    f = np.asarray(rep.frf_frequencies_hz)
    w = 2 * np.pi * f[:, None]
    w2p = np.maximum(w2, 0.0)
    ref = np.einsum("am,fm->fa", x**2, 1.0 / (w2p - w**2 + 2j * XI * np.sqrt(w2p) * w))
    assert np.allclose(rep.frf_full, ref, rtol=round_off, atol=0.0)
    rho = w**2 / w2_c
    bound = d_aa * (rho + 2 * XI * np.sqrt(rho)) / (1 - rho) + round_off * np.abs(ref)
    err = np.abs(rep.frf_methods["modal, residualized"] - ref)
    assert np.all(err <= bound), (err / bound).max()
    # with the reference's own (modal) damping the model's FRF is its own: the two error summaries agree
    res = {m.method: m for m in rep.methods}["modal, residualized"]
    assert res.frf_max_error == res.frf_own_damping_max_error


def series_coefficients(K, M, R, B, C, n_terms):
    """c_k = C F (M F)^k B, k < n_terms, for the mean-axis flexibility F (``constrained_static``); (n_terms, n_a)."""
    out, y = [], constrained_static(K, M, R, B)
    for _ in range(n_terms):
        out.append(np.einsum("an,na->a", C, y))
        y = constrained_static(K, M, R, M @ y)
    return np.array(out)


@pytest.fixture(scope="module")
def full_series(toy, toy_modes):
    """h_k = uᵀF(MF)^k u, k = 0…3, of the full toy (mean-axis solves), and its ω₁² (scipy's modes)."""
    ut, w2, _ = toy_modes
    mats = toy.matrices.without_null_dofs()
    R = free_rigid_modes(mats.stiffness, rigid_body_modes(mats.dofs, toy.fe.grid_ids, toy.fe.grid_xyz))
    assert R.shape[1] == 6  # the toy is free-floating
    return series_coefficients(mats.stiffness.toarray(), mats.mass.toarray(), R, ut, ut.T, 4), w2[6]


def check_error_series(rep, name, reduced, full_series, round_off):
    r"""The structural-damping FRF error of a reduced model that holds the static response in its subspace.

    (K s − Ω²M)⁻¹ = Σ_k (Ω²)^k s^{−k−1} F(MF)^k on loads without rigid-body work (F the mean-axis flexibility),
    so H = Σ_k h_k Ω^{2k}/s^{k+1} with h_k = uᵀF(MF)^k u, and likewise for the reduced K̃, M̃ (h̃_k). When the
    static response v = Fu lies in the reduction basis T (v = T F̃ u: Guyan's static modes, Craig–Bampton's
    constraint modes), h₀ and h₁ = vᵀMv agree and h₂ − h̃₂ = vᵀM(F − TF̃Tᵀ)Mv ≥ 0: the error starts at Ω⁴. The
    remainder after k = 3 is at most 2 h₀ ρ₁⁴/(1 − ρ₁), ρ₁ = (Ω/ω₁)², since |h_k| ≤ h₀/ω₁^{2k} and ω̃₁ ≥ ω₁
    (Rayleigh). Returns h₂ − h̃₂.
    """
    full, w2_1 = full_series
    assert np.allclose(reduced[:2], full[:2], rtol=round_off, atol=0.0)  # statics and the Ω² term exact
    delta = full - reduced
    assert np.all(delta[2] > 0)  # the fixed-interface flexibility is positive definite
    f = np.asarray(rep.frf_frequencies_hz)
    om2, s = (2 * np.pi * f[:, None]) ** 2, 1 + 2j * XI
    leading = delta[2] * om2**2 / s**3 + delta[3] * om2**3 / s**4
    rho1 = om2 / w2_1
    bound = 2 * full[0] * rho1**4 / (1 - rho1) + round_off * np.abs(rep.frf_full)
    err = rep.frf_full - rep.frf_methods[name]
    assert np.all(np.abs(err - leading) <= bound), np.abs(err - leading) / bound
    return delta[2]


def test_guyan_error_starts_at_omega_to_the_fourth(toy, full_series, round_off):
    """Guyan with structural damping at 1, 2, 4 Hz (first elastic mode 13.9 Hz): :func:`check_error_series`.

    The coefficients are computed here by repeated mean-axis solves, not by the report's eigensolutions.
    """
    rep = reduction_report(toy.fe, toy.matrices, frf_actuators=[0, 4, 8], n_frf=3, frf_max_hz=4.0,
                           craig_bampton=False, frf_damping=STRUCTURAL)
    assert np.allclose(rep.frf_frequencies_hz, [1.0, 2.0, 4.0])
    gm = guyan_model(toy.fe, toy.matrices, damping=XI)  # the report's masters: defaults, grids from metadata
    rows, cols = gm.outputs.rows("actuator_displacement")[[0, 4, 8]], gm.inputs.rows("actuator_force")[[0, 4, 8]]
    check_error_series(rep, "Guyan", series_coefficients(gm.K, gm.M, gm.rigid_modes, gm.B[:, cols], gm.C_q[rows], 4),
                       full_series, round_off)


def test_craig_bampton_error_starts_at_omega_to_the_fourth_and_falls_with_the_cutoff(toy, full_series, round_off):
    """The Craig–Bampton assembly likewise (:func:`check_error_series`), at fixed-interface cutoffs 30 and 100 Hz:
    its Ω⁴ coefficient h₂ − h̃₂ falls as modes are added (each kept fixed-interface mode φ removes
    (φᵀMv)²/ω² ≥ 0 from vᵀM(F − TF̃Tᵀ)Mv, the mode sets being nested)."""
    deltas = []
    for cutoff in (30.0, 100.0):
        rep = reduction_report(toy.fe, toy.matrices, frf_actuators=[0, 4, 8], n_frf=3, frf_max_hz=4.0,
                               cb_cutoff_hz=cutoff, frf_damping=STRUCTURAL)
        split = split_components(toy.fe, toy.matrices)
        asm = assemble_components(toy.fe, split, component_models(toy.fe, toy.matrices, cutoff_hz=cutoff, split=split))
        u = asm.actuator_map[[0, 4, 8]]
        reduced = series_coefficients(asm.K.toarray(), asm.M.toarray(), asm.rigid_modes, u.T, u, 4)
        deltas.append(check_error_series(rep, "Craig-Bampton", reduced, full_series, round_off))
    assert np.all(deltas[1] < deltas[0])


def test_unknown_damping_model_is_an_error(toy):
    with pytest.raises(ConfigError, match="frf_damping = 'viscous'; give 'structural' or 'modal'"):
        reduction_report(toy.fe, toy.matrices, n_frf=3, craig_bampton=False, frf_damping="viscous")
