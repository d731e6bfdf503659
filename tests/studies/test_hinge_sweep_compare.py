"""hinge-whatif against the modal engine of rebuilt FE models: the noise-off study and the relative difference
per point (plain arithmetic on given metrics; the sweep itself runs in the slow tests and the CLI)."""

import pytest


def test_noise_off_study_turns_noise_and_quantization_off():
    from activemirror.studies.whatif.hinge_sweep import base_study

    on, off = base_study(), base_study(noise=False)
    assert on.controller.noise and on.controller.quantization
    assert not off.controller.noise and not off.controller.quantization
    assert off.history == on.history and off.name != on.name      # the same history, another point id


def test_summary_gives_the_relative_difference_to_the_rebuilt_modal_engine():
    from activemirror.studies.whatif.hinge_sweep import base_study, summarize, summary_markdown

    def rec(f, err):
        return {"status": "ok", "stiffness_hz": f, "damping_ratio": 0.0, "stiffness_nm_per_rad": 1.0,
                "damping_nms_per_rad": 0.0, "hinge_modes_hz": [f], "hinge_mode_damping": [0.0],
                "metrics": {"max_error_end_nm": err, "settle_fraction_max": 0.5}}

    modal = {6.0: {"max_error_end_nm": 1000.0, "settle_fraction_max": 0.4},
             30.0: {"max_error_end_nm": 100.0, "settle_fraction_max": 0.3}}
    summary = summarize([rec(6.0, 1050.0), rec(30.0, 92.0)], base_study(noise=False), modal)
    rel = {r["stiffness_hz"]: r["exudyn_vs_modal"] for r in summary["modal_engine_overlap"]}
    assert rel[6.0] == pytest.approx(0.05) and rel[30.0] == pytest.approx(-0.08)
    assert "Largest |exudyn / modal_rebuilt − 1| over the points: 0.08." in summary_markdown(summary)


def test_validation_page_gives_ratio_and_verdict_per_point(monkeypatch):
    """``benchmarks/validate_hinge_sweep.py``: FFRF / modal per point and the 10 % verdict (plain arithmetic on
    given metrics: 1050/1000 agrees, 80/100 differs, a missing modal run has no ratio)."""
    import importlib.util
    from pathlib import Path

    from activemirror.studies.whatif.hinge_sweep import base_study, summarize

    bench = Path(__file__).resolve().parents[2] / "benchmarks"
    monkeypatch.syspath_prepend(str(bench))
    spec = importlib.util.spec_from_file_location("validate_hinge_sweep", bench / "validate_hinge_sweep.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)

    def rec(f, err):
        return {"status": "ok", "stiffness_hz": f, "damping_ratio": 0.0, "stiffness_nm_per_rad": 1.0,
                "damping_nms_per_rad": 0.0, "hinge_modes_hz": [0.9 * f, f], "hinge_mode_damping": [0.0, 0.0],
                "metrics": {"max_error_end_nm": err, "settle_fraction_max": 0.5}}

    modal = {6.0: {"max_error_end_nm": 1000.0, "settle_fraction_max": 0.4},
             30.0: {"max_error_end_nm": 100.0, "settle_fraction_max": 0.3}}
    summary = summarize([rec(6.0, 1050.0), rec(12.0, 500.0), rec(30.0, 80.0)], base_study(noise=False), modal)
    rows = {r["stiffness_hz"]: r for r in script.rows_of(summary, {6.0: 5.6, 30.0: 25.0})}
    assert rows[6.0]["ratio"] == pytest.approx(1.05) and rows[6.0]["verdict"] == "agree"
    assert rows[30.0]["ratio"] == pytest.approx(0.8) and rows[30.0]["verdict"] == "differ"
    assert rows[12.0]["ratio"] is None and rows[12.0]["fe_hinge_hz"] is None   # recorded modal sweep only
    assert rows[6.0]["ffrf_hinge_hz"] == pytest.approx(5.4) and rows[30.0]["fe_hinge_hz"] == 25.0
    text = script.page("m", summary, list(rows.values()), "python benchmarks/validate_hinge_sweep.py")
    assert "| 6 | 1050 | 1000 | 1.050 | agree |" in text and "| 30 | 80 | 100 | 0.800 | differ |" in text
