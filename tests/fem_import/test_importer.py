"""``import_deck``: one model folder from a deck, checked against independent references.

* Free-free influence functions (hinged bodies, automatic determinate support) equal the pseudo-inverse
  solution f ↦ K⁺f on MYSTRAN's A-set K for the self-equilibrated actuator loads (numpy, no support), and the
  support carries no reaction.
* The same structure written in basic and in rotated/cylindrical/spherical CP and CD frames gives the same
  frequencies, flexibility and basic-frame translations (a shell's drilling rotation carries no stiffness, so
  its value is a choice of the writing and of MYSTRAN's AUTOSPC, not a result).
* The recovered mode shapes equal MYSTRAN's own SOL 103 shapes (its G-set recovery) for isolated modes; the
  SPOINT rows equal S = n·(u_mirror − u_body) of the actuator map.
* ``plate_py`` (free-free NX plate): six rigid-body modes, the elastic frequencies of the NX Nastran OP2 within
  the MIN4-versus-NX element difference, GPWG mass = ρ t A.
* An ill-conditioned SOL 101 is an error naming the deck and MYSTRAN's EPSILON.
* An RBE3's reference grid (mass with rotary inertia, rotated CD frames on the independent grids) is recovered
  as MYSTRAN's own SOL 103 recovers it.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from activemirror.errors import NastranImportError, SolverRunError
from activemirror.fem_import._pynastran import new_bdf
from activemirror.fem_import.actuators import spoint_shapes_from_grids
from activemirror.fem_import.deck import deck_text
from activemirror.fem_import.importer import (
    a_set_modes,
    determinate_support,
    import_deck,
    rigid_mode_count,
    singular_free_basis,
)
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.op2 import read_op2_modes
from activemirror.fem_import.recovery import g_set_recovery
from activemirror.fem_import.reduction.matrices import load_matrices
from activemirror.fem_import.reduction.nastran import read_deck
from activemirror.fem_import.sample_decks import sample_deck, write_sample
from activemirror.fem_import.solve import solve_deck

pytestmark = pytest.mark.mystran


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    """(deck path, model folder, facts) of each sample deck in each frame writing, modes up to 400 Hz."""
    out = {}
    for name in ("segmented-mirror", "hinged-bodies"):
        for frames in ("basic", "local"):
            folder = tmp_path_factory.mktemp(f"{name}-{frames}")
            deck, _ = write_sample(sample_deck(name, frames), folder / "input")
            facts = import_deck(deck, out_dir=folder / "model", cutoff_hz=400.0)
            out[name, frames] = deck, folder / "model", facts
    return out


def _model(imported, name, frames):
    return load_femodel(imported[name, frames][1] / "femodel.h5")


def test_the_folder_holds_modes_influence_mass_matrices_and_solver_files(imported):
    deck, folder, facts = imported["hinged-bodies", "local"]
    model = load_femodel(folder / "femodel.h5")
    assert model.modes is not None and model.influence is not None and model.mass is not None
    assert model.modes.count == facts.n_modes and model.modes.frequencies_hz[-1] <= 400.0
    mats = load_matrices(folder / "matrices.npz")
    assert mats.set_name == "A" and mats.size > 0
    names = {p.suffix.upper() for p in (folder / "mystran").iterdir()}
    assert {".F06", ".OP2", ".DAT"} <= names


def test_free_free_influence_equals_the_pseudo_inverse_on_the_a_set(imported):
    """K⁺ f for the self-equilibrated SPOINT loads f = G_Sᵀ e (G_S: the SPOINT rows of the recovery map)."""
    deck, folder, facts = imported["hinged-bodies", "local"]
    model = load_femodel(folder / "femodel.h5")
    assert facts.n_rigid == 6 and len(facts.support) == 6
    assert facts.reaction_n < 1e-9  # self-equilibrated loads: zero reactions on a determinate support
    assert facts.epsilon < 1e-8
    mats = load_matrices(folder / "matrices.npz").without_null_dofs()
    bulk, _ = read_deck(deck)
    rec = g_set_recovery(bulk, mats.dofs, grid_ids=model.grid_ids, grid_xyz=model.grid_xyz,
                         grid_cd_rotation=model.grid_cd_rotation, spoint_ids=model.spoint_ids, mpc_ids=[2])
    g_s = rec.matrix[6 * model.grid_ids.size:].toarray()  # SPOINT rows
    k = mats.stiffness.toarray()
    flex = g_s @ np.linalg.pinv(k, rcond=1e-12, hermitian=True) @ g_s.T
    np.testing.assert_allclose(model.actuator_flexibility(), flex[np.ix_(*[np.searchsorted(
        model.spoint_ids, model.actuators.spoint_ids)] * 2)], rtol=2e-5, atol=2e-5 * np.abs(flex).max())


@pytest.mark.parametrize("name", ["segmented-mirror", "hinged-bodies"])
def test_basic_and_local_frames_give_the_same_model(imported, name):
    basic, local = _model(imported, name, "basic"), _model(imported, name, "local")
    elastic = basic.modes.frequencies_hz > 1.0
    np.testing.assert_allclose(local.modes.frequencies_hz[elastic], basic.modes.frequencies_hz[elastic], rtol=1e-9)
    np.testing.assert_allclose(local.actuator_flexibility(), basic.actuator_flexibility(), rtol=1e-5,
                               atol=1e-6 * np.abs(basic.actuator_flexibility()).max())
    np.testing.assert_allclose(local.mass.mass, basic.mass.mass, rtol=1e-6)
    f = basic.modes.frequencies_hz
    for i in np.flatnonzero(elastic):
        isolated = (i == 0 or f[i] - f[i - 1] > 1e-3 * f[i]) and (i + 1 == f.size or f[i + 1] - f[i] > 1e-3 * f[i])
        if isolated:
            # translations: a shell's drilling rotation has no stiffness, so its value is a choice of the writing
            a, b = basic.modes.grid_shapes[i, :, :3].ravel(), local.modes.grid_shapes[i, :, :3].ravel()
            assert abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b)) == pytest.approx(1.0, abs=1e-9)


def test_recovered_shapes_equal_mystran_sol103_and_the_actuator_map(imported):
    deck, folder, _ = imported["segmented-mirror", "local"]
    model = load_femodel(folder / "femodel.h5")
    mystran = solve_deck(deck, sol=103, n_modes=6)
    f_ours, f_mys = model.modes.frequencies_hz, mystran.modes.frequencies_hz
    np.testing.assert_allclose(f_ours[:6], f_mys[:6], rtol=1e-5)  # MYSTRAN's Lanczos, single-precision OP2
    for i in range(6):
        if min(abs(f_ours[i] - f_ours[j]) for j in range(f_ours.size) if j != i) > 1e-3 * f_ours[i]:
            a, b = model.modes.grid_shapes[i, :, :3].ravel(), mystran.modes.grid_shapes[i, :, :3].ravel()
            assert abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b)) > 1 - 1e-6
    act = model.actuators
    cols = np.searchsorted(model.spoint_ids, act.spoint_ids)
    formed = spoint_shapes_from_grids(model.modes.grid_shapes, model.grid_ids, act)
    np.testing.assert_allclose(model.modes.spoint_shapes[:, cols], formed, atol=1e-9 * np.abs(formed).max())


def test_sliced_route_equals_the_dense_pencil(imported):
    _, folder, _ = imported["segmented-mirror", "local"]
    mats = load_matrices(folder / "matrices.npz").without_null_dofs()
    t = singular_free_basis(mats.stiffness, mats.mass, mats.dofs)
    k, m = (t.T @ mats.stiffness @ t).tocsr(), (t.T @ mats.mass @ t).tocsr()
    lam, vec, _ = a_set_modes(k, m, cutoff_hz=400.0)
    shift = 1e3  # rad²/s²: M is singular (massless rotations), so solve M φ = μ (K + c M) φ, λ = 1/μ − c
    mu = scipy.linalg.eigh(m.toarray(), k.toarray() + shift * m.toarray(), eigvals_only=True)
    ref = np.sort(1.0 / mu[mu > 1e-12 * mu.max()] - shift)
    np.testing.assert_allclose(lam, ref[: lam.size], rtol=1e-9)
    assert ref[lam.size] > (2 * np.pi * 400.0) ** 2  # nothing below the cut-off left out
    np.testing.assert_allclose(vec @ (m @ vec.T), np.eye(lam.size), atol=1e-9)


def test_plate_py_free_free_against_nx_nastran(tmp_path, validation_dir):
    deck = validation_dir / "plate_py" / "plate_py.dat"
    facts = import_deck(deck, out_dir=tmp_path / "plate", n_modes=10)
    model = load_femodel(facts.model_file)
    nx = read_op2_modes(validation_dir / "plate_py" / "plate_py.op2")
    assert facts.n_rigid == 6 and rigid_mode_count(model.modes, model.grid_xyz) == 6
    # NX CQUAD4 against MYSTRAN MIN4 on a 20 × 10 mesh: the element formulations differ by a few tenths of a percent
    np.testing.assert_allclose(model.modes.frequencies_hz[6:10], np.sqrt(nx.eigenvalues[6:10]) / (2 * np.pi),
                               rtol=4e-3)
    assert model.mass.mass == pytest.approx(7.3315e-4 * 0.125 * 2.0 * 1.0, rel=1e-6)  # ρ t A (deck values)


WEAK_CHAIN = """SOL 101
CEND
MPC = 2
SPC = 1
BEGIN BULK
GRID,1,,0.,0.,0.
GRID,11,,0.,0.,0.
GRID,12,,1.,0.,0.
GRID,13,,2.,0.,0.
SPC1,1,123456,1
SPC1,1,12456,11,12,13
CELAS2,100,1.-13,11,3,1,3
CELAS2,101,1000.,11,3,12,3
CELAS2,102,1000.,12,3,13,3
CONM2,201,11,,0.2
CONM2,202,12,,0.3
SPOINT,901
MPC,2,901,1,-1.,12,3,1.
ENDDATA
"""


def test_ill_conditioned_sol101_names_the_deck_and_epsilon(tmp_path):
    """A chain held to ground by a 1e-13 N/m spring, loaded at one grid (an SPOINT that is no relative
    displacement): K is singular to working precision and MYSTRAN's EPSILON is of order one."""
    deck = tmp_path / "weak_chain.bdf"
    deck.write_text(WEAK_CHAIN)
    with pytest.raises(SolverRunError, match=r"weak_chain\.bdf: .*EPSILON error estimate is -0\.5"):
        solve_deck(deck, sol=101)


