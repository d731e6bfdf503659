"""`activemirror run` on the shipped clamped sample deck (``examples/segmented-mirror``, CP/CD frames), solved by
MYSTRAN: the modal engine and the Guyan plant meet the step, the feasibility check warns at the saturation.

Reference for the static force: a uniform step a along every actuator axis moves each glass segment rigidly
along its axis off its unloaded back-plate, so every actuator force is its axial spring's, k_axial·a with
k_axial = 2e4 N/m (the CBUSH of :mod:`activemirror.fem_import.sample_decks`), independent of MYSTRAN.
"""

import numpy as np
import pytest

from activemirror.cli import main
from activemirror.fem_import.actuators import read_component_map
from activemirror.fem_import.model import save_femodel
from activemirror.fem_import.reduction.nastran import deck_matrices
from activemirror.fem_import.sample_decks import sample_deck, write_sample
from activemirror.fem_import.solve import solve_deck
from activemirror.studies.engine.recorder import read_results

pytestmark = [pytest.mark.slow, pytest.mark.mystran]

K_AXIAL_N_PER_M = 2.0e4  # sample_decks: voice-coil actuator, axial stiffness


@pytest.fixture(scope="module")
def project(tmp_path_factory, mystran_exe):
    """A project folder: ``model/`` (femodel.h5 with modes and influence functions, matrices.npz) of the
    segmented mirror written in its local frames, and a ``studies/`` folder beside it."""
    root = tmp_path_factory.mktemp("segmented")
    deck, comps = write_sample(sample_deck("segmented-mirror", "local"), root / "deck")
    components = read_component_map(comps)
    modes = solve_deck(deck, sol=103, n_modes=40, components=components)
    static = solve_deck(deck, sol=101, components=components)
    (root / "model").mkdir()
    save_femodel(modes.with_(influence=static.influence), root / "model" / "femodel.h5")
    deck_matrices(deck, root / "model")
    (root / "studies").mkdir()
    return root


def _study(project, name: str, amplitude_m: float, attitude: bool = False):
    path = project / "studies" / f"{name}.yaml"
    path.write_text(f"name: {name}\nmodel: {{path: ../model}}\n"
                    f"controller: {{attitude: {str(attitude).lower()}, noise: false}}\n"
                    f"history: {{kind: step, amplitude_m: {amplitude_m:.6e}, steps: 2}}\n")
    return path


