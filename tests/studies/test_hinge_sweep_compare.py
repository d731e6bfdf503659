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
    from activemirror.studies.whatif.hinge_sweep import base_study, summarize

    script = _validation_script(monkeypatch)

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


def _validation_script(monkeypatch):
    import importlib.util
    from pathlib import Path

    bench = Path(__file__).resolve().parents[2] / "benchmarks"
    monkeypatch.syspath_prepend(str(bench))
    spec = importlib.util.spec_from_file_location("validate_hinge_sweep", bench / "validate_hinge_sweep.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


def test_sensitivity_moves_only_the_band_and_keeps_the_shapes(monkeypatch):
    """``shifted_modes``: f → (1 + s) f inside the band (ω² scaled by (1 + s)²), every other mode and every shape
    unchanged; ``nearest_fe_offset``: the largest relative distance to the nearest FE mode (hand-computed)."""
    import dataclasses

    import numpy as np

    from activemirror.fem_import.model import Modes

    script = _validation_script(monkeypatch)
    f = np.array([1.0, 18.0, 19.0, 25.0])
    modes = Modes((2 * np.pi * f) ** 2, np.ones((4, 2, 6)), np.ones((4, 3)), "mass")

    @dataclasses.dataclass(frozen=True)
    class Model:
        modes: Modes

    moved, n = script.shifted_modes(Model(modes), (17.5, 19.5), 1.01)
    assert n == 2
    np.testing.assert_allclose(moved.modes.frequencies_hz, [1.0, 18.18, 19.19, 25.0], rtol=1e-12)
    assert moved.modes.grid_shapes is modes.grid_shapes and np.array_equal(modes.frequencies_hz, f)
    assert script.nearest_fe_offset([18.09, 19.0], f) == pytest.approx(0.005, rel=1e-9)


def test_sensitivity_table_gives_the_ffrf_error_over_the_shifted_modal_one(monkeypatch):
    from activemirror.studies.whatif.hinge_sweep import base_study, summarize

    script = _validation_script(monkeypatch)
    rec = {"status": "ok", "stiffness_hz": 30.0, "damping_ratio": 0.0, "stiffness_nm_per_rad": 1.0,
           "damping_nms_per_rad": 0.0, "hinge_modes_hz": [18.3, 19.5], "hinge_mode_damping": [0.0, 0.0],
           "metrics": {"max_error_end_nm": 140.0, "settle_fraction_max": 0.8}}
    summary = summarize([rec], base_study(noise=False), {30.0: {"max_error_end_nm": 160.0,
                                                                "settle_fraction_max": 0.8}})
    rows = script.rows_of(summary, {30.0: 18.8}, {30.0: 0.0066})
    text = script.page("m", summary, rows, "c", {30.0: {0.005: (150.0, 9), 0.01: (140.0, 9)}})
    assert "| 30 | 140 | 160 | 0.875 | differ |" in text and "| 0.66% |" in text
    assert "| 30 | 9 | 150 | 0.933 | 140 | 1.000 |" in text


def test_a_difference_is_explained_only_by_a_shift_within_the_measured_offset(monkeypatch):
    """A differing point is put down to the hinge-mode frequencies only when a shift no larger than the FFRF
    hinge modes' measured offset brings the modal engine within 10 % (140 / 150 = 0.933 at +0.5 % ≤ 0.66 %)."""
    script = _validation_script(monkeypatch)
    row = {"stiffness_hz": 30.0, "ffrf_nm": 140.0, "modal_nm": 160.0, "ratio": 0.875, "fe_offset": 0.0066}
    text = script._explained(row, {0.005: (150.0, 9), 0.01: (140.0, 9)})
    assert "falls from 160 to 150 nm and FFRF / modal = 0.933" in text and "the rest, 6.7%, is not explained" in text
    assert "not explained" in script._explained(row, {0.005: (160.0, 9), 0.01: (140.0, 9)})  # +1 % > 0.66 %
    assert "not explained" in script._explained({**row, "fe_offset": None}, {0.005: (150.0, 9)})
