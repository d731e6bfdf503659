"""The FFRF plant's damping and Table 2's loop on its linear plant, standard reference model, when one is built.

The folder of a built standard model is named by ``ACTIVEMIRROR_STANDARD_MODEL`` (as in
``test_margins_standard``); it is only read. Without it the test is skipped.

* Exudyn's linearization of the plant of ``run --plant exudyn`` (:func:`~activemirror.studies.setup.plants.exudyn_plant`):
  every elastic mode below 1 kHz within ±10 % of the FE modal model's ζ = 0.005 (study §3).
* Table 2's loop at 4 kHz (:func:`~activemirror.control.analysis.closed_loop_eigenvalues`) on the FFRF linear
  plant (:func:`~activemirror.studies.whatif.compare_plants.ffrf_modal_plant`): stable, while the bodies' own
  modal damping alone leaves the cluster near 344 Hz outside the unit circle.
"""

import os
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

ENV = "ACTIVEMIRROR_STANDARD_MODEL"
ZETA = 0.005


@pytest.fixture(scope="module")
def standard():
    from activemirror.fem_import.model import FEMODEL_FILE, load_femodel

    folder = os.environ.get(ENV)
    if not folder or not (Path(folder) / FEMODEL_FILE).is_file():
        pytest.skip(f"no built standard model: set {ENV} to its folder")
    return load_femodel(Path(folder) / FEMODEL_FILE), Path(folder)


def test_every_elastic_mode_below_1khz_has_the_fe_damping_ratio(standard):
    from activemirror.exudyn_model.plant import damped_modes, linearized_damping, linearized_system
    from activemirror.studies.setup.plants import exudyn_plant

    fe, folder = standard
    plant = exudyn_plant("exudyn", fe, folder, control_dt_s=1 / 4000, delay_fraction=0.5)
    s = plant.stepper.simulation_settings
    m, k, g = linearized_system(plant.exu, plant.mbs, s)
    f, z = damped_modes(m, k, linearized_damping(plant.exu, plant.mbs, s), g)
    below = f < 1000.0
    assert below.sum() > 400                               # measured 402
    assert np.all(np.abs(z[below] / ZETA - 1) < 0.10)      # measured 0.004998 … 0.005002


def test_table2_loop_is_stable_on_the_ffrf_linear_plant(standard):
    from activemirror.control.analysis import closed_loop_eigenvalues
    from activemirror.exudyn_model.damping import system_damping
    from activemirror.studies.setup.config import ControllerConfig
    from activemirror.studies.setup.plants import reduced_structure
    from activemirror.studies.setup.study import make_controllers
    from activemirror.studies.whatif.compare_plants import ffrf_modal_plant

    fe, folder = standard
    mirror, _ = make_controllers(ControllerConfig(), fe, 0.5)
    stiffness = None if mirror.stiffness is None else np.asarray(mirror.stiffness, float)
    structure = reduced_structure(fe, folder)

    def largest(plant):
        z = closed_loop_eigenvalues(plant, mirror.config, mirror.dt, stiffness_n_per_m=stiffness)
        i = int(np.argmax(np.abs(z)))
        return abs(z[i]), abs(np.angle(z[i])) / (2 * np.pi * mirror.dt)

    radius, _ = largest(ffrf_modal_plant(system_damping(structure, ZETA)))
    # measured 0.99998704: the solar-panel mode near 1.65 Hz, which the mirror loop hardly moves
    assert radius < 1.0
    assert radius == pytest.approx(np.exp(-ZETA * 2 * np.pi * 1.65 / 4000), abs=2e-6)
    radius, pole_hz = largest(ffrf_modal_plant(structure))
    assert radius > 1.0 and 300.0 < pole_hz < 400.0       # measured 1.00050 at 344.4 Hz