@pytest.mark.parametrize("plant", ["modal", "guyan"])
def test_the_clamped_sample_deck_meets_the_step_on_the_modal_and_guyan_plants(project, plant, tmp_path, capsys,
                                                                               monkeypatch):
    study = _study(project, "step", 5.0e-6)
    monkeypatch.chdir(tmp_path)  # the study's relative model path is relative to the study file
    assert main(["run", str(study), "--plant", plant, "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    row = capsys.readouterr().out.splitlines()[2].split("|")
    assert row[4].strip() == "True"  # ±200 nm at the end of both command steps (study §11)
    attrs = read_results(tmp_path / "out" / "results" / f"{row[1].strip()}.h5")["attrs"]
    # 5 µm on every actuator: k_axial·a = 0.1 N (module docstring), MYSTRAN's K̄ within its single precision
    assert attrs["feasibility_peak_static_force_n"] == pytest.approx(K_AXIAL_N_PER_M * 5.0e-6, rel=1e-4)


def test_a_command_beyond_the_saturation_is_warned_with_the_hand_formula_force(project, tmp_path, caplog):
    amplitude = 1.385e-5  # k_axial·a = 0.277 N > 0.2 N
    study = _study(project, "strong", amplitude)
    with caplog.at_level("WARNING", logger="activemirror.studies.engine.feasibility"):
        assert main(["run", str(study), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    warnings = [r.getMessage() for r in caplog.records if r.name.endswith("feasibility")]
    assert len(warnings) == 1 and "0.277 N at actuator" in warnings[0] and "±0.2 N actuator saturation" in warnings[0]
    attrs = read_results(tmp_path / "out" / "results" / "strong.h5")["attrs"]
    assert attrs["feasibility_peak_static_force_n"] == pytest.approx(K_AXIAL_N_PER_M * amplitude, rel=1e-4)


def test_attitude_control_of_the_clamped_sample_deck_is_one_error(project, tmp_path, capsys):
    study = _study(project, "attitude", 1.0e-6, attitude=True)
    assert main(["run", str(study), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "controller.attitude = true" in err and "no rigid rotations" in err


@pytest.fixture(scope="module")
def hinged(tmp_path_factory, mystran_exe):
    """The free-free hinged sample deck (local frames) imported by `activemirror import` into ``model/``."""
    root = tmp_path_factory.mktemp("hinged")
    deck, comps = write_sample(sample_deck("hinged-bodies", "local"), root / "deck")
    assert main(["import", str(deck), "--components", str(comps), "--n", "40", "--out", str(root / "model")]) == 0
    (root / "studies").mkdir()
    return root


def test_the_free_free_sample_deck_runs_its_attitude_loop_on_the_modal_engine(hinged, tmp_path, caplog):
    study = hinged / "studies" / "free.yaml"
    study.write_text("name: free\nmodel: {path: ../model}\ncontroller: {attitude: true, noise: false}\n"
                     "history: {kind: step, amplitude_m: 1.0e-7, steps: 1, step_s: 0.25}\n")
    with caplog.at_level("WARNING", logger="activemirror.studies.setup.study"):
        assert main(["run", str(study), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    # a 5 kg structure: the Table 1 gains (reference satellite inertia) cannot hold it, and the check says so
    assert any("attitude loop" in r.getMessage() and "unstable" in r.getMessage() for r in caplog.records)
    h = read_results(tmp_path / "out" / "results" / "free.h5")["history"]
    assert h["attitude_rad"].shape[1] == 3 and np.all(np.isfinite(h["attitude_rad"]))
    assert np.all(np.isfinite(h["torque_nm"]))


def test_the_guyan_path_of_a_free_model_without_bus_grid_runs_the_attitude_loop(hinged, tmp_path):
    """The hinged bodies name no bus grid: the Guyan path reads the mean-axis rigid rotation (as the modal
    engine does), so the attitude loop is on by default and its history is recorded."""
    study = hinged / "studies" / "guyan.yaml"
    study.write_text("name: g\nmodel: {path: ../model}\nhistory: {kind: step, amplitude_m: 1.0e-7, steps: 1, "
                     "step_s: 0.25}\n")
    assert main(["run", str(study), "--plant", "guyan", "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    h = read_results(tmp_path / "out" / "results" / "g_guyan.h5")["history"]
    assert h["attitude_rad"].shape[1] == 3 and np.all(np.isfinite(h["attitude_rad"]))
    assert np.any(h["torque_nm"] != 0.0)  # the loop acts: its torques answer the attitude noise


def test_an_unstable_mirror_loop_is_warned_before_the_run_and_grows_at_its_pole(hinged, tmp_path, caplog):
    study = hinged / "studies" / "unstable.yaml"
    study.write_text("name: unstable\nmodel: {path: ../model}\n"
                     "controller: {attitude: false, noise: false, quantization: false, saturation: false}\n"
                     "history: {kind: step, amplitude_m: 1.0e-6, steps: 4}\n")
    with caplog.at_level("WARNING", logger="activemirror.studies.setup.study"):
        assert main(["run", str(study), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    warnings = [r.getMessage() for r in caplog.records if "unstable" in r.getMessage()]
    assert len(warnings) == 1 and "activemirror margins" in warnings[0]
    results = read_results(tmp_path / "out" / "results" / "unstable.h5")
    radius = results["attrs"]["feasibility_loop_radius"]
    assert radius > 1.0
    # independent of the eigenvalues: the simulated loop's settled error grows by |z| per control sample
    err = results["steps"]["max_error_settled_m"]
    growth_per_s = np.log(err[3] / err[2]) / 0.5
    assert growth_per_s == pytest.approx(np.log(radius) * 4000.0, rel=0.05)  # 4000 Hz: Table 2 default
