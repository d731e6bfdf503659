"""Baseline 6 Hz petal hinges: ringing in the averaging window is what makes the simulated K̄_I worse than eq. (102).

The mechanism, shown on the coarse reference model with the baseline hinges (petal modes 5.68–5.89 Hz, 0.5 %
structural damping: a decay time 1/(ζω) ≈ 5.6 s, far longer than a step), 200 random commands of ±100 µm,
noise level 1, the second half of each step averaged (eq. (103)):

* Table 3's 0.5 s step shapes each command at 4 Hz (Table 2: half the step), which excites the 5.7 Hz petal
  modes; they are still ringing when the averaging window opens, so the averages carry a per-step error the
  static model of eq. (85) does not have.  Three views of it agree: the drift between the two halves of the
  window (hundreds of nm against 2 σ_p̄ ≈ 2 nm of white sensor noise), the fit residual over the eq. (102) noise
  (the settle check, which warns), and the diagonal errors of K̄_I in units of their eq. (102) standard
  deviation (the Fig. 7a test's Gauss–Markov std): RMS about 1.7 where noise alone gives 1.
* Without any noise (level 0) the same commands leave the same drift and a K̄_I error of their own, z₀ in the
  same units; the level-1 excess is that error added in quadrature, ``z ≈ sqrt(1 + z₀²)``.
* A 1 s step (shaping at 2 Hz) barely excites them: the drift falls by more than 10×, the fit residual and
  the normalized errors are back to 1.

The excess scales with the command amplitude (the ringing does, the noise does not): with the ±10 µm default
commands the same 0.5 s steps give RMS normalized errors near 1, which is why the default identification is
not affected.  Measured values are in the assertions' comments.

Simulates 100 + 200 + 100 s on the 133-mode coarse model; marked slow.
"""

import logging

import numpy as np
import pytest

from activemirror.identification import noise_level, random_commands, steady_response
from activemirror.studies.identify.workflow import (
    SETTLE_RATIO_WARN,
    IdentifyOptions,
    load_setup,
    run_identify,
)
from activemirror.studies.setup.stiffness_file import load_identified

pytestmark = [pytest.mark.mystran, pytest.mark.slow]

COMMANDS, AMPLITUDE_M = 200, 1e-4


def _normalized_diagonal_errors(k_i, k, p_bar, n_avg):
    """(K̄_I,ii - K̄_ii) / std_i with the Gauss–Markov std of eq. (102) errors (test_fig7a_coarse docstring)."""
    sp, sf = noise_level(1).std_of_mean(n_avg)
    pc = p_bar - p_bar.mean(axis=0)
    std = np.sqrt((sf**2 + (k**2).sum(axis=1) * sp**2) * np.diag(np.linalg.inv(pc.T @ pc)))
    return (np.diag(k_i) - np.diag(k)) / std


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages = []

    def emit(self, record):
        self.messages.append(record.getMessage())


@pytest.fixture(scope="module")
def runs(coarse_baseline_dir, tmp_path_factory):
    """``{step_s: (IdentifyResult, stored file, warnings logged, clean steady positions)}`` of the two runs."""
    setup = load_setup(coarse_baseline_dir)
    log = logging.getLogger("activemirror.studies.identify.workflow")
    out = {}
    for step_s, level in ((0.5, 1), (1.0, 1), (0.5, 0)):
        opts = IdentifyOptions(method="simulated", commands=COMMANDS, step_s=step_s, noise=level,
                               amplitude_m=AMPLITUDE_M, progress=False)
        folder = tmp_path_factory.mktemp(f"ringing_{step_s}_{level}")
        handler = _Collect()
        log.addHandler(handler)
        try:
            result = run_identify(coarse_baseline_dir, folder, opts)
        finally:
            log.removeHandler(handler)
        # the commands of run_identify (its seeded generator's first draw) and their eq. (99) steady positions,
        # for the Gauss–Markov std (the averaged positions differ from them by noise only)
        p_req = random_commands(np.random.default_rng(opts.seed), COMMANDS, setup.fe.actuators.count, AMPLITUDE_M)
        clean = steady_response(setup.plant, p_req).p_bar_m
        out[step_s, level] = (result, load_identified(folder / "stiffness.h5"), handler.messages, clean)
    return setup, out


def test_ringing_in_the_window_explains_the_error_excess(runs):
    setup, out = runs
    k = setup.k_true_n_per_m
    stats = {}
    for key, (_, stored, _, clean) in out.items():
        n_avg = int(stored.attrs["n_averaged"])
        z = _normalized_diagonal_errors(stored.stiffness_n_per_m, k, clean, n_avg)  # level-1 std in both cases
        white = 2 * noise_level(1).std_of_mean(n_avg)[0]
        stats[key] = (float(np.sqrt(np.mean(z**2))), stored.attrs.get("settle_residual_over_noise"),
                      stored.attrs["window_drift_rms_m"], white)
    z05, ratio05, drift05, white05 = stats[0.5, 1]
    z10, ratio10, drift10, _ = stats[1.0, 1]
    z0, _, drift0, _ = stats[0.5, 0]
    # 0.5 s steps: ringing at the window, the settle check fails, K̄_I worse than eq. (102) allows
    assert drift05 > 30 * white05, stats  # measured: ~240 nm against 1.9 nm
    assert ratio05 > SETTLE_RATIO_WARN and z05 > 1.3, stats  # measured: ~1.6 and ~1.7
    assert abs(z05 / ratio05 - 1) < 0.25, stats  # the excess is the unmodelled per-step error the residual sees
    # without noise (level 0) the same ringing leaves an error z0 of its own; it adds to the noise in quadrature
    assert abs(drift0 / drift05 - 1) < 0.05, stats  # the ringing is the commands' doing, not the noise's
    assert abs(z05 / np.sqrt(1 + z0**2) - 1) < 0.1, stats  # measured: z0 ~1.4, sqrt(1 + z0²) ~1.70, z05 ~1.72
    # 1 s steps: the 2 Hz shaping leaves the petal modes nearly still; back to the noise of eq. (102)
    assert drift10 < drift05 / 10, stats  # measured: ~4 nm
    assert ratio10 < SETTLE_RATIO_WARN and z10 < 1.2, stats  # measured: ~1.0 and ~1.0


def test_the_settle_check_warns_and_names_the_remedy(runs):
    """The warning of ``workflow._settle_check`` on the 0.5 s run only; the table reports the check."""
    _, out = runs
    warned = [m for m in out[0.5, 1][2] if "settle check failed" in m]
    assert warned and "--step-s" in warned[0]
    assert not any("settle check failed" in m for m in out[1.0, 1][2])
    for key in ((0.5, 1), (1.0, 1)):
        table = out[key][0].table
        assert "settle check: fit residual" in table and "averaging window: RMS drift" in table
    assert "settle check" not in out[0.5, 0][0].table  # level 0: no noise to compare with
