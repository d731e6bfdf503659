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
