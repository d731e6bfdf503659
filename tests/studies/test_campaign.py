"""The reference campaign (study §11): every shipped study file validates and runs (quick, coarse model), the
report compares each result with the study's statement, and one failed study does not lose the others."""

import json

import numpy as np
import pytest

from activemirror.errors import ConfigError
from activemirror.studies.campaign.cases import NOT_YET, campaign_cases, evaluate_check, run_campaign
from activemirror.studies.engine.metrics import METRICS
from activemirror.studies.engine.recorder import read_results
from activemirror.studies.setup.catalogue import reference_special_files, reference_study_files
from activemirror.studies.setup.config import Check, load_study_file

#: Every simulation of §11 (study §11, simulations 1-8, and the attitude figures 41-45) has a shipped study file;
#: simulation 9 (Fig. 39) is a special entry run by the identification package, its 10 kHz / 3-sub-step variant
#: (Fig. 40) one whose operating loop runs in activemirror.studies.campaign.noise_substeps.
SIM09 = "sim09_identification_noise"
SIM09_10K = "sim09_identification_noise_10khz"
EXPECTED = {"sim01_step", "sim02_random_2um", "sim03_random_25um", "sim04_rigid_motions", "sim05_rigid_deformation",
            "sim06_chess_square", "sim07_mode_shapes", "sim08_dynamic_feedforward", "attitude"}


def test_every_shipped_study_file_validates_with_known_metrics():
    files = reference_study_files()
    assert {p.stem for p in files} == EXPECTED and not NOT_YET
    assert [p.stem for p in reference_special_files()] == [SIM09, SIM09_10K]
    for path in files:
        study = load_study_file(path)
        assert study.base.name == path.stem and study.checks and study.reference.startswith("§11")
        assert {c.metric for c in study.checks} <= set(METRICS)
        for _, cfg in campaign_cases(study, quick=True):
            assert cfg.model.preset == "coarse" and cfg.history.steps * cfg.history.step_s <= 4.0
            assert cfg.plant == "modal" and cfg.controller.control_hz == 4000  # §11: 4000 Hz, Table 2
    sim4 = load_study_file([p for p in files if p.stem == "sim04_rigid_motions"][0])
    assert sim4.variant("baseline_2hz").model.hinge == "baseline"
    assert sim4.variant("stiffened_0p25hz").history.step_s == 4.0  # 0.25 Hz command steps (Fig. 31)
    assert sim4.variant("stiffened_2hz").history.amplitude_m == 5e-4  # ±0.5 mm (Fig. 24)


def test_checks_compare_values_and_variants():
    m = {"a": {"e": 150.0, "s": True, "f": float("nan")}, "b": {"e": 300.0}}
    assert evaluate_check(Check("c", "e", max=200.0), m, "a") == (150.0, None, True)
    assert evaluate_check(Check("c", "e", variant="b", between=(30.0, 80.0)), m, "a")[2] is False
    assert evaluate_check(Check("c", "s", is_=True), m, "a")[2] is True
    assert evaluate_check(Check("c", "e", relation="<", other_metric="e", other_variant="b"), m, "a") == (150, 300, True)
    assert evaluate_check(Check("c", "e", relation="~", other_metric="e", other_variant="b", tolerance=100), m, "a")[2] \
        is False
    assert evaluate_check(Check("c", "f", max=1.0), m, "a")[2] is None  # missing value: not available
    assert evaluate_check(Check("c", "e", variant="gone", max=1.0), m, "a")[2] is None


def test_only_rejects_unknown_studies(tmp_path):
    with pytest.raises(ConfigError, match=r"--only sim99: not a campaign study; studies are \['attitude'"):
        run_campaign(tmp_path, only=["sim99"], quick=True)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    from activemirror.fem_import.reference import build_reference_model

    folder = tmp_path_factory.mktemp("models")
    build_reference_model("coarse", out_dir=folder / "model-coarse", figures=False)
    return folder


