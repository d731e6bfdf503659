"""Strict study configuration: unknown keys and out-of-range values are named with their path and unit."""

import pytest

from activemirror.errors import ConfigError
from activemirror.studies.config import StudyConfig, load_study, replace_path, study_from_dict


def test_defaults_and_a_full_file(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: rigid\nmodel: {preset: coarse, hinge: stiffened}\n"
                    "controller: {control_hz: 2800, attitude: false}\n"
                    "history: {kind: rigid, amplitude_m: 5.0e-4, steps: 3, step_s: 4.0}\n")
    cfg = load_study(path)
    assert cfg.controller.control_hz == 2800 and cfg.controller.attitude is False
    assert cfg.history.step_s == 4.0 and cfg.model.hinge == "stiffened"
    assert cfg.reduction.cutoff_hz == 1000.0 and StudyConfig().history.kind == "step"


@pytest.mark.parametrize(("data", "message"), [
    ({"histroy": {}}, r"unknown key histroy; allowed keys: \['controller', 'history'"),
    ({"history": {"amplitud_m": 1e-6}}, r"unknown key history.amplitud_m; allowed keys of history"),
    ({"history": {"amplitude_m": 2e-3}}, r"history.amplitude_m = 0.002: must be <= 0.0005 \[m\]"),
    ({"controller": {"control_hz": 3000}}, r"controller.control_hz = 3000: allowed values are \[4000, 2800, 1600\]"),
    ({"controller": {"delay_fraction": "half"}}, r"controller.delay_fraction = 'half': expected a number \[sample\]"),
    ({"history": {"steps": 2.5}}, r"history.steps = 2.5: expected an integer"),
    ({"model": ["coarse"]}, r"model: expected a mapping"),
])
def test_bad_values_are_named_with_path_and_unit(data, message):
    with pytest.raises(ConfigError, match=message):
        study_from_dict(data, source="study.yaml")


def test_replace_by_dotted_path_validates_and_rejects_unknown_paths():
    cfg = replace_path(StudyConfig(), "history.amplitude_m", 2e-6)
    assert cfg.history.amplitude_m == 2e-6
    with pytest.raises(ConfigError, match="unknown parameter path 'history.amp'"):
        replace_path(cfg, "history.amp", 1.0)
    with pytest.raises(ConfigError, match=r"reduction.damping = 0.9: must be <= 0.5"):
        replace_path(cfg, "reduction.damping", 0.9)


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ConfigError, match="nope.yaml: study file not found"):
        load_study(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("history: {kind: step\n")
    with pytest.raises(ConfigError, match="bad.yaml: not valid YAML"):
        load_study(bad)


@pytest.mark.mystran
def test_run_command_on_the_coarse_model(tmp_path, capsys):
    from activemirror.cli import main
    from activemirror.studies.recorder import read_results

    path = tmp_path / "s.yaml"
    path.write_text("name: tiny\nmodel: {preset: coarse}\nhistory: {kind: random, amplitude_m: 1.0e-6, steps: 1}\n"
                    "output: {decimate: 20}\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    assert "| tiny |" in capsys.readouterr().out
    data = read_results(tmp_path / "out" / "results" / "tiny.h5")
    assert data["attrs"]["complete"] and data["steps"]["max_error_settled_m"].shape == (1,)
    assert (tmp_path / "out" / "figures" / "tiny_response.png").is_file()
