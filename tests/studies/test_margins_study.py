"""The margins of a study's mirror loop on the coarse reference model (MYSTRAN cached).

* The Nyquist verdict (winding of det(I + L), from the frequency response alone) equals the verdict of the
  closed-loop eigenvalues for the study's design and for the same design with gains raised until it is
  unstable.
* The cut loop closes to the eigenvalues of ``analysis.closed_loop`` on the whole model.
* ``activemirror margins`` writes its table, JSON and figures; the verdicts in them agree.
"""

import json

import numpy as np
import pytest

from activemirror.cli import main
from activemirror.control.analysis import closed_loop_eigenvalues, scale_pd2
from activemirror.control.loopsplit import loop_response, loop_split
from activemirror.control.margins import (
    frequency_grid,
    nyquist_winding,
    open_loop_unstable_poles,
    winding_grid,
)
from activemirror.fem_import.model import load_femodel
from activemirror.studies.design.margins import study_loop
from activemirror.studies.setup.catalogue import reference_study_files
from activemirror.studies.setup.config import apply_overrides, load_study_file

pytestmark = [pytest.mark.slow, pytest.mark.mystran]


@pytest.fixture(scope="module")
def coarse(tmp_path_factory, coarse_model):
    out = tmp_path_factory.mktemp("margins_models")
    fe = load_femodel(coarse_model(out / "model-coarse"))
    step = next(p for p in reference_study_files() if p.stem == "sim01_step")
    study = apply_overrides(load_study_file(step).variants[0][1], {"model.preset": "coarse"})
    return fe, study, out, step


@pytest.mark.parametrize("scale", [1.0, 40.0])
def test_nyquist_verdict_equals_the_eigenvalues_on_the_coarse_model(coarse, scale):
    fe, study, _, _ = coarse
    loop = study_loop(study, fe)
    config = scale_pd2(loop.config, scale)
    split = loop_split(loop.plant, config, loop.dt)
    n = split.n_actuators
    turns = nyquist_winding(lambda w: np.linalg.det(np.eye(n) + loop_response(split, w)),
                            winding_grid(split, frequency_grid(split, 300, per_mode=5)))
    outside, on = open_loop_unstable_poles(split)
    assert on == 0 and abs(turns - round(turns)) < 1e-6
    radius = np.abs(closed_loop_eigenvalues(loop.plant, config, loop.dt)).max()
    assert (round(turns) == outside) == (radius < 1.0)
    if scale == 40.0:
        assert radius > 1.0  # the raised gains make an unstable loop: both verdicts see it


def test_margins_command_writes_agreeing_verdicts(coarse, tmp_path):
    _, _, models, step = coarse
    out = tmp_path / "margins"
    assert main(["margins", str(step), "--preset", "coarse", "--model-dir", str(models), "--out", str(out),
                 "--frequencies", "60", "--poles", "4"]) == 0
    data = json.loads((out / "margins.json").read_text())
    assert data["nyquist"]["stable"] == data["eigenvalues"]["stable"] is True
    assert len(data["groups"]) == 7 and len(data["least_damped_poles"]) == 4
    assert all((out / f"margins_{k}.png").stat().st_size > 1000 for k in ("sigma", "nyquist", "bode"))
    assert "| whole loop | 186 |" in (out / "margins.md").read_text()
