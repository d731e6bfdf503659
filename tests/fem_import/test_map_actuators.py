"""Actuators and supports declared in the component map (``actuators_added``, ``supports``).

Hand reference: a cantilever of ten CBARs (L = 1 m, E = 7e10 Pa, I₁ = I₂ = 1e-8 m⁴, no shear flexibility)
clamped at its root by the map. A unit force at the tip against ground gives S = L³/3EI; a pair between the
tip and mid-span grids, along y with the tip grid in a CD frame rotated 30° about x, gives
S = f(L, L) − 2 f(L, L/2) + f(L/2, L/2) with f(a, b) = b²(3a − b)/6EI (b ≤ a): L³/6EI; the two bending planes do
not couple. Euler–Bernoulli beam elements are exact for end loads, so MYSTRAN must meet these to its
single-precision OP2. Every wrong entry is one error naming the key, the value and the fix.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from activemirror.cli import main
from activemirror.errors import ConfigError, NastranImportError
from activemirror.fem_import._pynastran import new_bdf
from activemirror.fem_import.actuators import component_map_from_dict
from activemirror.fem_import.deck import deck_text
from activemirror.fem_import.importer import deck_with_map_additions, import_deck, import_op2
from activemirror.fem_import.map_actuators import resolve_additions, shell_normals
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.solve import grid_frames, read_bulk

E, INERTIA, L = 7.0e10, 1.0e-8, 1.0


def _beam(path, *, spoint_actuator: bool = False, own_spc: bool = False):
    bulk = new_bdf()
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)   # CD frame 5: 30° about basic x (z' = (0, -s, c))
    bulk.add_cord2r(5, [0.0, 0.0, 0.0], [0.0, -s, c], [1.0, 0.0, 0.0])
    for k in range(11):
        bulk.add_grid(k + 1, [0.1 * k, 0.0, 0.0], cd=5 if k == 10 else 0)
    bulk.add_mat1(1, E, None, 0.3, rho=2700.0)
    bulk.add_pbar(1, 1, 1.0e-4, INERTIA, INERTIA, 0.0, 2.0e-8)
    for k in range(10):
        bulk.add_cbar(k + 1, 1, [k + 1, k + 2], [0.0, 1.0, 0.0], None)
    if spoint_actuator:   # the deck's own actuator: S = u_11,z (basic) - u_1,z
        bulk.add_spoint([500])
        bulk.add_mpc(9, [500, 11, 11, 1], [0, 2, 3, 3], [-1.0, s, c, -1.0])   # basic z = s y' + c z'
    if own_spc:   # the deck holds the root's translations; the map adds its rotations
        bulk.add_spc1(3, "123", [1])
    case = (["MPC = 9"] if spoint_actuator else []) + (["SPC = 3"] if own_spc else [])
    text = deck_text(bulk, sol=101, case_control=case)
    path.write_text(text)
    return path


MAP = {"components": {"beam": {"pids": [1], "mirror": True}},
       "actuators_added": [{"grids": [11], "direction": [0, 0, 1], "reacts_on": "ground"},
                           {"grids": [11], "direction": [0, 2, 0], "reacts_on": 6, "spoints_from": 7001}],
       "supports": [{"grids": [1], "dofs": 123456}]}


@pytest.mark.mystran
def test_cantilever_tip_actuators_meet_the_beam_formulas(tmp_path):
    deck = _beam(tmp_path / "beam.bdf")
    comps = tmp_path / "components.yaml"
    comps.write_text(yaml.safe_dump(MAP))
    facts = import_deck(deck, out_dir=tmp_path / "model", components=comps, n_modes=4)
    fe = load_femodel(facts.model_file)
    assert fe.actuators.spoint_ids.tolist() == [1001, 7001]
    assert fe.actuators.mirror_grid_ids.tolist() == [11, 11] and fe.actuators.body_grid_ids.tolist() == [1, 6]
    np.testing.assert_allclose(fe.actuators.axes, [[0, 0, 1], [0, 1, 0]], atol=1e-15)
    hand = np.diag([L**3 / (3 * E * INERTIA), L**3 / (6 * E * INERTIA)])   # module docstring
    np.testing.assert_allclose(fe.actuator_flexibility(), hand, rtol=1e-6, atol=1e-6 * hand.max())
    assert facts.n_rigid == 0 and facts.support == ()
    # the written deck holds the MPCs in the CD frame of grid 11: basic y is c y' − s z' there, basic z s y' + c z'
    back = read_bulk(tmp_path / "model" / "mystran" / "beam_with_map.bdf")
    mpcs = {m.nodes[0]: m for cards in back.mpcs.values() for m in cards}
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    for spoint, (y, z) in ((1001, (s, c)), (7001, (c, -s))):
        terms = {(n, int(k)): v for n, k, v in zip(mpcs[spoint].nodes, mpcs[spoint].components,
                                                    mpcs[spoint].coefficients, strict=True) if n == 11}
        assert terms[11, 2] == pytest.approx(y, abs=1e-15) and terms[11, 3] == pytest.approx(z, abs=1e-15)


@pytest.mark.mystran
def test_added_sets_combine_with_the_decks_own_mpc_and_spc_requests(tmp_path):
    """The deck's own actuator S = u_11,z − u_1,z (MPC = 9) and SPC = 3 (root translations) with the map's pair
    along y and the root rotations (MPCADD, SPCADD): the same two beam formulas."""
    deck = _beam(tmp_path / "beam.bdf", spoint_actuator=True, own_spc=True)
    comps = tmp_path / "components.yaml"
    comps.write_text(yaml.safe_dump({"components": {"beam": {"pids": [1], "mirror": True}},
                                     "actuators_added": [{"grids": [11], "direction": [0, 1, 0], "reacts_on": 6}],
                                     "supports": [{"grids": [1], "dofs": 456}]}))
    fe = load_femodel(import_deck(deck, out_dir=tmp_path / "model", components=comps, n_modes=4).model_file)
    assert fe.actuators.spoint_ids.tolist() == [500, 1001]
    hand = np.diag([L**3 / (3 * E * INERTIA), L**3 / (6 * E * INERTIA)])   # module docstring
    np.testing.assert_allclose(fe.actuator_flexibility(), hand, rtol=1e-6, atol=1e-6 * hand.max())
    back = read_bulk(tmp_path / "model" / "mystran" / "beam_with_map.bdf")
    assert back.mpcadds and back.spcadds


def _bulk(tmp_path, **kwargs):
    deck = _beam(tmp_path / "beam.bdf", **kwargs)
    return deck, read_bulk(deck)


def _resolve(tmp_path, data, **kwargs):
    deck, bulk = _bulk(tmp_path, **kwargs)
    cmap = component_map_from_dict(data, source="map.yaml")
    ids, _, rot = grid_frames(bulk)
    return resolve_additions(cmap.additions, bulk, {int(g): rot[k] for k, g in enumerate(ids)})


def _with(actuator=None, support=None):
    data = {"components": {"beam": {"pids": [1]}}, "supports": [support or {"grids": [1], "dofs": 123456}]}
    if actuator is not None:
        data["actuators_added"] = [actuator]
    return data


BAD = [
    ({"grids": [99], "direction": [0, 0, 1], "reacts_on": "ground"},
     r"map.yaml: actuators_added\[0\].grids: grid 99 is not in the deck; name a GRID"),
    ({"grids": [[20, 30]], "direction": [0, 0, 1], "reacts_on": "ground"},
     r"actuators_added\[0\].grids: range \[20, 30, 1\] holds no grid of the deck"),
    ({"grids": [11], "direction": [0, 0, 0], "reacts_on": "ground"},
     r"actuators_added\[0\].direction: \[0, 0, 0\] has no length; give a non-zero vector"),
    ({"grids": [11], "direction": "up", "reacts_on": "ground"},
     r"actuators_added\[0\].direction: 'up'; give a basic vector \[x, y, z\] or 'normal'"),
    ({"grids": [11], "direction": "normal", "reacts_on": "ground"},
     r"actuators_added\[0\].direction: normal at grid 11, but no shell element uses it"),
    ({"grids": [11, 11], "direction": [0, 0, 1], "reacts_on": "ground"},
     r"actuators_added\[0\].grids: grid 11 is listed twice"),
    ({"grids": [10, 11], "direction": [0, 0, 1], "reacts_on": [1, 2, 3]},
     r"actuators_added\[0\].reacts_on: 3 grids for 2 actuated grids"),
    ({"grids": [11], "direction": [0, 0, 1], "reacts_on": 11},
     r"actuators_added\[0\]: grid 11 reacts on itself"),
    ({"grids": [11], "direction": [0, 0, 1], "reacts_on": 77},
     r"actuators_added\[0\].reacts_on: grid 77 is not in the deck"),
    ({"grids": [11], "direction": [0, 0, 1], "reacts_on": "ground", "spoints_from": 5},
     r"actuators_added\[0\].spoints_from: SPOINT 5 is already an id of the deck"),
    ({"grids": [11], "direction": [0, 0, 1], "reacts_on": "ground", "axis": 3},
     r"actuators_added\[0\]: unknown key 'axis'; the keys are grids, direction, reacts_on, spoints_from"),
    ({"grids": [11], "direction": [0, 0, 1]}, r"actuators_added\[0\]: give 'reacts_on'"),
]


@pytest.mark.parametrize(("actuator", "message"), BAD, ids=[m[:40] for _, m in BAD])
def test_each_wrong_actuator_entry_is_one_error_naming_the_key(tmp_path, actuator, message):
    with pytest.raises(NastranImportError, match=message):
        _resolve(tmp_path, _with(actuator))


def test_wrong_supports_and_ground_without_a_clamp_are_errors(tmp_path):
    with pytest.raises(NastranImportError, match=r"supports\[0\].dofs: 127; give the held components as digits"):
        _resolve(tmp_path, _with(support={"grids": [1], "dofs": 127}))
    with pytest.raises(NastranImportError, match=r"reacts_on: ground, but the map's supports clamp no grid"):
        _resolve(tmp_path, _with({"grids": [11], "direction": [0, 0, 1], "reacts_on": "ground"},
                                 {"grids": [1], "dofs": 123}))
    with pytest.raises(NastranImportError, match=r"the supports hold grids 11 and 1 along the whole axis"):
        _resolve(tmp_path, _with({"grids": [11], "direction": [1, 0, 0], "reacts_on": 1},
                                 {"grids": [1, 11], "dofs": 123456}))
    with pytest.raises(NastranImportError, match=r"unknown top-level key 'actuators'"):
        component_map_from_dict({"components": {"beam": {"pids": [1]}}, "actuators": []}, source="map.yaml")


def test_an_added_actuator_repeating_a_spoint_actuator_of_the_deck_is_an_error(tmp_path):
    deck, bulk = _bulk(tmp_path, spoint_actuator=True)
    cmap = component_map_from_dict(_with({"grids": [11], "direction": [0, 0, -1], "reacts_on": 1}),
                                   source="map.yaml")
    with pytest.raises(NastranImportError, match=r"grid 11 against grid 1 along \[0.0, 0.0, -1.0\] repeats an "
                                                 r"actuator SPOINT-MPC of the deck.*\(deck .*beam.bdf\)"):
        deck_with_map_additions(deck, cmap, tmp_path / "out.bdf")


def test_ranges_with_a_step_and_the_shell_normal(tmp_path):
    bulk = new_bdf()
    for k, (x, y) in enumerate([(0, 0), (1, 0), (1, 1), (0, 1)]):
        bulk.add_grid(k + 1, [float(x), float(y), 0.0])
    bulk.add_cquad4(1, 1, [1, 2, 3, 4])
    xyz = {g: np.asarray(n.xyz, float) for g, n in bulk.nodes.items()}
    # corners counter-clockwise seen from +z: the right-hand normal is +z, by hand
    np.testing.assert_allclose(shell_normals(bulk, [1, 3], xyz, "map"), [[0, 0, 1], [0, 0, 1]], atol=1e-15)
    res = _resolve(tmp_path, _with({"grids": [[2, 10, 4]], "direction": [0, 0, 3], "reacts_on": "ground"}))
    assert res.mirror_grid_ids.tolist() == [2, 6, 10] and res.reaction_grid_ids.tolist() == [1, 1, 1]
    np.testing.assert_allclose(res.axes, np.tile([0.0, 0.0, 1.0], (3, 1)))   # scaled to unit length


@pytest.mark.mystran
def test_a_wrong_map_is_one_line_on_the_command_line(tmp_path, capsys):
    deck = _beam(tmp_path / "beam.bdf")
    comps = tmp_path / "components.yaml"
    comps.write_text("components: {beam: {pids: [1]}}\nactuators_added:\n"
                     "  - {grids: [42], direction: [0, 0, 1], reacts_on: ground}\n"
                     "supports:\n  - {grids: [1], dofs: 123456}\n")
    assert main(["import", str(deck), "--components", str(comps), "--n", "2", "--out", str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "actuators_added[0].grids: grid 42 is not in the deck" in err


def test_added_actuators_with_the_users_own_op2_are_an_error(tmp_path):
    comps = tmp_path / "components.yaml"
    comps.write_text(yaml.safe_dump(MAP))
    with pytest.raises(ConfigError, match=r"actuators_added and supports change the model, but --op2 results"):
        import_op2(_beam(tmp_path / "beam.bdf"), out_dir=tmp_path / "m", modes_op2=tmp_path / "none.op2",
                   components=comps)
