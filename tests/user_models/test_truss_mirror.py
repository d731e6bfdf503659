"""The clamped truss-mirror sample deck (``examples/truss-mirror``) through the commands of docs/own-model.md only,
as a user would drive it: ``import`` (the deck in CP/CD frames and in basic), ``model info``, ``modes``,
``reduce``, a study file run on the modal, Guyan and Exudyn plants, and a named-joint what-if.

References, each independent of the tool's own solution path:

* the modes against scipy's dense generalized eigen-solution of the A-set K and M in ``matrices.npz``;
* the calibration mass on three orthogonal massless rods: ω_i = √(E A_i / (L m)) by hand;
* K̄⁻¹ (MYSTRAN SOL 101, float32 OP2) against U K⁻¹ Uᵀ solved by numpy on the A-set;
* the same structure written in basic frames: eigenvalues, K̄⁻¹ and mode shapes (rotated to basic);
* the static force K̄ p each step needs, from the scipy K̄, against the run's preflight value.
"""

import json

import numpy as np
import pytest

from activemirror.cli import main
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.linalg import generalized_eigh
from activemirror.fem_import.sample_decks import (
    CALIBRATION_AREAS_M2,
    CALIBRATION_E_PA,
    CALIBRATION_MASS_KG,
    CALIBRATION_ROD_M,
    FRAMES,
    sample_deck,
)
from activemirror.studies.engine.recorder import read_results

pytestmark = [pytest.mark.slow, pytest.mark.mystran]

NAME = "truss-mirror"
AMPLITUDE_M = 1.0e-6


@pytest.fixture(scope="module")
def project(imported_writings):
    """Both writings imported by ``activemirror import`` into ``model-basic/`` and ``model-local/``."""
    return imported_writings(NAME)


@pytest.mark.parametrize("frames", FRAMES)
def test_modes_match_scipy_on_the_a_set_and_the_rod_formula(project, frames, a_set):
    fe, k, m, _ = a_set(project / f"model-{frames}")
    lam = fe.modes.eigenvalues
    assert lam.size == 27 and int(fe.metadata["n_rigid_modes"]) == 0  # every mode up to the default 1000 Hz
    w2 = generalized_eigh(k, m)[0]
    np.testing.assert_allclose(lam, w2[:lam.size], rtol=1e-10)  # scipy, dense, on matrices.npz
    assert w2[lam.size] > (2 * np.pi * 1000.0) ** 2  # none missing below the cut-off
    omega = np.sqrt(CALIBRATION_E_PA * np.array(CALIBRATION_AREAS_M2) / (CALIBRATION_ROD_M * CALIBRATION_MASS_KG))
    found = np.sqrt(lam)[[int(np.argmin(np.abs(np.sqrt(lam) - w))) for w in omega]]
    np.testing.assert_allclose(found, omega, rtol=1e-12)  # ω = √(EA/(L m)) by hand: 76.88, 94.16, 115.32 Hz


@pytest.mark.parametrize("frames", FRAMES)
def test_flexibility_matches_the_a_set_solve(project, frames, a_set):
    fe, k, _, u = a_set(project / f"model-{frames}")
    flex = fe.actuator_flexibility()
    ref = u @ np.linalg.solve(k, u.T)  # U K⁻¹ Uᵀ on the clamped A-set
    assert flex.shape == (14, 14)
    assert np.abs(flex - ref).max() < 1e-7 * np.abs(ref).max()  # MYSTRAN's float32 OP2
    assert np.linalg.eigvalsh(0.5 * (flex + flex.T)).min() > 0.0


def test_basic_and_local_frames_give_the_same_model(project):
    basic, local = (load_femodel(project / f"model-{f}" / "femodel.h5") for f in FRAMES)
    lb, ll = basic.modes.eigenvalues, local.modes.eigenvalues
    np.testing.assert_allclose(ll, lb, rtol=1e-10)
    flex_b, flex_l = basic.actuator_flexibility(), local.actuator_flexibility()
    assert np.abs(flex_l - flex_b).max() < 1e-7 * np.abs(flex_b).max()
    f = np.sqrt(lb)
    gap = np.minimum(np.diff(f, prepend=0.0), np.diff(f, append=np.inf)) / f
    isolated = np.flatnonzero(gap > 1e-3)
    assert isolated.size >= 5  # the two segments are alike: most modes come in near-double pairs
    for k in isolated:  # shapes rotated from each grid's CD frame to basic: the same fields up to sign
        a, b = basic.modes.grid_shapes[k, :, :3].ravel(), local.modes.grid_shapes[k, :, :3].ravel()
        assert abs(abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b)) - 1.0) < 1e-9
    np.testing.assert_allclose(local.actuators.axes, sample_deck(NAME).actuators.axes, atol=1e-12)


