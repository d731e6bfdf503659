"""The free-free spacecraft sample deck (``examples/free-spacecraft``) through the commands of docs/own-model.md
only: ``import`` (CP/CD frames and basic), ``model info``, ``modes``, ``reduce``, a study file run on the modal,
Guyan and Exudyn plants with the attitude loop left to its default, and a what-if on the CELAS2 hinge joint.

References, independent of the tool's solution path:

* the modes against scipy's dense generalized eigen-solution of the A-set K and M in ``matrices.npz``, six of
  them rigid-body modes;
* K̄⁻¹ (MYSTRAN SOL 101 on the automatic statically determinate support) against U K⁺ Uᵀ on the free A-set
  (least squares: the actuator loads are self-equilibrated and U annihilates the rigid-body motions);
* the same structure written in basic frames: eigenvalues, K̄⁻¹ and mode shapes rotated to basic.

The import runs at its default (every mode up to 1000 Hz): there the first shift's 60 nearest roots span from
the rigid-body modes to 1.5 kHz and disagree with the next slice, and the import solves again with narrower slices.
"""

import json

import numpy as np
import pytest

from activemirror.cli import main
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.linalg import generalized_eigh
from activemirror.fem_import.sample_decks import FRAMES, sample_deck
from activemirror.studies.engine.recorder import read_results

pytestmark = [pytest.mark.slow, pytest.mark.mystran]

NAME = "free-spacecraft"
AMPLITUDE_M = 1.0e-6


@pytest.fixture(scope="module")
def project(imported_writings):
    """Both writings imported by ``activemirror import`` into ``model-basic/`` and ``model-local/``."""
    return imported_writings(NAME)


@pytest.mark.parametrize("frames", FRAMES)
def test_modes_match_scipy_on_the_free_a_set(project, frames, a_set):
    fe, k, m, _ = a_set(project / f"model-{frames}")
    lam = fe.modes.eigenvalues
    assert int(fe.metadata["n_rigid_modes"]) == 6 and lam.size == 41
    w2 = generalized_eigh(k, m)[0]
    assert np.abs(w2[:6]).max() < 1e-6 * w2[6]  # six rigid-body modes at round-off, the hinge mode at 1.66 Hz
    np.testing.assert_allclose(lam[6:], w2[6:lam.size], rtol=2e-9)  # scipy, dense, on matrices.npz
    assert w2[lam.size] > (2 * np.pi * 1000.0) ** 2  # none missing below the cut-off


@pytest.mark.parametrize("frames", FRAMES)
def test_flexibility_on_the_automatic_support_matches_the_free_a_set(project, frames, a_set):
    fe, k, _, u = a_set(project / f"model-{frames}")
    assert len(fe.metadata["support"]) > 0
    ref = u @ np.linalg.lstsq(k, u.T, rcond=1e-12)[0]  # U K⁺ Uᵀ: self-equilibrated loads on the free structure
    flex = fe.actuator_flexibility()
    assert flex.shape == (9, 9)
    assert np.abs(flex - ref).max() < 1e-7 * np.abs(ref).max()  # MYSTRAN's float32 OP2
    assert np.linalg.eigvalsh(0.5 * (flex + flex.T)).min() > 0.0
    # the mirror hangs below the bus looking down: every axis has a negative largest component, and the mirror
    # grid of each actuator is the one in the component marked mirror: true
    assert np.all(fe.actuators.axes[:, 2] < -0.9)
    np.testing.assert_array_equal(fe.actuators.mirror_grid_ids, sample_deck(NAME).actuators.mirror_grid_ids)


def test_basic_and_local_frames_give_the_same_model(project):
    basic, local = (load_femodel(project / f"model-{f}" / "femodel.h5") for f in FRAMES)
    lb, ll = basic.modes.eigenvalues[6:], local.modes.eigenvalues[6:]
    np.testing.assert_allclose(ll, lb, rtol=2e-9)
    flex_b, flex_l = basic.actuator_flexibility(), local.actuator_flexibility()
    assert np.abs(flex_l - flex_b).max() < 1e-7 * np.abs(flex_b).max()
    f = np.sqrt(lb)
    gap = np.minimum(np.diff(f, prepend=0.0), np.diff(f, append=np.inf)) / f
    for k in np.flatnonzero(gap > 1e-3) + 6:  # shapes rotated to basic: the same fields up to sign
        a, b = basic.modes.grid_shapes[k, :, :3].ravel(), local.modes.grid_shapes[k, :, :3].ravel()
        assert abs(abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b)) - 1.0) < 1e-9


