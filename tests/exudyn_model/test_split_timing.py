"""Delay-split control samples (Fig. 4a) on Exudyn's generalized-α integrator: centred node forces.

The runner holds the previous force over the delay τ and the new one over the rest of each sample. The
integrator satisfies the equations of motion at the step ends, so a piece's value given to the steps it covers
(``SolverSettings.centred_split = False``) makes it respond as to the hold delayed by
h/2; centred node values (:func:`activemirror.exudyn_model.settings.split_pieces`) remove that lag.

Reference: the exact zero-order-hold response of one damped mode, q̈ + 2ζωq̇ + ω²q = f, from the matrix
exponential of the augmented system (``scipy.linalg.expm``), with the input as held and delayed by h/2. The
forces change every piece (a random sequence, as the noise of §7) and the held force of a sample is the
previous sample's force (an actuator without lag: the force after the sample is then known, ``next_force =
force``). Expected orders in h (ω h ≪ 1): the previous node values differ from the exact hold at first order
(the lag h/2) and from the delayed hold at second order; centred node values differ from the exact hold at
second order (generalized-α is second-order accurate).
"""

import numpy as np
import pytest
import scipy.linalg as sla

from activemirror.exudyn_model.guyan import GUYAN_SETTINGS, GuyanPlant
from activemirror.exudyn_model.settings import split_pieces

DT = 1 / 4000          # control sample [s] (Table 2, 4 kHz)
TAU = DT / 2           # computational delay [s] (half a sample, §7)
OMEGA = 2 * np.pi * 20.0
ZETA = 0.02
N_SAMPLES = 2000


def _exact(forces, lag):
    """Displacement at each sample end for the hold (previous force over τ, then the new one), the whole
    force signal delayed by ``lag`` [s]."""
    big = np.zeros((3, 3))
    big[0, 1], big[1, 0], big[1, 1], big[1, 2] = 1.0, -OMEGA**2, -2 * ZETA * OMEGA, 1.0
    cache = {}

    def prop(x, f, t):
        if t not in cache:
            cache[t] = sla.expm(big * t)
        e = cache[t]
        return e[:2, :2] @ x + e[:2, 2] * f

    x, out, prev = np.zeros(2), [], 0.0
    for k, new in enumerate(forces):
        held = forces[k - 1] if k else 0.0
        for f, t in ((prev, lag), (held, TAU), (new, DT - TAU - lag)):
            if t > 0:
                x = prop(x, f, t)
        prev = new
        out.append(x[0])
    return np.array(out)


def _exudyn(forces, h, centred):
    plant = GuyanPlant([[1.0]], [[2 * ZETA * OMEGA]], [[OMEGA**2]], [[1.0]], np.zeros((1, 3)), [[1.0]],
                       np.zeros((3, 1)), settings=GUYAN_SETTINGS.with_(step_s=h, centred_split=centred))
    out, held = [], np.zeros(1)
    for f in forces:
        force = np.array([f])
        plant.step_split(held, force, np.zeros(3), TAU, DT)
        out.append(plant.measure().actuator_displacement[0])
        held = force
    return np.array(out)


@pytest.fixture(scope="module")
def responses():
    forces = np.random.default_rng(0).standard_normal(N_SAMPLES)
    x0 = _exact(forces, 0.0)
    out = {"exact": x0}
    for sub in (2, 4):
        h = DT / sub
        out[sub] = {"delayed": _exact(forces, h / 2), "previous": _exudyn(forces, h, False),
                    "centred": _exudyn(forces, h, True)}
    return out


def _err(a, b, ref):
    return np.linalg.norm(a - b) / np.linalg.norm(ref)


def test_split_pieces_of_a_sample():
    held, force, nxt = np.array([1.0]), np.array([3.0]), np.array([5.0])
    steps = lambda p: [(float(f[0]), n) for f, n in p]   # noqa: E731
    assert steps(split_pieces(held, force, 2, 4, centred=False)) == [(1.0, 2), (3.0, 2)]
    assert steps(split_pieces(held, force, 2, 4)) == [(1.0, 1), (2.0, 1), (3.0, 2)]
    assert steps(split_pieces(held, force, 2, 4, next_force=nxt)) == [(1.0, 1), (2.0, 1), (3.0, 1), (4.0, 1)]
    assert steps(split_pieces(held, force, 0, 2)) == [(3.0, 2)]      # no delay: the hold starts at the sample
    assert steps(split_pieces(force, force, 1, 2)) == [(3.0, 1), (3.0, 1)]   # an unchanged force stays exact


def test_previous_node_values_lag_the_hold_by_half_a_step(responses):
    x0 = responses["exact"]
    e_exact = {s: _err(responses[s]["previous"], x0, x0) for s in (2, 4)}
    e_delay = {s: _err(responses[s]["previous"], responses[s]["delayed"], x0) for s in (2, 4)}
    # first order against the hold: ~ ω h/2 (7.9e-3 at h = DT/2), halving with h
    assert 0.5 * OMEGA * DT / 4 < e_exact[2] < 2 * OMEGA * DT / 4
    assert 1.7 < e_exact[2] / e_exact[4] < 2.3
    # second order against the hold delayed by h/2 (ratio ~4)
    assert e_delay[2] < 2 * (OMEGA * DT / 2) ** 2
    assert e_delay[2] / e_delay[4] > 3.4
    assert e_delay[2] < 0.1 * e_exact[2]


def test_centred_node_values_follow_the_hold_at_second_order(responses):
    x0 = responses["exact"]
    e = {s: _err(responses[s]["centred"], x0, x0) for s in (2, 4)}
    assert e[2] < 2 * (OMEGA * DT / 2) ** 2
    assert e[2] / e[4] > 3.4                        # second order (4 in the limit)
    assert e[2] < 0.1 * _err(responses[2]["previous"], x0, x0)
