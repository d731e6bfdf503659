"""Hinge what-ifs on the Exudyn FFRF system of the coarse reference model (the hinge what-if).

Independent references:

* the single-DOF estimate of a rigid petal on its hinge spring, f = √(k/J)/2π and ζ = c/(2√(kJ)), with the
  petal inertia J booked by the deck (``components.h5``, ``fem_import/reference/deck.py:petal_hinge_inertia``);
* the FE modes of the deck rebuilt with the same hinge stiffness (``model build --petal-hinge-hz F``: a new
  MYSTRAN run, scipy slices on its A-set K, M) on the full model, where the single-DOF estimate no longer holds (stiff hinges: the back-plane and
  payload structure in series with the hinge).
"""

import json

import numpy as np
import pytest

HINGE_GRIDS_PER_PETAL = 2   # deck.py _hinges: two CBUSHes per petal at ±20° (study §2)


# ------------------------------------------------------------------------------------------ pure functions
def test_single_dof_formulas_invert_each_other():
    from activemirror.studies.setup.hinges import (
        single_dof_damping,
        single_dof_damping_ratio,
        single_dof_frequency,
        single_dof_stiffness,
    )

    j = 6.268667531419815
    k = single_dof_stiffness(6.0, j)
    assert k == pytest.approx(8909.174, rel=1e-6)   # the coarse deck's "8909 N.m/rad per petal (6 Hz target)"
    assert single_dof_frequency(k, j) == pytest.approx(6.0, rel=1e-12)
    c = single_dof_damping(0.1, k, j)
    assert c == pytest.approx(2 * 0.1 * np.sqrt(k * j), rel=1e-12)
    assert single_dof_damping_ratio(c, k, j) == pytest.approx(0.1, rel=1e-12)


def test_threshold_interpolates_a_log_linear_crossing_exactly():
    from activemirror.studies.whatif.hinge_sweep import threshold

    f = np.array([6.0, 10.0, 14.0, 18.0])
    err = 1000.0 * np.exp(-(f - 6.0) / 4.0)     # 200 nm at F = 6 + 4 ln 5 = 12.4378 Hz
    t = threshold(f[::-1], err[::-1])           # order of the points does not matter
    assert t["met_in_range"] and t["lowest_meeting"] == 14.0
    assert t["crossing"] == pytest.approx(6.0 + 4.0 * np.log(5.0), rel=1e-12)


def test_threshold_needs_every_higher_point_to_meet():
    from activemirror.studies.whatif.hinge_sweep import threshold

    assert threshold([6, 12, 20, 30], [5000, 150, 250, 100])["lowest_meeting"] == 30.0  # 12 Hz meets, 20 Hz not
    assert threshold([6, 12], [100, 90]) == {"lowest_meeting": 6.0, "crossing": None, "met_in_range": True}
    assert threshold([0.05, 0.2], [900, 400]) == {"lowest_meeting": None, "crossing": None, "met_in_range": False}


def test_bad_points_are_refused():
    from activemirror.errors import ConfigError
    from activemirror.studies.setup.hinges import HingePoint
    from activemirror.studies.whatif.hinge_sweep import whatif_points

    with pytest.raises(ConfigError, match="--stiffness-hz 0.1"):
        HingePoint(0.1)
    with pytest.raises(ConfigError, match="--damping-ratio -0.1"):
        HingePoint(None, -0.1)
    with pytest.raises(ConfigError, match="--stiffness-hz F"):
        whatif_points((), ())
    assert whatif_points([6, 20], [0.2]) == [HingePoint(6.0), HingePoint(20.0), HingePoint(None, 0.2)]


