"""The modal engine against the Exudyn FFRF system and the Exudyn Guyan path on the coarse reference model.

The same closed loop (Table 2, 4000 Hz mirror controller with the true K̄ feedforward, Table 1 attitude loop,
:func:`activemirror.studies.engine.runner.run_closed_loop`) drives three different reductions of the same MYSTRAN
model, each built by its own code path:

* the modal engine: the FE modes (coarse model: 41 elastic modes up to 42.5 Hz) with the static residual of
  eq. (26) on the actuator outputs, exact ZOH transition (``fem_import.reduction.modal`` + ``studies.modal_engine``);
* the Exudyn FFRF system: 17 Craig–Bampton bodies (constraint modes + fixed-interface modes to 150 Hz),
  41 joints, 186 body-fixed actuator paths, integrated by Exudyn's generalized-α (``exudyn_model``);
* the Exudyn Guyan path: K, M statically condensed on the actuator DOFs, bus rotations and LOS grids
  (study §5), integrated by Exudyn.

All three are exact in statics (K̄⁻¹; tested elsewhere), so what differs is the dynamics each keeps. The
actuator displacement histories must agree within 2 % of the step amplitude. Sensor/actuator noise
and quantization are off so that the difference is the plants' alone.

The FFRF system is far slower than real time, so its test runs a short step (0.1 s); the Guyan path is
checked on the study's 0.5 s step (see its docstring for the fast step).
"""

import numpy as np
import pytest

pytestmark = [pytest.mark.mystran, pytest.mark.slow]

STEP_M = 1.0e-6       # commanded step on all 186 actuators [m]
TOLERANCE = 0.02      # within 2 % of the step amplitude (plant agreement requirement)


@pytest.fixture(scope="module")
def coarse(tmp_path_factory, coarse_model):
    """(FE model, model folder) of the coarse baseline reference model (MYSTRAN runs cached by deck hash)."""
    from activemirror.fem_import.model import load_femodel

    folder = tmp_path_factory.mktemp("coarse_model")
    return load_femodel(coarse_model(folder)), folder


def _displacements(kind, fe, folder, step_s, shaping_hz):
    """Actuator displacement history [m] (every 4 kHz sample) of one 1 µm command step on plant ``kind``."""
    from activemirror.fem_import.reduction.modal import modal_model
    from activemirror.studies.engine.modal_engine import ModalEngine
    from activemirror.studies.engine.recorder import Recorder
    from activemirror.studies.engine.runner import run_closed_loop
    from activemirror.studies.setup.config import ControllerConfig, HistoryConfig
    from activemirror.studies.setup.plants import exudyn_plant
    from activemirror.studies.setup.study import make_controllers, make_history, with_shaping

    history = make_history(HistoryConfig(kind="step", amplitude_m=STEP_M, steps=1, step_s=step_s), fe)
    mirror, attitude = make_controllers(ControllerConfig(noise=False, quantization=False), fe, step_s)
    if shaping_hz is not None:
        mirror = with_shaping(mirror, shaping_hz)
    if kind == "modal":
        plant = ModalEngine(modal_model(fe, cutoff_hz=1000.0, damping=0.005, residualize=True))
    else:
        plant = exudyn_plant(kind, fe, folder, control_dt_s=mirror.dt, delay_fraction=0.5)
    rec = Recorder(plant.n_actuators, mirror.dt, step_s, decimate=1, n_los=plant.n_los)
    run_closed_loop(plant, mirror, history, attitude=attitude, recorder=rec, progress=False)
    return rec.history("displacement_m")


def test_ffrf_system_step_equals_modal_engine_within_2_percent(coarse):
    """A 1 µm step of 0.1 s with the command/force shaping at 20 Hz (the shaped rise lasts half the step, as the
    study's 4 Hz for its 0.5 s step; 800 FFRF integrator steps) on the modal engine and the FFRF system.

    Measured (coarse model): max |FFRF − modal| = 0.29 % of the step amplitude. The difference grows with the
    bandwidth of the command: a 0.05 s step shaped at 40 Hz gives 1.96 % (0.67 % after 5 ms, 1.27 % after
    25 ms). Part of that is the modal truncation: the coarse modal engine has FE modes only up to 42.5 Hz (the
    rest static, eq. (26)) while the FFRF bodies keep fixed-interface modes to 150 Hz; with the FFRF cutoff at
    45 Hz the 40 Hz step differs by 1.40 %. The rest comes from what the Craig–Bampton bodies condense
    differently from the full FE (stinger/bearing paths condensed statically with their masses lumped on the
    mirror and back-plane grids, damping ζ on the CB coordinates instead of on the FE modes)."""
    fe, folder = coarse
    modal = _displacements("modal", fe, folder, 0.1, 20.0)
    ffrf = _displacements("exudyn", fe, folder, 0.1, 20.0)
    assert np.abs(modal[-1] - STEP_M).max() < 0.1 * STEP_M      # the step is complete: a meaningful comparison
    assert np.abs(ffrf - modal).max() <= TOLERANCE * STEP_M


def test_guyan_path_study_step_equals_modal_engine_within_2_percent(coarse):
    """The study's own step (0.5 s, 4 Hz shaping, §11) on the modal engine and the Guyan path.

    Measured: max |Guyan − modal| = 0.17 % of the step. On a fast step (0.05 s, shaped at 40 Hz) the Guyan path
    differs by 3.8 % (not within 2 %): with masters only at the actuators, the bus rotations and the LOS grids,
    the condensation misses modes of the parts without masters (study §5: "verify that the static reduction does
    not change the dynamic properties"): the Guyan model's frequencies equal the FE's up to the 0.53 Hz mirror
    piston modes, then its next modes are 5.68 Hz where the FE has 1.67 and 1.77 Hz, and 8.5, 11.6, 14.6 Hz FE
    modes are absent (Guyan/FE frequency ratios 1.3–3.4 for FE modes 14–40). The 4 Hz study step hardly excites
    them; the 40 Hz step does. More masters on those parts would be the remedy (§5)."""
    fe, folder = coarse
    modal = _displacements("modal", fe, folder, 0.5, None)
    guyan = _displacements("guyan", fe, folder, 0.5, None)
    assert np.abs(modal[-1] - STEP_M).max() < 0.1 * STEP_M
    assert np.abs(guyan - modal).max() <= TOLERANCE * STEP_M


def test_run_study_with_exudyn_and_guyan_plants(coarse, tmp_path):
    """``activemirror run STUDY.yaml --plant exudyn|guyan`` (:func:`run_study` with ``plant``): the model found
    in its folder, results and summary rows written like the modal engine's, for the
    same ideal 1 µm step on both."""
    from activemirror.studies.engine.recorder import read_results
    from activemirror.studies.setup.config import study_from_dict
    from activemirror.studies.setup.study import run_study

    fe, folder = coarse
    cfg = study_from_dict({"name": "tiny", "model": {"path": str(folder / "femodel.h5")},
                           "controller": {"noise": False, "quantization": False},
                           "history": {"kind": "step", "amplitude_m": 1e-6, "steps": 1, "step_s": 0.005}})
    for plant in ("guyan", "exudyn"):
        row = run_study(cfg, tmp_path, plant=plant, fe=fe, progress=False)
        assert row["case"] == f"tiny_{plant}"
        res = read_results(tmp_path / "results" / f"tiny_{plant}.h5")
        assert res["attrs"]["plant"] == plant and res["attrs"]["complete"]
        assert res["history"]["displacement_m"].shape[1] == 186 and np.all(np.isfinite(res["history"]["los_points"]))
