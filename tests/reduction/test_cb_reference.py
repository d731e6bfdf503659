"""Craig–Bampton components of the coarse reference satellite against MYSTRAN's own solutions.

The model is built with MYSTRAN (cached by deck hash) and K, M are MYSTRAN's A-set printout of the modal
deck. Every reference is independent of the reduction: the FE modes (scipy Sturm-checked slices on MYSTRAN's
A-set K, M of the full model), the influence functions K̄⁻¹ (MYSTRAN SOL 101 with the SPOINT/MPC actuators, a different deck and
solution), the grid-point weight generator's mass (GPWG), and the axial path stiffness of the deck (two
bearings of 1 N/m in parallel, study §2).
"""

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from hypothesis import given, settings
from hypothesis import strategies as st

from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.structure import linearized_matrices
from activemirror.fem_import.reduction.craig_bampton import (
    assemble_components,
    load_components,
    save_components,
)
from activemirror.fem_import.reduction.linalg import elastic_frequencies_hz
from activemirror.fem_import.reduction.matrices import rigid_body_modes

pytestmark = pytest.mark.mystran

#: Fixed-interface cutoff of the components [Hz]: 7× the 30th elastic FE mode (21.9 Hz); the value the shared
#: fixture ``coarse_cb_components`` builds with (tests/conftest.py, COARSE_CB_CUTOFF_HZ).
CUTOFF_HZ = 150.0
BODIES = ("central_mirror", *(f"petal_{k}" for k in range(1, 7)), "central_backplane",
          *(f"petal_backplane_{k}" for k in range(1, 7)), "bus", "solar_panels", "spike")


@pytest.fixture(scope="module")
def coarse(coarse_cb_components):
    """(FE model, prepared components, split, components, assembly) of the coarse baseline model."""
    fe, prep, split, comps = coarse_cb_components
    asm = assemble_components(prep.fe, split, comps, actuator_map=prep.actuator_map)
    return fe, prep, split, comps, asm


@pytest.fixture(scope="module")
def assembly_w2(coarse):
    """Lowest 50 ω² of the assembly by shift-invert Lanczos (the large-assembly path of AssembledModel.modes,
    checked against the dense one in test_craig_bampton.test_large_assembly_path_agrees_with_the_dense_one)."""
    asm = coarse[4]
    return np.sort(spla.eigsh(asm.K.tocsc(), k=50, M=asm.M.tocsc(), sigma=-1.0, which="LM",
                              return_eigenvectors=False))


def test_bodies_are_the_reference_components(coarse):
    fe, prep, split, comps, _ = coarse
    assert split.names == BODIES
    # the 744 stinger and actuator-body grids are condensed out; every other grid is in exactly one body
    assert not np.any(np.isin(prep.matrices.dofs[:, 0], np.arange(1500001, 1500745)))
    n_act = fe.actuators.count
    # mirror attachments are pinned (stinger rotations released): three boundary DOFs per actuator
    mirrors = [c for c in comps if c.name == "central_mirror" or c.name.startswith("petal_") and "back" not in c.name]
    assert sum(c.boundary_dofs.shape[0] for c in mirrors) == 3 * n_act
    assert all(set(c.boundary_dofs[:, 1]) == {1, 2, 3} for c in mirrors)


def test_split_adds_up_to_the_condensed_stiffness(coarse):
    _, prep, split, _, _ = coarse
    n = split.matrices.size
    total = split.connector.tocsr()
    for rows, kc in zip(split.rows, split.stiffness, strict=True):
        place = sp.csr_matrix((np.ones(rows.size), (rows, np.arange(rows.size))), shape=(n, rows.size))
        total = total + place @ kc @ place.T
    k = prep.matrices.stiffness
    # what the split drops: connector terms below 1e-12 of their element's largest (released pin DOFs)
    assert abs(total - k).max() <= 1e-11 * abs(k).max()


def test_condensed_actuator_path_is_the_bearing_pair(coarse):
    # study §2 / deck.py: two bearings of 1 N/m along the axis in parallel (stinger and housing rigid axially)
    _, prep, split, _, _ = coarse
    act = prep.fe.actuators
    dofs = split.matrices.dofs
    conn = split.connector.tocsr()
    for i in (0, 100, act.count - 1):
        zm = np.flatnonzero((dofs[:, 0] == act.mirror_grid_ids[i]) & (dofs[:, 1] == 3))[0]
        zb = np.flatnonzero((dofs[:, 0] == act.body_grid_ids[i]) & (dofs[:, 1] == 3))[0]
        assert -conn[zm, zb] == pytest.approx(2.0, rel=1e-6)


