"""``activemirror demo`` command line: the model folder, reuse and FFRF step options reach the main job."""

import pytest

from activemirror.cli import main


def test_demo_options_reach_run_demo(tmp_path, monkeypatch, capsys):
    """--model-dir, --reuse-model and --ffrf-step-s are passed through unchanged (no model is built here)."""
    import activemirror.studies.demo as demo

    seen = {}

    def fake_run_demo(out_dir, **kwargs):
        seen.update(kwargs, out_dir=out_dir)
        return "| table |"

    monkeypatch.setattr(demo, "run_demo", fake_run_demo)
    rc = main(["demo", "--preset", "coarse", "--out", str(tmp_path / "out"), "--model-dir", str(tmp_path / "m"),
               "--reuse-model", "--ffrf-step-s", "0.5", "--no-progress"])
    assert rc == 0
    assert seen["model_dir"] == tmp_path / "m" and seen["reuse_model"] is True
    assert seen["ffrf_step_s"] == 0.5 and seen["preset"] == "coarse" and seen["progress"] is False
    assert "| table |" in capsys.readouterr().out


def test_demo_default_ffrf_step_is_the_documented_one(tmp_path, monkeypatch):
    import activemirror.studies.demo as demo

    seen = {}
    monkeypatch.setattr(demo, "run_demo", lambda out_dir, **kw: seen.update(kw) or "")
    assert main(["demo", "--out", str(tmp_path)]) == 0
    assert seen["ffrf_step_s"] == demo.FFRF_STEP_S and seen["model_dir"] is None and seen["reuse_model"] is False


@pytest.mark.parametrize("bad", ["0", "-0.1", "nan"])
def test_a_bad_ffrf_step_is_one_clear_line(tmp_path, capsys, bad):
    assert main(["demo", "--out", str(tmp_path), "--ffrf-step-s", bad]) != 0
    err = capsys.readouterr().err
    assert "--ffrf-step-s" in err and "positive" in err and "Traceback" not in err