def test_import_refuses_loads_that_are_not_self_equilibrated_on_a_floating_model(tmp_path):
    deck = tmp_path / "weak_chain.bdf"
    deck.write_text(WEAK_CHAIN)
    with pytest.raises(NastranImportError, match=r"weak_chain\.bdf: a unit actuator load needs a reaction of 1"):
        import_deck(deck, out_dir=tmp_path / "model", n_modes=2)


def test_unsupported_solve_of_the_hinged_deck_agrees_only_where_it_can(imported):
    """MYSTRAN factors the free-free hinged deck on round-off pivots; the import's supported solution is the
    reference its relative displacements are held to."""
    deck, folder, _ = imported["hinged-bodies", "basic"]
    supported = load_femodel(folder / "femodel.h5").actuator_flexibility()
    floating = solve_deck(deck, sol=101).actuator_flexibility()
    assert np.abs(floating - supported).max() < 1e-3 * np.abs(supported).max()


def test_determinate_support_picks_one_dof_per_rigid_mode():
    """Two free particles on a line (x translations only): the support must hold one DOF of each."""
    dofs = np.array([[1, 1], [2, 1], [3, 1]])
    rigid = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    support = determinate_support(rigid, dofs, excluded=set())
    assert len(support) == 2 and (3, 1) in support


