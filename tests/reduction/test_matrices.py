"""DOF bookkeeping: the actuator extraction matrix U, RBE2 motion transfer, the matrix file."""

import numpy as np
import pytest

from activemirror.errors import NastranImportError
from activemirror.fem_import.reduction.matrices import (
    actuator_output_map,
    load_matrices,
    motion_map,
    rigid_body_modes,
    save_matrices,
)


def test_actuator_map_is_the_relative_axial_displacement(toy):
    # S = nᵀ(u_mirror − u_body) (ActuatorMap definition), and it does not see rigid-body motion (study §4)
    U = actuator_output_map(toy.matrices.dofs, toy.fe.actuators)
    R = rigid_body_modes(toy.matrices.dofs, toy.fe.grid_ids, toy.fe.grid_xyz)
    assert np.abs(U @ R).max() == 0.0
    assert U.shape == (toy.fe.actuators.count, toy.matrices.size) and U.nnz == 2 * toy.fe.actuators.count
    assert sorted(np.unique(U.data).tolist()) == [-1.0, 1.0]


def test_rbe2_transfer_reproduces_rigid_motion(toy):
    # a grid linked to another moves with it rigidly: motion_map of a rigid field equals the field at that grid
    fe, dofs = toy.fe, toy.matrices.dofs
    keep = dofs[:, 0] != 3101  # eliminate one secondary-mirror grid, link it to the spike top 3004
    R = rigid_body_modes(dofs[keep], fe.grid_ids, fe.grid_xyz, about=(0.3, -0.2, 0.5))
    transfer = motion_map(dofs[keep], fe.grid_ids, fe.grid_xyz, [3101], rigid_links=[[3101, 3004]])
    expected = rigid_body_modes(dofs[~keep], fe.grid_ids, fe.grid_xyz, about=(0.3, -0.2, 0.5))
    assert np.abs(transfer @ R - expected).max() < 1e-15
    with pytest.raises(NastranImportError, match="grid 3101"):
        motion_map(dofs[keep], fe.grid_ids, fe.grid_xyz, [3101])


def test_matrix_file_round_trip(toy, tmp_path):
    mats = toy.matrices.with_(rigid_links=np.array([[3101, 3004]]))
    back = load_matrices(save_matrices(mats, tmp_path / "m.npz"))
    assert (back.stiffness != mats.stiffness).nnz == 0 and (back.mass != mats.mass).nnz == 0
    assert np.array_equal(back.dofs, mats.dofs) and back.rigid_links.tolist() == [[3101, 3004]]
