"""The FFRF plant of the toy satellite against the exact finite-element and Craig–Bampton solutions."""

import numpy as np
import pytest

from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.plant import Plant


def _plant(toy, toy_parts, settings=None, formulation="cartesian", **kw):
    split, comps, _ = toy_parts
    st = structure_from_components(toy.fe, split, comps, los_grids=toy.los_grids,
                                   **{k: v for k, v in kw.items() if k in ("zeta", "actuator_damping")})
    return ExudynPlant(st.with_(actuators=st.actuators.with_(formulation=formulation)),
                       settings or SolverSettings(step_s=1e-3),
                       **{k: v for k, v in kw.items() if k in ("angular_velocity", "about")})


def test_linearized_frequencies_match_craig_bampton_and_full_fe(toy, toy_parts_fine):
    _, comps, asm = toy_parts_fine
    f_ex, _ = _plant(toy, toy_parts_fine).eigenfrequencies_hz()
    # reference 1: eigenvalues of the same Craig-Bampton bodies assembled with the FE connectors (scipy eigh)
    f_cb = np.sqrt(np.abs(asm.eigenvalues())) / (2 * np.pi)
    # reference 2: the full 6-DOF FE model (scipy eigh of K, M of the toy)
    f_fe = np.sqrt(np.abs(toy.fe.modes.eigenvalues)) / (2 * np.pi)
    assert np.all(f_ex[:6] < 0.1)            # six rigid-body modes (free floating)
    assert f_ex[6] > 10.0                    # first elastic mode 13.86 Hz
    n = 6 + 30
    assert np.max(np.abs(f_ex[6:n] / f_cb[6:n] - 1)) < 1e-4
    assert np.max(np.abs(f_ex[6:n] / f_fe[6:n] - 1)) < 1e-2   # requirement: first 30 elastic within 1 %


def test_unit_actuator_force_settles_to_flexibility_column(toy, toy_parts, mirror_mass):
    # damping for a fast settle: modal 0.5 on the bodies, axial path damping near critical for the piston mode
    c_axial = 2.0 * np.sqrt(1.0e3 * mirror_mass / 9.0)
    plant = _plant(toy, toy_parts, zeta=0.5, actuator_damping=(0.0, c_axial))
    j = 4
    u = np.zeros(plant.n_actuators)
    u[j] = 1.0
    plant.step(u, np.zeros(3), 0.6)
    s = plant.measure().actuator_displacement
    ref = toy.flexibility[:, j]  # K̄⁻¹ column of the full FE model (examples.toy_satellite, bus clamped)
    assert np.linalg.norm(s - ref) / np.linalg.norm(ref) < 1e-2
    assert plant.stepper.jacobian_count() == 1


@pytest.mark.parametrize("formulation", ["cartesian", "body"])
def test_rigid_rotation_leaves_no_actuator_displacement(toy, toy_parts, formulation):
    # 1e-3 rad/s for 1 s: a 1e-3 rad rigid rotation about a principal axis through the centre of mass (a
    # steady torque-free motion), slow enough that the physical centrifugal deflection (m ω² r / k ≈ 1e-10 m
    # on the 1000 N/m axial springs) stays below the 1 nm bound
    omega = 1.0e-3 * np.linalg.eigh(toy.fe.mass.inertia)[1][:, 2]
    plant = _plant(toy, toy_parts, SolverSettings(step_s=2e-3), formulation, angular_velocity=omega,
                   about=toy.fe.mass.center_of_mass)
    plant.step(np.zeros(plant.n_actuators), np.zeros(3), 1.0)
    m = plant.measure()
    assert abs(np.linalg.norm(m.attitude) - 1.0e-3) < 1e-5
    assert np.max(np.abs(m.actuator_displacement)) < 1e-9   # requirement: < 1 nm
    # line-of-sight grids move rigidly: T = (A − I)(x₀ − c), R = the rotation vector ω·1 s
    from scipy.spatial.transform import Rotation

    c = toy.fe.mass.center_of_mass
    x0 = toy.fe.grid_xyz[toy.fe.grid_index(list(toy.los_grids))]
    a = Rotation.from_rotvec(omega * 1.0).as_matrix()
    assert np.max(np.abs(m.los_points[:, :3] - (x0 - c) @ (a - np.eye(3)).T)) < 1e-9
    assert np.max(np.abs(m.los_points[:, 3:] - omega * 1.0)) < 1e-9