def _rbe3_plate():
    """A clamped 5 × 5-grid aluminium plate (half its grids in a rotated CD frame) carrying a 0.5 kg mass with
    rotary inertia on a reference grid above it, held by an RBE3 to five plate grids (two weights)."""
    bulk = new_bdf()
    bulk.add_cord2r(7, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [np.cos(0.5), np.sin(0.5), 0.0])
    for j in range(5):
        for i in range(5):
            bulk.add_grid(100 + 10 * j + i, [0.1 * i, 0.1 * j, 0.0], cd=7 if (i + j) % 2 else 0)
    bulk.add_mat1(1, 7e10, None, 0.33, rho=2700.0)
    bulk.add_pshell(1, mid1=1, t=0.002, mid2=1, mid3=1)
    for j in range(4):
        for i in range(4):
            a = 100 + 10 * j + i
            bulk.add_cquad4(1 + 4 * j + i, 1, [a, a + 1, a + 11, a + 10])
    bulk.add_grid(900, [0.23, 0.17, 0.1])
    bulk.add_conm2(901, 900, 0.5, I=[1e-3, 0.0, 1e-3, 0.0, 0.0, 2e-3])
    bulk.add_rbe3(902, 900, "123456", [1.0, 2.0], ["123", "123"], [[111, 113, 131, 133], [122]])
    bulk.add_spc1(1, "123456", [100, 104, 140, 142])
    return bulk


