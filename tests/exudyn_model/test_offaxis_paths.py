"""Actuators whose grids lie apart across their axis in the compiled FFRF paths (exudyn_model.paths, .system).

The toy satellite with every actuator's reaction moved to the back-plane node 0.25 m across the axis: the MPC
S = n·(u_mirror − u_reaction) (study §2) takes the reaction grid's translation alone, so the plant measures
s = aᵀ(A_bᵀ(p_m − p_node) − r0) and puts the controlled force's reaction on the node, while the spring stays
the element's (the base point at the mirror node, moving rigidly with the base node). References: the exact
point positions of ExudynSystem (numpy) and central differences of the spring potential and of the force
pair's virtual work; the structure's own node rows (small motion) for the linear measurement; a rigid
rotation of the whole state.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from activemirror.errors import ConfigError
from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.exudyn_model.structure import _node_rows, linearized_matrices

#: The back-plane node each reaction moves to: 5 nodes on (0.25 m along x), or 5 back at the far edge.
SHIFT = 5


@pytest.fixture(scope="module")
def apart(toy, toy_parts):
    """The toy with body-fixed paths and reactions 0.25 m across the axis, turned by 0.37 rad."""
    split, comps, _ = toy_parts
    st = structure_from_components(toy.fe, split, comps, zeta=0.01, actuator_damping=(2.0, 0.2))
    a = st.actuators
    n_base = st.bodies[int(a.base_body[0])].positions.shape[0]
    node = np.where(a.base_node + SHIFT < n_base, a.base_node + SHIFT, a.base_node - SHIFT)
    st = st.with_(actuators=a.with_(base_node=node, formulation="body"))
    return st.rotated(Rotation.from_rotvec([0.3, 0.2, 0.1]).as_matrix(), toy.fe.mass.center_of_mass)


@pytest.fixture(scope="module")
def deformed(apart):
    """(plant, total coordinates) after 20 steps under random forces: turned, deformed, moving."""
    plant = ExudynPlant(apart, SolverSettings())
    plant.step(np.random.default_rng(3).normal(size=plant.n_actuators), np.zeros(3), 20 / 8000)
    return plant, plant.system.q_total()


def _sensed(sy, q):
    """s_i = a_iᵀ(A_bᵀ(p_m − p_node) − r0_i) from the mesh nodes' exact positions (mode rows of the nodes)."""
    st = sy.structure
    acts = st.actuators
    r, a = sy.frames(q)
    out = np.zeros(acts.n)
    for i in range(acts.n):
        ends = []
        for b, n in ((int(acts.mirror_body[i]), int(acts.mirror_node[i])), (int(acts.base_body[i]), int(acts.base_node[i]))):
            body = st.bodies[b]
            x = body.positions[n] + body.translation_rows([n]) @ q[sy.bodies[b].modal_coords]
            ends.append(r[b] + a[b] @ x)
        bb = int(acts.base_body[i])
        rest = st.global_position(int(acts.mirror_body[i]), int(acts.mirror_node[i])) - st.global_position(bb, int(acts.base_node[i]))
        axis = st.bodies[bb].rotation.T @ acts.axis[i]
        out[i] = axis @ (a[bb].T @ (ends[0] - ends[1]) - st.bodies[bb].rotation.T @ rest)
    return out


def test_every_reaction_is_apart_and_the_measurement_takes_the_node(deformed):
    plant, q = deformed
    sy = plant.system
    (group,) = sy.paths.groups
    assert group.across.all()
    ref = _sensed(sy, q)
    assert np.max(np.abs(ref)) > 1e-6
    compiled = sy.actuator_displacement(q)
    sy.compiled_measurement = False
    try:
        plain = sy.actuator_displacement(q)          # numpy on the point sets
    finally:
        sy.compiled_measurement = True
    for computed in (compiled, plain):
        assert np.max(np.abs(computed - ref)) < 1e-12 * np.max(np.abs(ref))


