"""Compiled joints (exudyn_model.connectors.CompiledJoints) against Exudyn's own RigidBodySpringDamper connectors.

Reference: the same structure with ``compiled_joints = False`` — one ``ObjectConnectorRigidBodySpringDamper``
per joint on two rigid markers (3-node virtual triangles rigidly attached to the joint grid, notes §2.3/§4),
Exudyn's C++ and its analytic Jacobians. Both formulations agree to first order in the joint's relative motion;
they differ in second-order terms (Exudyn's marker rotation fit and rotation parameters against the linearised
elastic rotation and the skew part here), which for these 1e-8 … 1e-4 m deformations lie far below the
tolerances below.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings


@pytest.fixture(scope="module")
def damped(toy, toy_parts):
    """The toy satellite with joint dampers (D = 0.01 s · K), turned by 0.37 rad about its centre of mass."""
    split, comps, _ = toy_parts
    st = structure_from_components(toy.fe, split, comps, zeta=0.01)
    st = st.with_(joints=tuple(j.with_(damping=0.01 * np.asarray(j.stiffness)) for j in st.joints))
    return st.rotated(Rotation.from_rotvec([0.3, 0.2, 0.1]).as_matrix(), toy.fe.mass.center_of_mass)


def _run(structure, compiled, rotation_parameters="EulerParameters"):
    plant = ExudynPlant(structure, SolverSettings(compiled_joints=compiled, rotation_parameters=rotation_parameters),
                        angular_velocity=(0.05, -0.02, 0.1))
    u = np.linspace(-1.0, 1.0, plant.n_actuators)
    ys = []
    for _ in range(20):
        plant.step(u, np.array([0.1, 0.0, -0.2]), 2 / 8000)
        ys.append(plant.measure().actuator_displacement)
    return plant, np.array(ys)


@pytest.mark.parametrize("rotation_parameters", ["EulerParameters", "Rxyz"])
def test_histories_and_energy_equal_exudyn_connectors(damped, rotation_parameters):
    # turned, spinning (0.1 rad/s), damped, actuator forces and a bus torque: 40 steps of h = 1/8000 s
    ref_plant, ref = _run(damped, False, rotation_parameters)
    plant, ys = _run(damped, True, rotation_parameters)
    assert all(o is None for o in plant.system.joint_objects) and len(plant.system.joints.indices) == 3
    assert np.max(np.abs(ref)) > 1e-4
    assert np.max(np.abs(ys - ref)) < 1e-7 * np.max(np.abs(ref))
    kin, pot = plant.mechanical_energy()
    kin_ref, pot_ref = ref_plant.mechanical_energy()
    assert abs(kin / kin_ref - 1) < 1e-9 and abs(pot / pot_ref - 1) < 1e-6


def test_linearized_frequencies_equal_exudyn_connectors(toy, toy_parts):
    split, comps, _ = toy_parts
    st = structure_from_components(toy.fe, split, comps, zeta=0.01)
    f = {flag: ExudynPlant(st, SolverSettings(compiled_joints=flag)).eigenfrequencies_hz(30)[0] for flag in (False, True)}
    assert np.all(f[True][:6] < 0.05)                                            # six rigid-body modes
    # the user-function Jacobian is numerical (Exudyn's connector Jacobian analytic)
    assert np.max(np.abs(f[True][6:] / f[False][6:] - 1)) < 1e-5


def test_joints_with_node_patches_stay_exudyn_connectors(toy, toy_parts):
    from activemirror.exudyn_model.system import hinge_patches

    split, comps, _ = toy_parts
    st = structure_from_components(toy.fe, split, comps, zeta=0.01)
    patched = hinge_patches(st, kinds=("interface",), names=())
    plant = ExudynPlant(patched, SolverSettings())
    has_patch = [bool(j.patch_a or j.patch_b) for j in patched.joints]
    assert any(has_patch)
    assert [o is None for o in plant.system.joint_objects] == [not p for p in has_patch]


@pytest.mark.mystran
@pytest.mark.slow
def test_coarse_reference_model_equals_exudyn_connectors(coarse_cb_components):
    """The default FFRF system of the coarse reference model (interface-reduced bodies, body-fixed compiled paths,
    41 joints, all without node patches, so all compiled), h = 1/8000 s, Table 2's 4 kHz controller, 20 samples:
    compiled joints against Exudyn's connectors (same structure, ``compiled_joints = False``) and both against
    MYSTRAN SOL 103 of the full coarse model (first 30 elastic within 1 %, the requirement)."""
    from activemirror.control.mirror import MirrorController
    from activemirror.control.presets import table2
    from activemirror.exudyn_model.interface import reduce_interfaces
    from activemirror.exudyn_model.plant import linearized_modes

    fe, prep, split, comps = coarse_cb_components
    st = reduce_interfaces(structure_from_components(prep.fe, split, comps, zeta=0.005))
    st = st.with_(actuators=st.actuators.with_(formulation="body"))
    flex = fe.actuator_flexibility()
    out = {}
    for flag in (False, True):
        plant = ExudynPlant(st, SolverSettings(compiled_joints=flag))
        w2, _ = linearized_modes(plant.exu, plant.mbs, plant.stepper.simulation_settings, 40)
        preset = table2(4000)
        mirror = MirrorController(preset.config, preset.dt_s, np.random.default_rng(3),
                                  np.zeros(plant.n_actuators, int), stiffness_n_per_m=np.linalg.inv(flex),
                                  group_masses_kg=[1.0])
        mirror.command(0.0, np.full(plant.n_actuators, 1e-7))
        seen = []
        plant.run_controlled(mirror, 20 / 4000.0, on_sample=lambda t, y, c, seen=seen: seen.append(y.copy()))
        out[flag] = np.sqrt(np.abs(w2)) / (2 * np.pi), np.array(seen)
    assert len(plant.system.joints.indices) == len(st.joints) == 41
    (f_ref, y_ref), (f, y) = out[False], out[True]
    assert np.max(np.abs(y_ref)) > 1e-9
    assert np.max(np.abs(y - y_ref)) < 1e-5 * np.max(np.abs(y_ref))
    # numerical Jacobian of the user function (Exudyn's connector Jacobian analytic)
    assert np.max(np.abs(f[6:36] / f_ref[6:36] - 1)) < 1e-4
    full = fe.modes.frequencies_hz[6:36]                                          # MYSTRAN SOL 103, full model
    assert np.max(np.abs(f[6:36] / full - 1)) < 0.01


def test_state_views_equal_the_lists_exudyn_passes(damped, monkeypatch):
    """paths.STATE_VIEWS: the compiled path and joint objects read their coordinates from Exudyn's current state
    instead of the lists passed to the user function. Reference: the lists (STATE_VIEWS = False), i.e. Exudyn's own
    object coordinates. The residuals and every column of Exudyn's numerical Jacobian (stiffness and damping) are
    evaluated at the current state, so histories and Jacobians are the same bit for bit."""
    from activemirror.exudyn_model import paths
    from activemirror.exudyn_model.plant import linearized_damping, linearized_system

    out = {}
    for flag in (False, True):
        monkeypatch.setattr(paths, "STATE_VIEWS", flag)
        plant, ys = _run(damped, True)
        fresh = ExudynPlant(damped, SolverSettings())
        s = fresh.stepper.simulation_settings
        out[flag] = ys, plant.system.q_total(), linearized_system(fresh.exu, fresh.mbs, s)[1], \
            linearized_damping(fresh.exu, fresh.mbs, s)
    for a, b in zip(out[False], out[True], strict=True):
        assert np.array_equal(a, b)
    assert np.max(np.abs(out[True][0])) > 1e-4 and np.max(np.abs(out[True][3])) > 0
