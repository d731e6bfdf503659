"""``controller.gains: auto``: the PD² gains chosen for the run's model before the run (study §7 tuning).

On the clamped truss mirror (``examples/truss-mirror``) the Table 2 gains are unstable; with the key the run is
stable. References, each independent of the tuning:

* the closed-loop poles of the chosen gains from numpy's eigenvalues of the closed-loop matrix of a modal plant
  built by hand from the FE modes and K̄⁻¹ (eq. (26): D = K̄⁻¹ − X [ω²]⁻¹ Xᵀ), not through the modal model;
* the simulation: under Table 2 the settled error grows from one command step to the next by the unstable
  pole's |z| to the power of the samples in between; under the chosen gains it does not grow;
* the coarse reference model: the chosen gains are stable where Table 2 is (the pre-run pole check's verdict).
"""

import dataclasses
import json
import math

import numpy as np
import pytest
import yaml

from activemirror.cli import main
from activemirror.control.analysis import ModalPlant, closed_loop
from activemirror.control.presets import table2
from activemirror.errors import ConfigError
from activemirror.fem_import.model import load_femodel
from activemirror.studies.engine.recorder import read_results
from activemirror.studies.setup import gains as gains_module
from activemirror.studies.setup.config import check_study, study_from_dict
from activemirror.studies.setup.gains import GAIN_CACHE
from activemirror.studies.setup.study import run_study

DT = 1.0 / 4000.0  # Table 2's 4 kHz column
STEP_S = 0.5
GAIN_KEYS = ("kp_n_per_m", "kda_n_s_per_m", "kd2a_n_s2_per_m", "objective", "radius", "ultimate_kp_n_per_m")


@pytest.mark.parametrize(("controller", "message"), [
    ({"gains": "yes"}, "controller.gains = 'yes': allowed values are ['preset', 'auto']"),
    ({"gains": "auto", "tuning": {"samplez": 3}}, "unknown key controller.tuning.samplez; allowed keys"),
    ({"gains": "auto", "tuning": {"samples": -1}}, "controller.tuning.samples = -1: must be >= 0"),
    ({"gains": "auto", "tuning": {"kp_min_n_per_m": 10.0, "kp_max_n_per_m": 1.0}},
     "controller.tuning.kp_min_n_per_m = 10.0 must be below controller.tuning.kp_max_n_per_m = 1.0"),
    ({"gains": "auto", "tuning": 3}, "controller.tuning: expected a mapping"),
])
def test_the_keys_are_checked(controller, message):
    with pytest.raises(ConfigError, match="^s.yaml: " + message.replace("[", r"\[").replace("]", r"\]")
                       .replace("(", r"\(").replace(")", r"\)")):
        study_from_dict({"controller": controller}, source="s.yaml")


def test_tuning_settings_without_auto_gains_are_an_error():
    cfg = study_from_dict({"controller": {"tuning": {"samples": 3}}})
    with pytest.raises(ConfigError, match=r"controller.tuning.samples = 3 applies to controller.gains: auto only"):
        check_study(cfg, source="s.yaml")
    auto = study_from_dict({"controller": {"gains": "auto", "tuning": {"samples": 3}}})
    assert check_study(auto) is auto and auto.controller.tuning.samples == 3


# ------------------------------------------------------------------------------------------------ truss mirror
@pytest.fixture(scope="module")
def truss(tmp_path_factory, mystran_exe):
    """The truss-mirror example imported by ``activemirror import`` (MYSTRAN results cached by deck hash)."""
    root = tmp_path_factory.mktemp("truss_gains")
    assert main(["import", "examples/truss-mirror/deck.bdf", "--components", "examples/truss-mirror/components.yaml",
                 "--out", str(root / "model")]) == 0
    return root


def _study(root, name: str, controller: dict, steps: int = 2) -> str:
    path = root / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"name": name, "model": {"path": "model"},
                                    "controller": {"noise": False, **controller},
                                    "history": {"kind": "step", "amplitude_m": 1.0e-6, "steps": steps,
                                                "step_s": STEP_S}}))
    return str(path)


def _attrs(out, name):
    return read_results(out / "results" / f"{name}.h5")


