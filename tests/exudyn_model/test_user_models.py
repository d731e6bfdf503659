"""The Exudyn FFRF plant of user-style decks (``activemirror.fem_import.sample_decks``) through the import step.

Models: the free-free hinged bodies (mirror panel, back-plate, base; two hinge CBUSHes soft about y, 40 N·m/rad
each) in basic and in CP/CD frames, and the clamped segmented mirror in CP/CD frames, each imported by
:func:`activemirror.fem_import.importer.import_deck` (MYSTRAN A-set with SPOINTs as MPC-independent DOFs, SOL 101).
References: K̄⁻¹ = U K⁺ Uᵀ from scipy on the folder's A-set K and M (mean axes for the free model, a plain
solve for the clamped one) and MYSTRAN's SOL 101 influence functions; the deck's hinge stiffness and the
single-DOF formula f = √(k/J)/2π; the modal engine on the same folder for a closed-loop step. The hinged bodies
with an RBE2 hinge (``hinged_bodies(hinge="rbe2")``: two RBE2s leaving the rotation about the hinge line free, CM
12346 in basic, 12345 in the cylindrical CD frame whose z is the line, and two CBUSHes resisting only that
rotation): the same statics and modes with the RBE2s as rigid joints. The clamped segmented mirror's eigen-analysis
against the structure's own matrices and the import step's modes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg as sla

from activemirror.errors import ConfigError
from activemirror.exudyn_model.from_map import structure_from_model
from activemirror.exudyn_model.interface import actuator_pair_loads
from activemirror.exudyn_model.joints import joint_line
from activemirror.exudyn_model.plant import (
    ExudynPlant,
    damped_modes,
    linearized_damping,
    linearized_system,
    massive_basis,
)
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.exudyn_model.structure import held_coordinates, linearized_matrices, rigid_joint_rows
from activemirror.fem_import.importer import import_deck
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.matrices import load_matrices
from activemirror.fem_import.sample_decks import hinged_bodies, sample_deck, write_sample
from activemirror.studies.setup.config import study_from_dict
from activemirror.studies.setup.hinges import JointChange
from activemirror.studies.setup.plants import structure_change_of
from activemirror.studies.setup.study import simulate_study

pytestmark = [pytest.mark.slow, pytest.mark.mystran]

CASES = (("hinged-bodies", "basic"), ("hinged-bodies", "local"), ("segmented-mirror", "local"))
#: Fixed-interface modes kept per body [Hz]: the bodies' constraint modes make the statics exact anyway.
CUTOFF_HZ = 2000.0
#: The hinge of the hinged-bodies deck: two CBUSHes of PBUSH K5 = 40 N·m/rad about y (sample_decks).
HINGE_K_NM_PER_RAD = 2 * 40.0


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """Each case imported into a model folder: ``{(name, frames): folder}``."""
    root = tmp_path_factory.mktemp("user_models")
    out = {}
    for name, frames in CASES:
        deck, comps = write_sample(sample_deck(name, frames), root / f"{name}-{frames}-src")
        import_deck(deck, out_dir=root / f"{name}-{frames}", components=comps, cutoff_hz=3000.0)
        out[(name, frames)] = root / f"{name}-{frames}"
    return out


def _model(folder):
    return load_femodel(folder / "femodel.h5"), load_matrices(folder / "matrices.npz")


def _structure_flexibility(st):
    """Actuator flexibility of the structure's own linearization (held frames eliminated)."""
    m, k, blocks = linearized_matrices(st)
    free = np.setdiff1d(np.arange(k.shape[0]), held_coordinates(st, blocks))
    f = actuator_pair_loads(st, blocks)[free]
    return f.T @ np.linalg.pinv(k[np.ix_(free, free)], rcond=1e-13) @ f


def _exudyn_flexibility(plant):
    """C K⁺ Cᵀ with Exudyn's stiffness Jacobian at rest (constraints projected out) and C = ∂s/∂q by differences
    of the exact actuator displacement (collocated: the force pairs' generalized forces are Cᵀ)."""
    m, k, g = linearized_system(plant.exu, plant.mbs, plant.stepper.simulation_settings)
    q0 = plant.system.q_total()
    s0 = plant.system.actuator_displacement(q0)
    c = np.zeros((s0.size, q0.size))
    for j in range(q0.size):
        dq = q0.copy()
        dq[j] += 1e-7
        c[:, j] = (plant.system.actuator_displacement(dq) - s0) / 1e-7
    n = sla.null_space(g) if g.shape[0] else np.eye(k.shape[0])
    cn = c @ n
    return cn @ np.linalg.pinv(n.T @ (0.5 * (k + k.T)) @ n, rcond=1e-12) @ cn.T


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


