"""Craig–Bampton components: the split, the assembly against the global FE modes, and the Exudyn data."""

import numpy as np
import pytest
import scipy.sparse as sp

from activemirror.errors import NastranImportError
from activemirror.fem_import.reduction.craig_bampton import (
    assemble_components,
    component_models,
    load_components,
    save_components,
    split_components,
)
from activemirror.fem_import.reduction.linalg import elastic_frequencies_hz, generalized_eigh
from activemirror.fem_import.reduction.matrices import dof_index, rigid_body_modes


@pytest.fixture(scope="module")
def split(toy):
    return split_components(toy.fe, toy.matrices)


@pytest.fixture(scope="module")
def components(toy, split):
    return component_models(toy.fe, toy.matrices, cutoff_hz=1000.0, split=split)


def test_split_adds_up_to_the_global_stiffness(toy, split):
    total = split.connector.copy()
    for rows, kc in zip(split.rows, split.stiffness, strict=True):
        total = total + sp.csr_matrix((kc.toarray().ravel(), (np.repeat(rows, rows.size), np.tile(rows, rows.size))),
                                      shape=total.shape)
    k = toy.matrices.stiffness
    assert abs(total - k).max() <= 4 * np.finfo(float).eps * abs(k).max()
    assert split.names == ("mirror", "backplane", "spike", "bus")


def test_connectors_are_the_springs_of_the_toy(toy, split):
    # the toy has 9 actuator springs and 3 interface springs: 12 grid pairs, each a 12 x 12 block
    pairs = {tuple(sorted(p)) for p in zip(*[toy.matrices.dofs[split.connector.tocoo().row, 0],
                                             toy.matrices.dofs[split.connector.tocoo().col, 0]], strict=True)
             if p[0] != p[1]}
    assert len(pairs) == toy.fe.actuators.count + 3


def test_assembled_components_reproduce_the_global_modes(toy, split, components):
    # first 30 elastic frequencies within 1 % of the global FE solution
    asm = assemble_components(toy.fe, split, components)
    f = elastic_frequencies_hz(asm.eigenvalues(), 6)
    full = toy.fe.modes.frequencies_hz[6:]
    assert np.all(np.abs(f[:30] / full[:30] - 1) < 0.01)
    assert np.all(f[:30] >= full[:30] * (1 - 1e-9))  # Rayleigh-Ritz: upper bounds


def test_assembly_converges_with_the_fixed_interface_cutoff(toy, split):
    full = toy.fe.modes.frequencies_hz[6:36]
    errors = []
    for cutoff in (150.0, 400.0, 1500.0):
        asm = assemble_components(toy.fe, split, component_models(toy.fe, toy.matrices, cutoff_hz=cutoff, split=split))
        errors.append(np.abs(elastic_frequencies_hz(asm.eigenvalues(), 6)[:30] / full - 1).max())
    assert errors[0] > errors[1] > errors[2]


def test_assembled_static_flexibility_equals_the_influence_functions(toy, split, components, round_off):
    # the actuator grids are boundary grids: the constraint modes make the statics exact
    asm = assemble_components(toy.fe, split, components)
    flex = asm.static_response()
    assert np.abs(flex - toy.flexibility).max() < round_off * np.abs(toy.flexibility).max()


def test_exudyn_rigid_body_invariants(toy, split, components):
    # second computation: the rigid-body mass matrix RᵀMR of each component's own M about the origin
    for comp, rows, mc in zip(components, split.rows, split.mass, strict=True):
        r = rigid_body_modes(toy.matrices.dofs[rows], toy.fe.grid_ids, toy.fe.grid_xyz)
        mrr = r.T @ mc @ r
        assert comp.total_mass == pytest.approx(mrr[0, 0], rel=1e-14)
        assert np.abs(comp.inertia_local - mrr[3:, 3:]).max() < 1e-13 * np.abs(mrr[3:, 3:]).max()
        # the translation-rotation block of RᵀMR is −m S(c)
        assert np.abs(comp.chi_u * comp.total_mass - [mrr[1, 5], mrr[2, 3], mrr[0, 4]]).max() < 1e-13 * mrr[0, 0]
        assert comp.lumped_mass.sum() == pytest.approx(3 * comp.total_mass, rel=1e-14)


