"""`activemirror run` on a user's model folder that the reference build did not write.

Model: the toy satellite of :mod:`activemirror.fem_import.reduction.examples` with its bus grid clamped (a
supported structure, no rigid-body modes), its modes and K̄⁻¹ from scipy on the clamped K and M, saved as a
``femodel.h5`` + ``matrices.npz`` folder. References: K̄⁻¹ = U K⁻¹ Uᵀ from a sparse solve on K (not the
model's influence functions), the static feedforward force K̄ p by hand from that solve.
"""

import dataclasses
import json

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from activemirror.cli import main
from activemirror.control.attitude import AttitudeController
from activemirror.control.presets import table1
from activemirror.errors import ConfigError
from activemirror.fem_import.model import Modes, save_femodel
from activemirror.fem_import.reduction.examples import toy_satellite
from activemirror.fem_import.reduction.matrices import FEMatrices, actuator_output_map, save_matrices
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.studies.engine.feasibility import attitude_spectral_radius, feasibility, log_feasibility
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.setup.catalogue import reference_study_files
from activemirror.studies.setup.config import apply_overrides, check_study, load_study_file, study_from_dict
from activemirror.studies.setup.plants import reduced_guyan
from activemirror.studies.setup.study import attitude_on, simulate_study
from activemirror.studies.sweep import load_sweep


def clamped_toy(n: int = 3):
    """``(fe, matrices, flexibility)``: the toy satellite clamped at its bus grid; K̄⁻¹ from a sparse solve."""
    toy = toy_satellite(n)
    fe, mats = toy.fe, toy.matrices
    bus = 6 * int(np.searchsorted(fe.grid_ids, toy.bus_grid))
    keep = np.setdiff1d(np.arange(mats.stiffness.shape[0]), np.arange(bus, bus + 6))
    k = mats.stiffness[keep][:, keep].tocsc()
    m = mats.mass[keep][:, keep].tocsc()
    w2, phi_k = sla.eigh(k.toarray(), m.toarray())
    phi = np.zeros((mats.stiffness.shape[0], w2.size))
    phi[keep] = phi_k
    u = actuator_output_map(mats.dofs, fe.actuators)
    modes = Modes(eigenvalues=w2, grid_shapes=phi.T.reshape(-1, fe.grid_ids.size, 6), spoint_shapes=(u @ phi).T,
                  normalization="mass")
    u_keep = u[:, keep].toarray()
    flex = u_keep @ spla.spsolve(k, u_keep.T)
    clamped = fe.with_(name=f"toy-clamped-{n}", deck_hash=f"toy-clamped-{n}", modes=modes, mass=None, metadata={})
    matrices = FEMatrices(stiffness=k.tocsr(), mass=m.tocsr(), dofs=mats.dofs[keep], set_name="A")
    return clamped, matrices, 0.5 * (flex + flex.T)


@pytest.fixture(scope="module")
def clamped(tmp_path_factory):
    """The clamped toy saved as a model folder: ``(folder, fe, flexibility)``."""
    fe, matrices, flex = clamped_toy()
    folder = tmp_path_factory.mktemp("clamped_toy")
    save_femodel(fe, folder / "femodel.h5")
    save_matrices(matrices, folder / "matrices.npz")
    return folder, fe, flex


def test_modal_engine_on_a_supported_model_has_no_attitude_and_reaches_the_static_flexibility(clamped):
    _, fe, flex = clamped
    engine = ModalEngine(modal_model(fe, cutoff_hz=50.0))
    assert not engine.has_attitude
    force = np.linspace(-0.1, 0.1, fe.actuators.count)
    # one exact ZOH interval of 200 s: the slowest mode (about 10 Hz, ξ = 0.005) has decayed by e^-60
    engine.step_split(force, force, np.zeros(3), 1e-4, 200.0)
    meas = engine.measure()
    # reference: U K⁻¹ Uᵀ f from the sparse solve on the clamped K (truncated modes + residual = K̄⁻¹)
    np.testing.assert_allclose(meas.actuator_displacement, flex @ force, rtol=1e-9, atol=1e-15)
    np.testing.assert_array_equal(meas.attitude, np.zeros(3))
    with pytest.raises(ConfigError, match="controller.attitude: false"):
        engine.step(force, np.array([0.0, 1.0, 0.0]), 1e-3)


def _study(folder, text: str):
    path = folder / "study.yaml"
    path.write_text(text)
    return path