@pytest.mark.parametrize("case", CASES, ids=["-".join(c) for c in CASES])
def test_ffrf_statics_equal_the_a_set_flexibility(folders, case, scipy_flexibility):
    fe, mats = _model(folders[case])
    st = structure_from_model(fe, mats, cutoff_hz=CUTOFF_HZ)
    ref = scipy_flexibility(fe, mats)
    # the clamped deck's back-plates are held; the free deck floats
    assert st.ground == (() if case[0] == "hinged-bodies" else (3, 4, 5))
    assert rel(_structure_flexibility(st), ref) < 1e-9             # bodies + joints + paths = the A-set's K
    assert rel(fe.actuator_flexibility(), ref) < 1e-6              # MYSTRAN SOL 101 (float32 OP2) agrees
    plant = ExudynPlant(st, SolverSettings(step_s=1 / 8000, newton_tolerance=None))
    assert rel(_exudyn_flexibility(plant), ref) < 1e-6             # numerical Jacobians of Exudyn and of C


def test_hinged_bodies_frames_give_the_same_structure(folders):
    flex = [_structure_flexibility(structure_from_model(*_model(folders[("hinged-bodies", f)]), cutoff_hz=CUTOFF_HZ))
            for f in ("basic", "local")]
    assert rel(flex[1], flex[0]) < 1e-9
    fe, _ = _model(folders[("hinged-bodies", "local")])
    plant = ExudynPlant(structure_from_model(*_model(folders[("hinged-bodies", "local")]), cutoff_hz=CUTOFF_HZ),
                        SolverSettings(step_s=1 / 8000, newton_tolerance=None))
    f, _ = plant.eigenfrequencies_hz(30)
    f_fe = fe.modes.frequencies_hz           # scipy shift-invert on the A-set (the import step)
    assert np.all(f[:6] < 0.01) and f[6] > 1.0
    assert np.max(np.abs(f[6:26] / f_fe[6:26] - 1)) < 1e-2        # first 20 elastic modes within 1 %


def test_hinge_what_if_meets_the_single_dof_formula(folders):
    fe, mats = _model(folders[("hinged-bodies", "local")])
    st = structure_from_model(fe, mats, cutoff_hz=CUTOFF_HZ)
    line = joint_line(st, "hinge")
    assert line.joints == tuple(j.name for j in st.joints if j.kind == "hinge") and len(line.joints) == 2
    np.testing.assert_allclose(np.abs(line.axis), [0.0, 1.0, 0.0], atol=1e-9)      # the deck's hinge line: y
    assert line.stiffness_nm_per_rad == pytest.approx(HINGE_K_NM_PER_RAD, rel=1e-6)
    assert sum(b.total_mass for b in st.bodies) == pytest.approx(fe.mass.mass, rel=1e-6)   # GPWG
    # a soft hinge (2 Hz, far below the panel's modes): the linearized hinge mode is the single-DOF estimate
    changed = JointChange("hinge", stiffness_hz=2.0, damping_ratio=0.05)(st)
    plant = ExudynPlant(changed, SolverSettings(step_s=1 / 8000, newton_tolerance=None))
    f, _ = plant.eigenfrequencies_hz(12)
    assert f[6] == pytest.approx(2.0, rel=1e-3)
    m, k, g = linearized_system(plant.exu, plant.mbs, plant.stepper.simulation_settings)
    hz, zeta = damped_modes(m, k, linearized_damping(plant.exu, plant.mbs, plant.stepper.simulation_settings), g,
                            f_min_hz=0.5)
    assert hz[0] == pytest.approx(2.0, rel=2e-3) and zeta[0] == pytest.approx(0.05, rel=2e-2)
    # the same what-if from a study's structure.joints
    cfg = study_from_dict({"plant": "exudyn", "structure": {"joints": {"hinge": {"stiffness_hz": 2.0,
                                                                                 "damping_ratio": 0.05}}}})
    assert structure_change_of(cfg.structure, folders[("hinged-bodies", "local")]) == \
        JointChange("hinge", 2.0, None, 0.05)