@pytest.fixture(scope="module")
def runs(truss):
    """Table 2 and ``controller.gains: auto`` (8 Monte Carlo samples), two 0.5 s command steps, no noise."""
    out = truss / "out"
    assert main(["run", _study(truss, "preset", {}), "--out", str(out), "--no-progress"]) == 0
    assert main(["run", _study(truss, "auto", {"gains": "auto", "tuning": {"samples": 8}}), "--out", str(out),
                 "--no-progress"]) == 0
    return _attrs(out, "preset"), _attrs(out, "auto")


def _hand_plant(fe) -> ModalPlant:
    """The truss's mirror-loop plant from its FE modes and K̄⁻¹ directly (every mode to 1000 Hz, ζ = 0.005)."""
    lam = fe.modes.eigenvalues
    x = fe.modes.spoint_shapes[:, fe.spoint_index(fe.actuators.spoint_ids)].T
    flex = fe.actuator_flexibility()
    d = 0.5 * (flex + flex.T) - (x / lam) @ x.T  # eq. (26)
    return ModalPlant(np.sqrt(lam), np.full(lam.size, 0.005), x, d)


def _radius(fe, kp, kda, kd2a) -> float:
    cfg = table2(4000).config
    cfg = dataclasses.replace(cfg, pd2=dataclasses.replace(cfg.pd2, kp_n_per_m=kp, kda_n_s_per_m=kda,
                                                            kd2a_n_s2_per_m=kd2a))
    return float(np.abs(np.linalg.eigvals(closed_loop(_hand_plant(fe), cfg, DT).a)).max())


@pytest.mark.slow
@pytest.mark.mystran
def test_table2_is_unstable_on_the_truss_and_its_error_grows_at_the_poles_rate(truss, runs):
    preset, _ = runs
    fe = load_femodel(truss / "model" / "femodel.h5")
    g = table2(4000).config.pd2
    radius = _radius(fe, g.kp_n_per_m, g.kda_n_s_per_m, g.kd2a_n_s2_per_m)
    assert preset["attrs"]["gains"] == "preset"
    assert radius > 1.002  # unstable (the pre-run check's warning names max |z| = 1.0023)
    assert preset["attrs"]["feasibility_loop_radius"] == pytest.approx(radius, abs=1e-9)
    err = preset["steps"]["max_error_settled_m"]
    growth = err[1] / err[0]  # one command step apart: |z| ** (0.5 s / 0.25 ms)
    assert growth == pytest.approx(radius ** round(STEP_S / DT), rel=0.05)
    assert err[1] > 200e-9


@pytest.mark.slow
@pytest.mark.mystran
def test_auto_gains_are_stable_on_the_truss_by_the_poles_and_by_the_simulation(truss, runs):
    preset, auto = runs
    a = auto["attrs"]
    fe = load_femodel(truss / "model" / "femodel.h5")
    assert a["gains"] == "auto" and not a["gains_cached"] and a["gains_samples"] == 8
    assert math.isinf(a["gains_preset_objective"])  # Table 2 diverges or is unstable here
    radius = _radius(fe, a["gains_kp_n_per_m"], a["gains_kda_n_s_per_m"], a["gains_kd2a_n_s2_per_m"])
    assert radius < 1.0
    assert a["gains_radius"] == pytest.approx(radius, abs=1e-9)
    assert a["feasibility_loop_radius"] == a["gains_radius"]  # the pre-run check ran on the chosen gains
    study = json.loads(a["study"])["controller"]
    assert study["gains"] == "auto" and study["tuning"]["samples"] == 8
    err = auto["steps"]["max_error_settled_m"]
    assert err[1] <= err[0] <= 200e-9  # the error does not grow from step to step, within ±200 nm (§11)
    e = np.abs(auto["history"]["displacement_m"] - auto["history"]["requested_m"]).max(axis=1)
    t = auto["history"]["time_s"]
    first, last = e[(t > 0.8 * STEP_S) & (t <= STEP_S)], e[t > 1.8 * STEP_S]
    assert last.max() <= first.max()
    assert preset["steps"]["max_error_settled_m"][1] > 100 * err[1]


