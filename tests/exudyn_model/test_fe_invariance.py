"""The FFRF statics of the clamped truss-mirror sample deck against its FE model, and what their difference is.

The FFRF bodies' elastic energy is invariant under rigid motions by construction (it is measured in each body's
frame). MYSTRAN's stiffness of the deck's curved shells (segments and reaction plates on a 4 m sphere) is not
exactly: a rigid turn of a segment meets a residual force of about 1e-7 of its largest stiffness term. The
structure's actuator flexibility differs from the A-set's K̄⁻¹ (scipy, plain solve of the clamped set) by that;
with each free body's block of the set's K projected onto rigid-invariant stiffness, P K_c P with
P = I − R R⁺ (R the component's rigid-body fields, each grid's CD frame), the two agree to round-off of the
projection. Flat shells (the free spacecraft) show no such residual.
"""

from __future__ import annotations

import numpy as np
import pytest

from activemirror.exudyn_model.from_map import (
    _component_stiffness,
    connector_joints,
    prepared_split,
    structure_from_model,
)
from activemirror.exudyn_model.interface import actuator_pair_loads
from activemirror.exudyn_model.structure import held_coordinates, linearized_matrices
from activemirror.fem_import.importer import import_deck
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.matrices import actuator_output_map, load_matrices, rigid_body_modes
from activemirror.fem_import.sample_decks import sample_deck, write_sample

pytestmark = [pytest.mark.slow, pytest.mark.mystran]


@pytest.fixture(scope="module")
def truss(tmp_path_factory):
    root = tmp_path_factory.mktemp("fe_invariance")
    deck, comps = write_sample(sample_deck("truss-mirror", "local"), root / "src")
    import_deck(deck, out_dir=root / "model", components=comps)
    return load_femodel(root / "model" / "femodel.h5"), load_matrices(root / "model" / "matrices.npz")


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_curved_shells_are_not_rigid_invariant_and_that_is_the_ffrf_difference(truss):
    fe, mats = truss
    prep, split, _ = prepared_split(fe, mats)
    pfe = prep.fe
    bodies_k = _component_stiffness(pfe, split, connector_joints(pfe, split))
    st = structure_from_model(fe, mats)
    k_set = split.matrices.stiffness.toarray()
    k_inv = k_set.copy()
    for c in range(len(split.names)):
        if c in st.ground:                       # held by the supports: no rigid motion to meet
            continue
        rows = split.rows[c]
        r = rigid_body_modes(split.matrices.dofs[rows], pfe.grid_ids, pfe.grid_xyz, grid_rotation=pfe.grid_cd_rotation)
        kc = bodies_k[c].toarray()
        residual = np.abs(kc @ r).max(axis=0) / (np.abs(kc).max() * np.abs(r).max(axis=0))
        assert residual[:3].max() < 1e-12 and 1e-9 < residual[3:].max() < 1e-6   # measured 1.0e-8 … 1.6e-7
        p = np.eye(rows.size) - r @ np.linalg.pinv(r)
        k_inv[np.ix_(rows, rows)] += p @ kc @ p - kc
    u = actuator_output_map(split.matrices.dofs, pfe.actuators, grid_ids=pfe.grid_ids, grid_xyz=pfe.grid_xyz,
                            grid_rotation=pfe.grid_cd_rotation).toarray()
    m, k, blocks = linearized_matrices(st)
    free = np.setdiff1d(np.arange(k.shape[0]), held_coordinates(st, blocks))
    f = actuator_pair_loads(st, blocks)[free]
    flex = f.T @ np.linalg.solve(k[np.ix_(free, free)], f)
    assert 1e-5 < rel(flex, u @ np.linalg.solve(k_set, u.T)) < 1e-4       # measured 4.1e-5: the FE's residual
    assert rel(flex, u @ np.linalg.solve(k_inv, u.T)) < 1e-6              # measured 4.7e-8
