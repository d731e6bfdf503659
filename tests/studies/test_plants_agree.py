"""The three plants agree on the attitude channel: plant_from_model on the coarse reference and a user's model.

References: the rigid closed form θ = τt²/2I of a constant torque τ about an attitude axis, I the moment of the
FE mass properties (MYSTRAN's grid-point weight generator) about that axis; the attitude axes of
fem_import.model.attitude_axes on the same mass properties, against model info --json and the FFRF structure;
the FE mode shapes of a hinge's two grids for the modal engine's joint channel, against the FFRF plant's
connector outputs on the same open-loop response.
"""

from __future__ import annotations

import numpy as np
import pytest

from activemirror.errors import ConfigError
from activemirror.exudyn_model.plant import ExudynPlant, linearized_system
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.fem_import.importer import import_deck
from activemirror.fem_import.info import folder_info
from activemirror.fem_import.model import attitude_axes, load_femodel
from activemirror.fem_import.reference.info import model_info
from activemirror.fem_import.sample_decks import sample_deck, write_sample
from activemirror.studies import plant_from_model
from activemirror.studies.setup.hinges import hinge_lines_of
from activemirror.studies.whatif.hinge_whatif import hinge_modes

pytestmark = [pytest.mark.slow, pytest.mark.mystran]

KINDS = ("modal", "guyan", "ffrf")
#: Torque [N·m] (the study's saturation, §6) held for RUN_S [s]: long against the slowest elastic modes (the
#: mirror segments on their 1 N/m actuator springs, about 0.5 Hz), whose quasi-static share then fades as 1/t².
#: Over SHORT_S [s] the segments still lag the bus, on every plant alike.
TORQUE_NM, RUN_S, SHORT_S = 0.1, 2.0, 0.5
#: Integrator step of the Exudyn plants [s]: the run is a slow rigid rotation (the modal engine is exact).
STEP_S = 2e-3


@pytest.fixture(scope="module")
def coarse(tmp_path_factory, coarse_model):
    out = tmp_path_factory.mktemp("plants_agree_coarse")
    coarse_model(out)
    return out, load_femodel(out / "femodel.h5")


@pytest.fixture(scope="module")
def plants(coarse):
    folder, _ = coarse
    return {kind: plant_from_model(folder, kind, step_s=None if kind == "modal" else STEP_S,
                                   joints=kind != "guyan") for kind in KINDS}


def _hold(plant, torque, duration, n=10):
    plant.reset()
    for _ in range(n):
        m = plant.advance(np.zeros(plant.n_actuators), torque, duration / n)
    return m


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_a_constant_torque_follows_the_rigid_closed_form(coarse, plants, kind, axis):
    _, fe = coarse
    moments, _ = attitude_axes(fe.mass.inertia)
    torque = np.zeros(3)
    torque[axis] = TORQUE_NM
    m = _hold(plants[kind], torque, RUN_S)
    rigid = TORQUE_NM * RUN_S**2 / (2.0 * moments[axis])
    ratio, rate = m.attitude / rigid, m.attitude_rate / (TORQUE_NM * RUN_S / moments[axis])
    assert ratio[axis] == pytest.approx(1.0, abs=1e-2), (ratio, rate)
    assert np.abs(np.delete(ratio, axis)).max() < 1e-2, ratio   # about the other axes: no coupling
    assert rate[axis] == pytest.approx(1.0, abs=1e-2), rate


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_the_plants_agree_before_the_mirror_follows(plants, axis):
    """Over SHORT_S the rotation about the axes across the mirror runs ahead of τt²/2I (the segments lag on
    their soft axial springs); the three plants show the same, to 1 % of each other."""
    torque = np.zeros(3)
    torque[axis] = TORQUE_NM
    angle = {kind: _hold(plants[kind], torque, SHORT_S).attitude[axis] for kind in KINDS}
    assert max(abs(angle[k] / angle["modal"] - 1.0) for k in KINDS) < 1e-2, angle


def test_axes_agree_between_model_info_the_structure_and_the_modal_model(coarse, plants):
    folder, fe = coarse
    _, axes = attitude_axes(fe.mass.inertia)
    assert np.linalg.det(axes) == pytest.approx(1.0) and np.all(np.diag(axes) > 0.99)   # ≈ x, y, z
    for info in (model_info(folder), folder_info(folder)):
        assert np.allclose(np.array(info["principal_axes"]).T, axes, atol=1e-12)      # one axis per row
        assert np.allclose(info["principal_inertia_kgm2"], np.einsum("ik,ij,jk->k", axes, fe.mass.inertia, axes))
    assert np.allclose(plants["ffrf"].structure.principal_axes, axes, atol=1e-12)     # one axis per column
    engine = plants["modal"]
    model = engine.model
    rig = model.rigid
    att, tq = model.outputs.slice("attitude"), model.inputs.slice("attitude_torque")
    gain = model.C_q[att][:, rig] @ model.B[rig][:, tq]       # θ̈ per torque of the rigid part: Aᵀ J⁻¹ A
    assert np.allclose(gain, axes.T @ np.linalg.inv(fe.mass.inertia) @ axes, rtol=1e-9, atol=1e-15)


def _about_hinge_axes(structure, hinges, motion):
    """(…, n_h) rotation [rad] of each hinge about its hinge line and (…, n_h) the rest of its rotation."""
    frames = {j.name: j.frame for j in structure.joints}
    t = np.array([frames[n].T @ hinges.axis[k] for k, n in enumerate(hinges.joints)])   # axis, joint frame
    theta = motion[..., 3:]
    along = np.einsum("...hk,hk->...h", theta, t)
    return along, np.linalg.norm(theta - along[..., None] * t, axis=-1)