def test_run_on_a_clamped_model_without_attitude_meets_the_step(clamped, tmp_path, capsys):
    folder, _, _ = clamped
    study = _study(tmp_path, f"name: clamped\nmodel: {{path: {folder / 'femodel.h5'}}}\n"
                   "controller: {attitude: false, noise: false}\nhistory: {kind: step, steps: 1, amplitude_m: 1.0e-6}\n")
    assert main(["run", str(study), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    table = capsys.readouterr().out
    assert "| clamped | 1 |" in table
    row = table.splitlines()[2].split("|")
    assert row[4].strip() == "True"  # meets ±200 nm (study §11) at the end of the step


def test_attitude_control_on_a_clamped_model_is_one_error_naming_the_file_and_key(clamped, tmp_path, capsys):
    folder, _, _ = clamped
    study = _study(tmp_path, f"name: clamped\nmodel: {{path: {folder / 'femodel.h5'}}}\n"
                   "controller: {attitude: true}\nhistory: {kind: step, steps: 1}\n")
    assert main(["run", str(study), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert str(study) in err and "controller.attitude = true" in err and "controller.attitude: false" in err


def test_attitude_default_follows_the_model(clamped, tmp_path):
    """controller.attitude left out: off on the clamped toy (no rigid rotations), on for the free toy satellite
    (its six rigid-body modes); the run records which, and the loop ran with it."""
    folder, _, _ = clamped
    base = {"controller": {"noise": False, "quantization": False}, "history": {"steps": 1, "step_s": 0.05}}
    cfg = study_from_dict({**base, "model": {"path": str(folder)}})
    assert cfg.controller.attitude is None
    run = simulate_study(cfg, tmp_path / "clamped", progress=False)
    assert run.attitude is False
    assert json.loads(run.results["attrs"]["study"])["controller"]["attitude"] is False
    free = toy_satellite(3).fe
    assert attitude_on(cfg.controller, free) and not attitude_on(cfg.controller, clamped_toy()[0])
    run = simulate_study(study_from_dict(base), tmp_path / "free", progress=False, fe=free)
    assert run.attitude is True
    assert json.loads(run.results["attrs"]["study"])["controller"]["attitude"] is True
    assert np.isfinite(run.results["attrs"]["feasibility_attitude_radius"])  # the attitude loop was built


def test_commanded_attitude_on_a_clamped_model_is_an_error(clamped, tmp_path):
    folder, fe, _ = clamped
    cfg = study_from_dict({"model": {"path": str(folder / "femodel.h5")}, "controller": {"attitude": False},
                           "history": {"steps": 1, "attitude_rad": [0.0, 1e-4, 0.0]}})
    with pytest.raises(ConfigError, match=r"history.attitude_rad .* no rigid rotations"):
        simulate_study(cfg, tmp_path, fe=fe, progress=False)


def test_a_relative_model_path_resolves_against_the_study_file_not_the_working_directory(clamped, tmp_path,
                                                                                            monkeypatch):
    folder, _, _ = clamped
    (tmp_path / "project" / "studies").mkdir(parents=True)
    (tmp_path / "project" / "model").symlink_to(folder, target_is_directory=True)
    (tmp_path / "elsewhere").mkdir()
    study = _study(tmp_path / "project" / "studies", "name: rel\nmodel: {path: ../model/femodel.h5}\n"
                   "controller: {attitude: false, stiffness: k.h5}\nhistory: {kind: step, steps: 1}\n"
                   "variants:\n  folder: {model.path: ../model}\n")
    monkeypatch.chdir(tmp_path / "elsewhere")
    cfgs = dict(load_study_file(study).variants)
    here = study.parent
    assert cfgs["folder"].model.path == str(here / "../model")
    assert cfgs["folder"].controller.stiffness == str(here / "k.h5")
    single = _study(tmp_path / "project" / "studies", "name: rel\nmodel: {path: ../model}\n"
                    "controller: {attitude: false, noise: false}\nhistory: {kind: step, steps: 1}\n")
    assert main(["run", "../project/studies/study.yaml", "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    assert single.is_file() and (tmp_path / "out" / "results" / "rel.h5").is_file()


@pytest.mark.parametrize("text, key", [
    ("model: {path: m/femodel.h5, petal_hinge_hz: 12.0}\n", "model.petal_hinge_hz"),
    ("model: {path: m/femodel.h5, preset: standard}\n", "model.preset"),
    ("model: {path: m/femodel.h5}\nvariants:\n  soft: {model.hinge: stiffened}\n", "model.hinge"),
    ("model: {preset: coarse}\nvariants:\n  user: {model.path: m}\n", "model.preset"),
])
def test_a_reference_model_key_beside_model_path_is_an_error(tmp_path, text, key):
    study = _study(tmp_path, "name: s\n" + text)
    with pytest.raises(ConfigError, match=rf"{key}.*does not apply beside model.path") as err:
        load_study_file(study)
    assert str(study) in str(err.value) and "\n" not in str(err.value)


def test_petal_hinge_beside_model_path_set_by_an_override_is_refused_before_the_run(tmp_path):
    cfg = apply_overrides(study_from_dict({"model": {"path": "m"}}), {"model.petal_hinge_hz": 12.0})
    with pytest.raises(ConfigError, match="model.petal_hinge_hz = 12.0 does not apply beside model.path"):
        check_study(cfg)


def test_structure_keys_are_checked_against_the_plant_of_the_command_line(tmp_path):
    study = _study(tmp_path, "name: s\nmodel: {preset: coarse}\nstructure: {hinge_hz: 8.0}\n")
    with pytest.raises(ConfigError, match=r"structure.hinge_hz = 8.0: .* not 'modal'"):
        load_study_file(study)
    assert load_study_file(study, plant="exudyn").base.structure.hinge_hz == 8.0
    exudyn = _study(tmp_path, "name: s\nplant: exudyn\nmodel: {preset: coarse}\nstructure: {hinge_hz: 8.0}\n")
    with pytest.raises(ConfigError, match=r"structure.hinge_hz = 8.0: .* not 'guyan'"):
        load_study_file(exudyn, plant="guyan")


def test_feasibility_warns_when_the_static_force_of_the_command_exceeds_the_saturation(clamped, tmp_path, caplog):
    folder, fe, flex = clamped
    stiffness = np.linalg.inv(flex)  # K̄ from the sparse solve on K, not from the model's influence functions
    amplitude = 2.77e-4
    peak_by_hand = np.abs(stiffness @ np.full(fe.actuators.count, amplitude))
    worst = int(np.argmax(peak_by_hand))
    # hand formula: a uniform step moves the mirror grillage rigidly off the unloaded back-plane, so every
    # actuator force is the axial spring's, k_axial·a = 1e3 N/m · 0.277 mm (examples.toy_satellite)
    np.testing.assert_allclose(peak_by_hand, 1.0e3 * amplitude, rtol=1e-9)
    assert peak_by_hand[worst] > 0.2  # the command needs more than the 0.2 N saturation (Table 3)
    cfg = study_from_dict({"model": {"path": str(folder)}, "controller": {"attitude": False, "noise": False},
                           "history": {"steps": 1, "amplitude_m": amplitude}})
    with caplog.at_level("WARNING", logger="activemirror.studies.engine.feasibility"):
        run = simulate_study(cfg, tmp_path, progress=False)
    warnings = [r.getMessage() for r in caplog.records if r.name.endswith("feasibility")]
    assert len(warnings) == 1 and "saturation" in warnings[0]
    attrs = run.results["attrs"]
    named = int(attrs["feasibility_force_actuator"])  # every actuator needs the same force here (a tie)
    spoint = int(fe.actuators.spoint_ids[named])
    assert f"0.277 N at actuator {named} (SPOINT {spoint}) in command step 1" in warnings[0]
    assert "±0.2 N" in warnings[0]
    np.testing.assert_allclose(attrs["feasibility_peak_static_force_n"], peak_by_hand[worst], rtol=1e-9)


def test_feasibility_is_quiet_for_a_feasible_command_and_names_a_command_beyond_the_sensor_range(caplog):
    stiffness = np.array([[3.0e3, -1.0e3], [-1.0e3, 2.0e3]])  # hand example: F = K̄ p
    fine = feasibility(np.array([[1e-5, 2e-5]]), stiffness, force_limit_n=0.2, sensor_range_m=5e-4)
    assert fine.peak_force_n == pytest.approx(0.03)  # |−1e3·1e-5 + 2e3·2e-5| = 0.03 N at actuator 1
    assert fine.force_actuator == 1 and not fine.force_exceeded and not fine.range_exceeded
    far = feasibility(np.array([[0.0, 0.0], [6e-4, -1e-4]]), stiffness, force_limit_n=None, sensor_range_m=5e-4)
    assert far.range_exceeded and (far.command_step, far.command_actuator) == (1, 0) and not far.force_exceeded
    with caplog.at_level("INFO", logger="activemirror.studies.engine.feasibility"):
        log_feasibility(fine, "fine")
        log_feasibility(far, "far", spoint_ids=[901, 902])
    levels = [(r.levelname, r.getMessage()) for r in caplog.records]
    assert levels[0][0] == "INFO"
    assert levels[1][0] == "WARNING" and "0.0006 m at actuator 0 (SPOINT 901) in command step 2" in levels[1][1]
    assert "±0.0005 m range of the position sensor" in levels[1][1]


def test_run_on_the_guyan_plant_takes_any_model_folder_with_an_actuator_map(clamped, tmp_path, monkeypatch, capsys):
    folder, fe, flex = clamped
    monkeypatch.setenv("ACTIVEMIRROR_CACHE", str(tmp_path / "cache"))
    gm = reduced_guyan(fe, folder)
    rows_a, cols_f = gm.outputs.slice("actuator_displacement"), gm.inputs.slice("actuator_force")
    static = gm.C_q[rows_a] @ np.linalg.solve(gm.K, gm.B[:, cols_f])
    np.testing.assert_allclose(static, flex, rtol=1e-8, atol=1e-12 * np.abs(flex).max())  # Guyan statics are exact
    study = _study(tmp_path, f"name: clamped\nmodel: {{path: {folder}}}\ncontroller: {{attitude: false, noise: false}}\n"
                   "history: {kind: step, steps: 1}\n")
    assert main(["run", str(study), "--plant", "guyan", "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    row = capsys.readouterr().out.splitlines()[2].split("|")
    assert row[1].strip() == "clamped_guyan" and row[4].strip() == "True"  # meets ±200 nm at the end of the step


def test_the_guyan_plant_without_matrices_is_one_error_naming_the_folder(clamped, tmp_path, monkeypatch):
    _, fe, _ = clamped
    monkeypatch.setenv("ACTIVEMIRROR_CACHE", str(tmp_path / "cache"))
    with pytest.raises(ConfigError, match=rf"{tmp_path}: no matrices.npz .* `activemirror import` writes it"):
        reduced_guyan(fe, tmp_path)


def test_a_model_with_its_own_actuator_count_groups_and_line_of_sight_grids_runs_every_history(tmp_path):
    fe, _, _ = clamped_toy(5)  # 9 actuators in three groups, two line-of-sight grids: nothing of the reference
    groups = np.array([0, 0, 1, 1, 2, 2, 2, 2, 2])
    fe = fe.with_(actuators=dataclasses.replace(fe.actuators, group=groups, group_names=("a", "b", "c")),
                  metadata={"los_grids": "3101,2"})
    for kind in ("step", "random", "rigid", "rigid_plus_deformation", "chess_square", "mode_shapes"):
        cfg = study_from_dict({"name": kind, "controller": {"attitude": False, "noise": False},
                               "history": {"kind": kind, "steps": 2, "step_s": 0.1, "group": 2}})
        run = simulate_study(cfg, tmp_path, fe=fe, progress=False)
        h = run.results["history"]
        assert h["displacement_m"].shape[1] == 9 and h["los_points"].shape[1:] == (2, 6)
        assert run.results["steps"]["los_points_end"].shape == (2, 2, 6)
        assert np.all(np.isfinite(h["los_points"])) and np.all(h["attitude_rad"] == 0.0)
        if kind == "chess_square":  # only group 2 moves
            np.testing.assert_array_equal(run.history.positions_m[:, groups != 2], 0.0)


def test_a_modal_engine_key_on_another_plant_is_an_error(tmp_path):
    study = _study(tmp_path, "name: s\nmodel: {preset: coarse}\nreduction: {cutoff_hz: 500.0, damping: 0.01}\n")
    assert load_study_file(study).base.reduction.cutoff_hz == 500.0
    for plant in ("guyan", "exudyn"):
        with pytest.raises(ConfigError, match=rf"reduction.cutoff_hz applies to the modal engine only, not the "
                                              rf"'{plant}' plant"):
            load_study_file(study, plant=plant)
    damping_only = _study(tmp_path, "name: s\nplant: guyan\nmodel: {preset: coarse}\nreduction: {damping: 0.01}\n")
    assert load_study_file(damping_only).base.reduction.damping == 0.01  # the Exudyn plants use the damping
    cfg = apply_overrides(study_from_dict({"plant": "guyan"}), {"reduction.residualize": False})
    with pytest.raises(ConfigError, match="reduction.residualize = False applies to the modal engine only"):
        check_study(cfg)


def test_a_stable_loop_is_checked_before_the_run_and_its_radius_stored(clamped, tmp_path):
    folder, _, _ = clamped
    cfg = study_from_dict({"model": {"path": str(folder)}, "controller": {"attitude": False, "noise": False},
                           "history": {"steps": 1}})
    run = simulate_study(cfg, tmp_path, progress=False)
    radius = run.results["attrs"]["feasibility_loop_radius"]
    assert 0.9 < radius < 1.0  # stable, and the error settles: ±200 nm at the end of the step
    assert run.row["meets ±200 nm"]


def test_sweep_paths_resolve_against_the_sweep_file_and_its_plant_checks_the_study(tmp_path, monkeypatch):
    (tmp_path / "sweeps").mkdir()
    (tmp_path / "elsewhere").mkdir()
    sweep = tmp_path / "sweeps" / "sweep.yaml"
    sweep.write_text("name: w\nstudy: study.yaml\nplant: exudyn\noverrides: {model.path: ../model}\n"
                     "design: {kind: grid, parameters: {structure.hinge_damping_ratio: [0.0, 0.1]}}\n")
    monkeypatch.chdir(tmp_path / "elsewhere")
    _study(tmp_path / "sweeps", "name: s\nmodel: {path: m}\nstructure: {hinge_hz: 8.0}\n")
    points = load_sweep(sweep).points
    assert [p.config.model.path for p in points] == [str(tmp_path / "sweeps" / "../model")] * 2
    assert {p.config.plant for p in points} == {"exudyn"}


def test_a_number_yaml_reads_as_text_is_an_error_saying_how_to_write_it(tmp_path):
    study = _study(tmp_path, "name: s\nmodel: {preset: coarse}\nhistory: {amplitude_m: 1e-6}\n")  # YAML 1.1: text
    with pytest.raises(ConfigError, match=r"history.amplitude_m = '1e-6': expected a number \[m\] \(YAML reads "
                                          r"1e-6 as text: write 1.0e-6\)"):
        load_study_file(study)


def test_control_limit_refuses_a_study_whose_keys_do_not_apply_to_the_modal_engine(tmp_path, capsys):
    study = _study(tmp_path, "name: s\nplant: exudyn\nmodel: {preset: coarse}\nstructure: {hinge_hz: 8.0}\n")
    assert main(["control-limit", str(study), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "structure.hinge_hz = 8.0" in err and "not 'modal'" in err


def test_attitude_loop_radius_equals_the_hand_cubic_on_the_principal_moments():
    toy = toy_satellite(3)  # free-floating, inertia from its K and M (examples.toy_satellite)
    t1 = table1()
    att = AttitudeController(t1.config, t1.dt_s, np.random.default_rng(0))
    radius = attitude_spectral_radius(modal_model(toy.fe), att)
    # by hand, per principal axis (scalar gains decouple the axes): with c = h²/(2J), p = K_P + K_D/h, d = K_D/h,
    # det(zI − A) = z³ + (c p − 2) z² + (1 + c p − c d) z − c d
    h, kp, kd = t1.dt_s, t1.config.kp_nm_per_rad, t1.config.kd_nm_s_per_rad
    d, p = kd / h, kp + kd / h
    roots = [np.roots([1.0, c * p - 2.0, 1.0 + c * p - c * d, -c * d])
             for c in h * h / (2.0 * np.linalg.eigvalsh(toy.fe.mass.inertia))]
    assert radius == pytest.approx(max(np.abs(r).max() for r in roots), rel=1e-9)
    assert radius > 1.0  # Table 1's gains, set for the reference satellite's inertia, do not hold this toy


def test_a_history_key_of_another_kind_is_an_error(tmp_path):
    study = _study(tmp_path, "name: s\nmodel: {preset: coarse}\nhistory: {kind: step, group: 2}\n")
    with pytest.raises(ConfigError, match="history.group applies to history.kind chess_square only, not 'step'"):
        load_study_file(study)
    variant = _study(tmp_path, "name: s\nmodel: {preset: coarse}\nhistory: {kind: rigid, tip_tilt: true}\n"
                     "variants:\n  deform: {history.kind: rigid_plus_deformation}\n")
    with pytest.raises(ConfigError, match=r"variants.deform: history.tip_tilt applies to history.kind rigid only"):
        load_study_file(variant)
    for path in reference_study_files():  # the shipped study files give only the keys their kind uses
        load_study_file(path)
