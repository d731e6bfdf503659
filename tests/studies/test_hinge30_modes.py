"""``benchmarks/validate_hinge_sweep.py``'s cause experiments on the toy satellite: the modal engine's model with
a band of its modes replaced by another plant's (``with_plant_modes``), the band statistics beside it and the
closed loop those runs take (``loop_error_nm``), against the toy's own flexibility, hand-computed scalings and
the study's own run of the same model."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from activemirror.control.analysis import ModalPlant
from activemirror.fem_import.reduction.examples import toy_satellite
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.tuning import actuator_modal_plant


@pytest.fixture(scope="module")
def script():
    bench = Path(__file__).resolve().parents[2] / "benchmarks"
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(bench))
        spec = importlib.util.spec_from_file_location("validate_hinge_sweep", bench / "validate_hinge_sweep.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def toy():
    t = toy_satellite(3)
    return t, modal_model(t.fe, cutoff_hz=500.0)


def _stiffer(plant: ModalPlant, band_hz, factor: float) -> ModalPlant:
    """``plant`` with the frequencies of its modes in ``band_hz`` multiplied by ``factor``."""
    f = plant.omega_rad_s / (2 * np.pi)
    sel = (f >= band_hz[0]) & (f < band_hz[1])
    w = np.where(sel, factor * plant.omega_rad_s, plant.omega_rad_s)
    return ModalPlant(w, plant.damping_ratio, plant.mode_shapes, plant.residual_flexibility_m_per_n)


def test_every_mode_replaced_by_its_own_plant_keeps_the_toy_flexibility(script, toy):
    """All elastic modes replaced by the model's own ModalPlant with its residual: the static actuator response is
    the toy's K̄⁻¹ (from its K with the bus clamped, an independent computation) and the rigid rotations stay."""
    t, model = toy
    plant = actuator_modal_plant(model)
    moved, dropped, added = script.with_plant_modes(model, plant, (0.0, np.inf), own_residual=True)
    assert dropped == int((~model.rigid).sum()) and added == plant.n_modes
    assert int(moved.rigid.sum()) == int(model.rigid.sum())
    scale = np.abs(t.flexibility).max()
    assert np.abs(moved.static_response() - t.flexibility).max() < 1e-9 * scale


def test_a_stiffer_band_changes_only_that_band(script, toy):
    """The FE modes of a band replaced by the same modes 2 % stiffer: those frequencies × 1.02, every other mode
    and the residual D unchanged, the static actuator flexibility lower by the band's x xᵀ/ω² (1 − 1/1.02²), and
    the band statistics give the 2 % offset and the flexibility ratio 1/1.02² (hand-computed)."""
    t, model = toy
    plant = actuator_modal_plant(model)
    f = plant.omega_rad_s / (2 * np.pi)
    band = (15.0, 23.0)               # the toy's modes at 19.1, 20.5, 20.8 and 21.5 Hz, 2 % up still inside
    moved, dropped, added = script.with_plant_modes(model, _stiffer(plant, band, 1.02), band)
    assert dropped == added == 4
    fm = np.sort(moved.omega[~moved.rigid]) / (2 * np.pi)
    f_all = np.sort(model.omega[~model.rigid]) / (2 * np.pi)
    inside = (f_all >= band[0]) & (f_all < band[1])
    np.testing.assert_allclose(fm, np.sort(np.where(inside, 1.02 * f_all, f_all)), rtol=1e-12)
    np.testing.assert_array_equal(moved.D, model.D)
    sel = (f >= band[0]) & (f < band[1])
    x, w = plant.mode_shapes[:, sel], plant.omega_rad_s[sel]
    expected = t.flexibility - (x / w**2) @ x.T * (1.0 - 1.0 / 1.02**2)
    assert np.abs(moved.static_response() - expected).max() < 1e-9 * np.abs(t.flexibility).max()
    stats = script.band_statistics(_stiffer(plant, band, 1.02), plant, band)
    assert stats["n"] == stats["n_ref"] == 4
    assert stats["offset"] == pytest.approx(0.02, rel=1e-9)
    assert stats["offset_range"] == (pytest.approx(0.02, rel=1e-9), pytest.approx(0.02, rel=1e-9))
    assert stats["flex_ratio"] == pytest.approx(1.0 / 1.02**2, rel=1e-9)
    assert stats["zeta"] == stats["zeta_ref"] == (pytest.approx(0.005), pytest.approx(0.005))