def test_ffrf_plant_is_a_plant_and_knows_its_los_points(toy, toy_parts):
    plant = _plant(toy, toy_parts)
    assert isinstance(plant, Plant)
    assert plant.n_los == len(toy.los_grids) > 0
    assert plant.measure().los_points.shape == (plant.n_los, 6)


def test_wrong_plant_step_is_refused(toy, toy_parts):
    from activemirror.errors import ConfigError

    plant = _plant(toy, toy_parts, SolverSettings(step_s=1e-3))
    with pytest.raises(ConfigError, match="h = 0.001"):
        plant.step(np.zeros(plant.n_actuators), np.zeros(3), 1.5e-3)


@pytest.mark.parametrize("formulation", ["cartesian", "body"])
def test_energy_is_conserved_without_damping_and_control(toy, toy_parts, formulation):
    # undamped bodies and paths, trapezoidal rule (ρ∞ = 1) which conserves the energy of a linear system
    # exactly; a 1 mN pulse keeps the motion small (µm), so geometric nonlinearity stays far below 1e-6
    settings = SolverSettings(step_s=1e-3, spectral_radius=1.0, newton_tolerance=1e-7)
    plant = _plant(toy, toy_parts, settings, formulation)
    plant.step(np.linspace(-1e-3, 1e-3, plant.n_actuators), np.zeros(3), 0.01)
    plant.step(np.zeros(plant.n_actuators), np.zeros(3), 0.01)
    e0 = sum(plant.mechanical_energy())
    plant.step(np.zeros(plant.n_actuators), np.zeros(3), 1.0)
    e1 = sum(plant.mechanical_energy())
    assert e0 > 0
    assert abs(e1 / e0 - 1) < 1e-6       # requirement: drift < 1e-6 over 1 s


def test_step_loop_equals_exudyn_solve_steps(toy, toy_parts):
    # h = 1e-3 with 1 N forces needs Jacobian updates inside steps: the persistent step loop must give
    # what Exudyn's own SolveSteps gives (reference: SolveSteps from the same initial state)
    plant = _plant(toy, toy_parts, SolverSettings(step_s=1e-3))
    u = np.linspace(-1.0, 1.0, plant.n_actuators)
    plant.step(u, np.zeros(3), 0.015)
    looped = plant.measure().actuator_displacement
    plant.reset()
    plant._set_force(u)
    plant.stepper.solve_steps(15)
    assert np.allclose(plant.measure().actuator_displacement, looped, rtol=1e-10, atol=0.0)


def test_body_fixed_actuators_hold_at_large_attitude(toy, toy_parts, mirror_mass):
    from scipy.spatial.transform import Rotation

    split, comps, asm = toy_parts
    c_axial = 2.0 * np.sqrt(1.0e3 * mirror_mass / 9.0)
    base = structure_from_components(toy.fe, split, comps, zeta=0.5, actuator_damping=(0.0, c_axial))
    body = base.with_(actuators=base.actuators.with_(formulation="body"))
    # the whole satellite turned by 0.37 rad: body-fixed paths must not see it (global-axis ones would mix
    # k_transverse into the axial direction: 6e6 · sin²φ ≈ 8e5 N/m instead of 1000 N/m)
    turned = body.rotated(Rotation.from_rotvec([0.3, 0.2, 0.1]).as_matrix(), toy.fe.mass.center_of_mass)
    f_cb = np.sqrt(np.abs(asm.eigenvalues())) / (2 * np.pi)     # scipy on the Craig-Bampton assembly
    f_turned, _ = ExudynPlant(turned).eigenfrequencies_hz()
    assert np.max(np.abs(f_turned[6:36] / f_cb[6:36] - 1)) < 1e-3
    plant = ExudynPlant(turned, SolverSettings(step_s=1e-3))
    u = np.zeros(plant.n_actuators)
    u[4] = 1.0
    plant.step(u, np.zeros(3), 0.6)
    s = plant.measure().actuator_displacement
    ref = toy.flexibility[:, 4]   # K̄⁻¹ column of the full FE model
    assert np.linalg.norm(s - ref) / np.linalg.norm(ref) < 1e-2


