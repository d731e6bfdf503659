"""``activemirror reduce MODEL_DIR --report OUT --json`` on the toy satellite, numbers checked independently."""

import argparse
import json
from dataclasses import replace

import numpy as np
import pytest

from activemirror.errors import ModelFileError
from activemirror.fem_import.model import save_femodel
from activemirror.fem_import.reduction import cli
from activemirror.fem_import.reduction.matrices import save_matrices


def run(argv):
    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.fixture(scope="module")
def report(toy, tmp_path_factory):
    model_dir = tmp_path_factory.mktemp("toy")
    save_femodel(toy.fe, model_dir / cli.MODEL_FILES[0])
    save_matrices(toy.matrices, model_dir / cli.MATRICES_FILE)
    out = model_dir / "report"
    assert run(["reduce", str(model_dir), "--report", str(out), "--cb-cutoff-hz", "1000"]) == 0
    return out


def test_report_files(report):
    assert {p.name for p in report.iterdir()} >= {"report.md", "report.json", "frf.png", "frequency_errors.png"}


def test_report_numbers(report, toy, round_off):
    data = json.loads((report / "report.json").read_text())
    methods = {m["method"]: m for m in data["methods"]}
    assert set(methods) == {"modal, truncated", "modal, residualized", "Guyan", "Craig-Bampton"}
    # static flexibility: exact for residualized modal, Guyan and Craig-Bampton (K̄⁻¹ by a direct solve)
    for name in ("modal, residualized", "Guyan", "Craig-Bampton"):
        assert methods[name]["static_flexibility_error"] < round_off
    assert methods["modal, truncated"]["static_flexibility_error"] > 1e3 * round_off
    # frequencies recomputed: the toy's full modes (scipy dense eigh)
    full = toy.fe.modes.frequencies_hz[6:56]
    assert np.allclose(data["full_frequencies_hz"], full, rtol=1e-14)
    cb = np.asarray(methods["Craig-Bampton"]["frequencies_hz"])
    assert np.abs(cb[:30] / full[:30] - 1).max() < 0.01
    guyan = methods["Guyan"]
    errors = np.asarray(guyan["frequency_errors"])
    first = guyan["first_frequency_over_5pct"]
    assert first is not None and np.all(np.abs(errors[: first["mode"] - 1]) <= 0.05)
    assert abs(errors[first["mode"] - 1]) > 0.05
    assert guyan["coordinates"] == 2 * toy.fe.actuators.count + 3 + 24
    assert len(data["frf_actuators"]) == 3
    # 360 DOFs: the reference is the sum of all modes with modal damping, and so is every method's FRF
    assert data["frf_damping"] == "modal" and "modal damping" in data["frf_reference"]
    assert "Damping model of every FRF in the table: modal" in (report / "report.md").read_text()
    for name in ("modal, truncated", "modal, residualized"):  # their own damping is the reference's
        assert methods[name]["frf_own_damping_max_error"] == methods[name]["frf_max_error"]


def test_missing_model_is_an_error(tmp_path):
    with pytest.raises(ModelFileError, match="femodel.h5 or model.h5"):
        run(["reduce", str(tmp_path), "--report", str(tmp_path / "out")])


