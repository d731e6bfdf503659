"""The PreStep controller hook equals the runner-style sample-by-sample stepping with the delay split."""

import numpy as np

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings


def _controller(toy, n_a):
    preset = table2(4000)   # 4 kHz, delay ½ sample = one step of h = 1/8000 s
    return MirrorController(preset.config, preset.dt_s, np.random.default_rng(3), np.zeros(n_a, dtype=int),
                            stiffness_n_per_m=np.linalg.inv(toy.flexibility), group_masses_kg=[1.0])


def test_prestep_hook_equals_stepping_with_delay_split(toy, toy_parts):
    split, comps, _ = toy_parts
    structure = structure_from_components(toy.fe, split, comps, zeta=0.01)
    plant = ExudynPlant(structure, SolverSettings(step_s=1.0 / 8000.0))
    request = np.full(plant.n_actuators, 1e-7)
    n = 20
    seen = []
    mirror = _controller(toy, plant.n_actuators)
    mirror.command(0.0, request)
    assert plant.run_controlled(mirror, n / 4000.0, on_sample=lambda t, y, c: seen.append(y)) >= n
    hooked = plant.measure().actuator_displacement

    plant.reset()
    mirror = _controller(toy, plant.n_actuators)
    mirror.command(0.0, request)
    meas = plant.measure()
    for k in range(n):
        assert np.allclose(meas.actuator_displacement, seen[k], rtol=1e-9, atol=1e-18)
        cmd = mirror.step(k / 4000.0, meas.actuator_displacement)
        plant.step(cmd.force_held_n, np.zeros(3), cmd.delay_s)
        plant.step(cmd.force_n, np.zeros(3), 1 / 4000.0 - cmd.delay_s)
        meas = plant.measure()
    assert np.max(np.abs(meas.actuator_displacement)) > 0
    assert np.allclose(meas.actuator_displacement, hooked, rtol=1e-9, atol=1e-18)