def test_the_cause_loop_is_the_study_loop(script, toy, tmp_path):
    """``loop_error_nm`` on the toy's modal engine, and on the engine of the model whose modes are all replaced by
    its own ModalPlant (attitude loop off), equal the end-of-step error of the study run
    (``run_study_metrics``, plant ``modal``) of the same history on the same model; ``window_errors`` of that
    run's file places its largest error inside the step's last 20 % with an RMS below it."""
    from activemirror.studies.setup.config import replace_path
    from activemirror.studies.setup.study import run_study_metrics
    from activemirror.studies.whatif.hinge_sweep import base_study

    t, model = toy
    cfg = replace_path(replace_path(base_study(1, 0.05, noise=False), "controller.attitude", False),
                       "reduction.cutoff_hz", 500.0)
    cfg = replace_path(cfg, "history.amplitude_m", 1e-6)
    _, metrics = run_study_metrics(cfg, tmp_path, plant="modal", fe=t.fe, progress=False, model_dir=tmp_path)
    own = script.loop_error_nm(ModalEngine(model), cfg, t.fe)
    moved, *_ = script.with_plant_modes(model, actuator_modal_plant(model), (0.0, np.inf), own_residual=True)
    replaced = script.loop_error_nm(ModalEngine(moved), cfg, t.fe)
    assert metrics["max_error_end_nm"] > 0
    assert own == pytest.approx(metrics["max_error_end_nm"], rel=1e-9)
    assert replaced == pytest.approx(own, rel=1e-6)
    (when, rms), = script.window_errors(next((tmp_path / "results").glob("*.h5")))
    assert 0.0 <= when < 0.2 * 0.05 and 0.0 < rms <= metrics["max_error_end_nm"]   # the window, an RMS below its max


def test_cause_section_states_the_budget(script):
    """The page's cause section from given runs (plain arithmetic): the step and attitude-loop changes, the FFRF
    modes alone against the FFRF run, and the two bands' parts of the difference adding up (20 + 30 = 50 nm of
    the 200 → 150 nm)."""
    inf = float("inf")

    def band(run, lo, hi, err, offsets=(0.0004, 0.01), flex=0.98, n=(9, 9)):
        return {"run": run, "band": [lo, hi], "dropped": n[0], "added": n[1], "error_nm": err, "n": n[1],
                "n_ref": n[0], "zeta": [0.005, 0.005], "zeta_ref": [0.005, 0.005], "flex_ratio": flex,
                "offset": None if offsets is None else max(map(abs, offsets)), "offset_range": offsets}

    c = {"pair_hz": 25.0,
         "ffrf": [{"run": "the chosen step", "step_s": 1.25e-4, "attitude": True, "error_nm": 150.0},
                  {"run": "half the chosen step", "step_s": 6.25e-5, "attitude": True, "error_nm": 149.85},
                  {"run": "the chosen step", "step_s": 1.25e-4, "attitude": False, "error_nm": 151.0}],
         "modal": [{"run": "the FE model", "band": None, "error_nm": 200.0},
                   band("below the hinge band", 0.0, 17.0, 195.0), band("the hinge band", 17.0, 20.0, 185.0),
                   band("below 25 Hz", 0.0, 25.0, 180.0, n=(35, 35)),
                   band("above 25 Hz", 25.0, inf, 170.0, None, 1.0, (3771, 375)),
                   band("all", 0.0, inf, 150.0, None, 1.0, (3806, 410))]}
    row = {"stiffness_hz": 30.0, "ffrf_nm": 150.0, "modal_nm": 199.0, "ratio": 150.0 / 199.0}
    c["windows"] = {"ffrf": [(0.0, 19.0), (0.0, 45.0)], "modal": [(0.0, 20.0), (0.0, 50.0)]}
    text = "\n".join(script._cause_section(row, c))
    assert "is at its first recorded sample in both runs" in text and "= 0.950, 0.900 (step by step)" in text
    assert "| half the chosen step | 6.25e-05 | on | 149.8 | 0.9990 |" in text
    assert "| the hinge band | 17–20 | 9 → 9 | 0.005 | 0.005 | +0.04%–+1.00% | 0.980 | 185 | 0.816 |" in text
    assert "| all | ≥ 0 | 3806 → 410 | 0.005 | 0.005 | — | 1.000 | 150 | 1.007 |" in text
    assert "-0.10%" in text and "FFRF / modal = 0.755, 151 / 200 nm; with it 0.754" in text
    assert "the FFRF run 151 nm (+0.67%)" in text and "Of the 50 nm between them" in text
    assert "below 25 Hz (35 → 35, FFRF +0.04% to +1.00% from the FE frequencies) take 20 nm, 15 nm of it" in text
    assert "take 30 nm; the two parts add to 50 nm." in text
