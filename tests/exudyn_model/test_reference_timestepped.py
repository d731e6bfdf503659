"""Time-stepped checks of the Exudyn FFRF system of the coarse reference satellite (the verification).

The structure is the default of ``structure_from_reference``: Craig–Bampton bodies of the reductions,
interface-reduced (``reduce_interfaces``), body-fixed compiled actuator paths. References: MYSTRAN's
influence functions K̄⁻¹ (SOL 101, another deck and solution), the rigid-body kinematics and energy
conservation of the undamped trapezoidal rule. Steps are as large as each check allows (implicit
generalized-α), so that the reference system runs in seconds.
"""

import numpy as np
import pytest

from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings

pytestmark = [pytest.mark.mystran, pytest.mark.slow]


@pytest.fixture(scope="module")
def reduced(coarse_cb_components):
    """(FE model, undamped interface-reduced Structure) of the coarse baseline reference model."""
    from activemirror.exudyn_model.from_fe import structure_from_components
    from activemirror.exudyn_model.interface import reduce_interfaces

    fe, prep, split, comps = coarse_cb_components
    los = [int(g) for g in fe.metadata["los_grids"].split()]
    return fe, reduce_interfaces(structure_from_components(prep.fe, split, comps, los_grids=los, zeta=0.0))


def _damped(structure, zeta, c_axial, joint_beta):
    """Modal damping ζ on every body, axial path damping [N·s/m], joint damping β·K_joint [s]."""
    bodies = tuple(b.with_modal_damping(zeta) if b.n_modes else b for b in structure.bodies)
    joints = tuple(j.with_(damping=joint_beta * np.asarray(j.stiffness)) for j in structure.joints)
    return structure.with_(bodies=bodies, joints=joints,
                           actuators=structure.actuators.with_(c_axial=c_axial))


def test_unit_actuator_force_settles_to_the_influence_function(reduced):
    fe, st = reduced
    # damping for a fast settle: ζ = 0.5 on the bodies, the mirror piston/tilt modes on the 2 N/m paths near
    # critical (c = 2√(k m_a), m_a = petal mirror mass per actuator), hinges and interfaces β = 0.05 s;
    # h = 5 ms with ρ∞ = 0 (generalized-α at full numerical dissipation): the steady state does not depend on
    # the damping nor on h
    petal = st.bodies[st.body_index("petal_1")]
    m_a = petal.total_mass / np.sum(st.actuators.mirror_body == st.body_index("petal_1"))
    c_axial = 2.0 * np.sqrt(st.actuators.k_axial * m_a)
    plant = ExudynPlant(_damped(st, 0.5, c_axial, 0.05), SolverSettings(step_s=5e-3, spectral_radius=0.0))
    j = 40                                           # petal 1
    u = np.zeros(plant.n_actuators)
    u[j] = 1.0
    plant.step(u, np.zeros(3), 4.0)
    s_before = plant.measure().actuator_displacement
    plant.step(u, np.zeros(3), 1.0)
    s = plant.measure().actuator_displacement
    ref = fe.actuator_flexibility()[:, j]           # MYSTRAN SOL 101 influence functions
    assert np.linalg.norm(s - s_before) < 1e-3 * np.linalg.norm(ref)   # settled (error 1.8e-1 at 1 s, 6.6e-5 at 4 s)
    assert np.linalg.norm(s - ref) / np.linalg.norm(ref) < 1e-2        # requirement: within 1 %


def test_rigid_rotation_leaves_no_actuator_displacement(reduced):
    fe, st = reduced
    # 1e-5 rad/s for 100 s: a 1e-3 rad rigid rotation about the principal axis nearest basic x (across the
    # actuator axes, where global-axis springs would show it), through the centre of mass, torque free. The
    # physical centrifugal deflection on the 2 N/m axial paths, m_a ω² z / k ≈ 0.5 kg · 1e-10 s⁻² · 1 m / 2 N/m
    # ≈ 3e-11 m, stays below the 1 nm bound.
    axes = np.linalg.eigh(fe.mass.inertia)[1]
    axis = axes[:, np.argmax(np.abs(axes[0]))]
    omega = 1.0e-5 * axis
    plant = ExudynPlant(st, SolverSettings(step_s=0.1), angular_velocity=omega, about=fe.mass.center_of_mass)
    plant.step(np.zeros(plant.n_actuators), np.zeros(3), 100.0)
    m = plant.measure()
    assert abs(np.linalg.norm(m.attitude) - 1.0e-3) < 1e-5
    assert np.max(np.abs(m.actuator_displacement)) < 1e-9   # requirement: < 1 nm


def test_energy_is_conserved_without_damping_and_control(reduced):
    _, st = reduced
    # undamped bodies, paths and joints, trapezoidal rule (ρ∞ = 1), which conserves the energy of a linear
    # system exactly; a 1 mN pattern for 10 ms keeps the motion small (sub-µm), so geometric nonlinearity
    # stays far below 1e-6 and the linear mode (one Newton iteration on the first Jacobian) is exact enough
    # (a Newton tolerance of 1e-7 lies below the residual's round-off on the stiff joints and never converges)
    plant = ExudynPlant(st, SolverSettings(step_s=1e-3, spectral_radius=1.0, newton_tolerance=None))
    plant.step(np.linspace(-1e-3, 1e-3, plant.n_actuators), np.zeros(3), 0.01)
    plant.step(np.zeros(plant.n_actuators), np.zeros(3), 0.01)
    e0 = sum(plant.mechanical_energy())
    plant.step(np.zeros(plant.n_actuators), np.zeros(3), 1.0)
    e1 = sum(plant.mechanical_energy())
    assert e0 > 0
    assert abs(e1 / e0 - 1) < 1e-6                  # requirement: drift < 1e-6 over 1 s
