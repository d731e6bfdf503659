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
    return free_free_body("petal", K.tocsr(), M.tocsr(), pos, 6), hinge_node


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
    assert f[6] == pytest.approx(f_target, rel=0.05)    # issue: within 5 % (node 5.999/19.84, patch 5.997/19.77, auto 5.998/19.81 Hz)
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
    assert delta / np.sqrt(4 * np.pi**2 + delta**2) == pytest.approx(zeta, rel=0.05)   # measured 0.0499


def test_collinear_patch_is_refused():
    from activemirror.errors import ConfigError

    structure, _, _ = _structure(1.0, (0, 1, 2))   # three nodes on the hinge edge: no rotation can be fitted
    with pytest.raises(ConfigError, match="non-collinear"):
        ExudynPlant(structure)