def test_rbe3_reference_grid_is_recovered_as_mystran_does(tmp_path):
    deck = tmp_path / "rbe3_plate.bdf"
    deck.write_text(deck_text(_rbe3_plate(), sol=103, case_control=["SPC = 1"]))
    model = load_femodel(import_deck(deck, out_dir=tmp_path / "model", n_modes=8).model_file)
    mystran = solve_deck(deck, sol=103, n_modes=8)
    np.testing.assert_allclose(model.modes.frequencies_hz, mystran.modes.frequencies_hz, rtol=1e-6)
    k = int(np.searchsorted(model.grid_ids, 900))
    for ours, theirs in zip(model.modes.grid_shapes[:, k], mystran.modes.grid_shapes[:, k], strict=True):
        sign = np.sign(ours @ theirs)  # the sign of a mode is free
        np.testing.assert_allclose(ours, sign * theirs, atol=1e-4 * np.abs(theirs).max())


def test_an_rbe2_dependent_grid_moves_rigidly_with_its_independent_grid(tmp_path):
    """u_dep = u_ind + θ_ind × (x_dep − x_ind), θ_dep = θ_ind (rigid-body kinematics, in basic)."""
    bulk = _rbe3_plate()
    bulk.add_grid(905, [0.3, 0.35, 0.12], cd=7)
    bulk.add_conm2(906, 905, 0.2)
    bulk.add_rbe2(907, 133, "123456", [905])
    deck = tmp_path / "plate.bdf"
    deck.write_text(deck_text(bulk, sol=103, case_control=["SPC = 1"]))
    model = load_femodel(import_deck(deck, out_dir=tmp_path / "model", n_modes=4).model_file)
    dep, ind = (int(np.searchsorted(model.grid_ids, g)) for g in (905, 133))
    shapes = model.modes.grid_shapes
    r = model.grid_xyz[dep] - model.grid_xyz[ind]
    expected = shapes[:, ind, :3] + np.cross(shapes[:, ind, 3:], r)
    np.testing.assert_allclose(shapes[:, dep, :3], expected, atol=1e-12 * np.abs(shapes).max())
    np.testing.assert_allclose(shapes[:, dep, 3:], shapes[:, ind, 3:], atol=1e-12 * np.abs(shapes).max())
    mystran = solve_deck(deck, sol=103, n_modes=4)  # MYSTRAN's own G-set recovery of the same grid
    for ours, theirs in zip(shapes[:, dep], mystran.modes.grid_shapes[:, dep], strict=True):
        np.testing.assert_allclose(ours, np.sign(ours @ theirs) * theirs, atol=1e-4 * np.abs(theirs).max())
