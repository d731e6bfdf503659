"""Craig–Bampton bodies from a user's component map: the sample decks (one body per component of their map,
``actuators`` and ``hinge`` marked ``connector: true``, grid ranges with gaps, clamped back-plates, SPOINTs
that are A-set DOFs, grids in rectangular/cylindrical/spherical CD frames), and the messages for maps and
models the split cannot take.

References: scipy on MYSTRAN's A-set K and M (K̄⁻¹ = U K⁺ Uᵀ, exact for the assembly since every connector
DOF is a boundary DOF; the full model's lowest frequencies, which the assembly bounds from above), and the same
deck written in basic frames.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from activemirror.errors import ConfigError, NastranImportError
from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.fem_import.actuators import read_component_map
from activemirror.fem_import.reduction.component_prep import prepare_user_components
from activemirror.fem_import.reduction.craig_bampton import (
    assemble_components,
    component_models,
    split_components,
)
from activemirror.fem_import.reduction.examples import toy_satellite
from activemirror.fem_import.reduction.matrices import actuator_output_map
from activemirror.fem_import.reduction.nastran import deck_matrices
from activemirror.fem_import.sample_decks import FRAMES, SAMPLES, sample_deck, write_sample
from activemirror.fem_import.solve import model_geometry, read_bulk, solve_deck

CUTOFF_HZ = 3000.0


def _assembly(name, frames, folder):
    """(assembly, K̄⁻¹ by scipy, lowest full ω² by scipy, split) of one sample deck in one writing."""
    deck, comps = write_sample(sample_deck(name, frames), folder)
    geometry = model_geometry(read_bulk(deck), components=read_component_map(comps))
    fe = solve_deck(deck, sol=103, n_modes=12).with_(**geometry)
    mats = deck_matrices(deck, folder)
    split = split_components(fe, mats)
    asm = assemble_components(fe, split, component_models(fe, mats, cutoff_hz=CUTOFF_HZ, split=split))
    full = mats.without_null_dofs()
    k, m = full.stiffness.toarray(), full.mass.toarray()
    u = actuator_output_map(full.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                            grid_rotation=fe.grid_cd_rotation).toarray()
    # directions with neither stiffness nor mass (a shell grid's drilling rotation written in basic axes, which
    # no single DOF carries) hold no energy: K and M on the complement of that null space
    # (only where there are such directions: the projection's own round-off would blur K's small eigenvalues)
    shift, basis = sla.eigh(k + 10.0 * m)
    if np.any(shift <= 1e-12 * shift.max()):
        basis = basis[:, shift > 1e-12 * shift.max()]
        k, m, u = basis.T @ k @ basis, basis.T @ m @ basis, u @ basis
    w, v = sla.eigh(k)
    keep = np.argsort(np.abs(w))[0 if sample_deck(name).clamped else 6:]
    x = u @ v[:, keep]
    mu = sla.eigh(m, k + 10.0 * m, eigvals_only=True, subset_by_index=[k.shape[0] - 20, k.shape[0] - 1])
    return asm, (x / w[keep]) @ x.T, np.sort(1.0 / mu - 10.0), split


@pytest.fixture(scope="module")
def assemblies(tmp_path_factory, mystran_exe):
    """``assemblies(name)`` -> ``{frames: (assembly, K̄⁻¹ by scipy, lowest full ω² by scipy, split)}``, built
    once per deck, so that one deck the split cannot take fails its own test only."""
    cache = {}

    def build(name):
        if name not in cache:
            cache[name] = {frames: _assembly(name, frames, tmp_path_factory.mktemp(f"{name}-{frames}"))
                           for frames in FRAMES}
        return cache[name]

    return build


@pytest.mark.mystran
@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_user_map_bodies_reproduce_the_full_model(assemblies, name):
    n_rigid = 0 if sample_deck(name).clamped else 6
    built = assemblies(name)
    for frames in FRAMES:
        asm, flex, full_w2, split = built[frames]
        assert set(split.names) <= {"segment_1", "segment_2", "segment_3", "backplate_1", "backplate_2",
                                    "backplate_3", "mirror", "backplate", "base", "bus", "wing", "instrument",
                                    "reaction_1", "reaction_2", "truss", "calibration"}
        assert asm.rigid_modes.shape[1] == n_rigid  # clamped back-plates: no rigid-body mode
        static = asm.static_response()
        # boundary DOFs: exact statics, up to the round-off of the component solves (K's condition about 1e10,
        # the shells' drilling springs)
        assert np.abs(static - flex).max() < 1e-8 * np.abs(flex).max()
        w2 = asm.eigenvalues(20)[n_rigid:n_rigid + 8]
        ref = full_w2[n_rigid:n_rigid + 8]
        assert np.all(w2 >= ref * (1 - 1e-9))  # Rayleigh-Ritz upper bounds
        assert np.abs(w2[:4] / ref[:4] - 1.0).max() < 1e-5
        assert np.abs(w2 / ref - 1.0).max() < 1e-2
    # the same bodies in both writings; where a bush turns two rotations of a grid in a rotated CD frame, that
    # grid's whole rotation triple is boundary, so the higher Ritz values differ a little
    w_b = built["basic"][0].eigenvalues(20)[n_rigid:n_rigid + 8]
    w_l = built["local"][0].eigenvalues(20)[n_rigid:n_rigid + 8]
    assert np.abs(w_l[:4] / w_b[:4] - 1.0).max() < 1e-8
    assert np.abs(w_l / w_b - 1.0).max() < 1e-5


def _toy_with(k_extra=None, m_extra=None, drop=None):
    toy = toy_satellite(3)
    mats = toy.matrices
    if k_extra is not None:
        mats = mats.with_(stiffness=(mats.stiffness + k_extra).tocsr())
    if m_extra is not None:
        mats = mats.with_(mass=(mats.mass + m_extra).tocsr())
    if drop is not None:
        keep = np.flatnonzero(~((mats.dofs[:, 0] == drop[0]) & (mats.dofs[:, 1] == drop[1])))
        mats = mats.with_(stiffness=mats.stiffness[keep][:, keep].tocsr(), mass=mats.mass[keep][:, keep].tocsr(),
                          dofs=mats.dofs[keep])
    return toy, mats


def _pair(toy, a_comp: str, b_comp: str):
    """A grid of each of two components and their rows (T1)."""
    fe = toy.fe
    a = fe.grid_ids[fe.grid_component == fe.component_names.index(a_comp)][0]
    b = fe.grid_ids[fe.grid_component == fe.component_names.index(b_comp)][-1]
    dofs = toy.matrices.dofs
    return int(a), int(b), [int(np.flatnonzero((dofs[:, 0] == g) & (dofs[:, 1] == 1))[0]) for g in (a, b)]


def test_scalar_spring_between_non_coincident_grids_is_named():
    toy = toy_satellite(3)
    a, b, (ra, rb) = _pair(toy, "mirror", "spike")
    n = toy.matrices.size
    e = sp.csr_matrix(([1.0, -1.0], ([ra, rb], [0, 0])), shape=(n, 1))
    toy, mats = _toy_with(k_extra=1e5 * (e @ e.T))
    with pytest.raises(NastranImportError, match=rf"coupling between grids {min(a, b)} \(\w+\) and {max(a, b)} "
                                                 r"\(\w+\) is not a two-node connector.*CELAS.*m apart"):
        split_components(toy.fe, mats)


def test_connector_on_a_missing_dof_is_named():
    toy = toy_satellite(3)
    body = int(toy.fe.actuators.body_grid_ids[0])  # the actuator spring turns its R1 (offset to the mirror grid)
    toy, mats = _toy_with(drop=(body, 4))
    with pytest.raises(NastranImportError, match=rf"grid {body} lacks DOFs \[4\] \(CD frame\) in the matrix set"):
        split_components(toy.fe, mats)


def test_mass_coupling_components_is_named():
    toy = toy_satellite(3)
    a, b, (ra, rb) = _pair(toy, "mirror", "spike")
    n = toy.matrices.size
    toy, mats = _toy_with(m_extra=sp.csr_matrix(([0.01, 0.01], ([ra, rb], [rb, ra])), shape=(n, n)))
    with pytest.raises(NastranImportError, match=rf"mass matrix couples components at grid pairs \[\({min(a, b)}, "):
        split_components(toy.fe, mats)


def test_a_clamped_corner_beside_a_connector_is_no_connector_error():
    """A mirror grid next to an actuator grid clamped (its DOFs out of the set): the mirror body is held, its
    residual on the rigid-body fields is the support's, not a bad connector's; the assembly has no rigid-body
    mode and its statics equal U K⁻¹ Uᵀ by scipy on the clamped K."""
    toy = toy_satellite(3)
    fe = toy.fe
    first = int(fe.actuators.mirror_grid_ids[0])
    mirror = fe.grid_ids[fe.grid_component == fe.component_names.index("mirror")]
    corner = int(mirror[np.argsort(np.linalg.norm(fe.grid_xyz[np.searchsorted(fe.grid_ids, mirror)]
                                                  - fe.grid_xyz[np.searchsorted(fe.grid_ids, first)], axis=1))[1]])
    _, mats = _toy_with()
    keep = np.flatnonzero(mats.dofs[:, 0] != corner)
    mats = mats.with_(stiffness=mats.stiffness[keep][:, keep].tocsr(), mass=mats.mass[keep][:, keep].tocsr(),
                      dofs=mats.dofs[keep])
    split = split_components(fe, mats)
    comps = component_models(fe, mats, cutoff_hz=500.0, split=split)
    asm = assemble_components(fe, split, comps)
    assert asm.rigid_modes.shape[1] == 0
    # the mirror is held (its frame does not move, every column a mode); the FFRF route of the reference model
    # takes free components only and says so
    assert [split.is_held(c) for c in range(len(split.names))] == [n == "mirror" for n in split.names]
    assert [c.frame_grid < 0 for c in comps] == [n == "mirror" for n in split.names]
    with pytest.raises(ConfigError, match=r"components \['mirror'\] are held by supports"):
        structure_from_components(fe, split, comps)
    u = actuator_output_map(mats.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz).toarray()
    flex = u @ np.linalg.solve(mats.stiffness.toarray(), u.T)
    assert np.abs(asm.static_response() - flex).max() < 1e-9 * np.abs(flex).max()


def test_grids_only_connectors_use_are_condensed():
    """A massless grid of no component (the sensor grid, reached by a beam and a spring only) is condensed into
    the connectors: the assembly keeps the statics of the full K (scipy, bus clamped); one that carries mass or
    is an actuator grid is an error naming it."""
    toy = toy_satellite(3)
    fe, mats = toy.fe, toy.matrices
    sensor = 2
    rows = np.flatnonzero(mats.dofs[:, 0] == sensor)
    m = mats.mass.tolil()
    m[rows, :] = 0.0
    m[:, rows] = 0.0
    mats = mats.with_(mass=m.tocsr())
    comp = fe.grid_component.copy()
    comp[fe.grid_index([sensor])] = -1
    fe_loose = fe.with_(grid_component=comp)
    prep = prepare_user_components(fe_loose, mats)
    split = split_components(prep.fe, prep.matrices)
    asm = assemble_components(prep.fe, split, component_models(prep.fe, prep.matrices, cutoff_hz=500.0, split=split))
    assert toy.flexibility.shape == asm.static_response().shape
    assert np.abs(asm.static_response() - toy.flexibility).max() < 1e-9 * np.abs(toy.flexibility).max()
    with pytest.raises(NastranImportError, match=rf"grids \[{sensor}\] belong to no component; list them"):
        split_components(fe_loose, mats)
    with pytest.raises(ConfigError, match=rf"grids \[{sensor}\] belong to no component of the map but carry mass"):
        prepare_user_components(fe_loose, toy.matrices)
    body = int(fe.actuators.body_grid_ids[0])
    comp[fe.grid_index([body])] = -1
    rows = np.flatnonzero(mats.dofs[:, 0] == body)
    m[rows, :] = 0.0
    m[:, rows] = 0.0
    with pytest.raises(ConfigError, match=rf"actuator grids \[{body}\] belong to no component"):
        prepare_user_components(fe.with_(grid_component=comp), mats.with_(mass=m.tocsr()))
