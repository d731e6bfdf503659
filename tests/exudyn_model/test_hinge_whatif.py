"""Hinge what-if: the hinge stiffness is a connector parameter; the petal mode follows the single-DOF estimate."""

import numpy as np
import pytest
import scipy.sparse as sp

from activemirror.exudyn_model.bases import free_free_body
from activemirror.exudyn_model.bodies import RigidBodyData
from activemirror.exudyn_model.modes import name_modes
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.exudyn_model.structure import Actuators, Joint, Structure
from activemirror.fem_import.reduction.examples import frame_element

SECTION = dict(E=7.0e10, G=2.7e10, A=3.0e-4, Iy=1.0e-7, Iz=1.0e-7, J=2.0e-7, rho=2.0e3)  # stiff sandwich strip
N, SIDE, X0 = 5, 0.6, 0.6   # petal: 5 × 5 beam grillage, 0.6 m square, hinge edge at x = 0.6 m


def _petal():
    xs = np.linspace(X0, X0 + SIDE, N)
    ys = np.linspace(-SIDE / 2, SIDE / 2, N)
    pos = np.array([[x, y, 0.0] for x in xs for y in ys])
    K = sp.lil_matrix((6 * N * N, 6 * N * N))
    M = sp.lil_matrix((6 * N * N, 6 * N * N))
    for i in range(N):
        for j in range(N):
            a = i * N + j
            for b in ([a + N] if i + 1 < N else []) + ([a + 1] if j + 1 < N else []):
                k, m = frame_element(pos[a], pos[b], **SECTION)
                idx = np.r_[6 * a:6 * a + 6, 6 * b:6 * b + 6]
                K[np.ix_(idx, idx)] += k
                M[np.ix_(idx, idx)] += m
    hinge_node = N // 2                     # middle node of the edge x = X0
    return free_free_body("petal", K.tocsr(), M.tocsr(), pos, 6, grid_ids=np.arange(101, 101 + N * N)), hinge_node


def _structure(k_hinge, patch=()):
    petal, node = _petal()
    point = petal.positions[node]
    central = RigidBodyData(name="central", total_mass=1.0e4, chi_u=np.zeros(3), inertia_local=1.0e4 * np.eye(3),
                            origin=np.zeros(3), rotation=np.eye(3), positions=point[None, :], grid_ids=np.array([1]))
    frame = np.column_stack([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]])   # joint z = hinge axis = global y
    stiff = np.diag([1e9, 1e9, 1e9, 1e8, 1e8, k_hinge])
    hinge = Joint("hinge", 0, 0, 1, node, point, frame, stiff, np.zeros((6, 6)), kind="hinge", patch_b=patch)
    acts = Actuators(mirror_body=np.array([1]), mirror_node=np.array([N * N - 1]), base_body=np.array([0]),
                     base_node=np.array([0]), axis=np.array([[0, 0, 1.0]]))
    return Structure(bodies=(central, petal), joints=(hinge,), actuators=acts, bus=0), petal, point


def _inertia_about_hinge(petal, point):
    # parallel-axis theorem on the exact 6-DOF inertia of the petal about its frame origin
    m, c = petal.total_mass, petal.chi_u
    i_c = petal.inertia_local - m * (c @ c * np.eye(3) - np.outer(c, c))
    r = c - point
    i_p = i_c + m * (r @ r * np.eye(3) - np.outer(r, r))
    return i_p[1, 1]


