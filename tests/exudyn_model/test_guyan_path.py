"""The Guyan path (one dense ObjectGenericODE2) against the dense matrices it is built from."""

import numpy as np
import pytest
import scipy.linalg as sla

from activemirror.errors import ConfigError
from activemirror.exudyn_model.guyan import GUYAN_SETTINGS, GuyanPlant
from activemirror.plant import Plant

N, K_SPRING, M_NODE = 6, 2.0e4, 0.5   # fixed–free spring–mass chain: 6 masses of 0.5 kg, springs 2e4 N/m


def _chain(alpha=0.0, beta=0.0):
    k = np.zeros((N, N))
    for i in range(N):
        k[i, i] += K_SPRING
        if i + 1 < N:
            k[np.ix_([i, i + 1], [i, i + 1])] += K_SPRING * np.array([[1, -1], [-1, 1]])
    m = M_NODE * np.eye(N)
    return m, alpha * m + beta * k, k


def _plant(alpha=0.0, beta=0.0, settings=GUYAN_SETTINGS, modal=True, sensed=(2, 5)):
    m, c, k = _chain(alpha, beta)
    b = np.eye(N)[:, [2, 5]]              # two "actuators": forces on masses 3 and 6
    bt = np.zeros((N, 3))
    bt[0, 0] = 1.0                        # a "torque" input on mass 1
    c_act = np.eye(N)[list(sensed)]       # their displacements (collocated), or those of other masses
    c_att = np.zeros((3, N))
    c_att[0, 0] = 1.0
    return GuyanPlant(m, c, k, b, bt, c_act, c_att, None, settings, modal=modal)


@pytest.mark.parametrize("modal", [False, True], ids=["physical", "modal"])
def test_frequencies_equal_the_dense_eigen_solution(modal):
    m, _, k = _chain()
    ref = np.sqrt(sla.eigh(k, m, eigvals_only=True)) / (2 * np.pi)   # scipy on the same M, K
    f = _plant(modal=modal).eigenfrequencies_hz()
    assert np.max(np.abs(f / ref - 1)) < 1e-10


@pytest.mark.parametrize("modal", [False, True], ids=["physical", "modal"])
def test_static_flexibility_equals_k_inverse(modal):
    # strong Rayleigh damping (ξ ≥ 0.5 on every mode) so that 0.5 s reach the steady state
    plant = _plant(alpha=60.0, beta=2e-4, settings=GUYAN_SETTINGS.with_(step_s=1e-3), modal=modal)
    m, _, k = _chain()
    flex = np.linalg.inv(k)[np.ix_([2, 5], [2, 5])]   # closed-form reference: K⁻¹ at the actuated DOFs
    for j in range(2):
        plant.reset()
        u = np.zeros(2)
        u[j] = 1.0
        meas = plant.advance(u, np.zeros(3), 0.5)
        assert np.max(np.abs(meas.actuator_displacement - flex[:, j])) < 1e-6 * flex[j, j]
    assert plant.stepper.jacobian_count() == 1


@pytest.mark.parametrize("modal", [False, True], ids=["physical", "modal"])
def test_static_flexibility_of_non_collocated_outputs(modal):
    # sensed masses 2 and 5, forces on 3 and 6 (B_f ≠ C_aᵀ: the generalized force from its own map)
    plant = _plant(alpha=60.0, beta=2e-4, settings=GUYAN_SETTINGS.with_(step_s=1e-3), modal=modal, sensed=(1, 4))
    assert not plant._collocated
    flex = np.linalg.inv(_chain()[2])[np.ix_([1, 4], [2, 5])]   # closed-form reference: K⁻¹ rows 2, 5, columns 3, 6
    for j in range(2):
        plant.reset()
        u = np.zeros(2)
        u[j] = 1.0
        meas = plant.advance(u, np.zeros(3), 0.5)
        assert np.max(np.abs(meas.actuator_displacement - flex[:, j])) < 1e-6 * np.abs(flex).max()


def test_torque_input_and_attitude_output():
    plant = _plant(alpha=60.0, beta=2e-4, settings=GUYAN_SETTINGS.with_(step_s=1e-3))
    meas = plant.advance(np.zeros(2), np.array([1.0, 0.0, 0.0]), 0.5)
    assert meas.attitude[0] == pytest.approx(np.linalg.inv(_chain()[2])[0, 0], rel=1e-6)
    assert abs(meas.attitude_rate[0]) < 1e-9


@pytest.mark.parametrize("modal", [False, True], ids=["physical", "modal"])
def test_step_response_matches_exact_modal_solution_with_half_step_lag(modal):
    # undamped, trapezoidal (ρ∞ = 1), h = T_min/200. A force switched on at a step start is seen by the
    # generalized-α equilibrium only at the step end (the start acceleration keeps the old force), i.e. it
    # acts as a ramp over that step: the exact reference is the step response delayed by h/2.
    m, _, k = _chain()
    w2, phi = sla.eigh(k, m)
    h = 2 * np.pi / np.sqrt(w2[-1]) / 200
    plant = _plant(settings=GUYAN_SETTINGS.with_(step_s=h, spectral_radius=1.0), modal=modal)
    f = np.array([0.0, 1.0])
    plant.step(f, np.zeros(3), 50 * h)          # force held for 50 steps from rest
    q_exact = phi @ ((phi.T @ (np.eye(N)[:, 5] * 1.0)) / w2 * (1 - np.cos(np.sqrt(w2) * 49.5 * h)))
    q = plant.coordinates()
    assert np.max(np.abs(q - q_exact)) < 1e-3 * np.max(np.abs(q_exact))


