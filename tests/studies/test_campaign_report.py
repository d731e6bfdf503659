"""The campaign report (studies.report) states what a reader needs beside the numbers: an unstable loop that was
not simulated reads as such in the statements table and in its study's section, and each case's notes (the gains
run, the sensor range left) are printed under its table."""

import json
from pathlib import Path

from activemirror.studies.campaign.cases import CaseOutcome, StudyOutcome, evaluate_check
from activemirror.studies.campaign.report import load_verdicts, verdict_for, write_report
from activemirror.studies.setup.config import Check

LOOP_NOTE = "Fig. 40 loop at 10000 Hz, 3 sub-steps: gains x 2.5, max|z| = 1.00114 at 359 Hz (unstable)"


def _outcomes():
    unstable = CaseOutcome("level_3", "sim09_level_3", "unstable", {"stiffness_frobenius_pct": 0.4},
                           error=f"{LOOP_NOTE}; the Fig. 40 run was skipped", notes=LOOP_NOTE)
    fine = CaseOutcome("baseline", "sim01_baseline", "ok", {"max_error_end_nm": 120.0},
                       notes="gains: Table 2 at 4 kHz; sensor range never left")
    limit = Check(claim="reaches ±200 nm", metric="max_error_end_nm", source="§11 simulation 9", variant="level_3",
                  max=200.0)
    step = Check(claim="±200 nm", metric="max_error_end_nm", source="§11 simulation 1", variant="baseline", max=200.0)
    checks9 = ((limit, *evaluate_check(limit, {"level_3": unstable.metrics}, "level_3")),)
    checks1 = ((step, *evaluate_check(step, {"baseline": fine.metrics}, "baseline")),)
    return [StudyOutcome("sim09", "Fig. 40", "§11", (unstable,), checks9),
            StudyOutcome("sim01", "step", "§11", (fine,), checks1)]


def test_unstable_loop_and_case_notes_reach_the_report(tmp_path):
    outcomes = _outcomes()
    assert outcomes[0].checks[0][-1] is None  # no metric: the check cannot be judged (independent of the report)
    assert outcomes[1].checks[0][-1] is True  # 120 nm <= 200 nm
    text = write_report(tmp_path, outcomes, settings={"engine": "modal"}, not_yet={}, wall_s=1.0).read_text()
    row9 = next(line for line in text.splitlines() if line.startswith("| sim09 | level_3 |"))
    assert "not simulated: the loop is unstable" in row9 and row9.endswith("| n/a (unstable loop) | – |")
    row1 = next(line for line in text.splitlines() if line.startswith("| sim01 | baseline |"))
    assert row1.endswith("| **yes** | – |")
    assert f"**sim09_level_3 unstable:** {LOOP_NOTE}; the Fig. 40 run was skipped" in text
    assert "*sim01_baseline:* gains: Table 2 at 4 kHz; sensor range never left" in text
    assert "agree 1, disagree 0, not available 1" in text
    data = json.loads((tmp_path / "campaign.json").read_text())
    assert data["studies"][0]["cases"][0]["notes"] == LOOP_NOTE


def test_a_disagreement_links_the_section_of_the_validation_page_that_explains_it(tmp_path):
    verdicts = load_verdicts()
    ids = [v["id"] for v in verdicts]
    assert len(ids) == len(set(ids))
    claim = "the dynamic feedforward improves the transient: earlier settling within ±200 nm"
    assert verdict_for("sim08_dynamic_feedforward", claim, verdicts)["id"] == "sim08-settling"
    check = Check(claim=claim, metric="settle_fraction_max", source="§11, Fig. 38", variant="with_dynamic",
                  relation="<", other_metric="settle_fraction_max", other_variant="without_dynamic")
    metrics = {"with_dynamic": {"settle_fraction_max": 0.4385}, "without_dynamic": {"settle_fraction_max": 0.4385}}
    outcome = StudyOutcome("sim08_dynamic_feedforward", "sim08", "§11", (), ((check, *evaluate_check(
        check, metrics, "with_dynamic")),))
    text = write_report(tmp_path, [outcome], settings={}, not_yet={}, wall_s=1.0).read_text()
    row = next(line for line in text.splitlines() if line.startswith("| sim08_dynamic_feedforward |"))
    assert row.endswith("| **no** | [Simulation 8: the dynamic feedforward and the settle fraction]"
                        "(docs/validation/campaign.md#sim08-settling) |")
    # the page has every section the report links to
    page = (Path(__file__).resolve().parents[2] / "docs" / "validation" / "campaign.md").read_text()
    assert all(f'<a id="{i}"></a>' in page for i in ids)
