"""The global modal model (study §3–4) against the full toy FE solution.

References: K̄⁻¹ of the toy is a direct solve with the bus clamped (examples._fe_model), independent of the
modal code; the full modes are scipy's dense eigensolution of the toy's K and M.
"""

import numpy as np
import pytest

from activemirror.errors import ConfigError
from activemirror.fem_import.model import attitude_axes
from activemirror.fem_import.reduction.linalg import generalized_eigh
from activemirror.fem_import.reduction.matrices import actuator_output_map, rigid_body_modes
from activemirror.fem_import.reduction.modal import (
    find_rigid_modes,
    modal_model,
    rigid_mass_properties,
    select_modes,
)


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_residualized_static_response_equals_the_influence_functions(toy, round_off):
    model = modal_model(toy.fe, cutoff_hz=300.0)
    assert rel(model.static_response(), toy.flexibility) < round_off


@pytest.mark.parametrize("cutoff_hz", [100.0, 300.0, 1000.0, 1e9])
def test_residual_is_the_sum_over_the_truncated_modes(toy, cutoff_hz, round_off):
    # eq. (22)-(23): X_h [ω_h²]⁻¹ X_hᵀ summed over the FE modes above the cutoff (the toy has all modes)
    model = modal_model(toy.fe, cutoff_hz=cutoff_hz)
    f = toy.fe.modes.frequencies_hz
    high = (f > cutoff_hz) & (np.arange(f.size) >= 6)
    x = toy.fe.modes.spoint_shapes[high]
    reference = (x.T / toy.fe.modes.eigenvalues[high]) @ x
    d = model.D[model.outputs.slice("actuator_displacement"), model.inputs.slice("actuator_force")]
    assert np.abs(d - reference).max() < round_off * np.abs(toy.flexibility).max()


def test_truncated_static_error_is_reported_and_shrinks_with_the_cutoff(toy, round_off):
    errors = [rel(modal_model(toy.fe, cutoff_hz=c, residualize=False).static_response(), toy.flexibility)
              for c in (50.0, 100.0, 300.0, 1000.0)]
    assert all(e > 1e3 * round_off for e in errors)  # truncation is visible, far above round-off
    assert all(a > b for a, b in zip(errors, errors[1:], strict=False))


def test_kept_modes_are_mass_orthonormal_and_hold_no_translation(toy, round_off):
    sel = select_modes(toy.fe, cutoff_hz=1000.0)
    phi = sel.grid_shapes.reshape(sel.grid_shapes.shape[0], -1).T
    M = toy.matrices.mass.toarray()
    gram = phi.T @ M @ phi
    # bound: how far the FE elastic modes themselves are from M-orthogonal to the exact rigid fields
    R = rigid_body_modes(toy.matrices.dofs, toy.fe.grid_ids, toy.fe.grid_xyz, about=toy.fe.mass.center_of_mass)
    el = phi[:, ~sel.rigid]
    fe_bound = np.abs(R.T @ M @ el).max() * np.abs(np.linalg.inv(toy.fe.mass.inertia)).max() ** 0.5
    assert np.abs(gram[np.ix_(sel.rigid, sel.rigid)] - np.eye(3)).max() < 1e-13
    assert np.abs(gram[np.ix_(~sel.rigid, ~sel.rigid)] - np.eye(el.shape[1])).max() < round_off  # scipy eigh
    assert np.abs(gram[np.ix_(sel.rigid, ~sel.rigid)]).max() <= 1.01 * fe_bound
    # no rigid translation left: translations are mass-orthogonal to every kept mode (to the FE bound)
    assert np.abs(R[:, :3].T @ M @ phi).max() / np.sqrt(toy.fe.mass.mass) <= 1.01 * fe_bound
    assert sel.rigid.sum() == 3 and np.all(sel.eigenvalues[sel.rigid] == 0.0)


def test_rigid_rotation_obeys_euler(toy):
    # θ̈ = Aᵀ J_c⁻¹ A T for the rigid part about the attitude axes A (J_c from the toy's M about its c.g.)
    model = modal_model(toy.fe)
    rig = model.rigid
    att, torque = model.outputs.slice("attitude"), model.inputs.slice("attitude_torque")
    gain = model.C_q[att][:, rig] @ model.B[rig][:, torque]
    axes = attitude_axes(toy.fe.mass.inertia)[1]
    assert rel(gain, axes.T @ np.linalg.inv(toy.fe.mass.inertia) @ axes) < 1e-12