def test_model_info_modes_and_reduce(project, capsys):
    folder = str(project / "model-local")
    assert main(["model", "info", folder]) == 0
    info = capsys.readouterr().out
    assert "9 actuators" in info and "6 rigid-body" in info and "support of the influence functions" in info
    assert main(["modes", folder]) == 0
    listed = [float(line.split()[1]) for line in capsys.readouterr().out.splitlines()[2:]]
    lam = load_femodel(project / "model-local" / "femodel.h5").modes.eigenvalues
    np.testing.assert_allclose(listed[6:], np.sqrt(lam[6:]) / (2 * np.pi), rtol=1e-5)  # 6 digits printed
    out = project / "report"
    assert main(["reduce", folder, "--report", str(out)]) == 0
    rows = {}
    for line in (out / "report.md").read_text().splitlines():
        if line.startswith(("| modal, residualized |", "| Craig-Bampton |")):
            rows.setdefault(line.split("|")[1].strip(), line.split("|"))
    assert float(rows["modal, residualized"][3]) < 1e-7  # static flexibility against MYSTRAN's K̄⁻¹
    assert float(rows["Craig-Bampton"][3]) < 1e-7


@pytest.mark.parametrize(("plant", "attitude"), [("modal", True), ("guyan", True), ("exudyn", True)])
def test_a_step_meets_the_requirement_with_the_default_attitude_loop(project, plant, attitude, capsys, caplog):
    """Attitude left out: on for every plant (the model floats freely; the Guyan path reads the mean-axis rigid
    rotation, as the model names no bus grid); Table 1's gains do not suit this light model, which the preflight
    says on the modal model."""
    study = project / "step.yaml"
    study.write_text("name: step\nmodel: {path: model-local}\ncontroller: {noise: false}\n"
                     f"history: {{kind: step, amplitude_m: {AMPLITUDE_M:.6e}, steps: 1, step_s: 0.1}}\n")
    out = project / f"run-{plant}"
    with caplog.at_level("WARNING", logger="activemirror.studies.setup.preflight"):
        assert main(["run", str(study), "--plant", plant, "--out", str(out), "--no-progress"]) == 0
    row = [line for line in capsys.readouterr().out.splitlines() if line.startswith("|")][2].split("|")
    assert row[4].strip() == "True"  # ±200 nm at the end of the step (study §11)
    attrs = read_results(out / "results" / f"{row[1].strip()}.h5")["attrs"]
    assert json.loads(attrs["study"])["controller"]["attitude"] is attitude
    unstable = [r for r in caplog.records if "attitude loop" in r.getMessage() and "unstable" in r.getMessage()]
    assert len(unstable) == (1 if plant == "modal" else 0)


def test_the_celas2_hinge_is_a_named_joint_of_the_ffrf_plant(project, capsys):
    """The CELAS2 hinge (no property id, so no name in the map) is the joint 'connector'; ten times softer, the
    same step runs another transient."""
    study = project / "hinge.yaml"
    study.write_text("name: hinge\nmodel: {path: model-local}\nplant: exudyn\ncontroller: {noise: false}\n"
                     f"history: {{kind: step, amplitude_m: {AMPLITUDE_M:.6e}, steps: 1, step_s: 0.1}}\n"
                     "structure: {joints: {nope: {stiffness_scale: 0.1}}}\n")
    assert main(["run", str(study), "--out", str(project / "whatif"), "--no-progress"]) == 2
    assert "its joints are ['bipods', 'connector']" in capsys.readouterr().err
    study.write_text(study.read_text().replace("nope", "connector"))
    assert main(["run", str(study), "--out", str(project / "whatif"), "--no-progress"]) == 0
    row = [line for line in capsys.readouterr().out.splitlines() if line.startswith("|")][2].split("|")
    assert row[4].strip() == "True"
    soft = read_results(project / "whatif" / "results" / f"{row[1].strip()}.h5")["history"]["displacement_m"]
    base_file = project / "run-exudyn" / "results" / "step_exudyn.h5"
    if not base_file.is_file():  # the step test on the Exudyn plant did not run first (a selection of the tests)
        (project / "step.yaml").write_text(study.read_text().replace("name: hinge", "name: step")
                                           .split("structure:")[0])
        assert main(["run", str(project / "step.yaml"), "--out", str(project / "run-exudyn"), "--no-progress"]) == 0
    base = read_results(base_file)["history"]["displacement_m"]
    assert soft.shape == base.shape and np.abs(soft - base).max() > 1e-10
