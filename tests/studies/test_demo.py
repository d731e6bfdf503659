"""The main job (``activemirror demo``) on the coarse reference model, with the Exudyn FFRF step."""

import json

import numpy as np
import pytest

from activemirror.studies.engine.recorder import read_results

pytestmark = [pytest.mark.mystran, pytest.mark.slow]


def test_demo_runs_the_ffrf_step_beside_the_modal_engine(tmp_path, mystran_exe):
    """The summary has the modal step, the random history, and the short step on the modal engine and on the
    FFRF system (20 ms here to keep the test short); the FFRF row's |FFRF − modal| column is the largest
    difference of the two saved actuator histories (recomputed here from the HDF5 files)."""
    from activemirror.studies.demo import run_demo

    out = tmp_path / "demo"
    table = run_demo(out, preset="coarse", random_steps=1, progress=False, ffrf_step_s=0.02)
    rows = {r["case"]: r for r in json.loads((out / "summary.json").read_text())}
    assert set(rows) == {"step", "random_2um", "step_0.02s", "step_0.02s_exudyn"}
    assert "step_0.02s_exudyn" in table and "max |FFRF - modal| [nm]" in table
    modal = read_results(out / "results" / "step_0.02s.h5")
    ffrf = read_results(out / "results" / "step_0.02s_exudyn.h5")
    assert ffrf["attrs"]["plant"] == "exudyn" and ffrf["attrs"]["shaping_hz"] == 100.0
    diff = np.abs(ffrf["history"]["displacement_m"] - modal["history"]["displacement_m"]).max()
    assert rows["step_0.02s_exudyn"]["max |FFRF - modal| [nm]"] == pytest.approx(diff * 1e9)
    # both plants move every actuator most of the way within the 20 ms step;
    # the plant-only agreement (ideal sensors) is tests/studies/test_modal_vs_exudyn.py
    for res in (modal, ffrf):
        assert np.all(res["history"]["displacement_m"][-1] > 0.5e-6)
    assert (out / "figures" / "step_0.02s_exudyn_response.png").is_file()
    assert set(json.loads((out / "timings.json").read_text())) >= {"model_s", "step_s", "ffrf_step_s"}
