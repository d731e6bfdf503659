"""Modal vs Guyan vs FFRF: the comparison table of :mod:`activemirror.studies.whatif.compare_plants` on the
coarse reference model, checked against values computed independently of the plants.

* frequencies: the FE modes of the femodel (scipy slices on MYSTRAN's A-set K, M of the full model);
* static errors: K̄⁻¹ from the influence functions (MYSTRAN SOL 101, ``fe.actuator_flexibility()``);
* end-of-step precision: the three plants' values must differ by no more than the largest difference of their
  actuator displacement histories (|max|a| − max|b|| ≤ max|a − b| over the same samples), and that difference is
  within 2 % of the step amplitude for the study-like shaped step (shaping over half the 0.1 s step).
"""

import json

import numpy as np
import pytest

STEP_M = 1.0e-6


def test_unknown_plant_is_rejected():
    from activemirror.errors import ConfigError
    from activemirror.studies.whatif.compare_plants import compare_plants

    with pytest.raises(ConfigError, match="allowed"):
        compare_plants(None, None, plants=("modal", "rigid"))


def test_cli_registers_compare_plants():
    import argparse

    from activemirror.studies.cli import register

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["compare-plants", "--preset", "coarse", "--steps", "2", "--step-s", "0.1",
                              "--out", "x"])
    assert args.steps == 2 and args.step_s == 0.1 and args.preset == "coarse" and args.model_dir is None
    with pytest.raises(SystemExit):   # --model-dir and --preset are exclusive
        parser.parse_args(["compare-plants", "--preset", "coarse", "--model-dir", "m", "--out", "x"])


@pytest.fixture(scope="module")
def comparison(tmp_path_factory, mystran_exe):
    """(FE model, rows, histories, out folder) of a 0.1 s ideal 1 µm step on the three coarse plants."""
    from activemirror.fem_import.model import load_femodel
    from activemirror.fem_import.reference import build_reference_model
    from activemirror.studies.whatif.compare_plants import ComparisonSettings, compare_plants

    folder = tmp_path_factory.mktemp("coarse_model")
    fe = load_femodel(build_reference_model("coarse", out_dir=folder, figures=False))
    out = tmp_path_factory.mktemp("compare")
    settings = ComparisonSettings(steps=1, step_s=0.1, amplitude_m=STEP_M, ideal=True, n_modes=20)
    rows, histories = compare_plants(fe, folder, settings, out_dir=out)
    return fe, {r.plant: r for r in rows}, histories, out


@pytest.mark.mystran
@pytest.mark.slow
def test_frequencies_against_the_fe_modes(comparison):
    """The table's frequency errors, recomputed from the FE modes: the modal engine keeps the FE modes
    (exact), the FFRF system within 1 %, the Guyan path keeps the
    seven mirror piston modes (0.497–0.529 Hz) but misses the 1.67/1.77 Hz and higher modes of the parts without
    masters (study §5; test_modal_vs_exudyn), so its error is large and reported as such."""
    from activemirror.studies.whatif.compare_plants import elastic

    fe, rows, _, _ = comparison
    ref = fe.modes.frequencies_hz[fe.modes.frequencies_hz > 0.05][:20]
    assert ref.size == 20
    for r in rows.values():
        f = np.asarray(r.frequencies_hz)
        assert f.size == 20
        assert r.max_frequency_error == pytest.approx(np.max(np.abs(f / ref - 1)), rel=1e-12)
    assert rows["modal"].max_frequency_error < 1e-9
    assert rows["exudyn"].max_frequency_error < 0.01
    guyan = np.asarray(rows["guyan"].frequencies_hz)
    assert np.max(np.abs(guyan[:7] / ref[:7] - 1)) < 1e-3
    assert rows["guyan"].max_frequency_error > 1.0           # 1.67 Hz FE mode -> 5.68 Hz (ratio 3.4)
    np.testing.assert_allclose(elastic(fe.modes.frequencies_hz, 20), ref)


@pytest.mark.mystran
@pytest.mark.slow
def test_static_flexibility_against_the_influence_functions(comparison):
    """Each plant's static actuator flexibility equals K̄⁻¹ (MYSTRAN SOL 101 influence functions) within 1 %:
    all 186 columns for the modal engine and the Guyan path, columns 0, 40, 100 for the FFRF
    system. The modal engine is exact through the residual of eq. (26), the Guyan path through static
    condensation (eq. (41)), the FFRF system through its static attachment shapes."""
    _, rows, _, _ = comparison
    assert rows["modal"].static_columns == rows["guyan"].static_columns == 186 and rows["exudyn"].static_columns == 3
    assert rows["modal"].max_static_error < 1e-8
    assert rows["guyan"].max_static_error < 1e-2
    assert rows["exudyn"].max_static_error < 1e-2


@pytest.mark.mystran
@pytest.mark.slow
def test_end_of_step_precisions_agree(comparison):
    """|precision_p − precision_modal| ≤ max |x_p − x_modal| (exact: the precision is a max of |x − target| over
    samples and actuators), and that bound ≤ 2 % of the step for the FFRF system and the Guyan path.

    Measured (coarse): max |x − x_modal| = 0.29 % (FFRF), 0.78 % (Guyan) of the step; precisions 30.81 (modal),
    30.88 (FFRF), 29.90 nm (Guyan)."""
    _, rows, hist, _ = comparison
    modal = hist["modal"]
    assert np.abs(modal[-1] - STEP_M).max() < 0.1 * STEP_M     # the step completes: a meaningful comparison
    for p in ("guyan", "exudyn"):
        diff = np.abs(hist[p] - modal).max()
        assert diff <= 0.02 * STEP_M
        gap = abs(rows[p].end_of_step_precision_nm - rows["modal"].end_of_step_precision_nm) * 1e-9
        assert gap <= diff + 1e-12
    for r in rows.values():
        assert np.isfinite(r.los_all_nm) and r.los_end_nm <= r.los_all_nm + 1e-9
        assert r.cpu_per_simulated_s > 0


@pytest.mark.mystran
@pytest.mark.slow
def test_table_files_written(comparison):
    _, rows, _, out = comparison
    data = json.loads((out / "compare_plants.json").read_text())
    assert [r["plant"] for r in data["rows"]] == ["modal", "guyan", "exudyn"]
    for r in data["rows"]:
        assert r["end_of_step_precision_nm"] == rows[r["plant"]].end_of_step_precision_nm
    md = (out / "compare_plants.md").read_text()
    assert md.count("\n| exudyn |") == 1 and "| 20 |" in md
    assert not list(out.glob("*.tmp"))
