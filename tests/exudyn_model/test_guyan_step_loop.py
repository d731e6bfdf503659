"""The Guyan path's fast step loop (no start-of-step copy from Python, one call per control sample, the previous
input's and the torque's generalized forces reused, one stacked output product) against the route it replaced:
the same histories.

Reference: the general route, rebuilt here: the step loop with the start-of-step state copied from Python
before every step (as Exudyn's ``SolveSteps`` does internally), two ``step`` calls per sample (the centred node
force of the delay's step, the mean of the held and the new force, then the new one) each with its own product B_f f + B_τ τ, and the separate output products C_a q, C_θ q,
C_θ q̇, C_los q; on the toy satellite and on the coarse reference model's Guyan path (Table 2's 4 kHz sample,
half-sample delay, h = 1/8000 s).
"""

import numpy as np
import pytest

from activemirror.exudyn_model.guyan import GUYAN_SETTINGS, GuyanPlant
from activemirror.exudyn_model.stepper import Stepper

DT, TAU = 1 / 4000, 1 / 8000


class _CopyingStepper(Stepper):
    """The general step loop: the current state copied to the start-of-step state before every step."""

    def advance(self, n_steps: int) -> None:
        if not self._initialized:
            self.initialize()
        solver, mbs, s = self.solver, self.mbs, self.simulation_settings
        sd = mbs.systemData
        current, start = self.exu.ConfigurationType.Current, self.exu.ConfigurationType.StartOfStep
        for _ in range(n_steps):
            sd.SetSystemState(sd.GetSystemState(current), configuration=start)
            solver.InitializeStep(mbs, s)
            assert solver.DiscontinuousIteration(mbs, s)
            solver.FinishStep(mbs, s)
            solver.it.currentStepIndex += 1
            self.steps += 1
        solver.it.startTime = self.steps * self.h
        solver.it.currentStepIndex = 1


def _fresh_hold(plant):
    """The general ``_hold``: a new product B_f f + B_τ τ (the modal input maps Φᵀ B) for every change of the
    inputs, nothing reused."""
    last = [np.zeros(plant.n_actuators + 3)]

    def hold(actuator_force, attitude_torque):
        u = np.concatenate([np.asarray(actuator_force, float), np.asarray(attitude_torque, float)])
        if np.any(u != last[0]):
            plant.mbs.SetObjectParameter(plant.obj, "forceVector",
                                         plant._b_force @ u[:-3] + plant._b_torque @ u[-3:])
            last[0] = u
    return hold


def _history(plant, legacy: bool, n_samples: int, seed: int = 3) -> np.ndarray:
    """(n_samples, n_out): outputs after each sample under random forces and torques (delay split)."""
    if legacy:
        plant.stepper = _CopyingStepper(plant.exu, plant.mbs, plant.settings)
        plant._hold = _fresh_hold(plant)
    plant.reset()
    rng = np.random.default_rng(seed)
    held = np.zeros(plant.n_actuators)
    rows = []
    for k in range(n_samples):
        force = 1e-2 * rng.standard_normal(plant.n_actuators)
        if k % 10 == 0:   # the torque held over several samples, as by the slower attitude loop
            torque = 1e-3 * rng.standard_normal(3)
        if legacy:   # the centred node forces of settings.split_pieces: the step that ends the delay (h) holds the mean
            plant.step(0.5 * (held + force), torque, TAU)
            plant.step(force, torque, DT - TAU)
            sd = plant.mbs.systemData
            q, v = np.asarray(sd.GetODE2Coordinates()), np.asarray(sd.GetODE2Coordinates_t())
            rows.append(np.concatenate([plant._c_act @ q, plant._c_att @ q, plant._c_att @ v, plant._c_los @ q]))
        else:
            plant.step_split(held, force, torque, TAU, DT)
            m = plant.measure()
            rows.append(np.concatenate([m.actuator_displacement, m.attitude, m.attitude_rate, m.los_points.ravel()]))
        held = force
    return np.array(rows)


def _compare(plant, n_samples: int) -> None:
    new = _history(plant, legacy=False, n_samples=n_samples)
    old = _history(plant, legacy=True, n_samples=n_samples)
    scale = np.abs(old).max(axis=0)
    assert np.all(scale > 0)
    # the same Exudyn steps (the states agree bit for bit); the outputs differ by the round-off of one stacked
    # product (toy: 5.9e-16 of each channel's peak)
    assert np.max(np.abs(new - old) / scale) < 1e-12


def test_reused_generalized_force_follows_a_caller_buffer_changed_in_place(toy):
    # a controller that writes its force into the same array every sample: the reuse is keyed on the values
    # (bit for bit), not on the array object; reference: the same forces given as new arrays to a second plant
    from activemirror.fem_import.reduction import guyan_model

    gm = guyan_model(toy.fe, toy.matrices)
    plants = [GuyanPlant.from_model(gm, GUYAN_SETTINGS.with_(step_s=TAU)) for _ in range(2)]
    rng = np.random.default_rng(5)
    buf_held, buf_new = np.zeros(plants[0].n_actuators), np.zeros(plants[0].n_actuators)
    held = np.zeros(plants[0].n_actuators)
    for _ in range(50):
        force = 1e-2 * rng.standard_normal(plants[0].n_actuators)
        buf_held[:], buf_new[:] = held, force
        plants[0].step_split(buf_held, buf_new, np.zeros(3), TAU, DT)
        plants[1].step_split(held.copy(), force.copy(), np.zeros(3), TAU, DT)
        held = force
    a, b = (p.measure().actuator_displacement for p in plants)
    assert np.max(np.abs(a)) > 0
    assert np.array_equal(a, b)


def test_fast_step_loop_gives_the_general_route_history_on_the_toy(toy):
    from activemirror.fem_import.reduction import guyan_model

    plant = GuyanPlant.from_model(guyan_model(toy.fe, toy.matrices), GUYAN_SETTINGS.with_(step_s=TAU))
    _compare(plant, 400)


@pytest.mark.mystran
@pytest.mark.slow
def test_fast_step_loop_gives_the_general_route_history_on_the_coarse_model(tmp_path_factory, mystran_exe):
    from activemirror.fem_import.model import load_femodel
    from activemirror.fem_import.reduction.guyan import guyan_model
    from activemirror.fem_import.reduction.modal import model_grids
    from activemirror.fem_import.reduction.nastran import deck_matrices
    from activemirror.fem_import.reference.build import build_reference_model

    out = tmp_path_factory.mktemp("guyan_loop_coarse")
    build_reference_model("coarse", hinge="baseline", out_dir=out, figures=False)
    fe = load_femodel(out / "femodel.h5")
    bus, los = model_grids(fe, None, None)
    gm = guyan_model(fe, deck_matrices(out / "deck" / "reference_modes.bdf", out), bus_grid=bus, los_grids=los,
                     damping=0.005)
    _compare(GuyanPlant.from_model(gm, GUYAN_SETTINGS.with_(step_s=TAU)), 400)
