"""Python user forces computed once per step in the linear Newton mode (:mod:`activemirror.exudyn_model.residual_reuse`).

Reference: the same plant with every evaluation computing its user forces (``reuse_user_forces = False``), and
the same plant whose second evaluation of each step returns other values: Exudyn's result of a step in the
linear mode does not depend on that evaluation, so all three runs agree bit for bit. The model is the
Exudyn tests' toy satellite with the system modal damper, its actuator paths and joints compiled.
"""

import numpy as np
import pytest

from activemirror.exudyn_model import modal_damper, paths
from activemirror.exudyn_model.damping import system_damping
from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings

DT = 1 / 4000       # Table 2's control period [s]
SAMPLES = 60


@pytest.fixture(scope="module")
def structure(toy, toy_parts):
    split, comps, _ = toy_parts
    st = structure_from_components(toy.fe, split, comps, los_grids=toy.los_grids, zeta=0.005)
    return system_damping(st, 0.005, cutoff_hz=300.0)


def _run(structure, reuse, newton_tolerance=None):
    """(outputs per sample, user-force computations per step after the first sample)."""
    plant = ExudynPlant(structure, SolverSettings(step_s=DT / 2, newton_tolerance=newton_tolerance,
                                                  reuse_user_forces=reuse))
    n = plant.n_actuators
    rng = np.random.default_rng(4)
    held, out = np.zeros(n), []
    calls = [0]
    damper_force, path_force = modal_damper.ModalDamper.force, paths._Group.user_force

    def counted(f):
        def g(self, q, q_t):
            calls[0] += 1
            return f(self, q, q_t)
        return g

    try:
        for k in range(SAMPLES):
            if k == 1:       # after the first sample, which holds the Jacobian
                modal_damper.ModalDamper.force = counted(damper_force)
                paths._Group.user_force = counted(path_force)
            force = rng.normal(0.0, 0.01, n)        # the §7 actuator noise scale [N]
            plant.step_split(held, force, np.array([1e-3, 0.0, 0.0]), DT / 2, DT)
            held = force
            m = plant.measure()
            out.append(np.r_[m.actuator_displacement, m.attitude, m.los_points.ravel()])
    finally:
        modal_damper.ModalDamper.force, paths._Group.user_force = damper_force, path_force
    objects = len(plant.system.paths.groups) + 1
    return np.array(out), calls[0] / (2 * (SAMPLES - 1)) / objects, plant


def test_the_reused_forces_give_the_same_run_bit_for_bit(structure):
    every, per_step_every, _ = _run(structure, reuse=False)
    once, per_step_once, plant = _run(structure, reuse=True)
    assert plant.stepper.reuse is not None and len(plant.stepper.reuse.objects) >= 2
    assert np.abs(every).max() > 0
    np.testing.assert_array_equal(once, every)
    assert per_step_every == pytest.approx(2.0)    # Exudyn evaluates the residual twice per step
    assert per_step_once == pytest.approx(1.0)
    assert plant.stepper.jacobian_count() == 1


def test_the_second_evaluation_is_not_used_in_the_linear_mode(structure):
    # what the reuse rests on: other values at every later evaluation of a step (same time t) of the damper's
    # and the paths' user forces leave the run unchanged, after the first sample (its first step computes the
    # Jacobian, whose numerical differentiation evaluates the paths at the same t)
    every, _, _ = _run(structure, reuse=False)
    plant = ExudynPlant(structure, SolverSettings(step_s=DT / 2, newton_tolerance=None, reuse_user_forces=False))
    mbs = plant.mbs
    objects = [i for i in range(mbs.systemData.NumberOfObjects()) if mbs.GetObject(i).get("objectType") == "GenericODE2"
               and isinstance(mbs.GetObjectParameter(i, "forceUserFunction"), dict)]
    assert len(objects) >= 2

    armed = [False]

    def later_wrong(function):
        last_t = [None]

        def force(mbs_, t, item, q, q_t):
            f = np.asarray(function(mbs_, t, item, q, q_t))
            repeated = last_t[0] == t
            last_t[0] = t
            return f + 1.0 if repeated and armed[0] else f
        return force

    for i in objects:
        mbs.SetObjectParameter(i, "forceUserFunction", later_wrong(mbs.GetObjectParameter(i, "forceUserFunction")["function"]))
    n = plant.n_actuators
    rng = np.random.default_rng(4)
    held, out = np.zeros(n), []
    for k in range(SAMPLES):
        armed[0] = k > 0
        force = rng.normal(0.0, 0.01, n)
        plant.step_split(held, force, np.array([1e-3, 0.0, 0.0]), DT / 2, DT)
        held = force
        m = plant.measure()
        out.append(np.r_[m.actuator_displacement, m.attitude, m.los_points.ravel()])
    np.testing.assert_array_equal(np.array(out), every)


def test_the_converged_iteration_computes_every_evaluation(structure):
    plant = ExudynPlant(structure, SolverSettings(step_s=DT / 2))
    assert plant.stepper.reuse is None