def test_modal_engine_and_ffrf_agree_on_a_closed_loop_step(folders, tmp_path):
    folder = folders[("hinged-bodies", "local")]
    runs = {}
    for plant in ("modal", "exudyn"):
        cfg = study_from_dict({"name": "step", "plant": plant, "model": {"path": str(folder / "femodel.h5")},
                               "controller": {"attitude": False, "noise": False, "quantization": False},
                               "history": {"kind": "step", "steps": 1, "amplitude_m": 1e-7, "step_s": 0.05}})
        runs[plant] = simulate_study(cfg, tmp_path / plant, progress=False)
    a = runs["modal"].results["history"]["displacement_m"]
    b = runs["exudyn"].results["history"]["displacement_m"]
    assert a.shape == b.shape
    # the modal engine (modes to 1000 Hz plus the static residual, ξ on the system's modes) against the FFRF
    # plant (Craig–Bampton bodies to 1000 Hz, ξ on each body's own modes): the same step history
    assert np.abs(a - b).max() < 3e-3 * 1e-7
    assert np.abs(a[-1] - b[-1]).max() < 2e-3 * 1e-7


def test_joint_keys_that_do_not_apply_are_errors(folders):
    folder = folders[("hinged-bodies", "local")]
    st = structure_from_model(*_model(folder), cutoff_hz=CUTOFF_HZ)
    with pytest.raises(ConfigError, match=r"structure.joints.bush: no joint of that name .* joints are \['hinge'\]"):
        JointChange("bush", stiffness_hz=2.0)(st)
    for structure in ({"hinge_hz": 8.0}, {"joints": {"petal_hinges": {"stiffness_hz": 8.0}}}):
        cfg = study_from_dict({"plant": "exudyn", "structure": structure})
        with pytest.raises(ConfigError, match=r"petal hinges are the reference model's; .*\(structure.joints.NAME\)"):
            structure_change_of(cfg.structure, folder)


def test_clamped_eigen_analysis_meets_the_import_steps_modes(folders):
    fe, mats = _model(folders[("segmented-mirror", "local")])
    st = structure_from_model(fe, mats, cutoff_hz=CUTOFF_HZ)
    plant = ExudynPlant(st, SolverSettings(step_s=1 / 8000, newton_tolerance=None))
    # the structure's own linearization (numpy, held frames eliminated, massless directions condensed)
    m, k, blocks = linearized_matrices(st)
    free = np.setdiff1d(np.arange(k.shape[0]), held_coordinates(st, blocks))
    mf, kf = m[np.ix_(free, free)], k[np.ix_(free, free)]
    t = massive_basis(mf, kf)
    f_st = np.sqrt(np.abs(sla.eigh(t.T @ kf @ t, t.T @ mf @ t, eigvals_only=True))) / (2 * np.pi)
    f_fe = fe.modes.frequencies_hz           # scipy shift-invert on the A-set (the import step)
    # Rayleigh-Ritz: the Craig-Bampton bodies bound the A-set's frequencies from above
    assert np.all(f_st[:20] >= f_fe[:20] * (1 - 1e-9))
    assert np.max(np.abs(f_st[:9] / f_fe[:9] - 1)) < 3e-4        # the nine actuator-band modes
    assert np.max(np.abs(f_st[:20] / f_fe[:20] - 1)) < 1e-2       # first 20 within 1 %
    for method in ("dense", "lanczos"):
        f, vec = plant.eigenfrequencies_hz(30, method=method)
        assert vec.shape[1] == 30
        # no rigid-body or spurious roots: the segments' frames rotate about their normals with neither mass
        # nor stiffness in the FFRF coordinates, which a plain projection leaves as a singular pencil
        assert f[0] > 30.0
        # Exudyn's numerical Jacobians against the structure's own matrices: the nine modes below the 500 Hz
        # band (a triple root at 56 Hz among them) to 2e-6, the rest (up to 1.2 kHz) to 1e-3
        err = np.abs(f / f_st[:30] - 1)
        assert err[:9].max() < 2e-6 and err.max() < 1e-3