@pytest.mark.slow
@pytest.mark.mystran
def test_the_choice_is_kept_in_the_model_folder_and_reused(truss, runs, monkeypatch):
    """A second run of the same study into another folder reads the gains from the model folder's cache (the tuning
    is not called); another controller setting is tuned again and kept beside it."""
    _, auto = runs
    cache = truss / "model" / GAIN_CACHE
    assert len(json.loads(cache.read_text())) == 1

    def no_tuning(*args, **kwargs):
        raise AssertionError("tuned again")

    monkeypatch.setattr(gains_module, "tune_gains", no_tuning)
    out = truss / "again"
    assert main(["run", _study(truss, "auto", {"gains": "auto", "tuning": {"samples": 8}}), "--out", str(out),
                 "--no-progress"]) == 0
    again = _attrs(out, "auto")["attrs"]
    assert again["gains_cached"]
    for key in GAIN_KEYS:
        assert again[f"gains_{key}"] == auto["attrs"][f"gains_{key}"]
    assert np.array_equal(_attrs(out, "auto")["history"]["displacement_m"], auto["history"]["displacement_m"])
    monkeypatch.undo()
    other = _study(truss, "auto_delay", {"gains": "auto", "delay_fraction": 0.4, "tuning": {"samples": 2}}, steps=1)
    assert main(["run", other, "--out", str(out), "--no-progress"]) == 0
    assert not _attrs(out, "auto_delay")["attrs"]["gains_cached"]
    assert len(json.loads(cache.read_text())) == 2


@pytest.mark.slow
@pytest.mark.mystran
@pytest.mark.parametrize(("tuning", "why"), [
    ({"kp_max_n_per_m": 100.0}, "still stable at K_P = 100 N/m"),       # below the ultimate gain
    ({"kp_min_n_per_m": 1e4, "kp_max_n_per_m": 1e6}, "not stable at K_P = 1e+04 N/m"),  # above it
])
def test_no_stable_gains_in_the_search_range_is_one_line(truss, tuning, why, capsys):
    study = _study(truss, "refused", {"gains": "auto", "tuning": {"samples": 2, **tuning}}, steps=1)
    assert main(["run", study, "--out", str(truss / "refused"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and why in err
    assert "controller.gains: auto found no stable PD² gains on model" in err
    assert "controller.tuning.kp_min_n_per_m, kp_max_n_per_m" in err
    assert not (truss / "refused" / "results" / "refused.h5").exists()


# ------------------------------------------------------------------------------------------- coarse reference
@pytest.mark.slow
@pytest.mark.mystran
def test_on_the_coarse_model_the_chosen_gains_are_stable_as_table2_is(tmp_path, coarse_model):
    """The pre-run pole check's verdict on Table 2 (stable on the reference satellite) and on the chosen gains;
    Table 2's J is that of the Monte Carlo's own evaluation of the preset gains."""
    models = tmp_path / "models"
    fe = load_femodel(coarse_model(models / "model-coarse"))  # the folder run_study's model_dir names
    base = {"model": {"preset": "coarse"}, "history": {"kind": "step", "amplitude_m": 1.0e-6, "steps": 1}}
    verdict = {}
    for name, extra in (("preset", {}), ("auto", {"gains": "auto",
                                                  "tuning": {"samples": 2, "steps": 1, "rel_tol": 0.05}})):
        cfg = study_from_dict({**base, "name": name, "controller": {"noise": False, **extra}})
        run_study(cfg, tmp_path / "out", fe=fe, model_dir=models, progress=False)
        verdict[name] = read_results(tmp_path / "out" / "results" / f"{name}.h5")["attrs"]
    assert verdict["preset"]["feasibility_loop_radius"] < 1.0  # Table 2 is stable on the coarse model
    a = verdict["auto"]
    assert a["gains_radius"] < 1.0 and a["feasibility_loop_radius"] == a["gains_radius"]
    assert a["gains_samples"] == 2
    # the search starts from the better of the Ziegler-Nichols start and Table 2 (controller.tuning.start): the
    # chosen J is at most Table 2's own, J = e_end / 200 nm + s_max of the same run
    assert a["gains_objective"] <= a["gains_preset_objective"] < 2.0