def test_mass_is_conserved(coarse):
    # GPWG of MYSTRAN's modal run (fe.mass) against the sum of the component masses (lumping keeps mass)
    fe, _, _, comps, _ = coarse
    assert sum(c.total_mass for c in comps) == pytest.approx(fe.mass.mass, rel=1e-6)


def test_assembled_components_reproduce_the_fe_modes(coarse, assembly_w2):
    """Six rigid-body modes, first 30 elastic frequencies within 1 % of the full model's FE modes.

    The part of the error not from truncation comes from lumping the stinger and actuator-body masses onto their attachment grids.
    """
    fe = coarse[0]
    w2 = assembly_w2
    f_rigid = np.sqrt(np.abs(w2[:7])) / (2 * np.pi)
    assert np.all(f_rigid[:6] < 0.05) and f_rigid[6] > 0.4   # FE: six below 0.05 Hz, first elastic 0.497 Hz
    f = elastic_frequencies_hz(w2, 6)[:30]
    full = fe.modes.frequencies_hz[6:36]
    assert np.max(np.abs(f / full - 1)) < 0.01


def test_assembled_static_flexibility_equals_the_influence_functions(coarse):
    # K̄⁻¹ of MYSTRAN SOL 101 (SPOINT/MPC actuators, unit SLOAD each); the actuator paths are condensed
    # exactly in statics, the rest of the assembly has the actuator grids as boundary: exact up to the A-set
    # printout precision (as the Guyan route on the same matrices) and the path's own flexibility with its ends
    # held (prep.residual_flexibility)
    fe, prep, _, _, asm = coarse
    flex = fe.actuator_flexibility()
    s = asm.static_response() + prep.residual_flexibility
    assert np.abs(s - flex).max() < 1e-6 * np.abs(flex).max()


def test_exudyn_invariants_of_the_reference_components(coarse):
    # second computation: the rigid-body mass matrix RᵀMR of each component's own 6-DOF M about its origin
    _, prep, split, comps, _ = coarse
    fe = prep.fe
    for comp, rows, mc in zip(comps, split.rows, split.mass, strict=True):
        r = rigid_body_modes(split.matrices.dofs[rows], fe.grid_ids, fe.grid_xyz, about=comp.origin)
        mrr = r.T @ mc @ r
        assert comp.total_mass == pytest.approx(mrr[0, 0], rel=1e-12), comp.name
        assert np.abs(comp.inertia_local - mrr[3:, 3:]).max() < 1e-12 * np.abs(mrr[3:, 3:]).max(), comp.name
        assert np.abs(comp.chi_u * comp.total_mass - [mrr[1, 5], mrr[2, 3], mrr[0, 4]]).max() < 1e-12 * mrr[0, 0]
        # the FFRF basis is free of rigid-body motion: its reduced mass is positive definite and the six
        # frame columns left out fix the rigid motion
        sla.cholesky(comp.mass_matrix_reduced)
        frame = np.setdiff1d(np.arange(comp.n_coordinates), comp.ffrf_columns)
        assert frame.size == 6


def test_fixed_interface_modes_are_mass_normalised(coarse):
    _, _, _, comps, _ = coarse
    for comp in comps:
        nb = comp.boundary_dofs.shape[0]
        if comp.n_coordinates == nb:  # back-planes: no fixed-interface mode below the cutoff
            continue
        mff = comp.mass[nb:, nb:]
        kff = comp.stiffness[nb:, nb:]
        assert np.abs(mff - np.eye(mff.shape[0])).max() < 1e-9, comp.name            # ΦᵀMΦ = I
        w2 = (2 * np.pi * comp.fixed_interface_hz) ** 2
        assert np.abs(kff - np.diag(w2)).max() < 1e-9 * max(w2.max(initial=1.0), 1.0), comp.name
        assert np.all(comp.fixed_interface_hz <= CUTOFF_HZ)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, len(BODIES) - 1), st.integers(0, 2**32 - 1))