#: a three-node patch around the hinge node (edge nodes either side + the inner neighbour), like the three
#: independent grids of the reference deck's hinge RBE2s
PATCH = (N // 2 - 1, N // 2 + 1, N + N // 2)


@pytest.mark.parametrize("patch", [(), PATCH, "auto"], ids=["node", "patch", "auto-patch"])
@pytest.mark.parametrize("f_target", [6.0, 20.0])
def test_hinge_stiffness_moves_petal_mode_to_single_dof_estimate(f_target, patch):
    from activemirror.exudyn_model.system import hinge_patches

    structure, petal, point = _structure(1.0, () if patch == "auto" else patch)
    if patch == "auto":   # the 4 nearest nodes of the hinge node (non-collinear), hinge_patches
        structure = hinge_patches(structure, 4)
        assert len(structure.joints[0].patch_b) >= 4 and structure.joints[0].patch_a == ()
    j_hinge = _inertia_about_hinge(petal, point)
    k = j_hinge * (2 * np.pi * f_target) ** 2            # single-DOF estimate f = √(k/J) / 2π
    stiffened = structure.with_joint("hinge", stiffness=structure.joints[0].with_rotational_stiffness(k).stiffness)
    plant = ExudynPlant(stiffened)
    f, vec = plant.eigenfrequencies_hz(12)
    assert np.all(f[:6] < 0.1)
    assert f[6] == pytest.approx(f_target, rel=0.05)    # requirement: within 5 %
    assert f[7] > 2 * f_target                           # the hinge mode is the isolated petal mode
    assert name_modes(plant, vec, f)[6] == "joint:hinge"   # named by its strain energy


def test_hinge_damper_gives_the_single_dof_damping_ratio():
    # hinge at 6 Hz with a rotational damper c = 2 ξ √(k J), ξ = 0.05 (single-DOF estimate); free decay after
    # a 10 ms actuator pulse, log decrement of the per-period maxima (5-step average removes the petal's
    # 200 Hz bending ripple)
    structure, petal, point = _structure(1.0)
    j_hinge = _inertia_about_hinge(petal, point)
    f_hinge, zeta = 6.0, 0.05
    k = j_hinge * (2 * np.pi * f_hinge) ** 2
    damped = structure.joints[0].with_rotational_stiffness(k, 2 * zeta * np.sqrt(k * j_hinge))
    plant = ExudynPlant(structure.with_joint("hinge", stiffness=damped.stiffness, damping=damped.damping),
                        SolverSettings(step_s=1e-3))
    plant.step(np.array([1.0]), np.zeros(3), 0.01)
    y = []
    for _ in range(800):
        plant.step(np.array([0.0]), np.zeros(3), 1e-3)
        y.append(plant.measure().actuator_displacement[0])
    smooth = np.convolve(y, np.ones(5) / 5, mode="valid")
    period = int(round(1 / f_hinge / 1e-3))
    peaks = [smooth[i * period:(i + 1) * period].max() for i in range(smooth.size // period)]
    delta = np.log(peaks[0] / peaks[-1]) / (len(peaks) - 1)
    assert delta / np.sqrt(4 * np.pi**2 + delta**2) == pytest.approx(zeta, rel=0.05)


def test_collinear_patch_is_refused():
    from activemirror.errors import ConfigError

    structure, _, _ = _structure(1.0, (0, 1, 2))   # three nodes on the hinge edge: no rotation can be fitted
    with pytest.raises(ConfigError, match="non-collinear"):
        ExudynPlant(structure)


# ------------------------------------------------------------------ linearized damping matrix
def _linearized_all(structure):
    from activemirror.exudyn_model.plant import linearized_damping, linearized_system

    plant = ExudynPlant(structure)
    s = plant.stepper.simulation_settings
    m, k, g = linearized_system(plant.exu, plant.mbs, s)
    return plant, m, k, linearized_damping(plant.exu, plant.mbs, s), g


def test_linearized_damping_gives_the_bodies_modal_damping_ratio():
    """A petal with modal damping ζ = 0.005 on its own free-free modes (notes §3, modal damping
    2ζω_i on mass-normalised modes), joined to the central body by springs so soft (1e-3 N/m, N·m/rad) that
    it floats free: every elastic mode of the linearized (M, C, K) has ζ = 0.005, the value put in."""
    from activemirror.exudyn_model.plant import damped_modes

    petal, node = _petal()
    petal = petal.with_modal_damping(0.005)
    point = petal.positions[node]
    central = RigidBodyData(name="central", total_mass=1.0e4, chi_u=np.zeros(3), inertia_local=1.0e4 * np.eye(3),
                            origin=np.zeros(3), rotation=np.eye(3), positions=point[None, :], grid_ids=np.array([1]))
    soft = Joint("soft", 0, 0, 1, node, point, np.eye(3), 1e-3 * np.eye(6), np.zeros((6, 6)), kind="hinge")
    acts = Actuators(mirror_body=np.array([1]), mirror_node=np.array([N * N - 1]), base_body=np.array([0]),
                     base_node=np.array([0]), axis=np.array([[0, 0, 1.0]]), k_transverse=1e-3, k_axial=1e-3)
    plant, m, k, c, g = _linearized_all(Structure(bodies=(central, petal), joints=(soft,), actuators=acts, bus=0))
    body = plant.system.bodies[1]
    assert np.allclose(c[np.ix_(body.modal_coords, body.modal_coords)], petal.damping_reduced, rtol=1e-6,
                       atol=1e-9 * np.abs(petal.damping_reduced).max())
    f, zeta = damped_modes(m, k, c, g, f_min_hz=1.0)
    assert f.size == petal.n_modes and f[0] > 50.0       # the petal's elastic modes
    assert np.allclose(zeta, 0.005, rtol=1e-3)


def test_linearized_damping_gives_the_hinge_damper_ratio():
    """Hinge at 6 Hz with the damper c = 2ζ√(kJ), ζ = 0.05 (single-DOF estimate of the rigid petal on its
    hinge line, J by the parallel-axis theorem; studies.hinge_whatif.single_dof_damping): the hinge mode of the
    linearized (M, C, K) has that damping ratio within 1 % (the petal is not quite rigid), as the free decay of
    test_hinge_damper_gives_the_single_dof_damping_ratio shows. Less the bodies' modal damping
    (ExudynSystem.body_damping_matrix), the damping Jacobian equals the indirect route the hinge what-if used
    (C_h = K(k + c) − K(k): a RigidBodySpringDamper at rest is linear in its stiffness and damping alike)."""
    from activemirror.exudyn_model.plant import damped_modes

    structure, petal, point = _structure(1.0)
    structure = structure.with_(bodies=(structure.bodies[0], petal.with_modal_damping(0.005)))
    j_hinge = _inertia_about_hinge(petal, point)
    zeta_in = 0.05
    k = j_hinge * (2 * np.pi * 6.0) ** 2
    c_hinge = 2 * zeta_in * np.sqrt(k * j_hinge)
    damped = structure.joints[0].with_rotational_stiffness(k, c_hinge)
    structure = structure.with_joint("hinge", stiffness=damped.stiffness, damping=damped.damping)
    plant, m, kk, c, g = _linearized_all(structure)
    f, zeta = damped_modes(m, kk, c, g, f_min_hz=1.0)
    assert f[0] == pytest.approx(6.0, rel=0.05)
    assert zeta[0] == pytest.approx(zeta_in, rel=0.01)
    assert np.all(zeta[1:] < 0.2 * zeta_in)   # bending modes: 0.005 + the little hinge motion they have
    as_stiffness = structure.with_joint("hinge", stiffness=damped.stiffness + damped.damping)
    _, _, k_plus, _, _ = _linearized_all(as_stiffness)
    c_h = c - plant.system.body_damping_matrix()
    assert np.allclose(c_h, k_plus - kk, rtol=0, atol=1e-6 * np.abs(c_h).max())


def test_rbe2_patch_is_the_joint_grid_and_its_dependents_else_nearest_nodes(caplog):
    """hinge_patches with rbe2: the joint grid (weight 1 − 3·1e-3) and its RBE2 dependents (1e-3 each); a joint
    grid without an RBE2 falls back to the nearest nodes, logged. The hinge mode of the RBE2 patch is that of
    the single-node marker within 1e-3 (the toy's "RBE2" grids are not rigid, so not more)."""
    import logging

    from activemirror.exudyn_model.system import RBE2_DEPENDENT_WEIGHT, hinge_patches

    structure, petal, point = _structure(1.0)
    j_hinge = _inertia_about_hinge(petal, point)
    k = j_hinge * (2 * np.pi * 6.0) ** 2
    structure = structure.with_joint("hinge", stiffness=structure.joints[0].with_rotational_stiffness(k).stiffness)
    node = structure.joints[0].node_b
    grid = int(petal.grid_ids[node])
    deps = tuple(int(petal.grid_ids[n]) for n in PATCH)
    patched = hinge_patches(structure, rbe2={grid: deps})
    j = patched.joints[0]
    assert j.patch_a == () and j.patch_b == (node, *PATCH)
    assert j.patch_weights_b == pytest.approx((1 - 3 * RBE2_DEPENDENT_WEIGHT,) + (RBE2_DEPENDENT_WEIGHT,) * 3)
    f_rbe2 = ExudynPlant(patched).eigenfrequencies_hz(8)[0][6]
    f_node = ExudynPlant(structure).eigenfrequencies_hz(8)[0][6]
    assert f_rbe2 == pytest.approx(f_node, rel=1e-3)
    with caplog.at_level(logging.INFO, logger="activemirror.exudyn_model.system"):
        fallback = hinge_patches(structure, 4, rbe2={grid + 1000: deps})
    assert "no RBE2 independent grid" in caplog.text
    assert len(fallback.joints[0].patch_b) >= 4 and fallback.joints[0].patch_weights_b == ()
