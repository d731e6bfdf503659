"""All actuator forces through one generalized-force vector (exudyn_model.actuation)."""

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
    # reference: Q = ∂W/∂q by central differences of W(q) = Σ F_i·(p_mirror,i(q) − p_base,i(q)) with the
    # global forces F_i held, p from the exact point positions p = R + A(x + Ψζ) (ExudynSystem._points),
    # at a turned and deformed state (20 steps under random forces)
    plant = ExudynPlant(turned, SolverSettings(rotation_parameters=rotation_parameters))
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
        return np.sum(f * (sy._points(f"act_m{mb}_{bb}", qq, r, aa) - sy._points(f"act_b{mb}_{bb}", qq, r, aa)))

    step = 1e-7
    ref = np.array([(work(q + step * e) - work(q - step * e)) / (2 * step) for e in np.eye(q.size)])
    for computed in (loads.generalized_force(q, u), loads.generalized_force_numpy(q, u)):
        full = np.zeros(q.size)
        full[ltg] = computed
        assert np.max(np.abs(full - ref)) < 1e-7 * np.max(np.abs(ref))    # measured 5e-10
    assert np.all(ref[np.setdiff1d(np.arange(q.size), ltg)] == 0.0)      # nothing outside the object


def test_vector_input_matches_the_spring_offset_input(turned):
    # cross-check of two Exudyn formulations of the same force pairs: per-step spring offsets (force evaluated
    # by the connector in every residual) against the held generalized forces updated every 4 kHz sample
    u = np.linspace(-1.0, 1.0, turned.actuators.n)
    out = {}
    for inp in ("offset", "vector"):
        plant = ExudynPlant(turned, SolverSettings(actuator_input=inp))
        for _ in range(20):
            plant.step(u, np.zeros(3), 2 / 8000)
        out[inp] = plant.measure().actuator_displacement
    assert np.max(np.abs(out["vector"] - out["offset"])) < 1e-5 * np.max(np.abs(out["offset"]))   # measured 1e-6


def test_one_exudyn_call_per_force_update(turned):
    plant = ExudynPlant(turned)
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
    assert calls == ["forceVector"]


def test_bad_actuator_settings_are_refused():
    with pytest.raises(ConfigError, match="actuator_input"):
        SolverSettings(actuator_input="loads")
    with pytest.raises(ConfigError, match="rigid_marker_nodes"):
        SolverSettings(rigid_marker_nodes=4)


@pytest.mark.parametrize("nodes", [3, 6])
def test_triangle_and_triad_markers_give_the_craig_bampton_frequencies(toy, toy_parts, nodes):
    # body-fixed actuator paths and joints on 3-node (triangle) or 6-node (triad) virtual-node markers;
    # reference: scipy eigenvalues of the same Craig-Bampton bodies assembled with the FE connectors
    split, comps, asm = toy_parts
    st = structure_from_components(toy.fe, split, comps)
    st = st.with_(actuators=st.actuators.with_(formulation="body"))
    f, _ = ExudynPlant(st, SolverSettings(rigid_marker_nodes=nodes)).eigenfrequencies_hz(36)
    f_cb = np.sqrt(np.abs(asm.eigenvalues())) / (2 * np.pi)
    assert np.max(np.abs(f[6:36] / f_cb[6:36] - 1)) < 2e-4   # measured 2.5e-5 (3 nodes), 7.5e-5 (6 nodes)
