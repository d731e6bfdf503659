"""``kernel_state()`` of every control element reflects the element's own state.

Reference: the element's own ``step`` (or ``sample``, ``record``, ``__call__``).  Each test runs two equal
elements; one advances by its own method, the other by a computation that reads only its ``kernel_state()``
(the equations written in the state's docstring) and writes back through ``set_kernel_state`` or ``take``.
Outputs and the states reached must agree (bit for bit where the computation is the same, to rounding where a
matrix product is written out), and the element must go on from the written-back state as if it had stepped.
"""

import dataclasses
import math

import numpy as np
import pytest

from activemirror.control import reference_groups, table2
from activemirror.control.actuator import ActuatorChain
from activemirror.control.config import ActuatorConfig, PD2Gains
from activemirror.control.delay import ExtrapolationCoefficients, ParabolicExtrapolator
from activemirror.control.feedforward import SteadyAverager
from activemirror.control.filters import VectorFilter, derivative_cascade, discretize, lowpass
from activemirror.control.mirror import MirrorController
from activemirror.control.pd2 import pd2_force
from activemirror.control.quantize import NoiseSource, Quantizer

DT = 1 / 4000


def _quantize(state, x):
    """The quantizer written out from its kernel state (QuantizerState docstring)."""
    if not state.enabled:
        return x
    return np.clip(np.rint(x * state.inverse_lsb), state.lowest_code, state.highest_code) * state.lsb


@pytest.mark.parametrize("bits, half_range", [(16, 5e-4), (16, 0.2), (4, 1.0), (None, 1.0)])
def test_quantizer_state_quantizes_like_the_quantizer(bits, half_range):
    q = Quantizer(bits, half_range)
    x = np.random.default_rng(0).uniform(-2 * half_range, 2 * half_range, 10_000)  # half of them clip
    state = q.kernel_state()
    np.testing.assert_array_equal(_quantize(state, x), q(x))
    assert state.as_array().tolist() == [float(state.enabled), state.inverse_lsb, state.lowest_code,
                                         state.highest_code, state.lsb]


def test_noise_take_returns_the_rows_sample_would_return():
    rng_a, rng_b = np.random.default_rng(4), np.random.default_rng(4)
    a, b = NoiseSource(rng_a, 3.0, 5, block=16), NoiseSource(rng_b, 3.0, 5, block=16)
    expected = np.array([a.sample() for _ in range(40)])
    got = [b.sample()]  # draws the first block
    while len(got) < 40:
        state = b.kernel_state()
        assert state.rows.shape == (16, 5) and not state.rows.flags.writeable
        span = min(state.remaining, 40 - len(got))
        if span == 0:
            got.append(b.sample())  # refills
            continue
        np.testing.assert_array_equal(b.take(span), state.rows[state.next_row:state.next_row + span])
        got.extend(state.rows[state.next_row:state.next_row + span])
    np.testing.assert_array_equal(np.array(got), expected)
    assert b.kernel_state().next_row == a.kernel_state().next_row
    np.testing.assert_array_equal(b.sample(), a.sample())  # the generators are at the same place


def test_noise_take_refuses_rows_not_drawn():
    s = NoiseSource(np.random.default_rng(0), 1.0, 2, block=4)
    s.sample()
    assert s.kernel_state().remaining == 3
    with pytest.raises(ValueError, match="3 rows are left"):
        s.take(4)
    assert NoiseSource(np.random.default_rng(0), 0.0, 2).kernel_state().remaining == 0


@pytest.mark.parametrize("make", [lambda: discretize(*lowpass(2 * math.pi * 300.0), DT, "foh"),
                                  lambda: discretize(*derivative_cascade(2 * math.pi * 200.0), DT, "foh")])
