"""The reductions on a model solved by MYSTRAN, and the Nastran-way routes checked against the dense one.

Model: :func:`activemirror.fem_import.reduction.examples.nastran_satellite` (13 grids, 3 actuator SPOINTs,
free-floating). References: MYSTRAN's own SOL 103 modes (GIV, all 72), SOL 101 influence functions, and
its OUTPUT4 KGG/MGG. OP2 results are single precision (2⁻²⁴ ≈ 6e-8 relative), OUTPUT4 double.
"""

import argparse
import json

import numpy as np
import pytest

from activemirror.fem_import.actuators import component_map_from_dict
from activemirror.fem_import.deck import deck_text
from activemirror.fem_import.model import attitude_axes, save_femodel
from activemirror.fem_import.reduction import (
    assemble_components,
    cli,
    component_models,
    guyan_model,
    guyan_model_from_reduced,
    modal_model,
    split_components,
)
from activemirror.fem_import.reduction.craig_bampton import craig_bampton_reduce
from activemirror.fem_import.reduction.examples import nastran_satellite
from activemirror.fem_import.reduction.guyan import _axis_frames, guyan_reduce, master_set
from activemirror.fem_import.reduction.linalg import constrained_static, elastic_frequencies_hz
from activemirror.fem_import.reduction.matrices import (
    actuator_output_map,
    dof_index,
    load_matrices,
    motion_map,
    rigid_body_modes,
)
from activemirror.fem_import.reduction.nastran import a_set_matrices, g_set_matrices, rbe2_links, sol31_guyan
from activemirror.fem_import.solve import read_bulk, solve_deck

pytestmark = pytest.mark.mystran

SINGLE = 2.0**-24  # relative precision of the OP2 values
SINGLE_TOL = 8 * SINGLE  # a few single-precision roundings (sums over 72 modes, 3 SPOINTs)


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    sat = nastran_satellite()
    path = tmp_path_factory.mktemp("sat") / "sat.bdf"
    path.write_text(deck_text(sat.bulk, sol=101, case_control=list(sat.case_control)))
    cmap = component_map_from_dict(sat.components)
    modes = solve_deck(path, sol=103, n_modes=72, eig_method="giv", components=cmap)
    static = solve_deck(path, sol=101, components=cmap)
    fe = modes.with_(influence=static.influence, metadata={"bus_grid": "300", "los_grids": "400"})
    mats = g_set_matrices(nastran_satellite().bulk, case_control=sat.case_control, name="sat_kgg")
    return fe, mats


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_influence_functions_equal_the_mean_axis_flexibility_of_kgg(solved):
    # K̄⁻¹ of SOL 101 against U K⁺ Uᵀ of the exported K (study end of §4: frame independent)
    fe, mats = solved
    m = mats.without_null_dofs()
    U = actuator_output_map(m.dofs, fe.actuators).toarray()
    R = rigid_body_modes(m.dofs, fe.grid_ids, fe.grid_xyz)
    flex = U @ constrained_static(m.stiffness.toarray(), m.mass.toarray(), R, U.T)
    assert rel(fe.actuator_flexibility(), flex) < SINGLE_TOL


def test_modal_sum_over_all_modes_is_the_influence_function(solved):
    # eq. (22): with every mode kept the residual D = K̄⁻¹ − Σ X X/ω² vanishes
    fe, _ = solved
    model = modal_model(fe, cutoff_hz=1e6)
    d = model.D[model.outputs.slice("actuator_displacement"), model.inputs.slice("actuator_force")]
    assert np.abs(d).max() < SINGLE_TOL * np.abs(fe.actuator_flexibility()).max()
    assert model.rigid.sum() == 3


