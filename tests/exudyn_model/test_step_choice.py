"""The FFRF plant's integrator step chosen by a measured accuracy check (:mod:`activemirror.exudyn_model.step_choice`).

Reference: the same open-loop random forcing (delay-split samples, study Fig. 4a) integrated with a sixteenth
of the step and converged Newton iterations; the Richardson estimate of the chosen step's error must match
the error against it, and the step halves when the tolerance asks for it (second order: a quarter of the
error).
"""

import numpy as np
import pytest

from activemirror.errors import ConfigError
from activemirror.exudyn_model.damping import system_damping
from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.exudyn_model.step_choice import _run, choose_step, steps_for

DT = 1 / 4000       # Table 2's control period [s]
TAU = DT / 2        # its half-sample delay


@pytest.fixture(scope="module")
def structure(toy, toy_parts):
    split, comps, _ = toy_parts
    st = structure_from_components(toy.fe, split, comps, los_grids=toy.los_grids, zeta=0.005)
    return system_damping(st, 0.005, cutoff_hz=300.0)


def test_candidate_steps_resolve_the_delay():
    assert steps_for(DT, 0.5) == pytest.approx(DT / 2)
    assert steps_for(DT, 0.25) == pytest.approx(DT / 4)
    assert steps_for(DT, 0.0) == pytest.approx(DT)
    with pytest.raises(ConfigError, match="delay_fraction"):
        steps_for(DT, 0.123456)


def test_the_estimate_is_the_error_against_a_sixteenth_of_the_step(structure):
    choice = choose_step(structure, DT, 0.5)
    h = choice.settings.step_s
    assert h == pytest.approx(DT / 2) and choice.settings.newton_tolerance is None
    rng = np.random.default_rng(0)      # choose_step's forcing (seed 0)
    forces = rng.normal(0.0, 0.01, (40, structure.actuators.n))
    torque = np.array([1e-3, 0.0, 0.0])
    ref = _run(structure, SolverSettings(step_s=h / 16, newton_tolerance=1e-5), forces, torque, DT, TAU)
    y = _run(structure, choice.settings, forces, torque, DT, TAU)
    true = np.abs(y - ref).max() / np.abs(ref).max()
    # measured: estimate 2.09e-3, error 2.05e-3 on the toy
    assert choice.errors[h] == pytest.approx(true, rel=0.2)
    assert true < choice.errors[h] * 1.2 < 0.02


def test_a_tighter_tolerance_halves_the_step(structure):
    loose = choose_step(structure, DT, 0.5)
    tight = choose_step(structure, DT, 0.5, tolerance=0.5 * loose.errors[DT / 2])
    assert tight.settings.step_s == pytest.approx(DT / 4)
    assert tight.errors[DT / 4] == pytest.approx(loose.errors[DT / 2] / 4, rel=0.3)   # second order


def test_halving_stops_where_the_difference_does_not_shrink(structure, monkeypatch):
    # a response whose step dependence is not second order (here: a fixed offset per step size, as modes the
    # steps do not resolve give): the estimate at h/2 is not below half the one at h, so h is kept
    import activemirror.exudyn_model.step_choice as sc

    offsets = {DT / 2: 0.10, DT / 4: 0.02, DT / 8: 0.08}

    def fake_run(structure_, settings, forces, torque, dt, tau):
        return np.ones((forces.shape[0], 3)) * (1.0 + offsets.get(settings.step_s, 0.0))

    monkeypatch.setattr(sc, "_run", fake_run)
    choice = sc.choose_step(structure, DT, 0.5, tolerance=0.01)
    assert choice.settings.step_s == pytest.approx(DT / 2)
    assert set(choice.errors) == {DT / 2, DT / 4}