def test_integrator_step_must_divide_the_interval():
    plant = _plant(settings=GUYAN_SETTINGS.with_(step_s=1e-4))
    with pytest.raises(ConfigError, match="1.5e-05"):
        plant.step(np.zeros(2), np.zeros(3), 1.5e-5)


@pytest.mark.parametrize("modal", [False, True], ids=["physical", "modal"])
def test_guyan_model_of_the_toy(toy, modal):
    from activemirror.fem_import.reduction import guyan_model

    gm = guyan_model(toy.fe, toy.matrices)
    plant = GuyanPlant.from_model(gm, modal=modal)
    f = plant.eigenfrequencies_hz()
    ref = np.sqrt(np.abs(gm.eigenvalues())) / (2 * np.pi)   # scipy on the GuyanModel's own M̃, K̃
    assert np.max(np.abs(f[6:] / ref[6:] - 1)) < 1e-8
    assert np.all(f[:6] < 0.05)


def test_modal_and_physical_coordinates_give_the_same_closed_response(toy):
    # the same linear system in two coordinate sets (a change of variables S_d = Φη): equal outputs under the
    # same held forces, reference = the physical-coordinate plant (dense M̃, C̃, K̃ of the Guyan reduction)
    from activemirror.fem_import.reduction import guyan_model

    gm = guyan_model(toy.fe, toy.matrices)
    u = np.linspace(-1.0, 1.0, gm.inputs.slice("actuator_force").stop - gm.inputs.slice("actuator_force").start)
    out = []
    for modal, settings in ((False, GUYAN_SETTINGS.with_(sparse=False)), (True, GUYAN_SETTINGS)):
        plant = GuyanPlant.from_model(gm, settings.with_(step_s=1 / 8000), modal=modal)
        for _ in range(40):
            plant.step(u, np.array([0.0, 0.0, 0.1]), 2 / 8000)
        out.append(plant.measure())
    ref = out[0].actuator_displacement
    assert np.max(np.abs(out[1].actuator_displacement - ref)) < 1e-7 * np.max(np.abs(ref))
    assert np.allclose(out[1].attitude, out[0].attitude, rtol=1e-6, atol=1e-15)


def test_guyan_plant_is_a_plant_and_knows_its_los_points():
    plant = _plant()
    assert isinstance(plant, Plant)
    assert plant.n_los == 0 and plant.measure().los_points.shape == (0, 6)
    c_los = np.zeros((12, N))
    c_los[0, 5] = 1.0
    m, c, k = _chain()
    two = GuyanPlant(m, c, k, np.eye(N)[:, [2, 5]], np.zeros((N, 3)), np.eye(N)[[2, 5]], np.zeros((3, N)), c_los)
    assert two.n_los == 2 and two.measure().los_points.shape == (2, 6)


def test_a_guyan_plant_built_first_loads_the_fast_module():
    """Exudyn picks its module once per process, at its first import, from ``sys.exudynFast``: importing the
    Guyan path first (its item classes, like every Exudyn name, come through exudyn_model._exudyn, which sets
    that attribute before it imports Exudyn) must load the fast module the settings ask for; an
    ``exudyn.itemInterface`` imported before the choice would load the checked module for the whole process.
    Checked in a fresh interpreter, where nothing has imported Exudyn yet."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        import sys
        import numpy as np
        assert "exudyn" not in sys.modules
        from activemirror.exudyn_model.guyan import GUYAN_SETTINGS, GuyanPlant
        from activemirror.exudyn_model import _exudyn
        n = 2
        plant = GuyanPlant(np.eye(n), np.zeros((n, n)), 1e4 * np.eye(n), np.eye(n), np.zeros((n, 3)), np.eye(n),
                           np.zeros((3, n)), None, GUYAN_SETTINGS)
        plant.measure()
        print(GUYAN_SETTINGS.fast_module, _exudyn.fast_module_loaded())
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["True", "True"]


def test_an_explicit_module_choice_before_the_import_is_kept():
    """``sys.exudynFast = False`` set before ``activemirror.exudyn_model`` is imported selects the checked
    module; a plant whose settings ask for the fast one then runs on the loaded module (fresh interpreter)."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        import sys
        import numpy as np
        sys.exudynFast = False
        from activemirror.exudyn_model.guyan import GUYAN_SETTINGS, GuyanPlant
        from activemirror.exudyn_model import _exudyn
        n = 2
        plant = GuyanPlant(np.eye(n), np.zeros((n, n)), 1e4 * np.eye(n), np.eye(n), np.zeros((n, 3)), np.eye(n),
                           np.zeros((3, n)), None, GUYAN_SETTINGS)
        plant.step(np.ones(n), np.zeros(3), 2 / 8000)
        print(GUYAN_SETTINGS.fast_module, _exudyn.fast_module_loaded(), "exudyn.exudynCPP" in sys.modules)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["True", "False", "True"]