def test_filter_state_is_the_live_state_of_step(make):
    n = 7
    own, driven = VectorFilter(make(), n), VectorFilter(make(), n)
    u = np.random.default_rng(1).normal(size=(50, n))
    own.prime(u[0])
    driven.prime(u[0])
    state = driven.kernel_state()
    nx, ny = state.n_states, state.n_outputs
    assert state.matrix.shape == (ny + nx, nx + 1) and not state.matrix.flags.writeable
    for row in u:
        y = own.step(row)
        z = state.state  # [y; x'] = matrix @ [x; u], written into the live state as step does
        z[nx] = row
        r = state.matrix @ z
        z[:nx] = r[ny:]
        np.testing.assert_array_equal(r[:ny], y)
    np.testing.assert_array_equal(driven.x, own.x)
    assert driven.kernel_state().state is state.state


def test_extrapolator_state_runs_eq_63_and_hands_back():
    n = 4
    coef = ExtrapolationCoefficients.from_delay(0.5)
    own, driven = ParabolicExtrapolator(coef, n), ParabolicExtrapolator(coef, n)
    f = np.random.default_rng(2).normal(size=(30, n))
    own.step(f[0])
    driven.step(f[0])  # the first sample primes
    state = driven.kernel_state()
    assert state.primed and not state.identity and not state.weights.flags.writeable
    index = state.index
    for row in f[1:20]:
        index = (index + 1) % 3
        state.history[index] = row
        np.testing.assert_array_equal(state.weights[index] @ state.history, own.step(row))
    driven.set_kernel_state(dataclasses.replace(state, index=index))
    for row in f[20:]:
        np.testing.assert_array_equal(driven.step(row), own.step(row))
    assert ParabolicExtrapolator(ExtrapolationCoefficients.identity(), n).kernel_state().identity
    with pytest.raises(ValueError, match="primed"):
        ParabolicExtrapolator(coef, n).set_kernel_state(ParabolicExtrapolator(coef, n).kernel_state())


def test_averager_state_records_and_hands_back():
    window, n = 5, 3
    own, driven = SteadyAverager(window, n), SteadyAverager(window, n)
    rng = np.random.default_rng(3)
    state = driven.kernel_state()
    index, count = state.index, state.count
    for _ in range(8):
        force, position = rng.normal(size=n), rng.normal(size=n)
        own.record(force, position)
        state.forces[index], state.positions[index] = force, position
        index, count = (index + 1) % window, min(count + 1, window)
    driven.set_kernel_state(dataclasses.replace(state, index=index, count=count))
    assert driven.count == own.count
    for a, b in zip(driven.average(), own.average(), strict=True):
        np.testing.assert_array_equal(a, b)
    own.record(np.ones(n), np.ones(n))
    driven.record(np.ones(n), np.ones(n))
    for a, b in zip(driven.average(), own.average(), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="out of range"):
        driven.set_kernel_state(dataclasses.replace(state, index=window))


@pytest.mark.parametrize("config", [ActuatorConfig(), ActuatorConfig(filter_hz=None, coulomb_friction_n=1e-4),
                                    ActuatorConfig(saturation_n=0.1, bits=None, noise_std_n=0.0)])