def test_spring_forces_are_minus_the_gradient_of_the_path_potential(deformed):
    # reference: −∂U/∂q by central differences of U = ½ Σ dᵢᵀ K dᵢ (ActuatorPaths.path_displacements, numpy)
    plant, q = deformed
    paths = plant.system.paths
    (group,) = paths.groups
    paths.set_force(np.zeros(plant.n_actuators))
    computed = np.zeros(q.size)
    computed[group.ltg] = group.user_force(q[group.ltg] - group.q_ref, np.zeros(group.ltg.size))
    step = 1e-7
    ref = np.array([-(paths.potential_energy(q + step * e) - paths.potential_energy(q - step * e)) / (2 * step)
                    for e in np.eye(q.size)])
    assert np.max(np.abs(ref)) > 1e-3
    assert np.max(np.abs(computed - ref)) < 1e-6 * np.max(np.abs(ref))


def _pair_work(sy, q, f_glob):
    """W = Σ F_i·(p_m,i − p_node,i) with the global forces F_i held, from the nodes' exact positions."""
    st = sy.structure
    acts = st.actuators
    r, a = sy.frames(q)
    w = 0.0
    for i in range(acts.n):
        for sign, b, n in ((1.0, int(acts.mirror_body[i]), int(acts.mirror_node[i])),
                           (-1.0, int(acts.base_body[i]), int(acts.base_node[i]))):
            body = st.bodies[b]
            x = body.positions[n] + body.translation_rows([n]) @ q[sy.bodies[b].modal_coords]
            w += sign * f_glob[i] @ (r[b] + a[b] @ x)
    return w


@pytest.mark.parametrize(("paths", "formulation"), [("kernel", "body"), ("kernel", "cartesian"),
                                                     ("connectors", "body")])
def test_the_controlled_force_pair_acts_on_the_mirror_node_and_the_reaction_node(apart, paths, formulation):
    # reference: Q = ∂W/∂q by central differences of the force pair's virtual work on the two nodes (the MPC's
    # grids), forces F_i = A_b a_i u_i held (body-fixed axes; cartesian: the global axis a_i); the kernel's share
    # of u is its force at u minus its force at u = 0
    st = apart.with_(actuators=apart.actuators.with_(formulation=formulation))
    plant = ExudynPlant(st, SolverSettings(actuator_paths=paths))
    u = np.random.default_rng(4).normal(size=plant.n_actuators)
    plant.step(u, np.zeros(3), 20 / 8000)
    sy = plant.system
    q = sy.q_total()
    _, a = sy.frames(q)
    acts = st.actuators
    f_glob = np.array([(a[int(acts.base_body[i])] @ st.bodies[int(acts.base_body[i])].rotation.T @ acts.axis[i]
                        if formulation == "body" else acts.axis[i]) * u[i] for i in range(acts.n)])
    computed = np.zeros(q.size)
    if paths == "kernel":
        (group,) = sy.paths.groups
        local = q[group.ltg] - group.q_ref
        sy.paths.set_force(u)
        with_u = group.user_force(local, np.zeros(local.size))
        sy.paths.set_force(np.zeros(u.size))
        computed[group.ltg] = with_u - group.user_force(local, np.zeros(local.size))
    else:
        computed[np.asarray(plant.mbs.systemData.GetObjectLTGODE2(plant._loads.obj))] = plant._loads.generalized_force(q, u)
    step = 1e-7
    ref = np.array([(_pair_work(sy, q + step * e, f_glob) - _pair_work(sy, q - step * e, f_glob)) / (2 * step)
                    for e in np.eye(q.size)])
    assert np.max(np.abs(computed - ref)) < 1e-7 * np.max(np.abs(ref))
    # the pair offset across the axis has a net moment, as the MPC's: Σ (p_node − p_m) × F ≠ 0 at rest


def _rigidly_turned(sy, q, rot, about):
    """The total coordinates of ``q`` with every body frame turned by ``rot`` about ``about`` (modes kept)."""
    out = q.copy()
    r, a = sy.frames(q)
    for b, handle in enumerate(sy.bodies):
        c = handle.rigid_coords
        out[c[:3]] = about + rot @ (r[b] - about)
        w, x, y, z = np.roll(Rotation.from_matrix(rot @ a[b]).as_quat(), 1)
        out[c[3:]] = [w, x, y, z]
    return out


