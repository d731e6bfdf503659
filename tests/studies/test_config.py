"""Strict study configuration: unknown keys and out-of-range values are named with their path and unit."""

import pytest

from activemirror.errors import ConfigError
from activemirror.studies.setup.config import StudyConfig, load_study, replace_path, study_from_dict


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
    ({"controller": {"control_hz": 50}}, r"controller.control_hz = 50: must be >= 100 \[Hz\]"),
    ({"feedforward": {"stiffness": "a.h5"}, "controller": {"stiffness": "b.h5"}},
     r"feedforward.stiffness = 'a.h5' and controller.stiffness = 'b.h5' name the same parameter"),
    ({"feedforward": {"gain": 1.0}}, r"feedforward: only feedforward.stiffness \(an alias of controller.stiffness\)"),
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
    from activemirror.studies.engine.recorder import read_results

    path = tmp_path / "s.yaml"
    path.write_text("name: tiny\nmodel: {preset: coarse}\nhistory: {kind: random, amplitude_m: 1.0e-6, steps: 1}\n"
                    "output: {decimate: 20}\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    assert "| tiny |" in capsys.readouterr().out
    data = read_results(tmp_path / "out" / "results" / "tiny.h5")
    assert data["attrs"]["complete"] and data["steps"]["max_error_settled_m"].shape == (1,)
    assert (tmp_path / "out" / "figures" / "tiny_response.png").is_file()


def test_study_file_variants_are_full_configs_named_after_the_file():
    from activemirror.studies.setup.config import study_file_from_dict

    study = study_file_from_dict({
        "name": "rigid", "model": {"preset": "coarse"}, "history": {"kind": "rigid", "amplitude_m": 5e-4},
        "variants": {"stiff": {"model.hinge": "stiffened"}, "slow": {"history.step_s": 4.0}},
        "checks": [{"claim": "c", "metric": "max_error_end_nm", "variant": "stiff", "max": 200},
                   {"claim": "d", "metric": "los_all_nm", "variant": "stiff", "relation": "<",
                    "other": {"variant": "slow"}}]})
    stiff, slow = study.variant("stiff"), study.variant("slow")
    assert (stiff.name, stiff.model.hinge, stiff.history.step_s) == ("rigid_stiff", "stiffened", 0.5)
    assert (slow.name, slow.model.hinge, slow.history.step_s) == ("rigid_slow", "baseline", 4.0)
    assert study.checks[1].other_variant == "slow" and study.checks[1].other_metric == "los_all_nm"


@pytest.mark.parametrize(("extra", "message"), [
    ({"variants": {"a": {"history.amplitud_m": 1e-6}}}, r"variants.a: unknown parameter path 'history.amplitud_m'"),
    ({"variants": {"a": {}}, "checks": [{"claim": "c", "metric": "m", "variant": "b", "max": 1}]},
     r"checks\[0\] names variant 'b'; variants are \['a'\]"),
    ({"checks": [{"claim": "c", "metric": "m", "max": 1, "min": 0}]}, r"exactly one of max, min"),
    ({"checks": [{"claim": "c", "metric": "m", "relation": "<<", "other": {"variant": "x"}}]},
     r"relation = '<<': allowed values"),
    ({"checks": [{"claim": "c", "metric": "m", "max": 1, "colour": 2}]}, r"unknown key checks\[0\].colour"),
    ({"quick": {"history.step": 2}}, r"quick: unknown parameter path 'history.step'"),
])
def test_bad_study_files_name_the_key(extra, message):
    from activemirror.studies.setup.config import study_file_from_dict

    with pytest.raises(ConfigError, match=message):
        study_file_from_dict({"name": "s", **extra}, source="s.yaml")


def test_load_study_refuses_a_file_with_variants_and_plant_is_validated(tmp_path):
    path = tmp_path / "v.yaml"
    path.write_text("name: v\nmodel: {preset: coarse}\nvariants: {a: {}, b: {controller.attitude: false}}\n")
    with pytest.raises(ConfigError, match=r"has variants \['a', 'b'\]; read it with load_study_file"):
        load_study(path)
    with pytest.raises(ConfigError, match=r"plant = 'ffrf': allowed values are \['modal', 'exudyn', 'guyan'\]"):
        study_from_dict({"plant": "ffrf"})
    assert study_from_dict({"plant": "guyan"}).plant == "guyan"


def test_feedforward_stiffness_is_an_alias_of_controller_stiffness(tmp_path):
    """``feedforward.stiffness: PATH`` (the identified K̄_I of a study) is an alias of controller.stiffness.
    Both spellings give the same config, in a file, in variants and as a dotted (sweep) path."""
    from activemirror.studies.setup.config import load_study_file

    old = study_from_dict({"controller": {"stiffness": "k.h5", "control_hz": 2800}})
    new = study_from_dict({"controller": {"control_hz": 2800}, "feedforward": {"stiffness": "k.h5"}})
    assert new == old and new.controller.stiffness == "k.h5" and new.controller.control_hz == 2800
    assert study_from_dict({"feedforward": {"stiffness": "k.h5"}}).controller.stiffness == "k.h5"
    same = study_from_dict({"feedforward": {"stiffness": "k.h5"}, "controller": {"stiffness": "k.h5"}})
    assert same == study_from_dict({"controller": {"stiffness": "k.h5"}})
    assert replace_path(StudyConfig(), "feedforward.stiffness", "k.h5").controller.stiffness == "k.h5"
    path = tmp_path / "s.yaml"
    path.write_text("name: s\nmodel: {preset: coarse}\nfeedforward: {stiffness: a.h5}\nvariants:\n  b: {feedforward.stiffness: b.h5}\n"
                    "  c: {controller.stiffness: c.h5}\n")
    study = load_study_file(path)  # relative paths: relative to the study file's folder
    assert study.base.controller.stiffness == str(tmp_path / "a.h5")
    assert [cfg.controller.stiffness for _, cfg in study.variants] == [str(tmp_path / "b.h5"), str(tmp_path / "c.h5")]


def test_control_hz_takes_any_frequency_in_range():
    """Any control frequency (the control-design what-ifs and §11 simulation 9 at 10 kHz), not only Table 2's."""
    assert study_from_dict({"controller": {"control_hz": 10000}}).controller.control_hz == 10000
    assert study_from_dict({"controller": {"control_hz": 2200}}).controller.control_hz == 2200
    with pytest.raises(ConfigError, match=r"controller.control_hz = 60000: must be <= 50000 \[Hz\]"):
        study_from_dict({"controller": {"control_hz": 60000}})


def test_check_from_dict_is_public_and_names_where():
    """campaign.run_noise_file reads the checks of its study file with config.check_from_dict (the same parser as
    study files use): a valid mapping becomes a Check, a bad one is refused with the caller's location."""
    from activemirror.studies.setup.config import Check, check_from_dict

    got = check_from_dict({"claim": "c", "metric": "max_error_end_nm", "max": 200, "source": "§11"},
                          "sim09.yaml: checks[0]")
    assert got == Check(claim="c", metric="max_error_end_nm", source="§11", max=200.0)
    with pytest.raises(ConfigError, match=r"sim09.yaml: checks\[1\]: exactly one of max, min, between, is, relation"):
        check_from_dict({"claim": "c", "metric": "m"}, "sim09.yaml: checks[1]")
