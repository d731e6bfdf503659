"""Fig. 7a on the coarse reference model: the simulated process and the static-response approach agree (§9).

Both identify K̄_I from the same 200 random commands of ±100 µm (above n_act + 1 = 187; forces up to
K_P · 100 µm = 0.1 N, inside the 0.2 N range) with Table 3's step of 0.5 s, the second half of each step
averaged (eq. (103): n = 1000 at 4 kHz), noise level 1 (Table 2 sensor and actuator noise, 16 bits), on the
coarse model with the stiffened petal hinges (§11: petal modes of 20 Hz or more):

* simulated: the closed loop without feedforward on the modal engine, attitude loop on (§9);
* static: eq. (99) with the residualized K̄⁻¹, plus eq. (102) errors with the σ_p, σ_F of a §9 reference run
  (the same loop at constant command for four steps).

Tolerance, from the noise model rather than from the result: a position error δ of the averages acts like a
force error K̄ δ, so with eq. (102) errors of σ_p̄ = σ_p/√n and σ_F̄ = σ_F/√n row i of the least squares
has the force noise σ_i² = σ_F̄² + Σ_j K̄_ij² σ_p̄², and its diagonal estimate has the standard deviation
(Gauss–Markov) std_i = σ_i sqrt([(P_cᵀ P_c)⁻¹]_ii), P_c the centred steady positions: 1/√n from the averaging,
about 1/√(commands) from P_c.  Each estimate must be within 5 std_i of K̄_ii (eq. (109)) and the two within
5 √2 std_i of each other (independent errors); the RMS of those normalized errors over the 186 diagonals must
stay below 1.5 (1 for an exact noise model).  The bound 5 √2 std_i is below 0.7 % of K̄_ii here (0.59 %
computed), the agreement the test states.  Measured: normalized errors RMS 0.88 / max 3.2 (simulated), 1.02 / 2.6
(static).

With the baseline 6 Hz hinges the same settings give RMS 1.5 / max 5.0 for the simulated estimate, and 3.5 /
12 when only the last 20 % of each step is averaged: the 5.7 Hz petal modes still ring at the end of a step, an
error the static-response approach does not model (the mechanism, its
dependence on step length and window, and the settle check that flags it: ``test_ringing.py`` and the Notes of
``identification.workflow``).

Speed: 100 s simulated in one closed loop (marked slow; it runs in ``make test``).
"""

import numpy as np
import pytest

from activemirror.identification import identify_ldl, random_commands, steady_response, stiffness_errors
from activemirror.studies.identify.closed_loop import reference_noise, simulated_data
from activemirror.studies.identify.workflow import IdentifyOptions, identify_static, load_setup

pytestmark = [pytest.mark.mystran, pytest.mark.slow]

N_COMMANDS, STEP_S, SETTLE, AMPLITUDE_M, LEVEL = 200, 0.5, 0.5, 1e-4, 1


@pytest.fixture(scope="module")
def estimates(coarse_stiffened_dir):
    setup = load_setup(coarse_stiffened_dir)
    n_act = setup.fe.actuators.count
    p_req = random_commands(np.random.default_rng(2), N_COMMANDS, n_act, AMPLITUDE_M)
    sim, n_avg = simulated_data(setup.fe, setup.modal, p_req, level=LEVEL, step_s=STEP_S, settle_fraction=SETTLE,
                                rng=np.random.default_rng(1), progress=False)
    noise = reference_noise(setup.fe, setup.modal, level=LEVEL, step_s=STEP_S, settle_fraction=SETTLE, steps=4,
                            rng=np.random.default_rng(10), progress=False)
    opts = IdentifyOptions(commands=N_COMMANDS, step_s=STEP_S, settle_fraction=SETTLE, progress=False)
    static, n_static = identify_static(setup, opts, noise, np.random.default_rng(3), p_req)
    assert n_avg == n_static == 1000
    clean = steady_response(setup.plant, p_req)
    sp, sf = noise.std_of_mean(n_avg)
    k = setup.k_ref_n_per_m
    pc = clean.p_bar_m - clean.p_bar_m.mean(axis=0)
    std = np.sqrt((sf**2 + (k**2).sum(axis=1) * sp**2) * np.diag(np.linalg.inv(pc.T @ pc)))
    return setup, identify_ldl(sim.p_bar_m, sim.f_bar_n), static, std


def test_simulated_and_static_diagonals_agree(estimates):
    setup, sim, static, std = estimates
    k = np.diag(setup.k_ref_n_per_m)
    bound_pct = 100 * 5 * np.sqrt(2) * std / k
    assert bound_pct.max() < 0.7  # the stated agreement
    d_sim, d_static = np.diag(sim.stiffness_n_per_m), np.diag(static.stiffness_n_per_m)
    z = (d_sim - d_static) / (np.sqrt(2) * std)
    assert np.all(np.abs(z) < 5), np.abs(z).max()
    assert np.sqrt(np.mean(z**2)) < 1.5


def test_both_against_the_true_stiffness(estimates):
    """Eq. (109): the reference is K̄, the inverse of the FE actuator flexibility (MYSTRAN SOL 101)."""
    setup, sim, static, std = estimates
    flex = setup.fe.actuator_flexibility()
    k_fe = np.linalg.inv(0.5 * (flex + flex.T))
    for est in (sim, static):
        z = (np.diag(est.stiffness_n_per_m) - np.diag(k_fe)) / std
        assert np.all(np.abs(z) < 5) and np.sqrt(np.mean(z**2)) < 1.5, (est.method, np.abs(z).max())
        errors = stiffness_errors(est.stiffness_n_per_m, k_fe)
        assert errors.max_abs_diagonal_pct < 100 * 5 * (std / np.diag(k_fe)).max()