# ------------------------------------------------------------------- RBE2s between bodies: rigid joints
RBE2_FRAMES = ("basic", "local")


@pytest.fixture(scope="module")
def rbe2_models(tmp_path_factory):
    """``{frames: (FEModel, FEMatrices, Structure)}`` of the hinged bodies with the RBE2 hinge."""
    root = tmp_path_factory.mktemp("rbe2_joints")
    out = {}
    for frames in RBE2_FRAMES:
        deck, comps = write_sample(hinged_bodies(frames, hinge="rbe2"), root / f"{frames}-src")
        import_deck(deck, out_dir=root / frames, components=comps, cutoff_hz=3000.0)
        fe, mats = _model(root / frames)
        out[frames] = (fe, mats, structure_from_model(fe, mats, cutoff_hz=CUTOFF_HZ))
    return out


def _constrained_flexibility(st):
    """Actuator flexibility of the structure's linearization in the null space of its rigid joints."""
    m, k, blocks = linearized_matrices(st)
    n = sla.null_space(rigid_joint_rows(st, blocks))
    f = n.T @ actuator_pair_loads(st, blocks)
    return f.T @ np.linalg.pinv(n.T @ k @ n, rcond=1e-13) @ f


@pytest.mark.parametrize("frames", RBE2_FRAMES)
def test_rbe2_joints_give_the_a_set_statics(rbe2_models, frames, scipy_flexibility):
    fe, mats, st = rbe2_models[frames]
    rigid = [j for j in st.joints if j.rigid]
    assert [j.name for j in rigid] == ["rbe2_861", "rbe2_862"]
    # the independent grid's drilling rotation (no stiffness on either side: dropped from the set) is not held
    assert all(sum(j.constrained) == 5 for j in rigid)
    ref = scipy_flexibility(fe, mats)
    assert rel(fe.actuator_flexibility(), ref) < 1e-6              # MYSTRAN SOL 101 (float32 OP2) agrees
    assert rel(_constrained_flexibility(st), ref) < 1e-9       # bodies + joints + constraints = the A-set's K
    plant = ExudynPlant(st, SolverSettings(step_s=1 / 8000, newton_tolerance=None))
    assert rel(_exudyn_flexibility(plant), ref) < 1e-6             # Exudyn's generic joints, numerical Jacobians


def test_rbe2_frames_agree_and_modes_meet_the_import_step(rbe2_models):
    flex = [_constrained_flexibility(rbe2_models[f][2]) for f in RBE2_FRAMES]
    assert rel(flex[1], flex[0]) < 1e-9
    fe, _, st = rbe2_models["local"]
    f, _ = ExudynPlant(st, SolverSettings(step_s=1 / 8000, newton_tolerance=None)).eigenfrequencies_hz(30)
    f_fe = fe.modes.frequencies_hz           # scipy shift-invert on the A-set (the import step)
    assert np.all(f[:6] < 0.01) and f[6] > 1.0
    assert f[6] == pytest.approx(f_fe[6], rel=1e-6)                # the hinge mode, held by the two K5 bushes
    assert np.max(np.abs(f[6:26] / f_fe[6:26] - 1)) < 5e-3        # first 20 elastic modes within 0.5 %


def test_rigid_joints_have_no_what_if_and_bad_rbe2s_are_named(rbe2_models):
    fe, mats, st = rbe2_models["basic"]
    with pytest.raises(ConfigError, match=r"structure.joints.rbe2_861: \['rbe2_861'\] are rigid .* CBUSH"):
        JointChange("rbe2_861", stiffness_scale=2.0)(st)
    assert JointChange("hinge", stiffness_scale=2.0)(st).joints     # the bushes keep their what-if
    # an RBE2 from a back-plate grid to a base grid and a mirror grid: dependents in two bodies
    bad = np.vstack([mats.rigid_elements, [[999, 2022, 123456, 3022], [999, 2022, 123456, 1022]]])
    with pytest.raises(ConfigError, match=r"RBE2 999: its independent grid 2022 is in component 'backplate' and its "
                                          r"dependent grids in \['mirror', 'base'\].*one RBE2 per body"):
        structure_from_model(fe, dataclasses.replace(mats, rigid_elements=bad), cutoff_hz=CUTOFF_HZ)