def test_modal_only_without_matrices(toy, tmp_path, capsys):
    save_femodel(toy.fe, tmp_path / cli.MODEL_FILES[1])
    assert run(["reduce", str(tmp_path), "--report", str(tmp_path / "out"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [m["method"] for m in data["methods"]] == ["modal, truncated", "modal, residualized"]
    assert [s["method"] for s in data["skipped"]] == ["Guyan", "Craig-Bampton"]


def test_model_without_influence_functions_uses_k_and_m(toy, tmp_path, capsys, round_off):
    # a SOL 103-only model: K̄⁻¹ is computed from K, M (mean axes) and equals the toy's clamped-bus solve
    save_femodel(toy.fe.with_(influence=None), tmp_path / cli.MODEL_FILES[0])
    save_matrices(toy.matrices, tmp_path / cli.MATRICES_FILE)
    assert run(["reduce", str(tmp_path), "--report", str(tmp_path / "out"), "--json", "--frf-points", "20"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["flexibility_reference"].startswith("U K⁺ Uᵀ")
    methods = {m["method"]: m for m in data["methods"]}
    assert methods["Guyan"]["static_flexibility_error"] < round_off
    from activemirror.fem_import.reduction.report import _with_influence
    fe, _ = _with_influence(toy.fe.with_(influence=None), toy.matrices)
    assert np.abs(fe.actuator_flexibility() - toy.flexibility).max() < round_off * np.abs(toy.flexibility).max()


def table_rows(markdown: str) -> dict:
    """The method rows of the summary table of ``report.md``: method name -> list of cell texts."""
    lines = markdown.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| method |"))
    rows = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    return rows


def test_json_and_table_say_the_same(toy, tmp_path, capsys):
    """``--json`` prints exactly report.json, and every number of report.md's table is that number as printed
    (parsed back: equal within the printed digits; coordinates and modes exactly)."""
    save_femodel(toy.fe, tmp_path / cli.MODEL_FILES[0])
    save_matrices(toy.matrices, tmp_path / cli.MATRICES_FILE)
    out = tmp_path / "out"
    assert run(["reduce", str(tmp_path), "--report", str(out), "--json", "--frf-points", "20",
                "--cb-cutoff-hz", "1000"]) == 0
    printed = json.loads(capsys.readouterr().out)
    data = json.loads((out / "report.json").read_text())
    assert printed == data
    rows = table_rows((out / "report.md").read_text())
    assert list(rows) == [m["method"] for m in data["methods"]]
    for m in data["methods"]:
        coords, static, freq, first, frf = rows[m["method"]]
        assert coords == f"{m['coordinates']} {m['coordinate_kind']}"
        assert float(static) == pytest.approx(m["static_flexibility_error"], rel=5e-3, abs=0.0)
        worst, n = freq.split(" (n=")
        assert float(worst) == pytest.approx(np.abs(m["frequency_errors"]).max(), rel=5e-3)
        assert int(n.rstrip(")")) == len(m["frequency_errors"])
        over = m["first_frequency_over_5pct"]
        assert first == ("none" if over is None else f"mode {over['mode']} ({over['full_hz']:.2f} Hz)")
        pairs = [p.split("/") for p in frf.split(", ")]
        assert len(pairs) == len(data["frf_actuators"])
        for (med, big), m_ref, b_ref in zip(pairs, m["frf_median_error"], m["frf_max_error"], strict=True):
            assert float(med) == pytest.approx(m_ref, rel=5e-2) and float(big) == pytest.approx(b_ref, rel=5e-2)


def test_residualized_error_is_the_asymmetry_of_the_influence_functions(toy, tmp_path, capsys):
    """A SOL 101 K̄⁻¹ is symmetric only to the solver's round-off. The residualized modal model carries the symmetrised K̄⁻¹ (eq. (26)), so its static error is
    exactly that asymmetry, which the report states as the floor: here a deliberate 1e-6 skew on the toy."""
    flex = toy.flexibility
    skew_part = 1e-6 * np.abs(flex).max() * np.triu(np.ones_like(flex), 1)
    skew_part = skew_part - skew_part.T
    infl = toy.fe.influence
    disp = infl.spoint_displacements.copy()
    rows = np.searchsorted(infl.load_spoint_ids, toy.fe.actuators.spoint_ids)
    cols = toy.fe.spoint_index(toy.fe.actuators.spoint_ids)
    disp[np.ix_(rows, cols)] += skew_part
    fe = toy.fe.with_(influence=replace(infl, spoint_displacements=disp))
    save_femodel(fe, tmp_path / cli.MODEL_FILES[0])
    assert run(["reduce", str(tmp_path), "--report", str(tmp_path / "out"), "--json", "--frf-points", "5"]) == 0
    data = json.loads(capsys.readouterr().out)
    asked = np.abs(skew_part).max(axis=0) / np.abs(flex + skew_part).max(axis=0)
    assert data["flexibility_asymmetry"] == pytest.approx(asked.max(), rel=1e-6)
    residualized = {m["method"]: m for m in data["methods"]}["modal, residualized"]
    assert residualized["static_flexibility_error"] == pytest.approx(data["flexibility_asymmetry"], rel=1e-6)
    assert f"{data['flexibility_asymmetry']:.2e}" in (tmp_path / "out" / "report.md").read_text()


def test_frf_summary_recomputed_from_the_saved_curves(report):
    """The FRF medians and maxima of report.json, recomputed from the curves in frf.npz: |H_red − H|/|H|."""
    data = json.loads((report / "report.json").read_text())
    curves = np.load(report / "frf.npz")
    assert np.array_equal(curves["frequencies_hz"], data["frf_frequencies_hz"])
    assert curves["actuators"].tolist() == data["frf_actuators"]
    for m in data["methods"]:
        rel = np.abs(curves[f"method:{m['method']}"] - curves["full"]) / np.abs(curves["full"])
        assert np.allclose(np.median(rel, axis=0), m["frf_median_error"], rtol=1e-12)
        assert np.allclose(rel.max(axis=0), m["frf_max_error"], rtol=1e-12)


def test_frf_damping_option_reaches_the_report(toy, tmp_path, capsys):
    """``--frf-damping structural`` on the toy (whose default reference is the modal-damping sum): the full
    FRF becomes the dense solve of (K(1 + 2jξ) − Ω²M) u = Uᵀ (numpy LAPACK, independent of the report's code,
    ξ = 0.005 as in the toy), and report.json and report.md say so; an unknown model is refused by the parser."""
    from activemirror.fem_import.reduction.matrices import actuator_output_map

    save_femodel(toy.fe, tmp_path / cli.MODEL_FILES[0])
    save_matrices(toy.matrices, tmp_path / cli.MATRICES_FILE)
    out = tmp_path / "out"
    assert run(["reduce", str(tmp_path), "--report", str(out), "--json", "--frf-points", "4", "--frf-actuators",
                "0", "4", "8", "--frf-damping", "structural", "--cb-cutoff-hz", "1000"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["frf_damping"] == "structural"
    assert "Damping model of every FRF in the table: structural" in (out / "report.md").read_text()
    mats = toy.matrices.without_null_dofs()
    ut = actuator_output_map(mats.dofs, toy.fe.actuators, grid_ids=toy.fe.grid_ids, grid_xyz=toy.fe.grid_xyz,
                             rigid_links=mats.rigid_links)[[0, 4, 8]].T.toarray()
    K, M = mats.stiffness.toarray(), mats.mass.toarray()
    curves = np.load(out / "frf.npz")
    ref = np.array([np.einsum("na,na->a", ut, np.linalg.solve(K * (1 + 2j * 0.005) - (2 * np.pi * f) ** 2 * M, ut))
                    for f in curves["frequencies_hz"]])
    assert np.allclose(curves["full"], ref, rtol=1e-8, atol=0.0)
    with pytest.raises(SystemExit):
        run(["reduce", str(tmp_path), "--report", str(out), "--frf-damping", "viscous"])
    assert "invalid choice: 'viscous'" in capsys.readouterr().err
