"""The studies runner drives the Exudyn plants like any other plant (the Plant protocol)."""

import numpy as np

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.guyan import GUYAN_SETTINGS, GuyanPlant
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.fem_import.reduction import guyan_model
from activemirror.studies.engine.runner import CommandHistory, run_closed_loop

DT = 1.0 / 4000.0


def _run(plant, toy):
    preset = table2(4000)
    n_a = plant.n_actuators
    mirror = MirrorController(preset.config, DT, np.random.default_rng(2), np.zeros(n_a, dtype=int),
                              stiffness_n_per_m=np.linalg.inv(toy.flexibility), group_masses_kg=[1.0])
    history = CommandHistory(step_s=20 * DT, positions_m=np.full((2, n_a), 1e-7), attitude_rad=np.zeros((2, 3)))
    return run_closed_loop(plant, mirror, history, progress=False)


def test_runner_drives_ffrf_and_guyan_plants_alike(toy, toy_parts):
    split, comps, _ = toy_parts
    ffrf = ExudynPlant(structure_from_components(toy.fe, split, comps, zeta=0.01), SolverSettings(step_s=DT / 2))
    guyan = GuyanPlant.from_model(guyan_model(toy.fe, toy.matrices), GUYAN_SETTINGS.with_(step_s=DT / 2))
    for plant in (ffrf, guyan):
        _run(plant, toy)
        assert plant.time == 40 * DT
        assert np.all(np.isfinite(plant.measure().actuator_displacement))