def test_summary_names_the_threshold_and_writes_figures(tmp_path):
    from activemirror.studies.whatif.hinge_sweep import _plots, base_study, summarize, summary_markdown

    def rec(f, z, err):
        return {"status": "ok", "stiffness_hz": f, "damping_ratio": z, "stiffness_nm_per_rad": 1.0,
                "damping_nms_per_rad": 0.0, "hinge_modes_hz": [f or 5.7, (f or 5.9) + 0.2],
                "hinge_mode_damping": [z, z], "metrics": {"max_error_end_nm": err, "settle_fraction_max": 0.9}}

    records = [rec(6.0, 0.0, 5000.0), rec(20.0, 0.0, 150.0), rec(12.0, 0.0, 1000.0), rec(None, 0.2, 900.0)]
    summary = summarize(records, base_study())
    assert [r["stiffness_hz"] for r in summary["stiffness"]] == [6.0, 12.0, 20.0]
    assert summary["stiffness_threshold"]["lowest_meeting"] == 20.0
    assert summary["stiffness_threshold"]["lowest_meeting_hinge_hz"] == 20.0
    assert summary["damping_threshold"]["met_in_range"] is False
    assert [r["recorded_modal_nm"] for r in summary["modal_engine_overlap"]] == [14990.0, 1647.0, 170.0]
    text = summary_markdown(summary)
    assert "met from **F = 20 Hz** on (linearized hinge modes from 20 Hz)" in text and "no swept value meets" in text
    _plots(summary, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "max_error_end_nm_vs_damping_ratio.png", "max_error_end_nm_vs_hinge_hz_min.png",
        "max_error_end_nm_vs_stiffness_hz.png", "settle_fraction_max_vs_damping_ratio.png",
        "settle_fraction_max_vs_hinge_hz_min.png", "settle_fraction_max_vs_stiffness_hz.png"]


@pytest.mark.slow
def test_points_on_two_dask_workers_equal_the_serial_run():
    from activemirror.studies.setup.hinges import HingePoint
    from activemirror.studies.whatif.hinge_sweep import _map

    points = [HingePoint(6.0), HingePoint(20.0), HingePoint(None, 0.3)]
    serial = _map(points, repr, 1)
    assert _map(points, repr, 2) == serial == [repr(p) for p in points]


def test_cli_registers_hinge_whatif():
    import argparse

    from activemirror.studies.whatif.cli import register

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["hinge-whatif", "--stiffness-hz", "6", "12", "20", "30", "--out", "x"])
    assert args.stiffness_hz == [6.0, 12.0, 20.0, 30.0] and args.damping_ratio == () and args.steps == 1
    args = parser.parse_args(["hinge-whatif", "--damping-ratio", "0.05", "0.2", "--steps", "2", "--out", "x"])
    assert args.damping_ratio == [0.05, 0.2] and args.step_s == 0.5 and args.steps == 2


# ------------------------------------------------------------------------------------------ coarse model
@pytest.fixture(scope="module")
def coarse(tmp_path_factory, mystran_exe):
    """(FE model, model folder, FFRF structure, hinge lines) of the coarse baseline reference model; the FFRF
    structure is the one ``run --plant exudyn`` uses (:func:`~activemirror.studies.setup.plants.reduced_structure`)."""
    from activemirror.fem_import.model import load_femodel
    from activemirror.fem_import.reference import build_reference_model
    from activemirror.studies.setup.hinges import hinge_lines_of
    from activemirror.studies.setup.plants import reduced_structure

    folder = tmp_path_factory.mktemp("coarse_model")
    fe = load_femodel(build_reference_model("coarse", out_dir=folder, figures=False))
    structure = reduced_structure(fe, folder)
    return fe, folder, structure, hinge_lines_of(folder, structure)


