"""Fig. 8 percentage errors and the one-step position error of eq. (67)–(68).

References: hand-computed percentages; the steady state of eq. (65) solved directly with numpy.
"""

import numpy as np
import pytest

from activemirror.errors import IdentificationError
from activemirror.identification import format_error_table, one_step_position_error, stiffness_errors


def test_percentages_by_hand():
    k = np.array([[1000.0, -10.0, 0.0], [-10.0, 4000.0, 1e-3], [0.0, 1e-3, 9000.0]])
    k_hat = k + np.array([[10.0, 1.0, 3.0], [0.0, -20.0, 1e-3], [0.0, 0.0, 0.0]])
    e = stiffness_errors(k_hat, k)
    np.testing.assert_allclose(e.diagonal_pct, [1.0, -0.5, 0.0])  # 10/1000, -20/4000, 0
    assert e.off_diagonal_pct[0, 1] == pytest.approx(100 * 1.0 / np.sqrt(1000 * 4000))  # 0.05 %
    assert e.off_diagonal_pct[0, 2] == pytest.approx(100 * 3.0 / np.sqrt(1000 * 9000))  # 0.1 %
    # Fig. 8b's element-wise view: 100 % on a near-null 1e-3 N/m coupling, undefined on an exact zero
    assert e.elementwise_pct[1, 2] == pytest.approx(100.0)
    assert np.isnan(e.elementwise_pct[0, 2]) and np.isnan(e.off_diagonal_pct[1, 1])
    assert e.max_abs_diagonal_pct == pytest.approx(1.0)
    assert e.rms_diagonal_pct == pytest.approx(np.sqrt((1.0 + 0.25) / 3))
    text = format_error_table(e)
    assert "diagonal" in text and "1 %" in text


def test_reference_needs_a_positive_diagonal():
    with pytest.raises(IdentificationError, match="positive diagonal"):
        stiffness_errors(np.eye(2), np.diag([1.0, 0.0]))
    with pytest.raises(IdentificationError, match="equal and square"):
        stiffness_errors(np.eye(2), np.eye(3))


def test_one_step_error_equals_the_direct_eq_65_steady_state(random_spd):
    """(K̄ + K_P) p̄₁ = K_P p_req + F̄₀ + K̄_I (p_req - p̄₀), F̄₀ = K̄ p̄₀ (eq. (65)–(66)), solved directly."""
    rng = np.random.default_rng(301)
    k = random_spd(rng, 8)
    k_id = k * (1 + 0.01 * rng.standard_normal((8, 8)))
    kp = np.full(8, 1000.0)
    p_req, p0 = rng.uniform(-1e-4, 1e-4, (2, 8))
    p1 = np.linalg.solve(k + np.diag(kp), kp * p_req + k @ p0 + k_id @ (p_req - p0))
    err = one_step_position_error(k, k_id, kp, p_req, p0)
    np.testing.assert_allclose(err, p1 - p_req, rtol=1e-10, atol=1e-22)
    assert np.all(one_step_position_error(k, k, kp, p_req, p0) == 0.0)  # K̄_I = K̄: one-step convergence


def test_residual_over_noise_is_one_on_settled_data_and_sees_unmodelled_errors(random_spd):
    """Eq. (102) noise only: the ratio is 1 within its sampling error (chi-square: std 1/sqrt(2 (n - n_act - 1)
    n_act) = 0.0066 here, bound 0.03 = 4.6 std); an extra per-step error of twice the noise's equation-error std
    (something still ringing in the window) gives sqrt(1 + 2²) = 2.24 (std 0.015, bound 0.07) — the settle check
    of the simulated process."""
    from activemirror.identification import NoiseModel, SteadyData, add_averaging_errors, identify_ldl
    from activemirror.identification.metrics import residual_over_noise

    rng = np.random.default_rng(104)
    n_act, n, n_avg = 20, 600, 1000
    k = random_spd(rng, n_act)
    noise = NoiseModel(30e-9, 1e-5)
    p = rng.uniform(-1e-5, 1e-5, (n, n_act))
    data = add_averaging_errors(SteadyData(p, p, p @ k.T), noise, n_avg, rng)
    est = identify_ldl(data.p_bar_m, data.f_bar_n)
    ratio = residual_over_noise(est.stiffness_n_per_m, est.f0_n, data.p_bar_m, data.f_bar_n, noise, n_avg)
    assert abs(ratio - 1.0) < 0.03
    sp, sf = noise.std_of_mean(n_avg)
    sigma = np.sqrt(sf**2 + (k**2).sum(axis=1) * sp**2)
    f_bad = data.f_bar_n + 2.0 * sigma * rng.standard_normal((n, n_act))
    bad = identify_ldl(data.p_bar_m, f_bad)
    ratio_bad = residual_over_noise(bad.stiffness_n_per_m, bad.f0_n, data.p_bar_m, f_bad, noise, n_avg)
    assert abs(ratio_bad - np.sqrt(5.0)) < 0.07
    with pytest.raises(IdentificationError, match="n_act \\+ 2"):
        residual_over_noise(k, np.zeros(n_act), p[:21], p[:21] @ k.T, noise, n_avg)
    with pytest.raises(IdentificationError, match="noise model"):
        residual_over_noise(k, np.zeros(n_act), p, p @ k.T, NoiseModel(0.0, 0.0), n_avg)
