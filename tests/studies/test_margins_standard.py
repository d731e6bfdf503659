"""The margins of the study's mirror loop on the standard reference model, when one is built.

The folder of a built standard model (its ``femodel.h5``) is named by the environment variable
``ACTIVEMIRROR_STANDARD_MODEL`` (a model folder as the campaign and ``activemirror demo`` build); it is only
read. Without it the test is skipped: building the standard model takes far longer
than a test should.

* The Nyquist verdict (winding of det(I + L) over the frequency grid, from the frequency response alone) equals
  the verdict of the closed-loop eigenvalues, ``max |z| < 1``, for the study's design (sim01_step, Table 2 at
  4 kHz, the modes above 300 Hz as static flexibility) and for the same design with its gains raised forty-fold,
  which both see as unstable (as on the coarse model, test_margins_study).
"""

import os
from pathlib import Path

import numpy as np
import pytest

from activemirror.control.analysis import closed_loop_eigenvalues, scale_pd2
from activemirror.control.loopsplit import loop_response, loop_split
from activemirror.control.margins import (
    frequency_grid,
    nyquist_winding,
    open_loop_unstable_poles,
    winding_grid,
)
from activemirror.fem_import.model import FEMODEL_FILE, load_femodel
from activemirror.studies.design.margins import MarginSettings, actuator_groups, analyse, study_loop
from activemirror.studies.setup.catalogue import reference_study_files
from activemirror.studies.setup.config import apply_overrides, load_study_file

pytestmark = pytest.mark.slow

ENV = "ACTIVEMIRROR_STANDARD_MODEL"
CUTOFF_HZ = 300.0


@pytest.fixture(scope="module")
def standard_loop():
    folder = os.environ.get(ENV)
    if not folder:
        pytest.skip(f"{ENV} is not set: name the folder of a built standard reference model (its {FEMODEL_FILE}) "
                    "to check the margins' stability verdict on it")
    path = Path(folder) / FEMODEL_FILE
    if not path.is_file():
        pytest.fail(f"{ENV}={folder}: no {FEMODEL_FILE} there (expected a built standard reference model folder)")
    fe = load_femodel(path)
    step = next(p for p in reference_study_files() if p.stem == "sim01_step")
    study = apply_overrides(load_study_file(step).variants[0][1], {"model.preset": "standard"})
    return fe, study_loop(study, fe, cutoff_hz=CUTOFF_HZ)


def test_margins_verdict_equals_the_eigenvalues_on_the_standard_model(standard_loop):
    fe, loop = standard_loop
    assert fe.actuators.count == 186  # the study's actuators (§2)
    report = analyse(loop, actuator_groups(fe), MarginSettings(n_base=200, per_mode=2, poles=4, cutoff_hz=CUTOFF_HZ))
    assert report.loop.open_loop_on_circle == 0 and abs(report.loop.winding - round(report.loop.winding)) < 1e-6
    assert report.eigen_stable is not None and report.nyquist_stable == report.eigen_stable


def test_raised_gains_are_unstable_for_both_verdicts_on_the_standard_model(standard_loop):
    _, loop = standard_loop
    config = scale_pd2(loop.config, 40.0)
    split = loop_split(loop.plant, config, loop.dt, stiffness_n_per_m=loop.stiffness_n_per_m)
    eye = np.eye(split.n_actuators)

    def det_at(w, chunk=48):  # in batches: the responses of thousands of frequencies at once would not fit
        return np.concatenate([np.linalg.det(eye + loop_response(split, w[i:i + chunk]))
                               for i in range(0, w.size, chunk)])

    turns = nyquist_winding(det_at, winding_grid(split, frequency_grid(split, 200, per_mode=2)))
    outside, on = open_loop_unstable_poles(split)
    assert on == 0 and abs(turns - round(turns)) < 1e-6
    radius = np.abs(closed_loop_eigenvalues(loop.plant, config, loop.dt,
                                            stiffness_n_per_m=loop.stiffness_n_per_m)).max()
    assert radius > 1.0 and round(turns) != outside  # both verdicts: unstable