@pytest.mark.mystran
@pytest.mark.slow
def test_hinge_lines_are_the_deck_hinges(coarse):
    """Two joints per petal, the hinge axis the tangent at the petal's centre azimuth (deck.py: CORD2R 10+k with x
    radial, PBUSH K5 = k/2 about its y), the petal's stiffness and inertia those the deck wrote in the metadata."""
    fe, _, structure, hinges = coarse
    assert len(hinges.joints) == 6 * HINGE_GRIDS_PER_PETAL
    assert np.bincount(hinges.petal).tolist() == [0] + [HINGE_GRIDS_PER_PETAL] * 6
    assert hinges.stiffness_nm_per_rad == pytest.approx(float(fe.metadata["hinge_stiffness_Nm_per_rad"]), rel=1e-6)
    assert hinges.inertia_kgm2 == pytest.approx(float(fe.metadata["hinge_inertia_kgm2"]), rel=1e-12)
    centres = {}
    for name, k in zip(hinges.joints, hinges.petal, strict=True):
        j = next(x for x in structure.joints if x.name == name)
        centres.setdefault(int(k), []).append(np.asarray(j.point, float))
    for (k, pts), axis in zip(sorted(centres.items()), hinges.axis[::2], strict=True):
        mid = np.mean(pts, axis=0)
        tangent = np.array([-mid[1], mid[0], 0.0]) / np.hypot(mid[0], mid[1])
        assert abs(abs(axis @ tangent) - 1.0) < 1e-9, f"petal {k}"


@pytest.mark.mystran
@pytest.mark.slow
def test_with_hinges_changes_only_the_hinge_axis_terms(coarse):
    from activemirror.studies.setup.hinges import with_hinges

    _, _, structure, hinges = coarse
    k_new, c_new = 3.0 * hinges.stiffness_nm_per_rad, 40.0
    changed = with_hinges(structure, hinges, k_new, c_new)
    old = {j.name: j for j in structure.joints}
    for j in changed.joints:
        if j.name not in hinges.joints:
            assert np.array_equal(j.stiffness, old[j.name].stiffness) and not j.damping.any()
            continue
        t = hinges.axis[hinges.joints.index(j.name)]
        tt = np.zeros((6, 6))
        tt[3:, 3:] = np.outer(t, t)
        np.testing.assert_allclose(j.stiffness - old[j.name].stiffness,
                                   (k_new - hinges.stiffness_nm_per_rad) / HINGE_GRIDS_PER_PETAL * tt, atol=1e-6)
        np.testing.assert_allclose(j.damping, c_new / HINGE_GRIDS_PER_PETAL * tt, atol=1e-12)
    assert not any(j.damping.any() for j in structure.joints)   # the original is untouched (frozen copies)


@pytest.mark.mystran
@pytest.mark.slow
@pytest.mark.parametrize("f_target", [3.0, 4.5])
def test_softened_hinge_moves_the_hinge_modes_to_the_single_dof_estimate(coarse, f_target):
    """Changing the connector stiffness moves the petal modes to the single-DOF estimate within 5 %,
    where the hinge is much softer than the structure in series with it. Measured (interface-reduced FFRF
    structure, 643 coordinates): 3 Hz: 2.885-3.006 Hz (-3.8 % … +0.2 %), 4.5 Hz: 4.294-4.462 Hz (-4.6 % …
    -0.8 %), all six modes with 97-98 % of their strain energy in the hinges. At the baseline 6 Hz the lowest is
    5.678 Hz (-5.4 %), at 20 Hz 16.29 Hz (-19 %): the structure in series; see the rebuilt-FE test below."""
    from activemirror.studies.setup.hinges import single_dof_stiffness, with_hinges
    from activemirror.studies.whatif.hinge_whatif import hinge_modes

    _, _, structure, hinges = coarse
    k = single_dof_stiffness(f_target, hinges.inertia_kgm2)
    modes = hinge_modes(with_hinges(structure, hinges, k), hinges)
    assert np.all(np.abs(modes.frequencies_hz / f_target - 1.0) < 0.05)
    assert np.all(modes.hinge_share > 0.9)
    assert not modes.damping_ratios.any()


