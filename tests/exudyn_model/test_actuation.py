"""Actuator forces and paths without one Exudyn call per actuator (exudyn_model.actuation, exudyn_model.paths)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from activemirror.errors import ConfigError
from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings


@pytest.fixture(scope="module")
def turned(toy, toy_parts):
    """The toy satellite with body-fixed actuator paths, turned by 0.37 rad about its centre of mass."""
    split, comps, _ = toy_parts
    base = structure_from_components(toy.fe, split, comps, zeta=0.01)
    body = base.with_(actuators=base.actuators.with_(formulation="body"))
    return body.rotated(Rotation.from_rotvec([0.3, 0.2, 0.1]).as_matrix(), toy.fe.mass.center_of_mass)


@pytest.mark.parametrize("rotation_parameters", ["EulerParameters", "Rxyz"])
def test_generalized_forces_are_the_virtual_work_gradient(turned, rotation_parameters):
    # reference: Q = ∂W/∂q by central differences of W(q) = Σ F_i·(p_mirror,i(q) − p_node,i(q)) with the
    # global forces F_i held (p_node the reaction node, act_n), p from the exact point positions p = R + A(x + Ψζ),
    # at a turned and deformed state (20 steps under random forces)
    plant = ExudynPlant(turned, SolverSettings(rotation_parameters=rotation_parameters, actuator_paths="connectors"))
    u = np.random.default_rng(1).normal(size=plant.n_actuators)
    plant.step(u, np.zeros(3), 20 / 8000)
    sy, loads = plant.system, plant._loads
    q = sy.q_total()
    ltg = np.asarray(plant.mbs.systemData.GetObjectLTGODE2(loads.obj))
    (mb, bb), (idx, axis_local) = next(iter(sy._out["act_groups"].items()))
    assert idx.size == plant.n_actuators
    _, a = sy.frames(q)
    f = (axis_local * u[idx, None]) @ a[bb].T

    def work(qq):
        r, aa = sy.frames(qq)
        return np.sum(f * (sy._points(f"act_m{mb}_{bb}", qq, r, aa) - sy._points(f"act_n{mb}_{bb}", qq, r, aa)))

    step = 1e-7
    ref = np.array([(work(q + step * e) - work(q - step * e)) / (2 * step) for e in np.eye(q.size)])
    for computed in (loads.generalized_force(q, u), loads.generalized_force_numpy(q, u)):
        full = np.zeros(q.size)
        full[ltg] = computed
        assert np.max(np.abs(full - ref)) < 1e-7 * np.max(np.abs(ref))
    assert np.all(ref[np.setdiff1d(np.arange(q.size), ltg)] == 0.0)      # nothing outside the object


def test_vector_input_matches_the_spring_offset_input(turned):
    # cross-check of two Exudyn formulations of the same force pairs: per-step spring offsets (force evaluated
    # by the connector in every residual) against the held generalized forces updated every 4 kHz sample
    u = np.linspace(-1.0, 1.0, turned.actuators.n)
    out = {}
    for inp in ("offset", "vector"):
        plant = ExudynPlant(turned, SolverSettings(actuator_paths="connectors", actuator_input=inp))
        for _ in range(20):
            plant.step(u, np.zeros(3), 2 / 8000)
        out[inp] = plant.measure().actuator_displacement
    assert np.max(np.abs(out["vector"] - out["offset"])) < 1e-5 * np.max(np.abs(out["offset"]))


@pytest.mark.parametrize(("paths", "expected"), [("connectors", ["forceVector"]), ("kernel", [])])
def test_one_exudyn_call_per_force_update(turned, paths, expected):
    plant = ExudynPlant(turned, SolverSettings(actuator_paths=paths))
    calls = []

    class Counting:   # records the parameter writes of the plant's system
        def __init__(self, mbs):
            self._mbs = mbs

        def SetObjectParameter(self, *args):
            calls.append(args[1])
            return self._mbs.SetObjectParameter(*args)

        def __getattr__(self, name):
            return getattr(self._mbs, name)

    plant.system.mbs = Counting(plant.system.mbs)
    plant._set_force(np.linspace(0.1, 1.0, plant.n_actuators))
    assert calls == expected      # compiled paths read the force array: no call at all


def test_bad_actuator_settings_are_refused():
    with pytest.raises(ConfigError, match="actuator_input"):
        SolverSettings(actuator_input="loads")
    with pytest.raises(ConfigError, match="rigid_marker_nodes"):
        SolverSettings(rigid_marker_nodes=4)
    with pytest.raises(ConfigError, match="actuator_paths"):
        SolverSettings(actuator_paths="springs")


@pytest.mark.parametrize("nodes", [3, 6])
def test_triangle_and_triad_markers_give_the_craig_bampton_frequencies(toy, toy_parts, nodes):
    # body-fixed actuator paths and joints on 3-node (triangle) or 6-node (triad) virtual-node markers;
    # reference: scipy eigenvalues of the same Craig-Bampton bodies assembled with the FE connectors
    split, comps, asm = toy_parts
    st = structure_from_components(toy.fe, split, comps)
    st = st.with_(actuators=st.actuators.with_(formulation="body"))
    f, _ = ExudynPlant(st, SolverSettings(rigid_marker_nodes=nodes, actuator_paths="connectors")).eigenfrequencies_hz(36)
    f_cb = np.sqrt(np.abs(asm.eigenvalues())) / (2 * np.pi)
    assert np.max(np.abs(f[6:36] / f_cb[6:36] - 1)) < 2e-4


def test_compiled_paths_equal_exudyn_cartesian_connectors(toy, toy_parts):
    # reference: Exudyn's own C++ CartesianSpringDamper paths (global axes, damped) with spring-offset forces,
    # 40 steps of h = 1/8000 s under 1 N forces; the compiled kernel must give the same motion
    split, comps, _ = toy_parts
    st = structure_from_components(toy.fe, split, comps, zeta=0.01, actuator_damping=(5.0, 0.5))
    st = st.with_(actuators=st.actuators.with_(formulation="cartesian"))
    u = np.linspace(-1.0, 1.0, st.actuators.n)
    out = {}
    for paths in ("connectors", "kernel"):
        plant = ExudynPlant(st, SolverSettings(actuator_paths=paths, actuator_input="offset"))
        plant.step(u, np.zeros(3), 40 / 8000)
        out[paths] = plant.measure()
    ref = out["connectors"].actuator_displacement
    assert np.max(np.abs(out["kernel"].actuator_displacement - ref)) < 1e-8 * np.max(np.abs(ref))
    assert np.allclose(out["kernel"].attitude, out["connectors"].attitude, rtol=0, atol=1e-14)


@pytest.mark.parametrize("rotation_parameters", ["EulerParameters", "Rxyz"])
def test_compiled_body_fixed_paths_derive_from_their_potential(turned, rotation_parameters):
    # reference: Q = −∂U/∂q by central differences of U(q) = ½ Σ dᵢᵀ K dᵢ, dᵢ = E_iᵀ(p_m − p_b) from the
    # exact point positions (ActuatorPaths.path_displacements, numpy), at a turned, deformed state at rest
    plant = ExudynPlant(turned, SolverSettings(rotation_parameters=rotation_parameters))
    plant.step(np.random.default_rng(2).normal(size=plant.n_actuators), np.zeros(3), 20 / 8000)
    paths = plant.system.paths
    (group,) = paths.groups
    q = plant.system.q_total()
    ltg = group.ltg
    paths.set_force(np.zeros(plant.n_actuators))
    q_local = q[ltg] - group.q_ref
    computed = np.zeros(q.size)
    computed[ltg] = group.user_force(q_local, np.zeros(ltg.size))
    step = 1e-7
    ref = np.array([-(paths.potential_energy(q + step * e) - paths.potential_energy(q - step * e)) / (2 * step)
                    for e in np.eye(q.size)])
    assert np.max(np.abs(ref)) > 1e-3
    assert np.max(np.abs(computed - ref)) < 1e-6 * np.max(np.abs(ref))