def test_spike_modes_are_named_like_the_full_fe_says(toy, toy_parts_fine):
    from activemirror.exudyn_model.modes import name_modes, strain_energy_shares

    split, comps, _ = toy_parts_fine
    plant = _plant(toy, toy_parts_fine)
    f, vec = plant.eigenfrequencies_hz(36)
    names = name_modes(plant, vec, f)
    assert names[:6] == ["rigid"] * 6
    elements, shares = strain_energy_shares(plant, vec)
    spike = shares[:, elements.index("body:spike")] > 0.5
    assert all(names[k] == "body:spike" for k in np.flatnonzero(spike))
    spike_ex = f[spike]
    # reference: full-FE modes (mass-normalised, φᵀKφ = ω²) with most strain energy in the spike component
    c = split.names.index("spike")
    rows, k_spike = split.rows[c], split.stiffness[c]
    dofs = split.matrices.dofs[rows]
    shapes = toy.fe.modes.grid_shapes[:, toy.fe.grid_index(dofs[:, 0]), dofs[:, 1] - 1]
    w2 = toy.fe.modes.eigenvalues
    share = np.einsum("mi,ij,mj->m", shapes, k_spike.toarray(), shapes) / np.maximum(w2, 1e-30)
    spike_fe = np.sqrt(w2[6:36][share[6:36] > 0.5]) / (2 * np.pi)
    assert spike_ex.size == spike_fe.size >= 2
    assert np.max(np.abs(spike_ex / spike_fe - 1)) < 1e-2


def test_interface_reduced_bodies_keep_statics_exact(toy, mirror_mass):
    from activemirror.exudyn_model.from_fe import structure_from_split
    from activemirror.fem_import.reduction import split_components

    split = split_components(toy.fe, toy.matrices)
    c_axial = 2.0 * np.sqrt(1.0e3 * mirror_mass / 9.0)
    st = structure_from_split(toy.fe, split, n_modes=10, actuator_dofs="axial", zeta=0.5,
                              actuator_damping=(0.0, c_axial))
    mirror = st.bodies[st.body_index("mirror")]
    assert mirror.n_modes == 10 + 9          # free-free modes + one axial attachment mode per actuator
    plant = ExudynPlant(st, SolverSettings(step_s=1e-3))
    f, _ = plant.eigenfrequencies_hz(12)
    f_fe = np.sqrt(toy.fe.modes.eigenvalues[6:9]) / (2 * np.pi)   # full FE: 13.86, 17.38, 17.43 Hz
    assert np.max(np.abs(f[6:9] / f_fe - 1)) < 2e-2
    u = np.zeros(plant.n_actuators)
    u[4] = 1.0
    plant.step(u, np.zeros(3), 0.6)
    s = plant.measure().actuator_displacement
    ref = toy.flexibility[:, 4]   # K̄⁻¹ column of the full FE model
    assert np.linalg.norm(s - ref) / np.linalg.norm(ref) < 1e-2


def test_hybrid_interface_reduction_meets_the_frequency_check(toy):
    from activemirror.exudyn_model.from_fe import structure_from_split
    from activemirror.fem_import.reduction import split_components

    split = split_components(toy.fe, toy.matrices)
    st = structure_from_split(toy.fe, split, n_modes=20, actuator_dofs="all")
    sizes = {b.name: b.n_modes for b in st.bodies}
    assert sizes["mirror"] == 20 + 3 * 9                 # free-free + 3 bearing loads per actuator
    assert sum(sizes.values()) < 0.5 * 342               # the 2 kHz Craig-Bampton set has 342 coordinates
    f, _ = ExudynPlant(st).eigenfrequencies_hz(36)
    f_fe = np.sqrt(np.abs(toy.fe.modes.eigenvalues[6:36])) / (2 * np.pi)   # scipy eigh of the full FE
    assert np.max(np.abs(f[6:36] / f_fe - 1)) < 1e-2     # requirement: first 30 elastic within 1 %


