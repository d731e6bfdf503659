"""Actuators recognised from MPCs and components from the YAML map, on small hand-made models."""

import numpy as np
import pytest

from activemirror.errors import NastranImportError
from activemirror.fem_import._pynastran import new_bdf
from activemirror.fem_import.actuators import (
    actuators_from_mpcs,
    assign_components,
    component_map_from_dict,
    spoint_shapes_from_grids,
)
from activemirror.fem_import.model import ActuatorMap


def two_plate_elements():
    """Two quads (pid 1 and 2) joined by a bar (pid 3) from grid 4 to grid 5."""
    grid_ids = np.arange(1, 9)
    elements = [(1, 1, (1, 2, 3, 4)), (2, 2, (5, 6, 7, 8)), (3, 3, (4, 5))]
    return grid_ids, elements


def test_connector_components_claim_no_grids():
    cmap = component_map_from_dict({"components": {"a": {"pids": [1]}, "b": {"pids": [2]},
                                                   "link": {"pids": [3], "connector": True}}})
    grid_ids, elements = two_plate_elements()
    grid_component, element_component = assign_components(cmap, grid_ids, elements)
    assert grid_component.tolist() == [0, 0, 0, 0, 1, 1, 1, 1]
    assert element_component == {1: 0, 2: 1, 3: 2}


def test_a_grid_used_by_two_components_is_ambiguous_and_named():
    cmap = component_map_from_dict({"components": {"a": {"pids": [1]}, "b": {"pids": [2, 3]}}})
    grid_ids, elements = two_plate_elements()
    with pytest.raises(NastranImportError, match=r"grids \[4\] are used by elements of several components.*'a', 'b'"):
        assign_components(cmap, grid_ids, elements)
    # listing the grid explicitly resolves it
    cmap = component_map_from_dict({"components": {"a": {"pids": [1]}, "b": {"pids": [2, 3], "grids": [4]}}})
    grid_component, _ = assign_components(cmap, grid_ids, elements)
    assert grid_component[3] == 1


def test_overlapping_and_missing_ids_are_errors_naming_them():
    with pytest.raises(NastranImportError, match=r"property ids \[2\] are listed in both 'a' and 'b'"):
        component_map_from_dict({"components": {"a": {"pids": [1, 2]}, "b": {"pids": [2]}}})
    with pytest.raises(NastranImportError, match=r"grid ids \[5, 6\] are listed in both"):
        component_map_from_dict({"components": {"a": {"grids": [[1, 6]]}, "b": {"grids": [[5, 8]]}}})
    cmap = component_map_from_dict({"components": {"a": {"pids": [1, 9]}}})
    grid_ids, elements = two_plate_elements()
    with pytest.raises(NastranImportError, match=r"'a' lists property ids \[9\] that no element"):
        assign_components(cmap, grid_ids, elements)
    with pytest.raises(NastranImportError, match=r"components.a: expected a mapping with keys among"):
        component_map_from_dict({"components": {"a": {"pid": [1]}}})


def test_mpc_relative_displacement_gives_axis_and_grids_in_either_term_order():
    n = np.array([0.0, 0.6, 0.8])  # a unit axis
    bulk = new_bdf()
    for nid in (1, 2, 3, 4):
        bulk.add_grid(nid, [0.0, 0.0, float(nid)])
    bulk.add_spoint([10, 11])
    # SPOINT 10 dependent: −S + n·u1 − n·u2 = 0  → S = n·(u1 − u2): grid 1 is the mirror side
    bulk.add_mpc(1, [10, 1, 1, 2, 2], [0, 2, 3, 2, 3], [-1.0, n[1], n[2], -n[1], -n[2]])
    # SPOINT 11 written the other way round: S = −n·u3 + n·u4 = n·(u4 − u3): grid 4 is the mirror side
    bulk.add_mpc(1, [3, 3, 11, 4, 4], [2, 3, 0, 2, 3], [-n[1], -n[2], -1.0, n[1], n[2]])
    rot = {nid: np.eye(3) for nid in (1, 2, 3, 4)}
    act = actuators_from_mpcs(bulk, rot)
    assert act.spoint_ids.tolist() == [10, 11]
    assert act.mirror_grid_ids.tolist() == [1, 4] and act.body_grid_ids.tolist() == [2, 3]
    np.testing.assert_allclose(act.axes, [n, n])


def test_negative_axis_keeps_the_documented_sign():
    """S = n·(u_mirror − u_body) with n = (0, −0.6, −0.8) (largest component negative), a mirror hanging below
    its body, the mirror grids in a component marked ``mirror: true``: both MPC forms (SPOINT dependent, SPOINT
    independent) and both grid orders read the same actuator; the mirror grid stays the mirror grid (it used to
    swap with the body grid)."""
    n = np.array([0.0, -0.6, -0.8])
    bulk = new_bdf()
    pairs = {}
    for k in range(4):
        body, mirror = 20 + 2 * k, 21 + 2 * k
        base = np.array([0.1 * k, 0.0, 1.0])
        bulk.add_grid(body, list(base))
        bulk.add_grid(mirror, list(base + 0.04 * n))
        pairs[30 + k] = (mirror, body)
        bulk.add_spoint([30 + k])
    m, b = pairs[30]
    bulk.add_mpc(1, [30, m, m, b, b], [0, 2, 3, 2, 3], [-1.0, n[1], n[2], -n[1], -n[2]])
    m, b = pairs[31]  # body terms first
    bulk.add_mpc(1, [31, b, b, m, m], [0, 2, 3, 2, 3], [1.0, n[1], n[2], -n[1], -n[2]])
    m, b = pairs[32]  # a grid DOF dependent, the SPOINT independent
    bulk.add_mpc(1, [m, 32, m, b, b], [3, 0, 2, 2, 3], [n[2], -1.0, n[1], -n[1], -n[2]])
    m, b = pairs[33]  # grid dependent, body first
    bulk.add_mpc(1, [b, b, 33, m, m], [3, 2, 0, 2, 3], [-n[2], -n[1], -1.0, n[1], n[2]])
    def group(grid):
        return int(grid % 2)  # 1: mirror grids (odd ids), 0: bodies

    act = actuators_from_mpcs(bulk, {nid: np.eye(3) for nid in bulk.nodes}, group_of_grid=group,
                              group_names=("body", "mirror"), mirror_groups=[1])
    assert act.group.tolist() == [1, 1, 1, 1]
    assert act.mirror_grid_ids.tolist() == [pairs[s][0] for s in range(30, 34)]
    assert act.body_grid_ids.tolist() == [pairs[s][1] for s in range(30, 34)]
    np.testing.assert_allclose(act.axes, np.tile(n, (4, 1)), atol=1e-15)


