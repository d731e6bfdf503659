"""The FFRF plant's default Newton mode is safe on a user's model (:mod:`activemirror.exudyn_model.step_choice`,
:func:`activemirror.studies.setup.plants.plant_from_model`).

Reference: the converged modified-Newton iteration of the same plant (the one-iteration mode is its first
iterate), the rigid closed form θ = τt²/2I of a constant torque (I of the FE mass properties) and, on the
coarse reference model, the one-iteration mode its studies run, kept where the check finds it within the
step tolerance of the converged iteration. The hinged-bodies sample deck in basic frames with its Craig–Bampton
bodies (``interface=None``) diverges from the first steps with one iteration per step on the Jacobian at rest;
the interface-reduced bodies a study builds (``MODEL_INTERFACE``) do not, and the default stays converged.
"""

import numpy as np
import pytest

from activemirror.exudyn_model.damping import system_damping
from activemirror.exudyn_model.from_map import structure_from_model
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.exudyn_model.step_choice import CONVERGED_NEWTON_TOLERANCE, STEP_TOLERANCE, choose_step
from activemirror.fem_import.importer import import_deck
from activemirror.fem_import.model import attitude_axes, load_femodel
from activemirror.fem_import.reduction.matrices import load_matrices
from activemirror.fem_import.reference.build import build_reference_model
from activemirror.fem_import.sample_decks import sample_deck, write_sample
from activemirror.studies import plant_from_model
from activemirror.studies.setup.plants import exudyn_plant, reduced_structure

pytestmark = [pytest.mark.slow, pytest.mark.mystran]

DT = 1 / 4000       # Table 2's control period [s], half-sample delay
ZETA = 0.005        # study §3


@pytest.fixture(scope="module")
def basic_folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("newton_default")
    deck, comps = write_sample(sample_deck("hinged-bodies", "basic"), root / "src")
    import_deck(deck, out_dir=root / "model", components=comps, cutoff_hz=3000.0)
    return root / "model"


def _hold(plant, torque, duration, n=5):
    plant.reset()
    for _ in range(n):
        m = plant.advance(np.zeros(plant.n_actuators), torque, duration / n)
    return m


def test_the_default_ffrf_plant_of_a_user_model_follows_the_rigid_closed_form(basic_folder):
    fe = load_femodel(basic_folder / "femodel.h5")
    moments, _ = attitude_axes(fe.mass.inertia)
    torque, run_s = np.array([0.0, 0.0, 0.01]), 2.0   # long against the slowest elastic modes
    plant = plant_from_model(basic_folder, "ffrf", step_s=5e-4)
    assert plant.settings.newton_tolerance == CONVERGED_NEWTON_TOLERANCE
    m = _hold(plant, torque, run_s, n=10)
    assert m.attitude[2] == pytest.approx(0.01 * run_s**2 / (2 * moments[2]), rel=1e-2)
    # the cause: one iteration per step on the Jacobian at rest, opt-in, diverges on this model's Craig-Bampton
    # bodies
    fast = ExudynPlant(_craig_bampton(fe, basic_folder), SolverSettings(step_s=5e-4, newton_tolerance=None))
    assert not np.all(np.isfinite(_hold(fast, torque, 0.05).actuator_displacement))


def _craig_bampton(fe, folder):
    """The model's structure with its Craig-Bampton bodies (no interface reduction), damped as a study's."""
    st = structure_from_model(fe, load_matrices(folder / "matrices.npz"), zeta=ZETA, interface=None)
    return system_damping(st, ZETA)


def test_the_step_check_falls_back_to_the_converged_iteration(basic_folder):
    fe = load_femodel(basic_folder / "femodel.h5")
    # the interface-reduced bodies a study builds: one iteration per step stays finite but, against a tolerance
    # below its measured difference from the converged iteration (2.2e-4), is refused for the converged one
    st = system_damping(reduced_structure(fe, basic_folder, zeta=ZETA), ZETA)
    choice = choose_step(st, DT, 0.5, tolerance=1e-4)
    assert choice.settings.newton_tolerance == CONVERGED_NEWTON_TOLERANCE
    assert 1e-4 < choice.newton_difference < np.inf and all(np.isfinite(list(choice.errors.values())))
    # the run --plant exudyn route of a user's model takes the converged iteration without trying the fast one
    plant = exudyn_plant("exudyn", fe, basic_folder, control_dt_s=DT, delay_fraction=0.5)
    assert plant.settings.newton_tolerance == CONVERGED_NEWTON_TOLERANCE


def test_the_coarse_reference_keeps_one_iteration_per_step(tmp_path_factory):
    out = tmp_path_factory.mktemp("newton_default_coarse")
    build_reference_model("coarse", hinge="baseline", out_dir=out, figures=False)
    fe = load_femodel(out / "femodel.h5")
    st = system_damping(reduced_structure(fe, out, zeta=ZETA), ZETA)
    choice = choose_step(st, DT, 0.5)
    assert choice.settings.newton_tolerance is None
    assert choice.newton_difference <= STEP_TOLERANCE
