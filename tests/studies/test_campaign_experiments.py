"""The experiments behind the campaign's verdicts on the stiffened hinges, the LOS, simulation 2's steps, Fig. 40
and the control limit (``studies.campaign.experiments``), on the coarse reference model and small arrays.

References: the moved modes keep the static flexibility X ω⁻² Xᵀ + D of the unchanged model (eq. (26)) and move
exactly the modes of the band; the per-step static force of a run equals the pre-run check's peak
(``engine.feasibility.feasibility`` on the same commands and K̄) in the same step; the LOS extent of points on a
circle of radius r is r (radius), 2r (largest distance) and 2r (span per axis); merged campaigns keep the later
campaign's studies."""

from pathlib import Path

import numpy as np
import pytest

from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.studies.campaign import experiments
from activemirror.studies.engine.feasibility import feasibility
from activemirror.studies.engine.los import LineOfSight
from activemirror.studies.engine.recorder import read_results
from activemirror.studies.setup.config import apply_overrides, load_study_file
from activemirror.studies.setup.study import make_controllers, simulate_study

STUDIES = Path(__file__).resolve().parents[2] / "studies" / "reference"


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    from activemirror.fem_import.reference import build_reference_model

    path = build_reference_model("coarse", out_dir=tmp_path_factory.mktemp("models") / "model-coarse", figures=False)
    return path, load_femodel(path)


def _static_flexibility(m):
    rows, cols = m.outputs.slice("actuator_displacement"), m.inputs.slice("actuator_force")
    x, el = np.asarray(m.C_q[rows]), ~np.asarray(m.rigid, bool)
    return (x[:, el] / m.omega[el] ** 2) @ x[:, el].T + np.asarray(m.D[rows, cols])


def test_moved_modes_keep_the_static_flexibility_and_move_the_band_only(coarse):
    _, fe = coarse
    model = modal_model(fe)
    f = model.omega / (2 * np.pi)
    band = (5.0, 7.0)  # the coarse model's six petal-hinge modes (baseline, about 5.7-5.9 Hz)
    moved, idx = experiments.moved_modes(model, band, 18.0)
    inside = np.flatnonzero((f >= band[0]) & (f <= band[1]) & ~np.asarray(model.rigid, bool))
    assert idx.tolist() == inside.tolist() and idx.size == 6
    np.testing.assert_allclose(moved.omega[idx], 2 * np.pi * 18.0)
    others = np.setdiff1d(np.arange(model.omega.size), idx)
    assert np.array_equal(moved.omega[others], model.omega[others])
    flex = _static_flexibility(model)
    np.testing.assert_allclose(_static_flexibility(moved), flex, rtol=0, atol=1e-12 * np.abs(flex).max())
    assert np.array_equal(moved.C_q, model.C_q) and np.array_equal(moved.zeta, model.zeta)


@pytest.mark.slow
def test_step_static_forces_equal_the_pre_run_check(coarse, tmp_path):
    path, fe = coarse
    cfg = apply_overrides(load_study_file(STUDIES / "sim02_random_2um.yaml").variants[0][1],
                          {"model.path": str(path), "history.steps": 3, "output.decimate": 20})
    run = simulate_study(cfg, tmp_path, fe=fe, progress=False)
    mirror, _ = make_controllers(cfg.controller, fe, cfg.history.step_s)
    r = experiments.step_static_forces(read_results(tmp_path / "results" / f"{run.name}.h5"), mirror.stiffness)
    check = feasibility(run.history.positions_m, mirror.stiffness, force_limit_n=0.2, sensor_range_m=None)
    assert r["force_n"].max() == pytest.approx(check.peak_force_n, rel=1e-12)
    assert int(np.argmax(r["force_n"])) == check.force_step
    np.testing.assert_array_equal(r["error_m"], run.results["steps"]["max_error_settled_m"])
    assert np.all((r["last_saturated"] >= 0) & (r["last_saturated"] <= 1))
    assert np.array_equal(r["saturated_settled"], r["last_saturated"] > 0.8)


def test_los_extent_of_points_on_a_circle():
    class Flat(LineOfSight):  # the LOS error is the points themselves
        def error(self, los_points):
            return np.asarray(los_points)

    r = 3e-8
    a = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    pts = r * np.c_[np.cos(a), np.sin(a)]
    results = {"history": {"los_points": pts, "time_s": np.arange(400) * 1e-3},
               "steps": {"max_error_settled_m": np.zeros(2)}, "attrs": {"command_step_s": 0.2}}
    los = Flat(np.eye(3), np.array([0.0, 0.0, 1.0]))
    x = experiments.los_extent(results, los)
    assert x["radius_m"] == pytest.approx(r, rel=1e-12)
    assert x["diameter_m"] == pytest.approx(2 * r, rel=1e-12)
    np.testing.assert_allclose(x["span_m"], 2 * r, rtol=1e-4)
    assert x["step_radius_m"].shape == (2,) and np.all(x["step_radius_m"] <= r * (1 + 1e-12))
    assert x["peak_hz"] == pytest.approx(2.5)  # one turn in 0.4 s


def test_merged_campaigns_keep_the_later_studies():
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from validate_campaign import merge_campaigns

    first = {"settings": {"model_dir": "a"}, "studies": [{"name": "s1", "v": 1}, {"name": "s2", "v": 1}]}
    second = {"settings": {"model_dir": "b"}, "studies": [{"name": "s2", "v": 2}]}
    merged, dirs = merge_campaigns([(Path("A"), first), (Path("B"), second)])
    assert [(s["name"], s["v"]) for s in merged["studies"]] == [("s1", 1), ("s2", 2)]
    assert dirs == {"s1": Path("A"), "s2": Path("B")} and merged["settings"] == {"model_dir": "a"}
    assert merged["merged_from"][1] == {"studies": ["s2"], "model_dir": "b"}