def test_without_a_mirror_mark_the_axis_has_its_largest_component_positive():
    bulk = new_bdf()
    bulk.add_grid(1, [0.0, 0.0, 0.0])
    bulk.add_grid(2, [0.0, 0.0, 0.0])
    bulk.add_spoint([10])
    bulk.add_mpc(1, [10, 1, 2], [0, 3, 3], [-1.0, -1.0, 1.0])  # S = −u1,z + u2,z = +z·(u2 − u1)
    act = actuators_from_mpcs(bulk, {1: np.eye(3), 2: np.eye(3)})
    assert act.mirror_grid_ids.tolist() == [2] and act.body_grid_ids.tolist() == [1]
    np.testing.assert_allclose(act.axes, [[0.0, 0.0, 1.0]])
    # marking grid 1's component as the mirror side turns the reading round: S = −z·(u1 − u2)
    act = actuators_from_mpcs(bulk, {1: np.eye(3), 2: np.eye(3)}, group_of_grid=lambda g: g - 1,
                              group_names=("a", "b"), mirror_groups=[0])
    assert act.mirror_grid_ids.tolist() == [1] and act.body_grid_ids.tolist() == [2]
    np.testing.assert_allclose(act.axes, [[0.0, 0.0, -1.0]])


def test_non_unit_axis_is_refused():
    bulk = new_bdf()
    bulk.add_grid(1, [0.0, 0.0, 0.0])
    bulk.add_grid(2, [0.0, 0.0, 1.0])
    bulk.add_spoint([10])
    bulk.add_mpc(7, [10, 1, 2], [0, 3, 3], [-1.0, 2.0, -2.0])
    with pytest.raises(NastranImportError, match="MPC 7 for SPOINT 10: the axis has length 2"):
        actuators_from_mpcs(bulk, {1: np.eye(3), 2: np.eye(3)})


def test_spoint_rows_from_grid_shapes_are_axial_relative_displacements():
    rng = np.random.default_rng(1)
    shapes = rng.normal(size=(3, 4, 6))
    act = ActuatorMap(spoint_ids=np.array([7]), mirror_grid_ids=np.array([30]), body_grid_ids=np.array([10]),
                      axes=np.array([[0.0, 0.6, 0.8]]), group=np.array([0]), group_names=("m",))
    rows = spoint_shapes_from_grids(shapes, np.array([10, 20, 30, 40]), act)
    expected = (shapes[:, 2, :3] - shapes[:, 0, :3]) @ np.array([0.0, 0.6, 0.8])
    np.testing.assert_allclose(rows[:, 0], expected)


def test_grid_ranges_may_span_ids_that_are_not_grids():
    """A range claims the model's grids inside it (ids between them need not exist); a range holding no grid,
    a single id that is no grid, a connector listing grids and overlapping ranges are errors naming them."""
    grid_ids, elements = two_plate_elements()
    grid_ids = grid_ids * 10  # grids 10, 20, …, 80: gaps between the ids
    elements = [(e, p, tuple(10 * g for g in nodes)) for e, p, nodes in elements]
    cmap = component_map_from_dict({"components": {"a": {"grids": [[1, 45]]}, "b": {"grids": [[46, 1000]]},
                                                   "link": {"pids": [3], "connector": True}}})
    grid_component, _ = assign_components(cmap, grid_ids, elements)
    assert grid_component.tolist() == [0, 0, 0, 0, 1, 1, 1, 1]
    cmap = component_map_from_dict({"components": {"a": {"pids": [1], "grids": [[81, 99]]}}})
    with pytest.raises(NastranImportError, match=r"component 'a': grid range \[81, 99\] holds no grid"):
        assign_components(cmap, grid_ids, elements)
    cmap = component_map_from_dict({"components": {"a": {"pids": [1], "grids": [15]}}})
    with pytest.raises(NastranImportError, match=r"'a' lists grid ids \[15\] that are not in the model"):
        assign_components(cmap, grid_ids, elements)
    with pytest.raises(NastranImportError, match=r"components.link: a connector component claims no grids"):
        component_map_from_dict({"components": {"link": {"pids": [3], "grids": [[1, 9]], "connector": True}}})
    with pytest.raises(NastranImportError, match=r"grid ids 50…100 are listed in both 'a' and 'b'"):
        component_map_from_dict({"components": {"a": {"grids": [[1, 100]]}, "b": {"grids": [[50, 200]]}}})
    with pytest.raises(NastranImportError, match=r"components.a.mirror: 'yes'; write true or false"):
        component_map_from_dict({"components": {"a": {"pids": [1], "mirror": "yes"}}})