@pytest.mark.mystran
@pytest.mark.slow
def test_stiffened_hinge_modes_match_the_rebuilt_fe_model(coarse, tmp_path_factory):
    """The 20 Hz (single-DOF) hinge as a connector parameter against the FE modes of the deck rebuilt with
    the same hinge stiffness: the lowest petal-hinge mode (``model info`` petal_hinge_hz, 16.24 Hz) within 1 %
    (measured 16.29 Hz, +0.3 %, on the interface-reduced structure; 16.233 Hz on the full Craig–Bampton one),
    and six FE modes in the band of the six Exudyn hinge modes (Exudyn 16.29-16.60 Hz, FE 16.24-16.47 Hz).
    The single-DOF estimate is 19 % high there."""
    from activemirror.fem_import.model import load_femodel
    from activemirror.fem_import.reference import build_reference_model
    from activemirror.fem_import.reference.info import model_info
    from activemirror.studies.setup.hinges import single_dof_stiffness, with_hinges
    from activemirror.studies.whatif.hinge_whatif import hinge_modes

    _, _, structure, hinges = coarse
    folder = tmp_path_factory.mktemp("coarse_20hz")
    rebuilt = load_femodel(build_reference_model("coarse", petal_hinge_hz=20.0, out_dir=folder, figures=False))
    info = model_info(folder, model=rebuilt)
    k = single_dof_stiffness(20.0, hinges.inertia_kgm2)
    assert info["hinge_stiffness_Nm_per_rad"] == pytest.approx(k, rel=1e-6)   # the same hinge in both
    modes = hinge_modes(with_hinges(structure, hinges, k), hinges)
    assert modes.frequencies_hz[0] == pytest.approx(info["petal_hinge_hz"], rel=0.01)
    fe_f = rebuilt.modes.frequencies_hz
    near = fe_f[(fe_f > 0.99 * modes.frequencies_hz[0]) & (fe_f < 1.01 * modes.frequencies_hz[-1])]
    assert near.size >= 6   # six FE modes in the Exudyn hinge-mode band (±1 %)
    assert modes.frequencies_hz.max() < 0.85 * 20.0   # single-DOF estimate not valid for stiff hinges


@pytest.mark.mystran
@pytest.mark.slow
def test_hinge_damper_gives_the_single_dof_damping_ratio(coarse):
    """A rotational hinge damper c = 2ζ√(kJ) (ζ = 0.1) at baseline stiffness. Two references:

    * the single-DOF closed form ζ = c/(2√(kJ)): within 10 % (measured 0.0912-0.0940). The stated tolerance is what
      the single-DOF model leaves out: its frequency is 2-5 % above the Exudyn hinge modes, and 4 % of their
      strain energy lies outside the hinges (next check);
    * exactly, for a damper proportional to the hinge stiffness (C_h = (c/k) K_h):
      ζ_i = φᵀC_hφ/(2ω_i) = (c/k)·E_h,i/(ω_i·φᵀMφ/ω_i²)/2 = ζ_sdof · s_i · ω_i/ω_sdof with s_i the mode's
      strain-energy share in the hinges, evaluated from the connectors' outputs at a perturbed state
      (:func:`~activemirror.exudyn_model.modes.strain_energy_shares`) — another code path than the damping
      matrix of the Jacobian difference; within 1 % (measured 3e-4: the share is evaluated at a finite
      amplitude).
    """
    from activemirror.studies.setup.hinges import single_dof_damping, single_dof_frequency, with_hinges
    from activemirror.studies.whatif.hinge_whatif import hinge_modes

    _, _, structure, hinges = coarse
    zeta, k = 0.1, hinges.stiffness_nm_per_rad
    c = single_dof_damping(zeta, k, hinges.inertia_kgm2)
    undamped = hinge_modes(structure, hinges)
    damped = hinge_modes(with_hinges(structure, hinges, None, c), hinges)
    np.testing.assert_allclose(damped.frequencies_hz, undamped.frequencies_hz, rtol=1e-6)  # no stiffness (eigsh: 2.5e-9)
    assert np.all(np.abs(damped.damping_ratios / zeta - 1.0) < 0.10)
    expected = zeta * damped.hinge_share * damped.frequencies_hz / single_dof_frequency(k, hinges.inertia_kgm2)
    np.testing.assert_allclose(damped.damping_ratios, expected, rtol=0.01)


