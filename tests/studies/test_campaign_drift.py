"""The campaign's verdicts on the coarse reference model: the slow drift of short command steps (the incremental
static feedforward, eq. (57), with 0.1 s steps) and the runner's warning on an end-of-step error that grows from
step to step; the pole check quiet on Table 2; simulation 8's dynamic feedforward applied.

Reference for the growth: the same plant, controller and commands with the absolute static feedforward
(eq. (56), ``F2 = K̄ p_req``, nothing carried from step to step), whose error decays; and the study's 0.5 s steps,
whose incremental feedforward does not drift."""

import dataclasses

import numpy as np
import pytest

from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.studies.engine import histories
from activemirror.studies.engine.feasibility import STABILITY_CACHE, loop_spectral_radius
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.runner import GROWTH_MIN_STEPS, error_growth, run_closed_loop
from activemirror.studies.setup.config import study_from_dict
from activemirror.studies.setup.preflight import loop_stability
from activemirror.studies.setup.study import make_controllers


def test_a_bounded_error_of_random_commands_is_no_growth():
    rng = np.random.default_rng(0)
    for _ in range(50):
        assert error_growth(1e-7 * rng.uniform(0.5, 1.5, 100), 0.1) is None
    assert error_growth(1e-7 * np.exp(0.1 * np.arange(GROWTH_MIN_STEPS - 1)), 0.1) is None  # too few steps


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    from activemirror.fem_import.reference import build_reference_model

    return build_reference_model("coarse", out_dir=tmp_path_factory.mktemp("models") / "model-coarse", figures=False)


def _held(coarse, mode, step_s, steps):
    """One random ±1 µm shape commanded and held for ``steps`` steps of ``step_s``; no noise or quantization.
    Returns the end-of-step errors [m]."""
    fe = load_femodel(coarse)
    cfg = study_from_dict({"controller": {"attitude": False, "noise": False, "quantization": False,
                                          "static_feedforward": mode}})
    mirror, _ = make_controllers(cfg.controller, fe, step_s)
    assert mirror.config.static_feedforward.mode == mode
    shape = histories.random_shapes(np.random.default_rng(2), fe.actuators.count, 1e-6, 1, step_s=step_s)
    held = dataclasses.replace(shape, positions_m=np.repeat(shape.positions_m, steps, axis=0),
                               attitude_rad=np.zeros((steps, 3)))
    engine = ModalEngine(modal_model(fe, cutoff_hz=cfg.reduction.cutoff_hz))
    return run_closed_loop(engine, mirror, held, progress=False).step_metric("max_error_settled_m")


@pytest.mark.slow
def test_incremental_feedforward_with_short_steps_drifts_and_is_warned(coarse, caplog):
    with caplog.at_level("WARNING", logger="activemirror.studies.engine.runner"):
        inc = _held(coarse, "incremental", 0.1, 100)
    warnings = [r.getMessage() for r in caplog.records if "grows steadily" in r.getMessage()]
    assert len(warnings) == 1 and "controller.static_feedforward: absolute" in warnings[0]
    growth = error_growth(inc, 0.1)
    # measured: ln(error) rises about 0.1 per s (e-folding about 10 s) with the command held
    assert inc[-1] > 2 * inc[10] and growth.rate_per_s > 0.05
    caplog.clear()
    with caplog.at_level("WARNING", logger="activemirror.studies.engine.runner"):
        ab = _held(coarse, "absolute", 0.1, 100)
        study_steps = _held(coarse, "incremental", 0.5, 20)
    assert not [r for r in caplog.records if "grows steadily" in r.getMessage()]
    assert ab[-1] < 0.1 * ab[10]  # eq. (56): nothing carried over from step to step, the error decays
    assert study_steps[-1] < study_steps[2]  # the study's 0.5 s steps: the incremental form settles too


@pytest.mark.slow
def test_the_pole_check_is_quiet_on_the_coarse_model_with_table2_and_caches_its_poles(coarse, caplog):
    """Table 2 at 4 kHz on the coarse model: stable, no warning (its slowest poles keep the structure's ζ = 0.005:
    1.7 Hz modes the actuators barely move), and the poles land in the model folder's cache."""
    fe = load_femodel(coarse)
    cfg = study_from_dict({"controller": {"attitude": False}})
    mirror, _ = make_controllers(cfg.controller, fe, 0.5)
    model = modal_model(fe, cutoff_hz=cfg.reduction.cutoff_hz)
    cache = coarse.parent / STABILITY_CACHE
    with caplog.at_level("INFO"):
        radius = loop_stability(fe, cfg.reduction, mirror, "coarse", model, cache=cache)
    assert 0.99 < radius < 1.0 and not [r for r in caplog.records if r.levelname == "WARNING" and "loop" in r.getMessage()]
    poles = loop_spectral_radius(model, mirror, cache=cache)
    assert poles.residualized == 0 and poles.min_damping == pytest.approx(0.005, rel=0.05) and cache.is_file()


@pytest.mark.slow
def test_sim08_applies_the_dynamic_feedforward_and_its_settle_fraction_is_the_shaping_profiles(coarse, tmp_path):
    """Simulation 8's "settles earlier" reads equal settle fractions: F3 is applied (and lowers the tracking error
    of the shaped request), but both variants settle within 0.02 of a step after the shaped request itself comes
    within ±200 nm of the target (computed here from the stored request, independent of the recorder's metric)."""
    from activemirror.studies.campaign.experiments import dynamic_feedforward_settling
    from activemirror.studies.setup.catalogue import reference_study_files

    path = next(p for p in reference_study_files() if p.stem == "sim08_dynamic_feedforward")
    r = dynamic_feedforward_settling(path, str(coarse), tmp_path)
    with_, without = r["with_dynamic"], r["without_dynamic"]
    assert with_["max_f3_n"] > 1e-4 and without["max_f3_n"] == 0.0
    assert with_["tracking_rms_m"] < 0.9 * without["tracking_rms_m"]
    for v in (with_, without):
        gap = v["settle_fraction"] - v["request_settle_fraction"]
        assert np.all(gap >= 0.0) and np.all(gap < 0.02)


def test_the_attitude_pd_noise_response_from_rest_and_stationary_agree():
    """attitude_noise_maxima (a seeded simulation of eq. (48) from rest) against attitude_noise_std (the discrete
    Lyapunov equation of the same loop): a long run's largest |θ| is several stationary standard deviations, and
    within the first samples, from rest, it stays below them. G = J⁻¹ of a 1700 kg·m² inertia."""
    from types import SimpleNamespace

    from activemirror.control.presets import table1
    from activemirror.studies.campaign.experiments import attitude_noise_maxima, attitude_noise_std

    g = np.eye(3) / 1700.0
    model = SimpleNamespace(rigid=np.ones(3, bool), C_q=np.eye(3), B=g,
                            outputs=SimpleNamespace(slice=lambda name: slice(0, 3)),
                            inputs=SimpleNamespace(slice=lambda name: slice(0, 3)))
    att = SimpleNamespace(dt=table1().dt_s, config=table1().config)
    std = attitude_noise_std(model, att)
    assert np.allclose(std, std[0])
    long = attitude_noise_maxima(model, att, 2000, trials=200)
    # the largest of 3 × 2000 correlated samples of a Gaussian of σ = std: between 2.5 σ and 6 σ
    assert 2.5 * std[0] < np.median(long) < 6.0 * std[0]
    assert np.median(attitude_noise_maxima(model, att, 2, trials=200)) < np.median(long)