def test_attitude_torque_pulse_gives_the_rigid_rate_about_a_principal_axis(toy, toy_parts):
    # damped flexible modes die out, leaving the rigid rotation: ω = τ Δt / I_k with I_k the moment of the
    # full FE model (toy.fe.mass) about attitude axis 3 (≈ z, a principal axis); torque about it for 0.1 s
    i_k = toy.fe.mass.attitude_axes[0][2]
    assert i_k == pytest.approx(np.linalg.eigvalsh(toy.fe.mass.inertia)[0], rel=1e-12)
    plant = _plant(toy, toy_parts, zeta=0.3, actuator_damping=(0.0, 60.0))
    tau = np.array([0.0, 0.0, 0.5])
    plant.step(np.zeros(plant.n_actuators), tau, 0.1)
    plant.step(np.zeros(plant.n_actuators), np.zeros(3), 0.6)
    m = plant.measure()
    assert m.attitude_rate[2] == pytest.approx(0.5 * 0.1 / i_k, rel=1e-6)
    assert np.max(np.abs(m.attitude_rate[:2])) < 1e-9
    # angle: τΔt²/(2I) during the pulse + ω (t − Δt) after it; the flexible lag during the pulse ≈ 1e-3
    assert m.attitude[2] == pytest.approx(0.5 / i_k * (0.1**2 / 2 + 0.1 * 0.6), rel=2e-3)


def test_rigid_bus_carries_the_fe_mass_properties(toy):
    from activemirror.exudyn_model.bodies import RigidBodyData
    from activemirror.exudyn_model.from_fe import structure_from_split
    from activemirror.fem_import.reduction import split_components

    split = split_components(toy.fe, toy.matrices)
    st = structure_from_split(toy.fe, split, n_modes=6, actuator_dofs="axial", rigid=("bus",), zeta=0.3,
                              actuator_damping=(0.0, 60.0))
    bus = st.bodies[st.bus]
    assert isinstance(bus, RigidBodyData) and bus.name == "bus"
    # toy bus: 400 kg grid + the bus–sensor tube (examples.toy_satellite), exact 6-DOF mass
    assert bus.total_mass == pytest.approx(400.0 + 7.8e3 * 6.0e-4 * np.linalg.norm([0.05, 0.0, 0.1]), rel=1e-12)
    # the rigid bus changes no mass property: a torque pulse gives ω = τΔt/I of the full FE model
    i_k = toy.fe.mass.attitude_axes[0][2]
    plant = ExudynPlant(st, SolverSettings(step_s=1e-3))
    plant.step(np.zeros(plant.n_actuators), np.array([0.0, 0.0, 0.5]), 0.1)
    plant.step(np.zeros(plant.n_actuators), np.zeros(3), 0.6)
    assert plant.measure().attitude_rate[2] == pytest.approx(0.05 / i_k, rel=1e-6)


def test_lanczos_modes_equal_exudyn_dense_modes(toy, toy_parts):
    # the fallback for ill-conditioned mass matrices (plant.linearized_modes: null-space projection of the
    # Euler-parameter constraints + shift-invert eigsh) against Exudyn's own dense ComputeODE2Eigenvalues
    from activemirror.exudyn_model.plant import linearized_modes

    plant = _plant(toy, toy_parts)
    f_dense, _ = plant.eigenfrequencies_hz(20)
    w2, vec = linearized_modes(plant.exu, plant.mbs, plant.stepper.simulation_settings, 20)
    f = np.sqrt(np.abs(w2)) / (2 * np.pi)
    assert np.all(f[:6] < 0.1)
    assert np.max(np.abs(f[6:] / f_dense[6:20] - 1)) < 1e-4
    assert vec.shape == (plant.mbs.systemData.ODE2Size(), 20)
