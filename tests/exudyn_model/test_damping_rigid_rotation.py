"""The system modal damper leaves a large rigid rotation undamped (:mod:`activemirror.exudyn_model.modal_damper`).

Reference: the same structure with the system damping's stiffness-proportional tail alone (no modal damper),
whose joint, path and body dampers act on relative and modal motion only, and the rigid closed form
θ = τt²/2I of a constant torque, I the moment of the FE mass properties about the attitude axis. The model is
the hinged-bodies sample deck, whose three flexible bodies have their frames at different points (a rigid
rotation moves their frame translations off the rigid mode at rest); it turns by about 0.5 rad, far beyond
the linearisation at rest the damper is formed on.
"""

import numpy as np
import pytest

from activemirror.exudyn_model.damping import system_damping
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.fem_import.importer import import_deck
from activemirror.fem_import.model import attitude_axes, load_femodel
from activemirror.fem_import.sample_decks import sample_deck, write_sample
from activemirror.studies.setup.plants import reduced_structure

pytestmark = [pytest.mark.slow, pytest.mark.mystran]

ZETA = 0.005                                   # study §3
RUN_S, STEPS, ANGLE_RAD = 1.0, 10, 0.5


@pytest.fixture(scope="module")
def hinged(tmp_path_factory):
    root = tmp_path_factory.mktemp("damping_rotation")
    deck, comps = write_sample(sample_deck("hinged-bodies", "local"), root / "src")
    import_deck(deck, out_dir=root / "model", components=comps, cutoff_hz=3000.0)
    fe = load_femodel(root / "model" / "femodel.h5")
    return fe, system_damping(reduced_structure(fe, root / "model", zeta=ZETA), ZETA)


def _turn(structure, torque, rotation_parameters):
    plant = ExudynPlant(structure, SolverSettings(step_s=1e-3, rotation_parameters=rotation_parameters))
    for _ in range(STEPS):
        m = plant.advance(np.zeros(plant.n_actuators), torque, RUN_S / STEPS)
    return m


@pytest.mark.parametrize("rotation_parameters", ["EulerParameters", "Rxyz"])
def test_a_large_rigid_rotation_is_not_damped(hinged, rotation_parameters):
    fe, st = hinged
    assert st.modal_damping and len({tuple(b.origin) for b in st.bodies}) == len(st.bodies)
    moments, _ = attitude_axes(fe.mass.inertia)
    axis = 0
    torque = np.zeros(3)
    torque[axis] = 2.0 * ANGLE_RAD * moments[axis] / RUN_S**2
    damped = _turn(st, torque, rotation_parameters)
    tail = _turn(st.with_(modal_damping=()), torque, rotation_parameters)
    assert damped.attitude[axis] == pytest.approx(ANGLE_RAD, rel=1e-2)           # rigid closed form
    assert damped.attitude[axis] == pytest.approx(tail.attitude[axis], rel=1e-3)  # no damping of the rotation
    # the rate also carries the elastic oscillations, which the two damp differently: against the closed form
    assert damped.attitude_rate[axis] == pytest.approx(2.0 * ANGLE_RAD / RUN_S, rel=1e-2)
