"""The PreStep controller hook equals the runner-style sample-by-sample stepping with the delay split.

Reference: what ``studies.runner`` does with an Exudyn plant (``_advance_function``): per sample the controller,
``step_split(force_held_n, force_n, torque, τ, dt, next_force=force_next_held_n)``, ``measure`` (``step`` when
τ = 0); and, independently of :func:`~activemirror.exudyn_model.settings.split_pieces`, the node forces of the
delay split written out here as plain ``step`` calls (study Fig. 4a: the previous force held over τ, then the new
one; with ``centred_split`` the steps that end a piece hold the mean of the two pieces that meet there). The hook sets the same forces before the same integrator steps: equal bit for bit on the step loop.
"""

import dataclasses

import numpy as np
import pytest

from activemirror.control.config import DelayConfig
from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings

N_SAMPLES = 20
H = 1.0 / 8000.0
TOL = 1e-5   # Newton absolute tolerance [N]
#: (control period [s], delay fraction): Table 2's 4 kHz, τ = h (n_delay 1 of 2 steps); 2 kHz, τ = 2 h of 4; no delay
TIMINGS = {"4kHz": (1 / 4000, 0.5), "2kHz": (1 / 2000, 0.5), "no-delay": (1 / 4000, 0.0)}


def _controller(toy, n_a, dt=1 / 4000, fraction=0.5):
    preset = table2(4000)   # Table 2 gains; its 500 Hz actuator lag: the next held force is not the new force
    config = dataclasses.replace(preset.config, delay=DelayConfig(fraction=fraction, extrapolation=fraction > 0))
    mirror = MirrorController(config, dt, np.random.default_rng(3), np.zeros(n_a, dtype=int),
                              stiffness_n_per_m=np.linalg.inv(toy.flexibility), group_masses_kg=[1.0])
    mirror.command(0.0, np.full(n_a, 1e-7))
    return mirror


class _Unannounced:
    """The controller with ``force_next_held_n = None`` in its commands (as with Coulomb friction)."""

    def __init__(self, mirror):
        self.mirror, self.dt, self.delay_s = mirror, mirror.dt, mirror.delay_s

    def step(self, t, measured):
        return self.mirror.step(t, measured)._replace(force_next_held_n=None)


@pytest.fixture(scope="module")
def plants(toy, toy_parts):
    split, comps, _ = toy_parts
    structure = structure_from_components(toy.fe, split, comps, zeta=0.01)
    return {centred: ExudynPlant(structure, SolverSettings(step_s=H, newton_tolerance=TOL, centred_split=centred))
            for centred in (True, False)}


@pytest.fixture(params=[True, False], ids=["centred", "previous"])
def plant(request, plants):
    return plants[request.param]


def _hooked(plant, mirror, pieces, solve_steps=False, attitude=None):
    plant.reset()
    seen, times = [], []

    def record(t, y, c):
        seen.append(y)
        times.append(t)

    for n in pieces:
        assert plant.run_controlled(mirror, n * mirror.dt, on_sample=record, solve_steps=solve_steps,
                                    attitude=attitude) == n
    return np.array(seen), np.array(times), plant.measure()


def _runner_style(plant, mirror, torque=None, n_samples=N_SAMPLES):
    """studies.runner's sequence (module docstring): measurements before each sample, and the last state."""
    torque = np.zeros(3) if torque is None else torque
    plant.reset()
    meas, seen = plant.measure(), []
    for k in range(n_samples):
        seen.append(meas.actuator_displacement)
        cmd = mirror.step(k * mirror.dt, meas.actuator_displacement)
        if cmd.delay_s > 0:
            plant.step_split(cmd.force_held_n, cmd.force_n, torque, cmd.delay_s, mirror.dt,
                             next_force=cmd.force_next_held_n)
        else:
            plant.step(cmd.force_n, torque, mirror.dt)
        meas = plant.measure()
    return np.array(seen), meas


def _written_out(plant, mirror, n_samples=N_SAMPLES):
    """The delay split's node forces as plain ``step`` calls (Fig. 4a; centred: the mean where two pieces meet,
    the next sample's announced held force, or the new force where none is announced)."""
    plant.reset()
    meas, z = plant.measure(), np.zeros(3)
    for k in range(n_samples):
        cmd = mirror.step(k * mirror.dt, meas.actuator_displacement)
        held, new, tau, dt = cmd.force_held_n, cmd.force_n, cmd.delay_s, mirror.dt
        nxt = new if cmd.force_next_held_n is None else cmd.force_next_held_n
        if tau == 0:
            plant.step(new, z, dt)
        elif not plant.settings.centred_split:
            plant.step(held, z, tau)
            plant.step(new, z, dt - tau)
        else:
            plant.step(held, z, tau - H)
            plant.step(0.5 * (held + new), z, H)
            plant.step(new, z, dt - tau - H)
            plant.step(0.5 * (new + nxt), z, H)
        meas = plant.measure()
    return meas.actuator_displacement


