"""The FFRF plant's damping and Table 2's loop on its linear plant, coarse reference model (MYSTRAN cached).

* Damping ratios: Exudyn's linearization of the FFRF plant that ``run --plant exudyn`` builds
  (:func:`~activemirror.studies.setup.plants.exudyn_plant`: mass, stiffness and damping Jacobians, complex
  eigenvalues): every elastic mode below 1 kHz within ±10 % of the FE modal model's ζ = 0.005 (study §3).
* Table 2's loop at 4 kHz (:func:`~activemirror.control.analysis.closed_loop_eigenvalues`) on the FFRF linear plant
  (:func:`~activemirror.studies.whatif.compare_plants.ffrf_modal_plant`) against the same loop on the modal
  engine's plant (:func:`~activemirror.studies.design.control_limit.actuator_modal_plant`): stable, the same
  largest |z| to 1e-4.
"""

import numpy as np
import pytest

pytestmark = [pytest.mark.mystran, pytest.mark.slow]

ZETA = 0.005


@pytest.fixture(scope="module")
def coarse(tmp_path_factory, mystran_exe):
    from activemirror.fem_import.model import load_femodel
    from activemirror.fem_import.reference import build_reference_model

    folder = tmp_path_factory.mktemp("coarse_model")
    return load_femodel(build_reference_model("coarse", out_dir=folder, figures=False)), folder


def test_every_elastic_mode_below_1khz_has_the_fe_damping_ratio(coarse):
    from activemirror.exudyn_model.plant import damped_modes, linearized_damping, linearized_system
    from activemirror.studies.setup.plants import exudyn_plant

    fe, folder = coarse
    plant = exudyn_plant("exudyn", fe, folder, control_dt_s=1 / 4000, delay_fraction=0.5)
    s = plant.stepper.simulation_settings
    m, k, g = linearized_system(plant.exu, plant.mbs, s)
    f, z = damped_modes(m, k, linearized_damping(plant.exu, plant.mbs, s), g)
    below = f < 1000.0
    assert below.sum() > 400                    # the FFRF system's elastic modes below 1 kHz (coarse: 409)
    assert np.all(np.abs(z[below] / ZETA - 1) < 0.10)      # measured 0.004986 … 0.005014
    assert np.all(z[~below] > 0.9 * ZETA)                  # the stiffness-proportional tail above


@pytest.fixture(scope="module")
def loops(coarse):
    from activemirror.control.analysis import closed_loop_eigenvalues
    from activemirror.exudyn_model.damping import system_damping
    from activemirror.fem_import.reduction.modal import modal_model
    from activemirror.studies.design.control_limit import actuator_modal_plant
    from activemirror.studies.setup.config import ControllerConfig
    from activemirror.studies.setup.plants import reduced_structure
    from activemirror.studies.setup.study import make_controllers
    from activemirror.studies.whatif.compare_plants import ffrf_modal_plant

    fe, folder = coarse
    mirror, _ = make_controllers(ControllerConfig(), fe, 0.5)          # Table 2 at 4 kHz
    stiffness = None if mirror.stiffness is None else np.asarray(mirror.stiffness, float)
    structure = reduced_structure(fe, folder)

    def poles(plant):
        return closed_loop_eigenvalues(plant, mirror.config, mirror.dt, stiffness_n_per_m=stiffness)

    def max_z(plant):
        return float(np.abs(poles(plant)).max())

    modal = actuator_modal_plant(modal_model(fe, cutoff_hz=1000.0, damping=ZETA, residualize=True), 1000.0)
    ffrf = ffrf_modal_plant(system_damping(structure, ZETA))
    bodies = ffrf_modal_plant(structure)
    return {"modal": max_z(modal), "ffrf": max_z(ffrf), "bodies": max_z(bodies), "ffrf_zeta": ffrf.damping_ratio,
            "bodies_zeta": bodies.damping_ratio, "ffrf_poles": poles(ffrf), "bodies_poles": poles(bodies),
            "dt": mirror.dt}


def test_table2_loop_is_stable_on_the_ffrf_linear_plant_with_the_modal_engines_largest_pole(loops):
    # measured 0.99998692 on both (the slowest pole: the solar-panel mode near 1.67 Hz, which the mirror loop
    # hardly moves: exp(-ζω/4000))
    assert loops["ffrf"] < 1.0
    assert abs(loops["ffrf"] - loops["modal"]) < 1e-4
    np.testing.assert_allclose(loops["ffrf_zeta"], ZETA, rtol=1e-6)   # the diagonal is the system damping


def _band_damping(z, dt, lo_hz, hi_hz):
    """Damping ratios of the discrete poles z whose frequency lies in [lo_hz, hi_hz] (s = ln z / dt)."""
    s = np.log(z.astype(complex)) / dt
    f = np.abs(s.imag) / (2 * np.pi)
    band = (f >= lo_hz) & (f <= hi_hz)
    return -s.real[band] / np.abs(s[band])


def test_the_bodies_damping_alone_leaves_the_loop_undamped_near_323_hz(loops):
    # the same loop with the bodies damped on their own modes only (diagonal of its damping): modes far below ζ
    # and a cluster near 323 Hz barely damped (closed-loop damping in 300-350 Hz from 2.3e-4 (0.046 ζ), against
    # 3.7e-3 (0.75 ζ) with the system damping; max |z| 0.99999894, set by an undamped joint mode near 15 Hz;
    # the standard model's 344 Hz cluster, 1.00050, is the same effect)
    assert loops["bodies_zeta"].min() < 0.1 * ZETA
    bodies = _band_damping(loops["bodies_poles"], loops["dt"], 300.0, 350.0)
    system = _band_damping(loops["ffrf_poles"], loops["dt"], 300.0, 350.0)
    assert bodies.size and system.size
    assert bodies.min() < 0.1 * ZETA                   # nearly undamped, or unstable
    assert system.min() > 0.5 * ZETA                   # the system damping's closed loop there
    assert loops["bodies"] > 1.0 - 1e-5