def test_sol31_boundary_matrices_are_the_guyan_matrices(solved):
    fe, mats = solved
    dense = guyan_model(fe, mats)
    masters = dense.master_dofs
    result = sol31_guyan(nastran_satellite().bulk, masters, case_control=nastran_satellite().case_control,
                         n_modes=8, name="sat_sol31")
    order = np.lexsort((masters[:, 1], masters[:, 0]))
    assert np.array_equal(result.master_dofs, masters[order])
    k_dense, m_dense = dense.K[np.ix_(order, order)], dense.M[np.ix_(order, order)]
    # both from the same double-precision K, M: agreement to round-off of the condensation
    assert rel(result.stiffness, k_dense) < 1e-12
    assert rel(result.mass, m_dense) < 1e-12
    # the Guyan model built from the SOL 31 matrices has the same statics and frequencies
    model = guyan_model_from_reduced(fe, result.stiffness, result.mass, result.master_dofs)
    assert rel(model.static_response(), dense.static_response()) < 1e-10
    assert rel(elastic_frequencies_hz(model.eigenvalues(), 6), elastic_frequencies_hz(dense.eigenvalues(), 6)) < 1e-10


def test_sol31_fixed_interface_modes_equal_craig_bampton_reduce(solved):
    fe, mats = solved
    m = mats.without_null_dofs()
    masters = guyan_model(fe, mats).master_dofs
    masters = masters[np.lexsort((masters[:, 1], masters[:, 0]))]
    result = sol31_guyan(nastran_satellite().bulk, masters, case_control=nastran_satellite().case_control,
                         n_modes=8, name="sat_sol31")
    # the whole structure as one "component" whose boundary is the R-set
    rows = dof_index(m.dofs, masters[:, 0], masters[:, 1])
    comp = craig_bampton_reduce(m.stiffness, m.mass, m.dofs, rows, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                                n_modes=8, frame_grid=400)
    w2 = (2 * np.pi * comp.fixed_interface_hz) ** 2
    assert rel(w2, result.fixed_interface_eigenvalues) < 1e-8  # MYSTRAN Lanczos vs scipy eigh
    nb = rows.size
    assert rel(comp.stiffness[:nb, :nb], result.kxx[:nb, :nb]) < 1e-12
    # coupling mass Ψ_bᵀ M Φ: mode signs are arbitrary, so compare M_bq M_bqᵀ
    mbq, mbq_ref = comp.mass[:nb, nb:], result.mxx[:nb, nb:]
    assert rel(mbq @ mbq.T, mbq_ref @ mbq_ref.T) < 1e-8
    # and the boundary block equals the dense Guyan mass
    _, m_guyan, _ = guyan_reduce(m.stiffness, m.mass, rows)
    assert rel(comp.mass[:nb, :nb], m_guyan) < 1e-12


def test_components_of_the_mystran_model_reproduce_its_modes(solved):
    fe, mats = solved
    split = split_components(fe, mats)
    assert split.names == ("mirror", "backplane", "bus")
    asm = assemble_components(fe, split, component_models(fe, mats, cutoff_hz=5000.0, split=split))
    full = fe.modes.frequencies_hz[6:36]
    assert np.all(np.abs(elastic_frequencies_hz(asm.eigenvalues(), 6)[:30] / full - 1) < 0.01)
    assert rel(asm.static_response(), fe.actuator_flexibility()) < SINGLE_TOL


def test_a_set_printout_equals_the_g_set_export(solved):
    # the same matrices by two MYSTRAN routes: sparse F06 print (A-set) and dense OUTPUT4 (G-set, null DOFs
    # dropped: the MPC-dependent SPOINTs and the SPC'd dummy grid)
    _, mats = solved
    sat = nastran_satellite()
    a_set = a_set_matrices(sat.bulk, case_control=sat.case_control, name="sat_kaa")
    g_set = mats.without_null_dofs()
    assert np.array_equal(a_set.dofs, g_set.dofs)
    assert abs(a_set.stiffness - g_set.stiffness).max() < 1e-15 * abs(g_set.stiffness).max()
    assert abs(a_set.mass - g_set.mass).max() < 1e-15 * abs(g_set.mass).max()