@pytest.mark.parametrize("timing", list(TIMINGS), ids=list(TIMINGS))
@pytest.mark.parametrize("solve_steps", [False, True], ids=["step-loop", "SolveSteps"])
def test_prestep_hook_equals_runner_stepping(toy, plant, solve_steps, timing):
    dt, fraction = TIMINGS[timing]
    seen, times, hooked = _hooked(plant, _controller(toy, plant.n_actuators, dt, fraction), [N_SAMPLES], solve_steps)
    assert np.allclose(times, np.arange(N_SAMPLES) * dt, rtol=0, atol=1e-12)
    ref_seen, ref = _runner_style(plant, _controller(toy, plant.n_actuators, dt, fraction))
    assert np.max(np.abs(ref.actuator_displacement)) > 0
    # the same forces before the same steps: bit for bit on the step loop; SolveSteps (one Exudyn call, its own
    # first Jacobian) within round-off
    check = (np.testing.assert_array_equal if not solve_steps else
             lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-18))
    check(seen, ref_seen)
    check(hooked.actuator_displacement, ref.actuator_displacement)
    np.testing.assert_array_equal(_written_out(plant, _controller(toy, plant.n_actuators, dt, fraction)),
                                  ref.actuator_displacement)


def test_hook_takes_the_announced_next_held_force(toy, plants):
    """Centred: the command's next held force at the sample's last node (the 500 Hz actuator lag makes it differ
    from the new force); without it the force continues."""
    plant = plants[True]
    _, _, announced = _hooked(plant, _controller(toy, plant.n_actuators), [N_SAMPLES])
    _, _, continued = _hooked(plant, _Unannounced(_controller(toy, plant.n_actuators)), [N_SAMPLES])
    np.testing.assert_array_equal(_written_out(plant, _Unannounced(_controller(toy, plant.n_actuators))),
                                  continued.actuator_displacement)
    scale = np.max(np.abs(announced.actuator_displacement))
    assert np.max(np.abs(announced.actuator_displacement - continued.actuator_displacement)) > 1e-2 * scale


def test_centred_split_setting_changes_the_hooked_run(toy, plants):
    """centred_split=False keeps the old pieces (the written-out reference above); the two differ by far more
    than round-off."""
    out = {c: _hooked(p, _controller(toy, p.n_actuators), [N_SAMPLES])[2].actuator_displacement
           for c, p in plants.items()}
    assert np.max(np.abs(out[True] - out[False])) > 1e-2 * np.max(np.abs(out[False]))


@pytest.mark.parametrize("solve_steps", [False, True], ids=["step-loop", "SolveSteps"])
def test_consecutive_hooked_runs_continue_in_time(toy, plant, solve_steps):
    _, _, whole = _hooked(plant, _controller(toy, plant.n_actuators), [N_SAMPLES], solve_steps)
    _, times, split = _hooked(plant, _controller(toy, plant.n_actuators),
                              [N_SAMPLES // 2, N_SAMPLES - N_SAMPLES // 2], solve_steps)
    assert np.allclose(times, np.arange(N_SAMPLES) / 4000.0, rtol=0, atol=1e-12)
    assert plant.time == pytest.approx(N_SAMPLES / 4000.0, abs=1e-12)
    # SolveSteps starts the second run with a new Jacobian: equal up to the Newton tolerance over the axial
    # stiffness; the step loop keeps its Jacobian: the same computation
    assert np.allclose(split.actuator_displacement, whole.actuator_displacement, rtol=0,
                       atol=TOL / 1.0e3 if solve_steps else 1e-18)


def test_hook_runs_the_attitude_controller_at_its_own_rate(toy, plant):
    class Attitude:   # a fixed torque about principal axis 3, sampled every 10 mirror samples
        dt = 10 / 4000.0

        def __init__(self):
            self.times = []

        def step(self, t, angles):
            self.times.append(t)

            class Command:
                torque_nm = np.array([0.0, 0.0, 0.5])
            return Command()

    attitude = Attitude()
    _, _, hooked = _hooked(plant, _controller(toy, plant.n_actuators), [N_SAMPLES], attitude=attitude)
    assert np.allclose(attitude.times, [0.0, 10 / 4000.0], rtol=0, atol=1e-12)
    assert hooked.attitude_rate[2] > 0
    # reference: the runner's sequence with the torque held from t = 0
    _, meas = _runner_style(plant, _controller(toy, plant.n_actuators), torque=np.array([0.0, 0.0, 0.5]))
    assert np.allclose(meas.attitude_rate, hooked.attitude_rate, rtol=1e-9, atol=1e-18)
    assert np.allclose(meas.actuator_displacement, hooked.actuator_displacement, rtol=1e-9, atol=1e-18)


@pytest.mark.parametrize(("dt", "delay", "what"), [(1 / 3000, 0.0, "control period"),
                                                    (1 / 4000, 1 / 16000, "computational delay")])
def test_control_period_and_delay_must_be_whole_integrator_steps(plants, dt, delay, what):
    from activemirror.errors import ConfigError

    class Mirror:   # h = 1/8000 s: 1/3000 s is 2.67 steps, 1/16000 s half a step
        def __init__(self):
            self.dt, self.delay_s = dt, delay

    with pytest.raises(ConfigError, match=what):
        plants[True].run_controlled(Mirror(), 3 * dt)