def test_mass_properties_from_the_fe_rigid_modes(toy, round_off):
    # second method: mass, c.g., inertia from the mass-normalised FE rigid modes vs RᵀMR of the toy. The FE
    # rigid eigenvectors are rigid only to ε‖K‖/gap = round_off (gap = ω_1², eigenvector perturbation bound);
    # 10× allows the modest constant of that bound.
    tol = 10 * round_off
    mass, cg, inertia = rigid_mass_properties(toy.fe, find_rigid_modes(toy.fe, 1e-4))
    assert abs(mass / toy.fe.mass.mass - 1) < tol
    assert np.abs(cg - toy.fe.mass.center_of_mass).max() < tol  # [m], the toy is ~1 m large
    assert rel(inertia, toy.fe.mass.inertia) < tol
    # and the modal model built without FEModel.mass is the same to that accuracy
    a = modal_model(toy.fe)
    b = modal_model(toy.fe.with_(mass=None))
    assert rel(b.C_q, a.C_q) < tol


def test_frequency_response_with_all_modes_equals_the_full_dense_solution(toy, round_off):
    freqs = np.array([5.0, 50.0, 333.0, 900.0])
    model = modal_model(toy.fe, cutoff_hz=np.inf, damping=0.005)
    w2, phi = generalized_eigh(toy.matrices.stiffness.toarray(), toy.matrices.mass.toarray())
    x = actuator_output_map(toy.matrices.dofs, toy.fe.actuators) @ phi
    w = 2 * np.pi * freqs[:, None]
    w2 = np.maximum(w2, 0.0)
    full = np.einsum("am,fm,bm->fab", x, 1 / (w2 - w**2 + 2j * 0.005 * np.sqrt(w2) * w), x)
    assert np.abs(model.frequency_response(freqs) - full).max() < round_off * np.abs(full).max()


def test_low_frequency_response_tends_to_the_static_one(toy):
    model = modal_model(toy.fe, cutoff_hz=300.0, damping=0.0)
    h = model.frequency_response([1e-4])[0]
    assert rel(h.real, model.static_response()) < 1e-9  # (f/f_1)² = (1e-4/13.9)² ≈ 5e-11


def test_groups_and_shapes(toy):
    model = modal_model(toy.fe)
    assert model.inputs.names == ("actuator_force", "attitude_torque")
    assert model.inputs.sizes == (toy.fe.actuators.count, 3)
    assert model.outputs.sizes == (toy.fe.actuators.count, 3, 24)
    assert model.B.shape == (model.n_modes, model.inputs.total)
    assert np.all(model.D[model.outputs.slice("attitude")] == 0.0)  # no residual on the rotations (§4)


def test_damping_and_overrides(toy):
    model = modal_model(toy.fe, damping=0.01, damping_overrides={7: 0.05})
    assert model.zeta[model.mode_numbers == 7] == pytest.approx(0.05)
    assert np.all(model.zeta[model.mode_numbers != 7] == 0.01)
    with pytest.raises(ConfigError, match="mode 3 is not kept"):
        modal_model(toy.fe, damping_overrides={3: 0.02})  # FE mode 3 is a rigid mode, replaced
    with pytest.raises(ConfigError, match="damping"):
        modal_model(toy.fe, damping=1.5)


def test_static_response_to_torque_is_refused(toy):
    with pytest.raises(ConfigError, match="rigid"):
        modal_model(toy.fe).static_response("attitude_torque", "attitude")


def test_mean_axis_attitude_without_a_bus_grid(toy):
    # rigid-body attitude model: θ̈ = J_c⁻¹ T exactly, no elastic participation
    fe = toy.fe.with_(metadata={})
    model = modal_model(fe)
    att, torque = model.outputs.slice("attitude"), model.inputs.slice("attitude_torque")
    assert model.outputs.sizes[1] == 3 and model.outputs.sizes[2] == 0
    gain = model.C_q[att] @ model.B[:, torque]
    axes = attitude_axes(toy.fe.mass.inertia)[1]
    assert rel(gain, axes.T @ np.linalg.inv(toy.fe.mass.inertia) @ axes) < 1e-12
    assert np.all(model.B[~model.rigid][:, torque] == 0.0)
