"""Noisy identification: exact Gauss–Markov error, the 1/√n trend, more data never hurts, eq. (102)–(103).

References: the least-squares covariance ``σ² (P_cᵀ P_c)⁻¹`` of each row of ``K̄_I`` for force errors only
(Gauss–Markov theorem; ``P_c`` the centred positions, Frisch–Waugh–Lovell for the intercept), the standard
error of a mean, and Widrow's quantization theorem (variance ``lsb²/12``).
"""

import numpy as np
import pytest

from activemirror.errors import ConfigError
from activemirror.identification import (
    NoiseModel,
    RecursiveLDL,
    SteadyData,
    add_averaging_errors,
    identify_ldl,
    n_averaged,
    noise_level,
)

SIGMA_F = 1e-5 / np.sqrt(1000)  # level-1 force noise averaged over eq. (103)'s n = 1000 samples [N]


def _expected_sq_error(p, sigma_f):
    """E‖K̂ - K̄‖_F² = n_act σ² tr((P_cᵀ P_c)⁻¹) for independent force errors of std σ."""
    pc = p - p.mean(axis=0)
    return p.shape[1] * sigma_f**2 * np.trace(np.linalg.inv(pc.T @ pc))


def test_error_equals_the_gauss_markov_prediction(random_spd):
    """Monte Carlo mean of ‖ΔK‖² over 40 draws within 10 % of the exact expectation.

    The per-draw squared error is a sum of 20 independent row terms; the test checks that the Monte Carlo
    standard error is below 2.5 %, so the 10 % bound is at least four standard errors wide.
    """
    rng = np.random.default_rng(101)
    n_act = 20
    k = random_spd(rng, n_act)
    p = rng.uniform(-1e-5, 1e-5, (400, n_act))
    f = p @ k.T
    sq = np.array([np.sum((identify_ldl(p, f + SIGMA_F * rng.standard_normal(f.shape)).stiffness_n_per_m
                           - k) ** 2) for _ in range(40)])
    expected = _expected_sq_error(p, SIGMA_F)
    se = sq.std(ddof=1) / np.sqrt(sq.size) / expected
    assert se < 0.025
    assert abs(sq.mean() / expected - 1.0) < 0.10


def test_error_follows_one_over_sqrt_n(random_spd):
    """RMS ‖ΔK‖_F × √n constant within a factor 1.15 for n = 160 … 2560 (n_act = 20), force and position noise.

    For force noise alone the exact factor is √(n/(n - n_act - 2)) (mean of an inverse Wishart matrix):
    1.07 at n = 160, 1.004 at 2560; position noise of level 1 (30 nm / √1000) adds an errors-in-variables
    bias of relative order (σ_p / 5.8 µm)² ≈ 3e-8, invisible here.  Monte Carlo: 12 draws per n.
    """
    rng = np.random.default_rng(102)
    n_act = 20
    k = random_spd(rng, n_act)
    noise = noise_level(1)
    scaled = []
    for n in (160, 640, 2560):
        p = rng.uniform(-1e-5, 1e-5, (n, n_act))
        clean = SteadyData(p, p, p @ k.T)
        errs = [np.linalg.norm(identify_ldl(d.p_bar_m, d.f_bar_n).stiffness_n_per_m - k)
                for d in (add_averaging_errors(clean, noise, 1000, rng) for _ in range(12))]
        scaled.append(np.sqrt(np.mean(np.square(errs))) * np.sqrt(n))
    scaled = np.array(scaled)
    assert scaled.max() / scaled.min() < 1.15


