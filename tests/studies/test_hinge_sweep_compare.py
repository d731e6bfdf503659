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
