"""Quantization within half a step, saturation never exceeded, noise statistics within 3-sigma bounds."""

import numpy as np
import pytest

from activemirror.control import MirrorController, reference_groups, table2
from activemirror.control.quantize import NoiseSource, Quantizer, saturate


@pytest.mark.parametrize("bits, half_range", [(16, 5e-4), (16, 0.2), (8, 1.0)])
def test_quantization_error_within_half_lsb(bits, half_range):
    q = Quantizer(bits, half_range)
    assert q.lsb == 2 * half_range / 2**bits  # definition of the step of a uniform converter
    x = np.random.default_rng(0).uniform(-half_range, half_range - q.lsb, 100_000)
    err = q(x) - x
    assert np.all(np.abs(err) <= 0.5 * q.lsb * (1 + 1e-12))
    # the output lies on the grid of integer multiples of the step
    codes = q(x) / q.lsb
    np.testing.assert_allclose(codes, np.rint(codes), atol=1e-9)


def test_study_resolutions():
    # §7: 16 bits over ±0.5 mm gives the 15 nm position resolution quoted in the study
    assert round(Quantizer(16, 5e-4).lsb * 1e9, 1) == 15.3
    assert Quantizer(None, 1.0)(np.array([0.123]))[0] == 0.123


def test_quantizer_clips_outside_range():
    q = Quantizer(4, 1.0)  # codes -8..7, step 1/8
    np.testing.assert_array_equal(q(np.array([-5.0, 5.0])), [-1.0, 7 / 8])


def test_saturation_is_never_exceeded_by_the_controller_output():
    preset = table2(4000)
    g = reference_groups()
    n = g.size
    k = 1e3 * np.eye(n)
    c = MirrorController(preset.config, preset.dt_s, np.random.default_rng(3), g, stiffness_n_per_m=k)
    c.command(0.0, np.full(n, 4e-4))  # needs 0.4 N per actuator through the feedforward: twice the limit
    rng = np.random.default_rng(4)
    limit = preset.config.actuator.saturation_n
    seen = False
    for i in range(600):
        out = c.step(i * preset.dt_s, rng.uniform(-5e-4, 5e-4, n))
        assert np.abs(out.force_n).max() <= limit and np.abs(out.force_held_n).max() <= limit
        seen |= bool(out.saturated.any())
    assert seen  # the limit was actually active


def test_saturate_flags():
    y, flags = saturate(np.array([-1.0, -0.2, 0.0, 0.2, 1.0]), 0.2)
    np.testing.assert_array_equal(y, [-0.2, -0.2, 0.0, 0.2, 0.2])
    np.testing.assert_array_equal(flags, [True, False, False, False, True])


@pytest.mark.parametrize("sigma", [30e-9, 1e-5])
def test_noise_statistics_within_3_sigma(sigma):
    n, m = 186, 2000
    src = NoiseSource(np.random.default_rng(5), sigma, n)
    w = np.array([src.sample() for _ in range(m)])
    N = w.size
    # mean of N iid N(0, σ²) samples has standard deviation σ/sqrt(N)
    assert abs(w.mean()) < 3 * sigma / np.sqrt(N)
    # sample variance has standard deviation σ² sqrt(2/(N-1))
    assert abs(w.var(ddof=1) - sigma**2) < 3 * sigma**2 * np.sqrt(2 / (N - 1))
    # no correlation between consecutive samples: lag-1 correlation ~ N(0, 1/N)
    r1 = np.mean(w[1:] * w[:-1]) / sigma**2
    assert abs(r1) < 3 / np.sqrt(w[1:].size)


def test_controller_measurement_noise_statistics():
    # a noisy controller on a constant true position: p_mes - S is noise (σ = 30 nm) plus quantization error
    # (uniform, variance lsb²/12): total variance σ² + lsb²/12 (independent sum)
    preset = table2(4000)
    g = reference_groups()
    c = MirrorController(preset.config, preset.dt_s, np.random.default_rng(6), g, stiffness_n_per_m=np.eye(g.size))
    s = np.full(g.size, 1.234e-5)
    e = np.array([c.step(i * preset.dt_s, s).measured_m - s for i in range(500)])
    lsb = 2 * 5e-4 / 2**16
    sg2, su2 = 30e-9**2, lsb**2 / 12
    var = sg2 + su2
    # fourth central moment of the sum: 3σ_g⁴ + 6σ_g²σ_u² + lsb⁴/80; the sample variance's variance is (μ4 - var²)/N
    mu4 = 3 * sg2**2 + 6 * sg2 * su2 + lsb**4 / 80
    N = e.size
    assert abs(e.mean()) < 3 * np.sqrt(var / N)
    assert abs(e.var() - var) < 3 * np.sqrt((mu4 - var**2) / N)
