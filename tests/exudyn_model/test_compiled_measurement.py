"""The compiled actuator-displacement kernel (exudyn_model.paths) against the numpy outputs of exudyn_model.system.

Reference: :meth:`ExudynSystem.actuator_displacement` with ``compiled_measurement = False`` — the exact
point positions p = R + A(x + Ψζ) of the mirror node and the coincident back-plane point, formed in numpy and
projected on the back-plane's body-fixed axis. The kernel evaluates the same formula in another order, so the
two agree to the round-off of the global positions (|p| ≈ 1 m: a few 1e-16 m), and closed-loop histories
driven by either agree to that level too (the loop is stable and linear in these increments).
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings

#: Round-off bound of a displacement formed from ~1 m global positions [m].
ROUND_OFF_M = 1e-14


@pytest.mark.parametrize("formulation", ["body", "cartesian"])
@pytest.mark.parametrize("rotation_parameters", ["EulerParameters", "Rxyz"])
def test_kernel_equals_the_numpy_outputs_at_a_turned_deformed_state(toy, toy_parts, formulation,
                                                                    rotation_parameters):
    split, comps, _ = toy_parts
    st = structure_from_components(toy.fe, split, comps, zeta=0.01)
    st = st.with_(actuators=st.actuators.with_(formulation=formulation))
    st = st.rotated(Rotation.from_rotvec([0.3, 0.2, 0.1]).as_matrix(), toy.fe.mass.center_of_mass)
    plant = ExudynPlant(st, SolverSettings(rotation_parameters=rotation_parameters),
                        angular_velocity=(0.02, -0.01, 0.03))
    plant.step(np.random.default_rng(4).normal(size=plant.n_actuators), np.zeros(3), 40 / 8000)
    sy = plant.system
    q = sy.q_total()
    compiled = sy.actuator_displacement(q)
    sy.compiled_measurement = False
    reference = sy.actuator_displacement(q)
    sy.compiled_measurement = True
    assert np.max(np.abs(reference)) > 1e-6                    # a real deformation, not the rest state
    assert np.max(np.abs(compiled - reference)) < ROUND_OFF_M


def _history(plant, toy, n_samples):
    preset = table2(4000)   # 4 kHz, delay ½ sample = one step of h = 1/8000 s
    mirror = MirrorController(preset.config, preset.dt_s, np.random.default_rng(3), np.zeros(plant.n_actuators, int),
                              stiffness_n_per_m=np.linalg.inv(toy.flexibility), group_masses_kg=[1.0])
    mirror.command(0.0, np.full(plant.n_actuators, 1e-7))
    seen = []
    plant.run_controlled(mirror, n_samples / 4000.0, on_sample=lambda t, y, c: seen.append(y.copy()))
    return np.array(seen)


def test_closed_loop_history_is_the_same_with_the_numpy_outputs(toy, toy_parts):
    split, comps, _ = toy_parts
    st = structure_from_components(toy.fe, split, comps, zeta=0.01)
    out = {flag: _history(ExudynPlant(st, SolverSettings(compiled_measurement=flag)), toy, 40)
           for flag in (False, True)}
    ref = out[False]
    assert np.max(np.abs(ref)) > 1e-8
    assert np.max(np.abs(out[True] - ref)) < ROUND_OFF_M


@pytest.mark.mystran
@pytest.mark.slow
def test_closed_loop_history_on_the_coarse_reference_model(coarse_cb_components):
    # the default FFRF system of the coarse reference model (interface-reduced bodies, body-fixed compiled paths,
    # h = 1/8000 s, Table 2's 4 kHz controller): 20 samples with the compiled and with the numpy outputs
    from activemirror.exudyn_model.interface import reduce_interfaces

    fe, prep, split, comps = coarse_cb_components
    st = reduce_interfaces(structure_from_components(prep.fe, split, comps, zeta=0.005))
    st = st.with_(actuators=st.actuators.with_(formulation="body"))

    class Toy:
        flexibility = fe.actuator_flexibility()

    out = {flag: _history(ExudynPlant(st, SolverSettings(compiled_measurement=flag)), Toy, 20)
           for flag in (False, True)}
    ref = out[False]
    assert np.max(np.abs(ref)) > 1e-9
    assert np.max(np.abs(out[True] - ref)) < 1e-6 * np.max(np.abs(ref))