@pytest.mark.mystran
@pytest.mark.slow
def test_cli_linear_only_and_a_short_closed_loop_point(coarse, tmp_path):
    """``hinge-whatif --linear-only`` writes the points and the summary; one short closed-loop point (a 20 ms
    step instead of the study's 0.5 s, for time) runs on the changed Exudyn system, records the what-if in its
    HDF5 and is read back, not rerun, the second time."""
    import h5py

    from activemirror.cli import main
    from activemirror.studies.setup.hinges import HingePoint, single_dof_stiffness
    from activemirror.studies.whatif.hinge_sweep import base_study, run_point

    fe, folder, _, hinges = coarse
    out = tmp_path / "linear"
    assert main(["hinge-whatif", "--model-dir", str(folder), "--stiffness-hz", "12", "--damping-ratio", "0.2",
                 "--linear-only", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    (row,) = summary["stiffness"]
    assert row["k_nm_per_rad"] == pytest.approx(single_dof_stiffness(12.0, hinges.inertia_kgm2))
    assert 10.0 < row["hinge_hz_min"] < row["hinge_hz_max"] < 12.0   # rebuilt FE: 10.80-11.11 Hz
    assert summary["damping"][0]["hinge_zeta_min"] == pytest.approx(0.2, rel=0.1)
    assert (out / "summary.md").is_file() and len(list((out / "points").glob("*.json"))) == 2

    config = base_study(steps=1, step_s=0.02)
    point = HingePoint(20.0, 0.1)
    rec = run_point(point, config, folder, tmp_path / "loop")
    assert rec["status"] == "ok" and rec["metrics"]["command_steps"] == 1
    assert rec["cpu_per_simulated_s"] > 0 and np.isfinite(rec["metrics"]["max_error_end_nm"])
    (h5,) = (tmp_path / "loop" / "points").glob("*/results/*.h5")
    with h5py.File(h5) as f:
        what = json.loads(f.attrs["hinge_whatif"])
    assert what["stiffness_hz"] == 20.0 and what["damping_nms_per_rad"] == pytest.approx(rec["damping_nms_per_rad"])
    again = run_point(point, config, folder, tmp_path / "loop")   # read back (NaN metrics: compare as JSON)
    assert json.dumps(again, sort_keys=True) == json.dumps(rec, sort_keys=True)


def test_modal_sweep_file_runs_the_same_history_as_the_exudyn_what_if():
    """The shipped sweep (modal engine, FE model rebuilt per hinge target) is the second method for the Exudyn
    connector what-if: the same study, history and controller as ``hinge-whatif``'s points."""
    from pathlib import Path

    import activemirror.studies as studies
    from activemirror.studies.sweep import load_sweep
    from activemirror.studies.whatif.hinge_sweep import base_study

    sweep = load_sweep(Path(studies.__file__).parent / "reference" / "sweeps" / "hinge_stiffness_modal.yaml")
    assert [dict(p.params)["model.petal_hinge_hz"] for p in sweep.points] == [6.0, 12.0, 20.0, 30.0]
    exudyn = base_study(steps=1, step_s=0.5)
    assert sweep.base.history == exudyn.history and sweep.base.controller == exudyn.controller
    assert sweep.base.model == exudyn.model and sweep.base.reduction == exudyn.reduction


# ------------------------------------------------------------------------------------------ the study's structure section
SIM04 = {"name": "h", "plant": "exudyn", "history": {"kind": "rigid", "amplitude_m": 5e-4, "steps": 1}}


@pytest.mark.parametrize(("data", "message"), [
    ({"structure": {"hinge_hz": 20.0}, "plant": "modal"},
     r"structure.hinge_hz = 20.0: a connector change of the Exudyn FFRF plant, allowed with plant 'exudyn' only, "
     r"not 'modal' \(on the modal engine model.petal_hinge_hz rebuilds the FE model"),
    ({"structure": {"hinge_damping_ratio": 0.3}, "plant": "guyan"},
     r"structure.hinge_damping_ratio = 0.3: .* not 'guyan' \(the Guyan path has no hinge connectors\)"),
    ({"structure": {"hinge_hz": 0.1}}, r"structure.hinge_hz = 0.1: must be >= 0.5 \[Hz\]"),
    ({"structure": {"hinge_damping_ratio": 3}}, r"structure.hinge_damping_ratio = 3.0: must be <= 2.0"),
    ({"structure": {"hinge_stiffness": 1e4}}, r"unknown key structure.hinge_stiffness; allowed keys of structure: "
                                              r"\['hinge_damping_ratio', 'hinge_hz', 'joints'\]"),
    ({"structure": {"hinge_hz": 20.0}, "model": {"petal_hinge_hz": 12.0}},
     r"structure.hinge_hz = 20.0 and model.petal_hinge_hz = 12.0 both set the petal hinge stiffness"),
    ({"structure": {"hinge_hz": 20.0}, "model": {"hinge": "stiffened"}},
     r"and model.hinge = 'stiffened' both set the petal hinge stiffness"),
])
def test_structure_section_is_checked_against_the_plant_and_the_model(data, message):
    from activemirror.errors import ConfigError
    from activemirror.studies.setup.config import study_file_from_dict

    with pytest.raises(ConfigError, match=message):
        study_file_from_dict({**SIM04, **data}, source="s.yaml")


def test_sweeps_reject_unknown_or_unfit_structure_paths_and_runs_check_the_plant(tmp_path):
    """Sweep points are checked as study files are (the point named); a run with another plant than the study's is
    refused before any model is loaded; a study variant is named in the message."""
    from activemirror.errors import ConfigError
    from activemirror.studies.setup.config import StructureConfig, StudyConfig, study_file_from_dict
    from activemirror.studies.setup.study import run_study_metrics
    from activemirror.studies.sweep import sweep_from_dict

    def sweep(parameters, **extra):
        return sweep_from_dict({"name": "t", "study": SIM04, "design": {"parameters": parameters}, **extra},
                               source="t.yaml")

    assert [p.config.structure.hinge_hz for p in sweep({"structure.hinge_hz": [12, 20]}).points] == [12.0, 20.0]
    with pytest.raises(ConfigError, match=r"unknown parameter path 'structure.hinge_freq_hz': 'hinge_freq_hz' is not "
                                          r"one of \['hinge_damping_ratio', 'hinge_hz', 'joints'\]"):
        sweep({"structure.hinge_freq_hz": [12]})
    with pytest.raises(ConfigError, match=r"t.yaml: design point 0: structure.hinge_hz = 12.0: .* not 'modal'"):
        sweep({"structure.hinge_hz": [12]}, plant="modal")
    with pytest.raises(ConfigError, match=r"design point 1: structure.hinge_hz = 300.0: must be <= 200.0 \[Hz\]"):
        sweep({"structure.hinge_hz": [12, 300]})
    with pytest.raises(ConfigError, match=r"s.yaml: variants.stiff: structure.hinge_hz = 20.0 and model.hinge"):
        study_file_from_dict({**SIM04, "structure": {"hinge_hz": 20.0},
                              "variants": {"base": {}, "stiff": {"model.hinge": "stiffened"}}}, source="s.yaml")
    changed = StudyConfig(plant="exudyn", structure=StructureConfig(hinge_hz=20.0))
    with pytest.raises(ConfigError, match=r"structure.hinge_hz = 20.0: .* not 'modal'"):
        run_study_metrics(changed, tmp_path, plant="modal", fe=object())
    with pytest.raises(ConfigError, match=r"structure_change: a connector what-if needs the 'exudyn'"):
        run_study_metrics(StudyConfig(), tmp_path, fe=object(), structure_change=lambda s: s)
    assert not list(tmp_path.iterdir())   # nothing was run or written


def test_exudyn_sweep_file_is_the_hinge_whatif_of_the_modal_sweep_file():
    """The shipped Exudyn sweep (connector what-if) runs the history, controller and model of ``hinge-whatif``'s
    points and of the modal-engine sweep with the FE model rebuilt per point; its points' structure change is the
    hinge what-if's :class:`HingeChange` of the same single-DOF frequency."""
    from pathlib import Path

    import activemirror.studies as studies
    from activemirror.studies.setup.hinges import HingeChange, HingePoint
    from activemirror.studies.setup.plants import structure_change_of
    from activemirror.studies.sweep import load_sweep
    from activemirror.studies.whatif.hinge_sweep import base_study

    folder = Path(studies.__file__).parent / "reference" / "sweeps"
    exudyn, modal = (load_sweep(folder / f"hinge_stiffness_{p}.yaml") for p in ("exudyn", "modal"))
    whatif = base_study(steps=1, step_s=0.5)
    assert exudyn.plant == "exudyn" and all(p.config.plant == "exudyn" for p in exudyn.points)
    for base in (modal.base, whatif):
        assert (exudyn.base.history, exudyn.base.controller, exudyn.base.model, exudyn.base.reduction) == (
            base.history, base.controller, base.model, base.reduction)
    hz = [dict(p.params)["structure.hinge_hz"] for p in exudyn.points]
    assert hz == [dict(p.params)["model.petal_hinge_hz"] for p in modal.points] == [6.0, 12.0, 20.0, 30.0]
    assert structure_change_of(exudyn.points[2].config.structure, "m") == HingeChange(HingePoint(20.0), "m")
    assert structure_change_of(exudyn.base.structure, "m") is None   # the defaults change nothing
    damping = load_sweep(folder / "hinge_damping_exudyn.yaml")
    assert [p.config.structure for p in damping.points][0].hinge_damping_ratio == 0.2


@pytest.mark.mystran
@pytest.mark.slow
def test_two_point_sweep_over_the_hinge_frequency_equals_the_hinge_whatif(coarse, tmp_path):
    """``activemirror sweep`` over ``structure.hinge_hz`` (12 and 20 Hz, plant exudyn) against ``hinge-whatif``'s
    points of the same single-DOF frequencies: the two routes (sweep file → study configuration → plant; what-if
    point → connector change) give the same metrics, bit for bit, and the two points differ (a 0.1 s command step
    of the §11 simulation 4 history, for time)."""
    from activemirror.studies.setup.hinges import HingePoint
    from activemirror.studies.sweep import run_sweep, sweep_from_dict
    from activemirror.studies.whatif.hinge_sweep import base_study, run_point

    _, folder, _, _ = coarse
    config = base_study(steps=1, step_s=0.1)
    sweep = sweep_from_dict({"name": "hinge", "plant": "exudyn",
                             "study": {"name": "s", "controller": {"control_hz": 4000, "attitude": True},
                                       "history": {"kind": "rigid", "amplitude_m": 5e-4, "seed": 4}},
                             "overrides": {"model.path": str(folder / "femodel.h5"), "history.steps": 1,
                                           "history.step_s": 0.1},
                             "design": {"parameters": {"structure.hinge_hz": [12.0, 20.0]}}}, source="hinge.yaml")
    assert (sweep.base.history, sweep.base.controller) == (config.history, config.controller)
    summary = run_sweep(sweep, tmp_path / "sweep", serial=True, model_dir=folder, progress=False)
    assert summary.done == 2, summary.rows
    records = {p.config.structure.hinge_hz: _read_json(tmp_path / "sweep" / "points" / f"{p.id}.json")
               for p in sweep.points}
    for f in (12.0, 20.0):
        whatif = run_point(HingePoint(f), config, folder, tmp_path / "whatif")
        assert whatif["single_dof_hz"] == pytest.approx(f, rel=1e-12)
        a, b = records[f]["metrics"], json.loads(json.dumps(whatif["metrics"]))
        a.pop("wall_per_simulated_s"), b.pop("wall_per_simulated_s")
        assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True), (f, a, b)
    assert records[12.0]["metrics"]["max_error_end_nm"] != records[20.0]["metrics"]["max_error_end_nm"]


def _read_json(path):
    return json.loads(path.read_text())
