"""The runner passes the next sample's held force to the plant's ``step_split`` as ``next_force`` (the Exudyn
plants' centred node forces, :func:`activemirror.exudyn_model.settings.split_pieces`); the modal engine ignores
it. Reference: the held force the plant receives one sample later (Fig. 4a, the output delayed by τ)."""

import numpy as np

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import Recorder
from activemirror.studies.engine.runner import run_closed_loop

from .test_runner import N_ACT, physical_plant, step_history


class _Recording:
    """The modal engine behind a ``step_split`` with ``next_force``; keeps what it was given."""

    def __init__(self, engine):
        self.engine, self.n_actuators, self.n_los = engine, engine.n_actuators, 4
        self.held, self.next = [], []

    def reset(self):
        self.engine.reset()

    def measure(self):
        return self.engine.measure()

    def step(self, force, torque, dt):
        self.engine.step(force, torque, dt)

    def step_split(self, held, force, torque, tau, dt, next_force=None):
        self.held.append(np.array(held))
        self.next.append(None if next_force is None else np.array(next_force))
        self.engine.step_split(held, force, torque, tau, dt)


def _run(plant, fused=None):
    model, k = physical_plant()
    preset = table2(4000)  # §7 noise and 16-bit converters on (Table 2 defaults)
    mirror = MirrorController(preset.config, preset.dt_s, np.random.default_rng(3), groups=np.ones(N_ACT, int),
                              stiffness_n_per_m=k, group_masses_kg=(1.8, 1.25))
    rec = Recorder(N_ACT, preset.dt_s, 0.5, decimate=1)
    run_closed_loop(plant, mirror, step_history(), recorder=rec, progress=False, fused=fused)
    return rec.history("displacement_m")


def test_next_force_is_the_held_force_of_the_next_sample():
    model, _ = physical_plant()
    plant = _Recording(ModalEngine(model))
    x = _run(plant)
    assert len(plant.held) == 4000 and all(f is not None for f in plant.next)
    np.testing.assert_allclose(np.array(plant.next[:-1]), np.array(plant.held[1:]), rtol=0, atol=1e-16)
    # the modal engine, which ignores next_force (generic path), runs the same loop
    np.testing.assert_array_equal(x, _run(ModalEngine(model), fused=False))
