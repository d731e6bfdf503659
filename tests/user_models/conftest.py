"""Shared steps of the user-model tests: a sample deck imported in both writings, and its A-set arrays."""

import pytest

from activemirror.cli import main
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.matrices import actuator_output_map, load_matrices
from activemirror.fem_import.sample_decks import FRAMES, sample_deck, write_sample


@pytest.fixture(scope="module")
def imported_writings(tmp_path_factory, mystran_exe):
    """A function of a sample-deck name: both writings imported by ``activemirror import`` into
    ``model-basic/`` and ``model-local/`` of a fresh folder, which it returns."""

    def run(name):
        root = tmp_path_factory.mktemp(name)
        for frames in FRAMES:
            deck, comps = write_sample(sample_deck(name, frames), root / f"deck-{frames}")
            assert main(["import", str(deck), "--components", str(comps), "--out", str(root / f"model-{frames}")]) == 0
        return root

    return run


@pytest.fixture(scope="session")
def a_set():
    """A function of a model folder: its FEModel, the dense A-set K [N/m] and M [kg] and the actuator map U."""

    def read(folder):
        fe = load_femodel(folder / "femodel.h5")
        mats = load_matrices(folder / "matrices.npz").without_null_dofs()
        u = actuator_output_map(mats.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                                rigid_links=mats.rigid_links, grid_rotation=fe.grid_cd_rotation,
                                held_grids=mats.held_grids).toarray()
        return fe, mats.stiffness.toarray(), mats.mass.toarray(), u

    return read