def test_model_info_and_modes_commands(project, capsys):
    folder = str(project / "model-local")
    assert main(["model", "info", folder]) == 0
    info = capsys.readouterr().out
    assert "14 actuators" in info and "calibration" in info and "0 rigid-body" in info
    assert "76.8791 Hz  calibration" in info  # the calibration mode is the calibration component's
    assert main(["modes", folder]) == 0
    listed = [float(line.split()[1]) for line in capsys.readouterr().out.splitlines()[2:]]
    lam = load_femodel(project / "model-local" / "femodel.h5").modes.eigenvalues
    np.testing.assert_allclose(listed, np.sqrt(lam) / (2 * np.pi), rtol=1e-5)  # 6 significant digits printed


def test_reduce_reports_the_modal_and_guyan_models(project):
    out = project / "report"
    assert main(["reduce", str(project / "model-local"), "--report", str(out)]) == 0
    rows = {}
    for line in (out / "report.md").read_text().splitlines():  # the first table: accuracy per method
        if line.startswith(("| modal, residualized |", "| Guyan |")):
            rows.setdefault(line.split("|")[1].strip(), line.split("|"))
    # static flexibility at the actuators against MYSTRAN's K̄⁻¹: the residualized modal model and Guyan (whose
    # masters hold the actuators) are exact up to the float32 OP2
    assert float(rows["modal, residualized"][3]) < 1e-7
    assert float(rows["Guyan"][3]) < 1e-7


def _row(out: str) -> list[str]:
    """The cells of the first case of ``run``'s summary table."""
    return [line for line in out.splitlines() if line.startswith("|")][2].split("|")


def _study(project, name: str, extra: str = "") -> str:
    path = project / f"{name}.yaml"
    path.write_text(f"name: {name}\nmodel: {{path: model-local}}\n"  # relative to the study file
                    "controller: {noise: false}\n"                    # attitude left out: off, a clamped model
                    f"history: {{kind: step, amplitude_m: {AMPLITUDE_M:.6e}, steps: 1, step_s: 0.1}}\n{extra}")
    return str(path)


@pytest.fixture(scope="module")
def stiffness_by_hand(project, a_set):
    """K̄ = (U K⁻¹ Uᵀ)⁻¹ from the A-set, the static force reference."""
    _, k, _, u = a_set(project / "model-local")
    return np.linalg.inv(u @ np.linalg.solve(k, u.T))


@pytest.mark.parametrize("plant", ["modal", "guyan", "exudyn"])
def test_a_step_meets_the_requirement_on_every_plant(project, plant, stiffness_by_hand, capsys):
    out = project / f"run-{plant}"
    assert main(["run", _study(project, "step"), "--plant", plant, "--out", str(out), "--no-progress"]) == 0
    row = _row(capsys.readouterr().out)
    assert row[4].strip() == "True"  # ±200 nm at the end of the step (study §11)
    attrs = read_results(out / "results" / f"{row[1].strip()}.h5")["attrs"]
    assert json.loads(attrs["study"])["controller"]["attitude"] is False  # the default for a clamped model
    peak = np.abs(stiffness_by_hand @ np.full(14, AMPLITUDE_M)).max()
    assert attrs["feasibility_peak_static_force_n"] == pytest.approx(peak, rel=1e-6)


def test_a_named_joint_whatif_changes_the_exudyn_plant(project, capsys):
    bad = _study(project, "mounts_bad", "structure: {joints: {nope: {stiffness_scale: 0.5}}}\n")
    assert main(["run", bad, "--plant", "exudyn", "--out", str(project / "whatif"), "--no-progress"]) == 2
    assert "its joints are ['mounts']" in capsys.readouterr().err
    soft = _study(project, "mounts_soft", "structure: {joints: {mounts: {stiffness_scale: 0.01}}}\n")
    assert main(["run", soft, "--plant", "exudyn", "--out", str(project / "whatif"), "--no-progress"]) == 0
    row = _row(capsys.readouterr().out)
    soft_h = read_results(project / "whatif" / "results" / f"{row[1].strip()}.h5")
    base = project / "run-exudyn" / "results" / "step_exudyn.h5"
    if not base.is_file():  # the step test on the Exudyn plant did not run first (a selection of the tests)
        assert main(["run", _study(project, "step"), "--plant", "exudyn", "--out", str(project / "run-exudyn"),
                     "--no-progress"]) == 0
    base_h = read_results(base)
    # the mounts a hundred times softer: the same command, another transient
    a, b = soft_h["history"]["displacement_m"], base_h["history"]["displacement_m"]
    assert a.shape == b.shape and np.abs(a - b).max() > 1e-9