def test_the_modal_engine_and_the_ffrf_plant_see_the_same_hinge_motion(coarse, plants):
    """A torque about axis 0 swings the petals about their hinges: each hinge's rotation about its hinge line
    on the FFRF plant (its connector) against the modal engine's (the FE mode shapes of the hinge's two grids).
    The same pattern and sign; the modal engine's rotations are lower by up to 13 % of the largest (measured):
    the coarse model's FE modes stop at 42.5 Hz and the joint rows carry no residual flexibility, while the
    hinges' local rotation under the petals' inertial load is partly static."""
    folder, _ = coarse
    modal, ffrf = plants["modal"], plants["ffrf"]
    hinges = hinge_lines_of(folder, ffrf.structure)
    assert set(hinges.joints) <= set(modal.joint_names) and set(hinges.joints) <= set(ffrf.joint_names)
    torque = np.array([TORQUE_NM, 0.0, 0.0])
    a, b = _hold(modal, torque, SHORT_S), _hold(ffrf, torque, SHORT_S)
    rows_a = a.joint_motion[[modal.joint_names.index(n) for n in hinges.joints]]
    rows_b = b.joint_motion[[ffrf.joint_names.index(n) for n in hinges.joints]]
    rot_a = _about_hinge_axes(ffrf.structure, hinges, rows_a)[0]
    rot_b = _about_hinge_axes(ffrf.structure, hinges, rows_b)[0]
    assert np.isfinite(rot_a).all() and np.abs(rot_b).max() > 0.0
    big = np.abs(rot_b) > 0.5 * np.abs(rot_b).max()
    assert np.all(np.sign(rot_a[big]) == np.sign(rot_b[big]))
    assert np.abs(rot_a - rot_b).max() < 0.2 * np.abs(rot_b).max(), (rot_a, rot_b)


def test_hinge_modes_carry_their_shapes_and_each_hinges_motion(coarse, plants):
    """Each hinge mode turns its hinges about their hinge lines: the rotation about the line against the rest
    of the hinge rotation; and the hinges' spring energy ½ΣδᵀKδ from the joint motion equals the mode's hinge
    share of its strain energy ½φᵀKφ (K the Exudyn stiffness Jacobian: another code path)."""
    folder, _ = coarse
    structure = plants["ffrf"].structure
    hinges = hinge_lines_of(folder, structure)
    modes = hinge_modes(structure, hinges)
    assert modes.shapes.shape[1] == modes.joint_motion.shape[0] == modes.frequencies_hz.size
    assert modes.joint_motion.shape[1:] == (len(hinges.joints), 6)
    along, rest = _about_hinge_axes(structure, hinges, modes.joint_motion)
    assert np.all(rest.max(axis=1) < 0.1 * np.abs(along).max(axis=1)), rest.max(axis=1) / np.abs(along).max(axis=1)
    stiffness = {j.name: j.stiffness for j in structure.joints}
    fresh = ExudynPlant(structure)                  # at rest: the state hinge_modes linearizes at
    _, k, _ = linearized_system(fresh.exu, fresh.mbs, fresh.stepper.simulation_settings)
    ratio = []
    for i in range(modes.frequencies_hz.size):
        d = modes.joint_motion[i]
        hinge_energy = 0.5 * sum(d[h] @ stiffness[n] @ d[h] for h, n in enumerate(hinges.joints))
        phi = modes.shapes[:, i]
        ratio.append(hinge_energy / (0.5 * phi @ k @ phi))
    assert np.allclose(ratio, modes.hinge_share, rtol=2e-2), (ratio, modes.hinge_share)


def test_plant_from_model_rejects_what_it_cannot_build(coarse):
    folder, _ = coarse
    with pytest.raises(ConfigError, match="allowed"):
        plant_from_model(folder, "exudyn")
    with pytest.raises(ConfigError, match="no step_s"):
        plant_from_model(folder, "modal", step_s=1e-4)
    with pytest.raises(ConfigError, match="positive"):
        plant_from_model(folder, "guyan", step_s=0.0)
    with pytest.raises(ConfigError, match="no joints"):
        plant_from_model(folder, "guyan", joints=True)
    with pytest.raises(ConfigError, match="femodel.h5"):
        plant_from_model(folder / "deck", "modal")


@pytest.fixture(scope="module")
def user_folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("plants_agree_user")
    deck, comps = write_sample(sample_deck("hinged-bodies", "local"), root / "src")
    import_deck(deck, out_dir=root / "model", components=comps, cutoff_hz=3000.0)
    return root / "model"


@pytest.mark.parametrize("kind", KINDS)
def test_a_user_models_plants_follow_the_rigid_closed_form(user_folder, kind):
    """The hinged bodies name no bus grid: the modal engine and the Guyan path read the mean-axis rotation and
    take the torque as its inertial load; the FFRF plant turns its bus body (the heaviest), with the full
    Newton iteration (a rigid rotation is not a small motion about the Jacobian at rest)."""
    fe = load_femodel(user_folder / "femodel.h5")
    moments, _ = attitude_axes(fe.mass.inertia)
    plant = plant_from_model(user_folder, kind, step_s={"modal": None, "guyan": 1e-3, "ffrf": 5e-4}[kind],
                             solver=SolverSettings() if kind == "ffrf" else None)
    for axis in range(3):
        torque = np.zeros(3)
        torque[axis] = 0.01
        m = _hold(plant, torque, 2.0)
        assert m.attitude[axis] / (0.01 * 2.0**2 / (2 * moments[axis])) == pytest.approx(1.0, abs=1e-2)
