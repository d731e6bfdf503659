"""The PreStep controller hook equals the runner-style sample-by-sample stepping with the delay split."""

import numpy as np
import pytest

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings

N_SAMPLES = 20
TOL = 1e-5   # Newton absolute tolerance [N]


def _controller(toy, n_a):
    preset = table2(4000)   # 4 kHz, delay ½ sample = one step of h = 1/8000 s
    mirror = MirrorController(preset.config, preset.dt_s, np.random.default_rng(3), np.zeros(n_a, dtype=int),
                              stiffness_n_per_m=np.linalg.inv(toy.flexibility), group_masses_kg=[1.0])
    mirror.command(0.0, np.full(n_a, 1e-7))
    return mirror


@pytest.fixture(scope="module")
def plant(toy, toy_parts):
    split, comps, _ = toy_parts
    structure = structure_from_components(toy.fe, split, comps, zeta=0.01)
    return ExudynPlant(structure, SolverSettings(step_s=1.0 / 8000.0, newton_tolerance=TOL))


def _hooked(plant, toy, pieces, solve_steps=False):
    plant.reset()
    mirror = _controller(toy, plant.n_actuators)
    seen, times = [], []

    def record(t, y, c):
        seen.append(y)
        times.append(t)

    for n in pieces:
        assert plant.run_controlled(mirror, n / 4000.0, on_sample=record, solve_steps=solve_steps) == n
    return np.array(seen), np.array(times), plant.measure().actuator_displacement


@pytest.mark.parametrize("solve_steps", [False, True], ids=["step-loop", "SolveSteps"])
def test_prestep_hook_equals_stepping_with_delay_split(toy, plant, solve_steps):
    seen, times, hooked = _hooked(plant, toy, [N_SAMPLES], solve_steps)
    assert np.allclose(times, np.arange(N_SAMPLES) / 4000.0, rtol=0, atol=1e-12)
    plant.reset()
    mirror = _controller(toy, plant.n_actuators)
    meas = plant.measure()
    for k in range(N_SAMPLES):   # what studies.runner does: hold τ, new force for dt − τ, measure
        assert np.allclose(meas.actuator_displacement, seen[k], rtol=1e-9, atol=1e-18)
        cmd = mirror.step(k / 4000.0, meas.actuator_displacement)
        plant.step(cmd.force_held_n, np.zeros(3), cmd.delay_s)
        plant.step(cmd.force_n, np.zeros(3), 1 / 4000.0 - cmd.delay_s)
        meas = plant.measure()
    assert np.max(np.abs(meas.actuator_displacement)) > 0
    assert np.allclose(meas.actuator_displacement, hooked, rtol=1e-9, atol=1e-18)


@pytest.mark.parametrize("solve_steps", [False, True], ids=["step-loop", "SolveSteps"])
def test_consecutive_hooked_runs_continue_in_time(toy, plant, solve_steps):
    _, _, whole = _hooked(plant, toy, [N_SAMPLES], solve_steps)
    _, times, split = _hooked(plant, toy, [N_SAMPLES // 2, N_SAMPLES - N_SAMPLES // 2], solve_steps)
    assert np.allclose(times, np.arange(N_SAMPLES) / 4000.0, rtol=0, atol=1e-12)
    assert plant.time == pytest.approx(N_SAMPLES / 4000.0, abs=1e-12)
    # SolveSteps starts the second run with a new Jacobian: equal up to the Newton tolerance over the axial
    # stiffness; the step loop keeps its Jacobian: the same computation
    assert np.allclose(split, whole, rtol=0, atol=TOL / 1.0e3 if solve_steps else 1e-18)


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

    plant.reset()
    attitude = Attitude()
    plant.run_controlled(_controller(toy, plant.n_actuators), N_SAMPLES / 4000.0, attitude=attitude)
    assert np.allclose(attitude.times, [0.0, 10 / 4000.0], rtol=0, atol=1e-12)
    hooked = plant.measure()
    assert hooked.attitude_rate[2] > 0
    plant.reset()   # reference: the runner's sequence with the torque held from t = 0
    mirror = _controller(toy, plant.n_actuators)
    meas = plant.measure()
    torque = np.array([0.0, 0.0, 0.5])
    for k in range(N_SAMPLES):
        cmd = mirror.step(k / 4000.0, meas.actuator_displacement)
        plant.step(cmd.force_held_n, torque, cmd.delay_s)
        plant.step(cmd.force_n, torque, 1 / 4000.0 - cmd.delay_s)
        meas = plant.measure()
    assert np.allclose(meas.attitude_rate, hooked.attitude_rate, rtol=1e-9, atol=1e-18)
    assert np.allclose(meas.actuator_displacement, hooked.actuator_displacement, rtol=1e-9, atol=1e-18)


@pytest.mark.parametrize(("dt", "delay", "what"), [(1 / 3000, 0.0, "control period"),
                                                    (1 / 4000, 1 / 16000, "computational delay")])
def test_control_period_and_delay_must_be_whole_integrator_steps(plant, dt, delay, what):
    from activemirror.errors import ConfigError

    class Mirror:   # h = 1/8000 s: 1/3000 s is 2.67 steps, 1/16000 s half a step
        def __init__(self):
            self.dt, self.delay_s = dt, delay

    with pytest.raises(ConfigError, match=what):
        plant.run_controlled(Mirror(), 3 * dt)