def test_a_large_rigid_rotation_gives_no_path_forces_and_no_measured_displacement(deformed):
    # reference: the rest state turned rigidly by 2 rad about a far point: every path displacement, force and
    # measured displacement is zero (round-off), as at rest
    plant, q = deformed
    sy = plant.system
    (group,) = sy.paths.groups
    rest = sy._out["q_ref"].copy()
    turned = _rigidly_turned(sy, rest, Rotation.from_rotvec([1.2, -0.9, 1.3]).as_matrix(), np.array([3.0, -2.0, 1.0]))
    assert np.linalg.norm(turned - rest) > 1.0
    sy.paths.set_force(np.zeros(plant.n_actuators))
    forces = group.user_force(turned[group.ltg] - group.q_ref, np.zeros(group.ltg.size))
    k = max(group.kdiag)
    assert np.max(np.abs(forces)) < 1e-12 * k
    assert np.max(np.abs(sy.paths.path_displacements(turned))) < 1e-14
    assert np.max(np.abs(sy.paths.actuator_displacement(turned))) < 1e-14
    # and the deformed state turned keeps its measured displacements and its spring forces' magnitude
    q_turned = _rigidly_turned(sy, q, Rotation.from_rotvec([1.2, -0.9, 1.3]).as_matrix(), np.array([3.0, -2.0, 1.0]))
    np.testing.assert_allclose(sy.paths.actuator_displacement(q_turned), sy.paths.actuator_displacement(q),
                               rtol=0, atol=1e-14)     # round-off of positions some metres from the origin


def test_the_linear_measurement_is_the_mpc_less_the_base_frame_turn(apart):
    # reference: the MPC row n·(t_mirror − t_node) from the structure's node rows (small motion about rest,
    # coordinates [R, θ, ζ] per body), less n·(θ_b × r0) of the base frame's rotation carrying the rest offset
    plant = ExudynPlant(apart, SolverSettings())
    sy = plant.system
    q0 = sy.q_total()
    _, _, blocks = linearized_matrices(apart)
    acts = apart.actuators
    n_lin = blocks[-1].stop
    c_mpc = np.zeros((acts.n, n_lin))
    for i in range(acts.n):
        mb, mn, bb, bn = (int(acts.mirror_body[i]), int(acts.mirror_node[i]), int(acts.base_body[i]),
                          int(acts.base_node[i]))
        t_m, _ = _node_rows(apart.bodies[mb], mn)
        t_b, _ = _node_rows(apart.bodies[bb], bn)
        c_mpc[i, blocks[mb]] += acts.axis[i] @ t_m
        c_mpc[i, blocks[bb]] -= acts.axis[i] @ t_b
        r0 = apart.global_position(mb, mn) - apart.global_position(bb, bn)
        c_mpc[i, blocks[bb].start + 3:blocks[bb].start + 6] -= np.cross(r0, acts.axis[i])
    # the same small motion in Exudyn's coordinates: translations and modal coordinates one to one, the
    # rotation by Euler parameters about the reference (δe = ½ Ḡᵀ δθ ... taken by differences of δθ)
    s0 = sy.actuator_displacement(q0)
    c = np.zeros((acts.n, n_lin))
    step = 1e-7
    for b, handle in enumerate(sy.bodies):
        blk = blocks[b]
        for k in range(blk.stop - blk.start):
            dq = q0.copy()
            if k < 3:
                dq[handle.rigid_coords[k]] += step
            elif k < 6:
                rot = Rotation.from_rotvec(step * np.eye(3)[k - 3]).as_matrix()
                a = Rotation.from_quat(np.roll(q0[handle.rigid_coords[3:]], -1)).as_matrix()
                dq[handle.rigid_coords[3:]] = np.roll(Rotation.from_matrix(rot @ a).as_quat(), 1)
            else:
                dq[handle.modal_coords[k - 6]] += step
            c[:, blk.start + k] = (sy.actuator_displacement(dq) - s0) / step
    assert np.max(np.abs(c - c_mpc)) < 1e-6 * np.max(np.abs(c_mpc))


def test_the_spring_offset_input_is_refused_for_reactions_apart(apart):
    with pytest.raises(ConfigError, match="apart across their axis"):
        ExudynPlant(apart, SolverSettings(actuator_paths="connectors", actuator_input="offset"))