def test_reduced_energies_equal_the_component_energies(coarse, body, seed):
    """For any CB coordinates q: qᵀK̃q and qᵀM̃q equal the energies of the expanded 6-DOF motion Ψq with the
    component's own K and M (a second computation), and qᵀM̃q > 0 (M̃ positive definite)."""
    _, _, split, comps, _ = coarse
    comp = comps[body]
    q = np.random.default_rng(seed).standard_normal(comp.n_coordinates)
    dofs = split.matrices.dofs[split.rows[body]]
    row6 = np.searchsorted(np.unique(dofs[:, 0]), dofs[:, 0]) * 6 + dofs[:, 1] - 1  # the set's grids come first
    u = comp.basis[row6] @ q
    ek, em = u @ (split.stiffness[body] @ u), u @ (split.mass[body] @ u)
    assert q @ comp.stiffness @ q == pytest.approx(ek, rel=1e-8, abs=1e-10 * np.abs(comp.stiffness).max() * q @ q)
    assert q @ comp.mass @ q == pytest.approx(em, rel=1e-10)
    assert em > 0.0


def test_save_and_load_reference_components(coarse, tmp_path):
    _, _, _, comps, _ = coarse
    back = load_components(save_components(comps, tmp_path / "cb.h5"))
    for a, b in zip(comps, back, strict=True):
        assert a.name == b.name and np.array_equal(a.basis, b.basis) and np.array_equal(a.ffrf_columns, b.ffrf_columns)


def test_rbe2_dependent_line_of_sight_grids_move_rigidly(coarse):
    # the secondary-mirror triangle (study §10) is RBE2-dependent: massless nodes of the spike body whose rows
    # are the rigid transfer of the secondary grid's motion; the rotation rows equal the independent's
    fe, prep, _, comps, _ = coarse
    spike = next(c for c in comps if c.name == "spike")
    los = [int(g) for g in fe.metadata["los_grids"].split()]
    secondary = int(prep.matrices.rigid_links[prep.matrices.rigid_links[:, 0] == los[0], 1][0])
    i, j = int(np.flatnonzero(spike.grid_ids == los[0])[0]), int(np.flatnonzero(spike.grid_ids == secondary)[0])
    assert np.allclose(spike.basis[6 * i + 3:6 * i + 6], spike.basis[6 * j + 3:6 * j + 6], rtol=0, atol=0)
    d = spike.positions[i] - spike.positions[j]
    expected = spike.basis[6 * j:6 * j + 3] + np.cross(spike.basis[6 * j + 3:6 * j + 6].T, d).T
    assert np.abs(spike.basis[6 * i:6 * i + 3] - expected).max() < 1e-12 * np.abs(spike.basis[6 * j:6 * j + 6]).max()


def test_structure_linearized_frequencies_match_the_fe_modes(coarse, assembly_w2):
    """On the reference model: the Exudyn Structure (bodies, joints, actuator paths) linearised in
    numpy about its reference configuration: six rigid modes, first 30 elastic within 1 % of the full
    model's FE modes, and the same frequencies as the Craig–Bampton assembly it was built from (same space)."""
    fe, prep, split, comps, _ = coarse
    los = [int(g) for g in fe.metadata["los_grids"].split()]
    structure = structure_from_components(prep.fe, split, comps, los_grids=los)
    assert len(structure.bodies) == len(BODIES) and structure.actuators.n == fe.actuators.count
    assert structure.actuators.k_axial == pytest.approx(2.0, rel=1e-6)   # two 1 N/m bearings in parallel
    m, k, _ = linearized_matrices(structure)
    w2 = np.sort(spla.eigsh(sp.csc_matrix(k), k=45, M=sp.csc_matrix(m), sigma=-1.0, which="LM",
                            return_eigenvectors=False))
    f = np.sqrt(np.abs(w2)) / (2 * np.pi)
    assert np.all(f[:6] < 0.05) and f[6] > 0.4
    full = fe.modes.frequencies_hz[6:36]
    assert np.max(np.abs(f[6:36] / full - 1)) < 0.01
    f_cb = elastic_frequencies_hz(assembly_w2, 6)[:30]
    assert np.max(np.abs(f[6:36] / f_cb - 1)) < 1e-6