@pytest.fixture(scope="module")
def rbe2_model(tmp_path_factory):
    sat = nastran_satellite(sensor_rbe2=True)
    folder = tmp_path_factory.mktemp("sat_rbe2")
    path = folder / "sat_rbe2.bdf"
    path.write_text(deck_text(sat.bulk, sol=101, case_control=list(sat.case_control)))
    cmap = component_map_from_dict(sat.components)
    modes = solve_deck(path, sol=103, n_modes=60, eig_method="giv", components=cmap)
    static = solve_deck(path, sol=101, components=cmap)
    fe = modes.with_(influence=static.influence)
    save_femodel(fe, folder / "femodel.h5")
    return fe, path, folder


def test_rbe2_dependent_grid_follows_its_independent_grid(rbe2_model):
    # MYSTRAN's mode shapes at the RBE2-dependent grid 400 against motion_map's rigid transfer from grid 300
    fe, path, _ = rbe2_model
    links = rbe2_links(read_bulk(path))
    assert links.tolist() == [[400, 300]]
    dofs = np.column_stack([np.full(6, 300), np.arange(1, 7)])
    transfer = motion_map(dofs, fe.grid_ids, fe.grid_xyz, [400], links).toarray()
    shapes = fe.modes.grid_shapes
    recovered = np.einsum("ij,mj->mi", transfer, shapes[:, fe.grid_index(300)[0]])
    assert np.abs(recovered - shapes[:, fe.grid_index(400)[0]]).max() < SINGLE_TOL * np.abs(shapes).max()


def test_reduce_command_on_a_deck(rbe2_model, capsys):
    # the whole command: MYSTRAN A-set matrices from the deck, RBE2-eliminated LOS grid, all four methods
    fe, path, folder = rbe2_model
    out = folder / "report"
    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers())
    args = parser.parse_args(["reduce", str(folder), "--report", str(out), "--deck", str(path), "--bus-grid", "300",
                              "--los-grids", "400", "--json", "--cb-cutoff-hz", "5000"])
    assert args.func(args) == 0
    data = json.loads(capsys.readouterr().out)
    methods = {m["method"]: m for m in data["methods"]}
    assert set(methods) == {"modal, truncated", "modal, residualized", "Guyan", "Craig-Bampton"}
    for name in ("modal, residualized", "Guyan", "Craig-Bampton"):
        assert methods[name]["static_flexibility_error"] < SINGLE_TOL  # K̄⁻¹ from the OP2 (single precision)
    cb = np.abs(methods["Craig-Bampton"]["frequency_errors"][:30])
    assert cb.max() < 0.01
    assert (out / "matrices.npz").is_file()
    mats = load_matrices(out / "matrices.npz")
    assert mats.set_name == "A" and 400 not in mats.dofs[:, 0] and mats.rigid_links.tolist() == [[400, 300]]
    # the Guyan masters hold the bus grid's six DOFs, through which grid 400 is seen
    assert methods["Guyan"]["coordinates"] == 6 + 6


def test_attitude_patch_leaves_out_the_held_dummy_grid(solved):
    # the bus component lists the SPC'd dummy grid 999, which the matrix set lacks: the Guyan model's patch
    # leaves it out, so a rigid rotation about basic x, y, z reads exactly as θ = Aᵀ ω (A the attitude axes)
    fe, mats = solved
    ms = master_set(fe, mats)
    m = mats.without_null_dofs()
    A, _ = _axis_frames(m.dofs, fe.actuators, fe.grid_ids, fe.grid_cd_rotation)
    rotations = (A.T @ rigid_body_modes(m.dofs, fe.grid_ids, fe.grid_xyz, grid_rotation=fe.grid_cd_rotation,
                                        actuators=fe.actuators))[:, 3:]
    axes = attitude_axes(fe.mass.inertia)[1]
    assert np.abs(ms.attitude_map @ rotations - axes.T).max() < 1e-12
