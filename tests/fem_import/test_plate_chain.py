"""pyNastran's free-free ``plate_py`` deck (no actuators, no supports) through the whole chain, with the
component map of ``examples/plate-actuated`` that clamps its edge grids 1-60 and adds 20 actuators against
ground along basic z on a 5 x 4 pattern of interior grids: import, model info, reduce, run on the modal,
Guyan and Exudyn plants, and a joint what-if (an error: the plate has no joints).

References, each independent of MYSTRAN's SOL 101: K̄⁻¹ = K⁻¹ at the actuated grids' z rows from a dense
solve on the folder's A-set K (an actuator against a clamped grid measures S = u_z of its grid); the static
response of the Guyan model and of the Exudyn FFRF plant against the same; the commanded positions for the
closed loop (±200 nm, study §11). Why the Table 2 gains at 4 kHz hold this plate: its first clamped mode is
above 26 kHz, so the plant is its static flexibility at the loop's frequencies, and its smallest actuator
stiffness 1/max eig K̄⁻¹ (above 5e4 in the deck's units) keeps the PD's derivative term kd·f_c/k below one;
the run's own pre-run pole check must agree (|z| < 1).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
import yaml

from activemirror.cli import main
from activemirror.exudyn_model.from_map import structure_from_model
from activemirror.exudyn_model.interface import actuator_pair_loads
from activemirror.exudyn_model.plant import ExudynPlant, linearized_system
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.exudyn_model.structure import held_coordinates, linearized_matrices
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.guyan import guyan_model
from activemirror.fem_import.reduction.matrices import load_matrices
from activemirror.studies.engine.recorder import read_results

pytestmark = [pytest.mark.slow, pytest.mark.mystran]

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "plate-actuated"
#: The map's actuated grids: every second interior grid of the columns x = 0.2, 0.6, 1.0, 1.4, 1.8 in.
ACTUATED = [g for lo in (71, 107, 143, 179, 215) for g in range(lo, lo + 7, 2)]
AMPLITUDE_M = 1.0e-7


@pytest.fixture(scope="module")
def folder(tmp_path_factory, mystran_exe):
    root = tmp_path_factory.mktemp("plate")
    assert main(["import", str(EXAMPLE / "plate_py.dat"), "--components", str(EXAMPLE / "components.yaml"),
                 "--n", "20", "--out", str(root / "model")]) == 0
    (root / "studies").mkdir()
    return root


def _scipy_flexibility(fe, mats):
    """K⁻¹ at the z rows of the actuated grids (the reaction grids are clamped: S = u_z)."""
    lookup = {(int(g), int(c)): r for r, (g, c) in enumerate(mats.dofs)}
    rows = [lookup[int(g), 3] for g in fe.actuators.mirror_grid_ids]
    return np.linalg.inv(mats.stiffness.toarray())[np.ix_(rows, rows)]


def rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_the_default_cut_off_below_the_first_mode_is_one_line_naming_the_fix(folder, tmp_path, capsys):
    """The clamped plate's first mode lies far above 1000 Hz (no root below: K − ω²M at 1000 Hz is positive
    definite, its Cholesky factor exists, on the folder's A-set): the import at its default asks for --n in one
    line and writes nothing."""
    mats = load_matrices(folder / "model" / "matrices.npz").without_null_dofs()
    np.linalg.cholesky(mats.stiffness.toarray() - (2 * np.pi * 1000.0) ** 2 * mats.mass.toarray())
    assert main(["import", str(EXAMPLE / "plate_py.dat"), "--components", str(EXAMPLE / "components.yaml"),
                 "--out", str(tmp_path / "model")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no mode up to 1000 Hz" in err and "plate_py" in err and "--n" in err
    assert not (tmp_path / "model" / "femodel.h5").exists()


def test_the_map_adds_its_actuators_and_supports(folder):
    fe = load_femodel(folder / "model" / "femodel.h5")
    act = fe.actuators
    assert act.count == 20 and act.mirror_grid_ids.tolist() == ACTUATED
    assert act.spoint_ids.tolist() == list(range(1001, 1021))   # the next thousand above the deck's ids, + 1
    np.testing.assert_array_equal(act.axes, np.tile([0.0, 0.0, 1.0], (20, 1)))
    # ground: the nearest clamped edge grid (1-60), by hand from the grid coordinates
    edge = fe.grid_xyz[fe.grid_index(np.arange(1, 61))]
    for m, b in zip(act.mirror_grid_ids, act.body_grid_ids, strict=True):
        d = np.linalg.norm(edge - fe.grid_xyz[fe.grid_index([m])[0]], axis=1)
        assert b in np.flatnonzero(d == d.min()) + 1
    record = yaml.safe_load((folder / "model" / "map_additions.yaml").read_text())
    assert [a["grid"] for a in record["actuators_added"]] == ACTUATED
    assert {s["grid"] for s in record["supports"]} == set(range(1, 61))
    assert load_matrices(folder / "model" / "matrices.npz").held_grids.tolist() == list(range(1, 61))
    assert fe.modes.count == 20 and int(fe.metadata["n_rigid_modes"]) == 0   # clamped now


def test_influence_functions_equal_scipy_on_the_a_set(folder):
    fe = load_femodel(folder / "model" / "femodel.h5")
    mats = load_matrices(folder / "model" / "matrices.npz")
    ref = _scipy_flexibility(fe, mats)
    assert rel(fe.actuator_flexibility(), ref) < 1e-6     # MYSTRAN SOL 101, float32 OP2 (measured 5e-8)
    assert 1.0 / np.linalg.eigvalsh(ref).max() > 5e4       # the stiffness the module docstring's stability needs


def test_model_info_and_reduce(folder, capsys):
    assert main(["model", "info", str(folder / "model")]) == 0
    out = capsys.readouterr().out
    assert "plate" in out and "K̄⁻¹ (20×20)" in out
    assert main(["reduce", str(folder / "model"), "--report", str(folder / "report")]) == 0
    report = json.loads((folder / "report" / "report.json").read_text())
    methods = {m["method"]: m for m in report["methods"]}
    assert methods["Guyan"]["static_flexibility_error"] < 1e-6


def test_guyan_statics_equal_scipy(folder):
    fe = load_femodel(folder / "model" / "femodel.h5")
    mats = load_matrices(folder / "model" / "matrices.npz")
    gm = guyan_model(fe, mats)
    assert rel(np.asarray(gm.static_response())[:20, :20], _scipy_flexibility(fe, mats)) < 1e-9


def test_exudyn_statics_equal_scipy(folder):
    fe = load_femodel(folder / "model" / "femodel.h5")
    mats = load_matrices(folder / "model" / "matrices.npz")
    ref = _scipy_flexibility(fe, mats)
    st = structure_from_model(fe, mats)
    assert st.ground == (0,) and len(st.joints) == 0
    m, k, blocks = linearized_matrices(st)
    free = np.setdiff1d(np.arange(k.shape[0]), held_coordinates(st, blocks))
    f = actuator_pair_loads(st, blocks)[free]
    assert rel(f.T @ np.linalg.pinv(k[np.ix_(free, free)], rcond=1e-13) @ f, ref) < 1e-9
    plant = ExudynPlant(st, SolverSettings(step_s=1 / 8000, newton_tolerance=None))
    m, k, g = linearized_system(plant.exu, plant.mbs, plant.stepper.simulation_settings)
    q0 = plant.system.q_total()
    s0 = plant.system.actuator_displacement(q0)
    c = np.zeros((s0.size, q0.size))
    for j in range(q0.size):   # C = ∂s/∂q by differences of Exudyn's exact actuator displacement
        dq = q0.copy()
        dq[j] += 1e-7
        c[:, j] = (plant.system.actuator_displacement(dq) - s0) / 1e-7
    n = sla.null_space(g) if g.shape[0] else np.eye(k.shape[0])
    cn = c @ n
    assert rel(cn @ np.linalg.pinv(n.T @ (0.5 * (k + k.T)) @ n, rcond=1e-12) @ cn.T, ref) < 1e-6


def _study(folder, name, extra=""):
    path = folder / "studies" / f"{name}.yaml"
    path.write_text(f"name: {name}\nmodel: {{path: ../model}}\ncontroller: {{attitude: false, noise: false}}\n"
                    f"history: {{kind: step, amplitude_m: {AMPLITUDE_M:.6e}, steps: 2}}\n{extra}")
    return path


@pytest.mark.parametrize("plant", ["modal", "guyan", "exudyn"])
def test_the_closed_loop_meets_the_commands_on_every_plant(folder, plant, tmp_path, capsys):
    study = _study(folder, "step")
    assert main(["run", str(study), "--plant", plant, "--out", str(tmp_path), "--no-progress"]) == 0
    row = capsys.readouterr().out.splitlines()[2].split("|")
    assert row[4].strip() == "True"
    results = read_results(tmp_path / "results" / f"{row[1].strip()}.h5")
    steps, attrs = results["steps"], results["attrs"]
    assert np.all(steps["max_error_settled_m"] < 200e-9)          # ±200 nm of the commands (study §11)
    assert attrs["feasibility_loop_radius"] < 1.0                 # the pre-run pole check: stable
    # the static force K̄ p of each command step, K̄ from the dense solve on K (module docstring)
    fe = load_femodel(folder / "model" / "femodel.h5")
    stiffness = np.linalg.inv(_scipy_flexibility(fe, load_matrices(folder / "model" / "matrices.npz")))
    target = np.atleast_2d(np.asarray(steps["target_m"]))
    assert np.abs(target).max() == pytest.approx(AMPLITUDE_M, rel=1e-12)
    peak = max(float(np.abs(stiffness @ t).max()) for t in target)
    assert attrs["feasibility_peak_static_force_n"] == pytest.approx(peak, rel=1e-6)


def test_a_joint_what_if_on_the_plate_is_one_error_saying_it_has_no_joints(folder, tmp_path, capsys):
    study = _study(folder, "joint", "plant: exudyn\nstructure: {joints: {hinge: {stiffness_hz: 2.0}}}\n")
    assert main(["run", str(study), "--out", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "has no joints" in err and "structure.joints.hinge" in err