def test_actuator_state_runs_the_chain_and_hands_back(config):
    n = 6
    own = ActuatorChain(config, DT, 0.5, n, np.random.default_rng(5))
    driven = ActuatorChain(config, DT, 0.5, n, np.random.default_rng(5))
    rng = np.random.default_rng(6)
    f_app, s_true = rng.normal(scale=0.15, size=(40, n)), rng.normal(scale=1e-6, size=(40, n))
    own.step(f_app[0], s_true[0])
    driven.step(f_app[0], s_true[0])  # the first sample primes
    state = driven.kernel_state()
    assert state.primed and not state.lag.flags.writeable
    q, z, s_prev = driven.quantizer.kernel_state(), state.memory, state.previous_displacement_m
    for fa, s in zip(f_app[1:30], s_true[1:30], strict=True):
        held, new, u, saturated = own.step(fa, s)
        x = fa + driven.noise.sample()
        np.testing.assert_array_equal(np.abs(x) > state.flag_limit_n, saturated)
        v = _quantize(q, x)
        if state.saturate:
            v = np.clip(v, -state.saturation_n, state.saturation_n)
        np.testing.assert_array_equal(v, u)
        z[2] = v
        h, w, y_next = state.lag @ z
        z[0], z[1] = v, y_next
        friction = -state.friction_n * np.sign(s - s_prev)
        np.testing.assert_allclose(h + friction, held, rtol=1e-15, atol=1e-18)
        np.testing.assert_allclose(w + friction, new, rtol=1e-15, atol=1e-18)
        s_prev = s.copy()
    driven.set_kernel_state(dataclasses.replace(state, previous_displacement_m=s_prev))
    np.testing.assert_allclose(driven.kernel_state().memory, own.kernel_state().memory, rtol=1e-15, atol=1e-18)
    for fa, s in zip(f_app[30:], s_true[30:], strict=True):
        for a, b in zip(driven.step(fa, s), own.step(fa, s), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-17)
    with pytest.raises(ValueError, match="primed"):
        fresh = ActuatorChain(config, DT, 0.5, n, np.random.default_rng(0))
        fresh.set_kernel_state(fresh.kernel_state())


@pytest.mark.parametrize("pd2", [None, PD2Gains(alpha=0.8, beta=1.2)])
def test_mirror_state_gives_the_pd2_force_of_step(pd2):
    """``F1`` from the derivative filter's kernel state and the controller's: eq. (52) (fused) or eq. (49)."""
    preset = table2(4000)
    config = preset.config if pd2 is None else dataclasses.replace(preset.config, pd2=pd2)
    groups = reference_groups()
    n = groups.size
    c = MirrorController(config, preset.dt_s, np.random.default_rng(0), groups, stiffness_n_per_m=1e3 * np.eye(n))
    c.command(0.0, np.full(n, 1e-6))
    rng = np.random.default_rng(1)
    c.step(0.0, np.zeros(n))
    state = c.kernel_state()
    assert state.fused_feedback == (pd2 is None) and state.primed and not state.kp.flags.writeable
    np.testing.assert_array_equal(state.kp, c.kp)
    deriv = c.derivative.kernel_state()
    for k in range(1, 20):
        x = deriv.state[:deriv.n_states].copy()
        cmd = c.step(k * preset.dt_s, rng.normal(scale=1e-7, size=n))
        d = deriv.matrix[:deriv.n_outputs] @ np.vstack([x, cmd.measured_m])
        if state.fused_feedback:
            f1 = state.kp * cmd.requested_m + d[2]
        else:
            f1 = pd2_force(state.kp, state.kda, state.kd2a, cmd.requested_m - cmd.measured_m, d[0], d[1],
                           state.alpha, state.beta)
        np.testing.assert_allclose(f1, cmd.pd2_n, rtol=1e-12, atol=1e-12 * np.abs(cmd.pd2_n).max())
    assert c.kernel_state().samples_since_command == 20


def test_mirror_state_counts_the_samples_since_the_command():
    preset = table2(4000)
    groups = reference_groups()
    n = groups.size
    c = MirrorController(preset.config, preset.dt_s, np.random.default_rng(0), groups,
                         stiffness_n_per_m=1e3 * np.eye(n))
    c.command(0.0, np.full(n, 1e-6))
    assert not c.kernel_state().primed
    for k in range(5):
        c.step(k * preset.dt_s, np.zeros(n))
    state = c.kernel_state()
    assert state.samples_since_command == 5
    c.set_kernel_state(dataclasses.replace(state, samples_since_command=9))  # as four more samples leave it
    assert c.kernel_state().samples_since_command == 9
    c.command(0.5, np.zeros(n))
    assert c.kernel_state().samples_since_command == 0
    with pytest.raises(ValueError, match="primed"):
        c.set_kernel_state(dataclasses.replace(state, samples_since_command=-1))
