"""The study's controllers (:func:`activemirror.studies.setup.study.make_controllers`): the command and feedforward-force
shaping lasts half the command step (study §7: "The feedforward forces and commanded positions are pre-shaped
with geometric filters, both at 4 Hz frequencies, i.e. half of command step time", for Table 2's 2 Hz command
steps), so 1 Hz command steps (Table 2's 1600 Hz column) get 2 Hz shaping; 2 Hz steps stay exactly Table 2."""

import dataclasses
import logging
from types import SimpleNamespace

import numpy as np
import pytest

from activemirror.control.presets import reference_groups, table2
from activemirror.studies.setup.config import ControllerConfig
from activemirror.studies.setup.study import make_controllers

GROUPS = reference_groups()


def _stand_in_model():
    """The two things make_controllers reads of an FE model: actuator groups and the flexibility K̄⁻¹."""
    return SimpleNamespace(actuators=SimpleNamespace(group=GROUPS), actuator_flexibility=lambda: 1e-3 * np.eye(186))


@pytest.mark.parametrize("step_s", [0.5, 1.0])
def test_shaping_lasts_half_the_command_step(step_s):
    """§7: the shaped request reaches the commanded position exactly half a command step after the command, the
    force shaping the same; measured on the controller's own shapers, not on the configured frequency."""
    mirror, _ = make_controllers(ControllerConfig(attitude=False), _stand_in_model(), step_s)
    target = np.full(GROUPS.size, 1e-6)
    half = round(step_s / 2 / mirror.dt)   # samples in half a step
    for shaper in (mirror.command_shaper, mirror.force_shaper):
        shaper.restart(0.0, target)
        before = shaper.evaluate((half - 1) * mirror.dt)[0]
        assert np.all(before < target) and np.all(before > 0.999 * target)   # still rising one sample before
        np.testing.assert_array_equal(shaper.evaluate(half * mirror.dt)[0], target)   # settled at step/2


def test_two_hz_steps_are_table2_and_one_hz_steps_only_change_the_shaping(caplog):
    """With the default study controller, 0.5 s steps give exactly Table 2's 4000 Hz column (4 Hz shaping: what
    the study code built before the shaping followed the step); 1 s steps differ from it in the shaping (2 Hz) and
    the command period only. No "lasts … longer than" warning for a short step (before: "command_shaping lasts
    0.25 s" logged for a 0.1 s step). An explicit shaping frequency (argument or controller.shaping_hz) wins."""
    fe = _stand_in_model()
    column = table2(4000).config
    assert make_controllers(ControllerConfig(attitude=False), fe, 0.5)[0].config == column
    one = make_controllers(ControllerConfig(attitude=False), fe, 1.0)[0].config
    shaping = dataclasses.replace(column.command_shaping, frequency_hz=2.0)
    assert one == dataclasses.replace(column, command_shaping=shaping, force_shaping=shaping,
                                      static_feedforward=dataclasses.replace(column.static_feedforward,
                                                                             command_period_s=1.0))
    with caplog.at_level(logging.WARNING, logger="activemirror.control.mirror"):
        short = make_controllers(ControllerConfig(attitude=False), fe, 0.1)[0]
    assert short.config.command_shaping.frequency_hz == 20.0 and "lasts" not in caplog.text
    assert make_controllers(ControllerConfig(attitude=False), fe, 1.0, shaping_hz=4.0)[0].config.force_shaping \
        == column.force_shaping
    pinned = ControllerConfig(attitude=False, shaping_hz=4.0)
    assert make_controllers(pinned, fe, 1.0)[0].config.command_shaping == column.command_shaping


def test_table2_1600_hz_column_shapes_its_1_hz_steps_at_2_hz():
    """Table 2's 1600 Hz column commands at 1 Hz: half its 1 s step is 0.5 s, a 2 Hz profile (§7 rule)."""
    c = table2(1600).config
    assert (c.command_shaping.frequency_hz, c.force_shaping.frequency_hz) == (2.0, 2.0)
    assert c.static_feedforward.command_period_s == 1.0
    assert table2(4000).config.command_shaping.frequency_hz == table2(2800).config.command_shaping.frequency_hz == 4.0


@pytest.mark.mystran
def test_two_hz_step_history_on_coarse_equals_the_table2_controller(tmp_path, coarse_model):
    """A 0.5 s random ±1 µm command step on the coarse reference model (modal engine): the history with the
    study's controller equals, bit for bit, that with Table 2's 4000 Hz column built directly."""
    from activemirror.control.mirror import MirrorController
    from activemirror.fem_import.model import load_femodel
    from activemirror.studies.engine.runner import run_closed_loop
    from activemirror.studies.setup.config import HistoryConfig, ReductionConfig
    from activemirror.studies.setup.study import make_history, make_plant

    fe = load_femodel(coarse_model(tmp_path))
    history = make_history(HistoryConfig(kind="random", amplitude_m=1e-6, steps=1, step_s=0.5, seed=1), fe)
    study_mirror, _ = make_controllers(ControllerConfig(attitude=False, seed=5), fe, history.step_s)
    p = table2(4000)
    flex = fe.actuator_flexibility()
    direct = MirrorController(p.config, p.dt_s, np.random.default_rng(5), fe.actuators.group,
                              stiffness_n_per_m=np.linalg.inv(0.5 * (flex + flex.T)))
    runs = [run_closed_loop(make_plant("modal", fe, ReductionConfig(), tmp_path), m, history, progress=False)
            for m in (study_mirror, direct)]
    for name in ("displacement_m", "force_n", "requested_m", "static_n"):
        np.testing.assert_array_equal(runs[0].history(name), runs[1].history(name))
    assert np.abs(runs[0].history("requested_m")).max() > 0   # the step was commanded
