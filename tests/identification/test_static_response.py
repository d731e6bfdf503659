"""Static response eq. (94)–(101) against independent solutions, and identification from it.

References: dense ``numpy.linalg.solve`` of the coupled equations (eq. (98), both forms) written as one block
system; a time-marched damped 3-DOF system settling under the proportional feedback (``scipy.integrate``).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from activemirror.errors import ConfigError, IdentificationError
from activemirror.identification import (
    StaticPlant,
    add_averaging_errors,
    identify_ldl,
    noise_level,
    random_commands,
    reference_from_flexibility,
    sigma_from_run,
    steady_response,
    stiffness_errors,
)


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_residualized_steady_state_equals_the_coupled_block_solve(truth):
    """Eq. (99) with one LU vs [[K̄, -I], [K_P, I]] [p̄; F̄] = [-F₀; K_P p_req] solved command by command."""
    k, f0 = truth
    rng = np.random.default_rng(201)
    kp = rng.uniform(350.0, 1000.0, 30)  # the Table 2 range of K_P [N/m]
    p_req = random_commands(rng, 6, 30, 1e-5)
    data = steady_response(StaticPlant(kp, np.linalg.inv(k), f0), p_req)
    block = np.block([[k, -np.eye(30)], [np.diag(kp), np.eye(30)]])
    for i in range(6):
        x = np.linalg.solve(block, np.r_[-f0, kp * p_req[i]])
        assert _rel(data.p_bar_m[i], x[:30]) < 1e-12
        assert _rel(data.f_bar_n[i], x[30:]) < 1e-12


def test_modal_steady_state_equals_the_eq_98_block_solve():
    """Eq. (100) vs eq. (98) left: [ω²] q = X_lᵀ(F̄ - F₀), F̄ = K_P(p_req - p̄), p̄ = X_l q, as one system."""
    rng = np.random.default_rng(202)
    n_act, n_modes = 12, 8  # fewer modes than actuators: G singular, I + G K_P is not
    x_l = rng.standard_normal((n_act, n_modes)) * 0.5
    omega = 2 * np.pi * rng.uniform(20.0, 300.0, n_modes)
    kp, f0 = np.full(n_act, 1000.0), rng.uniform(-1e-2, 1e-2, n_act)
    p_req = random_commands(rng, 4, n_act, 1e-5)
    data = steady_response(StaticPlant.from_modes(kp, x_l, omega, f0), p_req)
    m, n = n_modes, n_act
    block = np.block([[np.diag(omega**2), -x_l.T, np.zeros((m, n))],
                      [np.zeros((n, m)), np.eye(n), np.diag(kp)],
                      [-x_l, np.zeros((n, n)), np.eye(n)]])
    for i in range(4):
        sol = np.linalg.solve(block, np.r_[-x_l.T @ f0, kp * p_req[i], np.zeros(n)])
        assert _rel(data.p_bar_m[i], sol[m + n:]) < 1e-12
        assert _rel(data.f_bar_n[i], sol[m:m + n]) < 1e-12


def test_steady_state_is_where_a_damped_system_settles():
    """3 masses of 0.1 kg, K̄ ~ 1e3 N/m, 20 N·s/m dampers, F = K_P(p_req - x): x(0.6 s) equals eq. (99).

    The slowest decay rate of this overdamped-to-lightly-damped system exceeds 40 1/s, so after 0.6 s the
    transient is below e^-24 ≈ 4e-11 of the step.
    """
    k = np.array([[2e3, -8e2, 0.0], [-8e2, 1.6e3, -5e2], [0.0, -5e2, 1.2e3]])
    kp, f0 = np.array([1e3, 7e2, 3.5e2]), np.array([2e-3, -1e-3, 5e-4])
    p_req = np.array([1e-5, -4e-6, 7e-6])
    mass, damp = 0.1, 20.0

    def rhs(t, y):
        x, v = y[:3], y[3:]
        f = kp * (p_req - x)
        return np.r_[v, (f - f0 - k @ x - damp * v) / mass]

    sol = solve_ivp(rhs, (0.0, 0.6), np.zeros(6), method="LSODA", rtol=1e-12, atol=1e-18)
    x_end = sol.y[:3, -1]
    data = steady_response(StaticPlant(kp, np.linalg.inv(k), f0), p_req[None])
    assert _rel(x_end, data.p_bar_m[0]) < 1e-8
    assert _rel(kp * (p_req - x_end), data.f_bar_n[0]) < 1e-8


def test_noise_free_static_identification_recovers_k_and_f0(truth):
    """Eq. (99) data of 200 random ±10 µm commands: K̄ (eq. (109) reference) and F₀ back to 1e-9."""
    k, f0 = truth
    rng = np.random.default_rng(203)
    data = steady_response(StaticPlant(np.full(30, 1000.0), np.linalg.inv(k), f0),
                           random_commands(rng, 200, 30, 1e-5))
    data = add_averaging_errors(data, noise_level(0), 1000, rng)
    est = identify_ldl(data.p_bar_m, data.f_bar_n)
    assert _rel(est.stiffness_n_per_m, k) < 1e-9
    assert np.max(np.abs(est.f0_n - f0)) < 1e-9 * np.sqrt(np.mean(data.f_bar_n**2))
    err = stiffness_errors(est.stiffness_n_per_m, k)
    assert err.max_abs_diagonal_pct < 1e-7


def test_truncated_modal_identification_recovers_the_eq_108_reference():
    """Without residualization the identified stiffness is the inverse of X_l [ω²]⁻¹ X_lᵀ (l = n_act).

    Orthonormal mode shapes at the actuators and ω = 2π·(5…16) Hz give a stiffness of 1e3–1e4 N/m.
    """
    rng = np.random.default_rng(204)
    n = 10
    x_l, _ = np.linalg.qr(rng.standard_normal((n, n)))
    omega = 2 * np.pi * rng.uniform(5.0, 16.0, n)
    plant = StaticPlant.from_modes(np.full(n, 1000.0), x_l, omega, np.zeros(n))
    data = steady_response(plant, random_commands(rng, 60, n, 1e-5))
    est = identify_ldl(data.p_bar_m, data.f_bar_n)
    k_ref = reference_from_flexibility(plant.flexibility_m_per_n)
    x_inv = np.linalg.inv(x_l)  # square X_l: (X [ω²]⁻¹ Xᵀ)⁻¹ = X⁻ᵀ [ω²] X⁻¹
    assert _rel(k_ref, x_inv.T @ np.diag(omega**2) @ x_inv) < 1e-10
    assert _rel(est.stiffness_n_per_m, k_ref) < 1e-9


def test_too_few_modes_is_rank_deficient_not_a_garbage_matrix():
    """l = 6 < n_act = 10: p̄ lives in a 6-dimensional subspace; identification and the eq. (108) reference refuse."""
    rng = np.random.default_rng(205)
    x_l = rng.standard_normal((10, 6))
    plant = StaticPlant.from_modes(np.full(10, 1000.0), x_l, 2 * np.pi * rng.uniform(20, 300, 6), np.zeros(10))
    data = steady_response(plant, random_commands(rng, 100, 10, 1e-5))
    with pytest.raises(IdentificationError, match=r"numerical rank 7 < n_act \+ 1 = 11"):
        identify_ldl(data.p_bar_m, data.f_bar_n)
    with pytest.raises(IdentificationError, match="rank 6 < n_act = 10"):
        reference_from_flexibility(plant.flexibility_m_per_n)


def test_sigma_from_run_reads_the_settled_samples():
    """σ of white sequences of known std (30 nm, 1e-5 N) over the settled half: within 2 % (20000 samples)."""
    rng = np.random.default_rng(206)
    t = 4000
    pos = np.r_[np.full((t // 2, 4), 1e-3), 1e-5 + 30e-9 * rng.standard_normal((t // 2, 4))]
    frc = np.r_[np.full((t // 2, 4), 1.0), 0.1 + 1e-5 * rng.standard_normal((t // 2, 4))]
    settled = np.arange(t) >= t // 2
    noise = sigma_from_run(pos, frc, settled)
    assert noise.sigma_p_m == pytest.approx(30e-9, rel=0.02)
    assert noise.sigma_f_n == pytest.approx(1e-5, rel=0.02)
    assert noise.lsb_p_m == 0.0
    with pytest.raises(IdentificationError, match="settled samples"):
        sigma_from_run(pos, frc, np.zeros(t, bool))


def test_plant_checks():
    with pytest.raises(ConfigError, match="positive"):
        StaticPlant(np.array([0.0]), np.eye(1), np.zeros(1))
    with pytest.raises(ConfigError, match="needs kp"):
        StaticPlant(np.ones(2), np.eye(3), np.zeros(2))
    with pytest.raises(ConfigError, match="free motions"):
        StaticPlant.from_modes(np.ones(2), np.eye(2), np.array([0.0, 1.0]), np.zeros(2))