@pytest.fixture(scope="module")
def quick_campaign(models, tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign")
    from activemirror.cli import main

    assert main(["campaign", "--quick", "--model-dir", str(models), "--out", str(out), "--no-progress"]) == 0
    return out, json.loads((out / "campaign.json").read_text())


@pytest.mark.mystran
def test_quick_campaign_runs_every_study_and_reports_each_statement(quick_campaign):
    out, data = quick_campaign
    studies = {s["name"]: s for s in data["studies"]}
    assert set(studies) == EXPECTED | {SIM09, SIM09_10K}
    for s in studies.values():
        assert all(c["status"] == "ok" for c in s["cases"]), [c["error"] for c in s["cases"]]
        assert json.loads((out / s["name"] / "outcome.json").read_text())["name"] == s["name"]
        for case in s["cases"] if s["name"] not in (SIM09, SIM09_10K) else ():  # noise studies: own figures
            assert (out / s["name"] / "figures" / f"{case['name']}_shape.png").is_file()  # 3D mirror shape
    report = (out / "report.md").read_text()
    n_checks = sum(len(s["checks"]) for s in studies.values())
    assert report.count("| **yes** |") + report.count("| **no** |") + report.count("| n/a |") == n_checks
    assert "precision in the order of 30-80 nm at ±25 µm" in report and "sim09_identification_noise" in report
    assert "![precision per case](figures/precision.png)" in report and (out / "figures" / "precision.png").is_file()


@pytest.mark.mystran
def test_quick_campaign_step_meets_200_nm_and_its_metric_matches_the_stored_history(quick_campaign):
    """Study §11, simulation 1: the step reaches ±200 nm at the end of each step. The stored (decimated)
    history, re-analysed here, gives at most the recorder's full-rate settled error and the same order."""
    out, data = quick_campaign
    step = {s["name"]: s for s in data["studies"]}["sim01_step"]
    value = step["checks"][0]["value"]
    assert step["checks"][0]["agree"] is True and value <= 200.0
    res = read_results(out / "sim01_step" / "results" / "sim01_step.h5")
    h, step_s = res["history"], float(res["attrs"]["command_step_s"])
    worst = 0.0
    for j, target in enumerate(res["steps"]["target_m"]):
        window = (h["time_s"] > (j + 0.8) * step_s + 1e-9) & (h["time_s"] <= (j + 1) * step_s + 1e-9)
        worst = max(worst, float(np.abs(h["displacement_m"][window] - target).max()) * 1e9)
    assert 0.5 * value <= worst <= value * (1 + 1e-12)


@pytest.mark.mystran
def test_quick_campaign_agrees_with_the_study_on_hinges_forces_and_attitude(quick_campaign):
    """§11 simulation 4: with >= 20 Hz petal hinges the ±0.5 mm rigid motions settle within ±200 nm, with the
    baseline 6 Hz hinges they do not (Fig. 25 vs 26). Attitude loop off: no attitude torque at all."""
    _, data = quick_campaign
    studies = {s["name"]: s for s in data["studies"]}
    sim4 = {c["variant"]: c["metrics"] for c in studies["sim04_rigid_motions"]["cases"]}
    assert sim4["stiffened_2hz"]["max_error_end_nm"] <= 200.0 < sim4["baseline_2hz"]["max_error_end_nm"]
    # §11 simulation 3, Fig. 20 vs 21: an outer petal actuator needs more force than a central one (forces not
    # clipped, as in the study's run); clipped at 0.2 N the ±25 µm shapes are not reached
    sim3 = {c["variant"]: c["metrics"] for c in studies["sim03_random_25um"]["cases"]}
    assert sim3["unclipped"]["force_outer_petal_n"] > sim3["unclipped"]["force_central_n"] > 0.2
    assert sim3["unclipped"]["max_error_end_nm"] < sim3["saturated"]["max_error_end_nm"]
    # §11 simulation 5 (Fig. 32): the ±25 µm random deformation part needs more than 0.2 N (as simulation 3);
    # unclipped, the stiffened-hinge case settles within ±200 nm and the baseline-hinge case does not; clipped at
    # 0.2 N the forces no longer balance on each mirror and its piston runs off (coarse, quick: 107 nm, 8.2 µm,
    # 4.3 mm; standard, 8 steps: 92.9 nm, 16.7 µm, 397 µm)
    sim5 = {c["variant"]: c["metrics"] for c in studies["sim05_rigid_deformation"]["cases"]}
    assert sim5["unclipped"]["max_force_n"] > 0.2 and not sim5["unclipped"]["saturated"]
    assert sim5["unclipped"]["max_error_end_nm"] <= 200.0 < sim5["baseline_unclipped"]["max_error_end_nm"]
    assert sim5["saturated"]["saturated"]
    assert sim5["saturated"]["max_error_end_nm"] > 1e3 * sim5["unclipped"]["max_error_end_nm"]
    att = {c["variant"]: c["metrics"] for c in studies["attitude"]["cases"]}
    assert att["loop_off"]["torque_max_nm"] == 0.0 and att["loop_on"]["torque_max_nm"] > 0.0
    assert att["commanded_angles"]["torque_max_nm"] == pytest.approx(0.1)  # Table 1 saturation, 5 mrad command


@pytest.mark.mystran
def test_a_failed_study_is_reported_and_the_others_are_kept(models, tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text("name: good\nreference: '§11 test'\nmodel: {preset: coarse}\nhistory: {kind: step, steps: 1}\n"
                    "checks: [{claim: '±200 nm', metric: max_error_end_nm, max: 200}]\n")
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"name: bad\nmodel: {{path: {tmp_path / 'missing.h5'}}}\nhistory: {{kind: step, steps: 1}}\n"
                   "checks: [{claim: '±200 nm', metric: max_error_end_nm, max: 200}]\n")
    report = run_campaign(tmp_path / "out", model_dir=models, quick=True, files=[bad, good], progress=False)
    data = json.loads((tmp_path / "out" / "campaign.json").read_text())
    status = {s["name"]: s["cases"][0]["status"] for s in data["studies"]}
    assert status == {"bad": "failed", "good": "ok"}
    assert "missing.h5" in data["studies"][0]["cases"][0]["error"]
    text = report.read_text()
    assert "**bad failed:**" in text and "| good | – | ±200 nm (" in text and "| n/a |" in text
    assert (tmp_path / "out" / "good" / "results" / "good.h5").is_file()
    # resume: the finished study is kept as it is, the failed one is run again
    h5 = tmp_path / "out" / "good" / "results" / "good.h5"
    mtime = h5.stat().st_mtime_ns
    run_campaign(tmp_path / "out", model_dir=models, quick=True, files=[bad, good], resume=True, progress=False)
    again = json.loads((tmp_path / "out" / "campaign.json").read_text())
    assert h5.stat().st_mtime_ns == mtime and again["studies"][1] == data["studies"][1]
    assert again["studies"][0]["cases"][0]["status"] == "failed"


def test_a_single_model_folder_runs_the_baseline_cases_and_names_what_the_others_need(tmp_path):
    sim4 = load_study_file([p for p in reference_study_files() if p.stem == "sim04_rigid_motions"][0])
    cases = dict(campaign_cases(sim4, quick=True, model_path=str(tmp_path / "femodel.h5")))
    assert cases["baseline_2hz"].model.path == str(tmp_path / "femodel.h5")
    assert isinstance(cases["stiffened_2hz"], ConfigError)
    assert "needs the stiffened petal hinges" in str(cases["stiffened_2hz"])


@pytest.mark.mystran
def test_quick_campaign_runs_simulation_9_through_the_noise_study(quick_campaign):
    """§11 simulation 9 (Fig. 39) in the campaign: one case per identification noise level 0-3, whose metrics
    are those that activemirror.studies.identify.noise_study wrote itself (noise_study.json), and the checks
    evaluated on them (level 3 vs level 0 precision, level 3 vs level 1 stiffness error)."""
    out, data = quick_campaign
    sim9 = {s["name"]: s for s in data["studies"]}[SIM09]
    levels = {c["variant"]: c["metrics"] for c in sim9["cases"]}
    assert list(levels) == ["level_0", "level_1", "level_2", "level_3"]
    own = {lv["level"]: lv for lv in json.loads((out / SIM09 / "noise_study.json").read_text())["levels"]}
    for n in range(4):
        m = levels[f"level_{n}"]
        assert m["max_error_end_nm"] == pytest.approx(own[n]["max_settled_error_m"] * 1e9, rel=1e-12)
        assert m["stiffness_frobenius_pct"] == own[n]["frobenius_pct"] and m["command_steps"] == 2
    assert levels["level_0"]["stiffness_frobenius_pct"] < levels["level_1"]["stiffness_frobenius_pct"]
    for c in sim9["checks"]:
        assert c["agree"] == (c["value"] > c["other_value"])   # both checks are ">" relations
    assert (out / SIM09 / "figures" / "fig39_noise_study.png").is_file()


def test_noise_entry_rejects_unknown_options(tmp_path):
    from activemirror.studies.campaign.cases import run_noise_file

    bad = tmp_path / "noise.yaml"
    bad.write_text("kind: identification_noise\nname: n\noptions: {levels: [0], comands: 10}\n")
    with pytest.raises(ConfigError, match=r"options.comands: allowed options are \['levels', 'commands'"):
        run_noise_file(bad, tmp_path, models={}, model_dir=tmp_path)


@pytest.mark.mystran
def test_quick_campaign_runs_the_10khz_substep_variant_of_simulation_9(quick_campaign):
    """§11 simulation 9, Fig. 40: the K̄_I of each noise level from the Fig. 39 sweep, then the operating loop at
    10 kHz (control.presets.mirror_preset's filters, the 4 kHz gains × the largest stable scale s) with 3
    static-feedforward updates per step. Checked against the files the two sweeps wrote themselves, against the
    Fig. 39 entry of the same campaign (same seed and commands: the same K̄_I), against eq. (68) iterated three
    times per step (studies.noise_substeps.substep_floor) with the K_P = 1000 s N/m that ran, and the recorded
    stability search against the rule of control.analysis.stable_gain_scale."""
    import h5py

    from activemirror.studies.campaign.noise_substeps import substep_floor
    from activemirror.studies.identify.closed_loop import static_error_prediction

    out, data = quick_campaign
    studies = {s["name"]: s for s in data["studies"]}
    fast, slow = studies[SIM09_10K], studies[SIM09]
    levels = {c["variant"]: c["metrics"] for c in fast["cases"]}
    assert list(levels) == ["level_0", "level_1", "level_2", "level_3"]
    own = {lv["level"]: lv for lv in json.loads((out / SIM09_10K / "noise_study.json").read_text())["levels"]}
    fig39 = {c["variant"]: c["metrics"] for c in slow["cases"]}
    for n in range(4):
        m = levels[f"level_{n}"]
        assert m["max_error_end_nm"] == pytest.approx(own[n]["max_settled_error_m"] * 1e9, rel=1e-12)
        # the 4 kHz reference of each level is the Fig. 39 entry's own result: identical K̄_I, noise and history
        assert m["fig39_error_end_nm"] == pytest.approx(fig39[f"level_{n}"]["max_error_end_nm"], rel=1e-12)
        assert m["stiffness_frobenius_pct"] == fig39[f"level_{n}"]["stiffness_frobenius_pct"]
    loop = json.loads((out / SIM09_10K / "noise_study.json").read_text())["operating_loop"]
    assert loop["gains"] == "stability" and loop["stable"] and loop["cutoff_hz"] == 400.0
    assert json.loads((out / SIM09_10K / "operating_loop.json").read_text())["scale"] == loop["scale"]
    # every scale above the chosen one failed: itself or its ×margin point unstable (tried: scale, max|z|, f)
    radius = {round(s, 9): r for s, r, _ in loop["tried"]}
    for s in (2.5, 2.0, 1.6, 1.28):
        if s > loop["scale"] + 1e-9:
            assert radius.get(round(s, 9), 0.0) >= 1.0 or radius.get(round(s * 1.25, 9), 0.0) >= 1.0
    assert radius[round(loop["scale"], 9)] == loop["spectral_radius"] < 1.0
    for n in range(4):
        m = levels[f"level_{n}"]
        assert m["gain_scale"] == loop["scale"] and m["loop_spectral_radius"] == loop["spectral_radius"]
        assert m["sensor_range_exceeded"] == 0.0  # the ±100 µm history stays inside the ±0.5 mm sensor range
    notes = [c["notes"] for c in fast["cases"]]
    assert all(n.startswith("Fig. 40 loop at 10000 Hz, 3 sub-steps: stable: max|z| = ") for n in notes)
    with h5py.File(out / SIM09_10K / "noise_study.h5", "r") as h5:
        k_ref, p = h5["reference_stiffness_n_per_m"][()], h5["positions_m"][()]
        for n in range(4):
            k_i = h5[f"level_{n}/stiffness_n_per_m"][()]
            kp = np.full(p.shape[1], loop["kp_n_per_m"])  # s × Table 2's 1000 N/m
            assert loop["kp_n_per_m"] == pytest.approx(1000.0 * loop["scale"])
            one = static_error_prediction(k_ref, k_i, kp, p)
            three = substep_floor(k_ref, k_i, kp, p, 3)
            np.testing.assert_allclose(substep_floor(k_ref, k_i, kp, p, 1), one, rtol=1e-9, atol=1e-20)
            assert np.abs(three).max() <= np.abs(one).max() + 1e-15  # eq. (82): the sub-steps shrink the floor
    # the sub-steps make the precision nearly independent of K̄_I (Fig. 40): the spread over the levels is far
    # below the 4 kHz spread of the same K̄_I
    fast_spread = np.ptp([levels[f"level_{n}"]["max_error_end_nm"] for n in range(4)])
    slow_spread = np.ptp([levels[f"level_{n}"]["fig39_error_end_nm"] for n in range(4)])
    assert fast_spread < 0.1 * slow_spread
    assert (out / SIM09_10K / "figures" / "fig39_noise_study.png").is_file()
    assert (out / SIM09_10K / "fig39" / "noise_study.json").is_file()
