"""Closed loop on the coarse reference satellite (MYSTRAN-built, cached by deck hash)."""

import dataclasses

import numpy as np
import pytest

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.studies.engine import histories
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import Recorder
from activemirror.studies.engine.runner import run_closed_loop

pytestmark = pytest.mark.mystran


@pytest.fixture(scope="module")
def coarse(tmp_path_factory, coarse_model):
    path = coarse_model(tmp_path_factory.mktemp("coarse"))
    return load_femodel(path)


def test_ideal_step_with_true_stiffness_settles_within_200_nm(coarse):
    """Study §11: ±200 nm at the end of each step. With ideal sensors/actuators (no noise, no quantization)
    and K̄_I = K̄ (the static feedforward is exact, eq. (56)), the residual error is the transient only."""
    model = modal_model(coarse)
    flex = coarse.actuator_flexibility()
    stiffness = np.linalg.inv(0.5 * (flex + flex.T))
    preset = table2(4000)
    cfg = preset.config
    cfg = dataclasses.replace(cfg, sensor=dataclasses.replace(cfg.sensor, noise_std_m=0.0, bits=None),
                              actuator=dataclasses.replace(cfg.actuator, noise_std_n=0.0, bits=None))
    mirror = MirrorController(cfg, preset.dt_s, np.random.default_rng(0), coarse.actuators.group,
                              stiffness_n_per_m=stiffness)
    engine = ModalEngine(model)
    history = histories.random_shapes(np.random.default_rng(3), coarse.actuators.count, 1e-6, 2)
    rec = Recorder(engine.n_actuators, preset.dt_s, history.step_s, decimate=50, n_los=engine.n_los)
    run_closed_loop(engine, mirror, history, recorder=rec, progress=False)
    assert np.all(rec.step_metric("max_error_settled_m") < 200e-9), rec.step_metric("max_error_settled_m")
    # the end-of-step force is the static feedforward K̄ p_req (eq. (56)) to within the settled error
    end_of_first = rec.history("force_n")[int(round(history.step_s / preset.dt_s)) // 50 - 1]
    expected = stiffness @ history.positions_m[0]
    np.testing.assert_allclose(end_of_first, expected, atol=0.02 * np.abs(expected).max())