def test_ffrf_basis_with_frame_motion_spans_the_craig_bampton_space(toy, split, components):
    # linearised FFRF body: u = Φ₆ R − X₆ θ + Ψ_f ζ (docs/design/exudyn.md §1), mass matrix from the stored invariants.
    # Its free-floating frequencies must equal those of the component's full Craig-Bampton matrices.
    for comp in components:
        m, chi = comp.total_mass, comp.chi_u
        s = np.array([[0, -chi[2], chi[1]], [chi[2], 0, -chi[0]], [-chi[1], chi[0], 0]])
        nf = comp.ffrf_columns.size
        mass = np.block([
            [m * np.eye(3), -m * s, comp.m_phit_psi],
            [m * s, comp.inertia_local, -comp.m_xref_tilde_psi],
            [comp.m_phit_psi.T, -comp.m_xref_tilde_psi.T, comp.mass_matrix_reduced],
        ])
        stiff = np.zeros((6 + nf, 6 + nf))
        stiff[6:, 6:] = comp.stiffness_matrix_reduced
        ffrf = elastic_frequencies_hz(generalized_eigh(stiff, mass)[0], 6)
        cb = elastic_frequencies_hz(generalized_eigh(comp.stiffness, comp.mass)[0], 6)
        assert np.allclose(ffrf, cb, rtol=1e-7), comp.name


def test_mode_basis_rows_follow_exudyn_order(toy, components):
    comp = components[0]
    t = comp.mode_basis_translational
    assert t.shape == (3 * comp.grid_ids.size, comp.n_coordinates - 6)
    j = 4
    row6 = 6 * j + np.arange(3)
    assert np.array_equal(t[3 * j:3 * j + 3], comp.basis[np.ix_(row6, comp.ffrf_columns)])
    # the frame grid's basis rows vanish: it is attached to the FFRF frame
    frame = int(np.searchsorted(comp.grid_ids, comp.frame_grid))
    assert np.all(t[3 * frame:3 * frame + 3] == 0.0)


def test_save_and_load(tmp_path, components):
    path = save_components(components, tmp_path / "components.h5")
    back = load_components(path)
    assert [c.name for c in back] == [c.name for c in components]
    for a, b in zip(components, back, strict=True):
        assert np.array_equal(a.basis, b.basis) and np.array_equal(a.mass, b.mass)
        assert a.frame_grid == b.frame_grid and a.total_mass == b.total_mass


def test_non_invariant_connector_is_refused(toy):
    # a scalar spring between the z DOFs of two grids 0.5 m apart (a CELAS) resists rigid rotation
    dofs = toy.matrices.dofs
    i, j = dof_index(dofs, [1000, 2012], [3, 3])
    e = np.zeros(dofs.shape[0])
    e[i], e[j] = 1.0, -1.0
    bad = toy.matrices.with_(stiffness=(toy.matrices.stiffness + sp.csr_matrix(1e4 * np.outer(e, e))).tocsr())
    with pytest.raises(NastranImportError, match="rigid-body"):
        split_components(toy.fe, bad)


def test_large_assembly_path_agrees_with_the_dense_one(toy, split, components, monkeypatch, round_off):
    # shift-invert Lanczos (used above 3000 coordinates) against the dense eigensolution of the same assembly;
    # 10 × round_off for eigenvalue perturbation as in test_modal.test_mass_properties_from_the_fe_rigid_modes
    asm = assemble_components(toy.fe, split, components)
    dense_w2, dense_static = asm.eigenvalues(), asm.static_response()
    monkeypatch.setattr("activemirror.fem_import.reduction.craig_bampton._DENSE_ASSEMBLY", 10)
    sparse_w2 = asm.eigenvalues(n_modes=40)
    assert np.abs(sparse_w2[6:40] / dense_w2[6:40] - 1).max() < 10 * round_off
    assert np.abs(asm.static_response() - dense_static).max() < round_off * np.abs(dense_static).max()