def test_more_data_does_not_degrade_the_estimate_in_expectation(random_spd):
    """Seeded Monte Carlo, 150 draws of a nested on-line sequence: the error after 44, 88, 176 rows.

    Stated bound: the mean paired change of ‖ΔK‖_F between consecutive checkpoints is negative by more than
    three standard errors (individual draws may get worse; the expectation may not).
    """
    rng = np.random.default_rng(103)
    n_act = 10
    k = random_spd(rng, n_act)
    checkpoints = (22, 44, 88, 176)
    errs = np.empty((150, len(checkpoints)))
    for t in range(150):
        p = rng.uniform(-1e-5, 1e-5, (checkpoints[-1], n_act))
        f = p @ k.T + 3 * SIGMA_F * rng.standard_normal(p.shape)
        rls, done = RecursiveLDL(n_act), 0
        for j, n in enumerate(checkpoints):
            rls.update(p[done:n], f[done:n])
            done = n
            errs[t, j] = np.linalg.norm(rls.estimate().stiffness_n_per_m - k)
    diff = np.diff(errs, axis=1)
    mean, se = diff.mean(axis=0), diff.std(axis=0, ddof=1) / np.sqrt(diff.shape[0])
    assert np.all(mean + 3 * se < 0)


def test_averaging_errors_have_the_eq_102_standard_deviation():
    """3000 × 30 draws: sample std of the added errors within 1 % (4 standard errors) of √((σ² + lsb²/12)/n)."""
    rng = np.random.default_rng(104)
    zeros = np.zeros((3000, 30))
    noise = noise_level(2)
    noisy = add_averaging_errors(SteadyData(zeros, zeros, zeros), noise, 250, rng)
    lsb_p, lsb_f = 1e-3 / 2**16, 0.4 / 2**16  # 16 bits over ±0.5 mm and ±0.2 N
    exp_p = np.sqrt((90e-9**2 + lsb_p**2 / 12) / 250)
    exp_f = np.sqrt((3e-5**2 + lsb_f**2 / 12) / 250)
    assert abs(noisy.p_bar_m.std() / exp_p - 1) < 0.01
    assert abs(noisy.f_bar_n.std() / exp_f - 1) < 0.01


def test_dithered_quantization_variance_against_explicit_samples():
    """Averaging 200 explicitly noisy, 16-bit-quantized samples (level 1) matches the lsb²/12 model.

    2000 trials at random true positions: the spread of the averages within 5 % (about 3 standard errors of
    a standard deviation from 2000 draws) of √((σ_p² + lsb²/12)/200) (Widrow's theorem: σ_p = 30 nm ≈ 2 lsb).
    """
    rng = np.random.default_rng(105)
    lsb = 1e-3 / 2**16
    truth = rng.uniform(-1e-5, 1e-5, 2000)
    samples = truth[:, None] + 30e-9 * rng.standard_normal((2000, 200))
    averaged = (np.round(samples / lsb) * lsb).mean(axis=1)
    expected = noise_level(1).std_of_mean(200)[0]
    assert abs((averaged - truth).std() / expected - 1) < 0.05


def test_level_0_is_noise_and_quantization_free():
    rng = np.random.default_rng(106)
    p = rng.uniform(size=(4, 3))
    out = add_averaging_errors(SteadyData(p, p, p), noise_level(0), 1000, rng)
    assert out.p_bar_m is p and out.f_bar_n is p
    levels = [noise_level(i) for i in range(4)]
    assert [lv.sigma_p_m for lv in levels] == [0.0, 30e-9, 90e-9, 150e-9]  # §11 list
    assert [lv.sigma_f_n for lv in levels] == [0.0, 1e-5, 3e-5, 5e-5]
    assert levels[0].lsb_p_m == 0 and levels[1].lsb_p_m == pytest.approx(15.2588e-9, rel=1e-5)
    with pytest.raises(ConfigError, match="noise level"):
        noise_level(4)


def test_eq_103_number_of_averaged_samples():
    """Table 3: 0.5 s steps at 4 kHz; with the last 20 % settled (§11) n = 400, with the last half 1000."""
    assert n_averaged(0.5, 4000.0, 0.8) == 400
    assert n_averaged(0.5, 4000.0, 0.5) == 1000
    with pytest.raises(ConfigError, match="nothing left"):
        n_averaged(0.5, 4000.0, 0.9999)
    with pytest.raises(ConfigError):
        NoiseModel(-1.0, 0.0)
