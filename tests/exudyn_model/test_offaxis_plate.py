"""The FFRF plant of actuators whose grids lie apart across their axis, on pyNastran's ``plate_py`` deck.

Two variants of the ``examples/plate-actuated`` map (the same 20 actuated grids along basic z): **pinned**, the
edge grids 1-60 held in 123 only and each actuator reacting on its nearest edge grid (0.2-0.6 in across the
axis; the reaction grid turns), and **interior**, the edges clamped and each actuator reacting on the next
interior grid (0.1 in across; the reaction grid moves and turns). The plate is one held body, so the MPC
S = n·(u_mirror − u_reaction) (study §2) is the plant's measurement exactly. References: K̄⁻¹ = U K⁻¹ Uᵀ from
a dense solve on the folder's A-set K with U the MPC rows (``actuator_output_map``), independent of Exudyn and
of the structure; the import step's modes (scipy on the A-set K and M).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from activemirror.exudyn_model.bodies import skew
from activemirror.exudyn_model.from_map import structure_from_model
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.exudyn_model.structure import _node_rows, held_coordinates, linearized_matrices
from activemirror.fem_import.importer import import_deck
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.matrices import load_matrices

pytestmark = [pytest.mark.slow, pytest.mark.mystran]

DECK = Path(__file__).resolve().parents[2] / "examples" / "plate-actuated" / "plate_py.dat"
#: The actuated grids of examples/plate-actuated: every second interior grid of the columns x = 0.2 ... 1.8 in.
ACTUATED = [g for lo in (71, 107, 143, 179, 215) for g in range(lo, lo + 7, 2)]
#: Pinned: the nearest edge grid of each (by hand from the 0.1 in mesh; ties to the lower id).
PINNED = [3, 5, 7, 13, 55, 55, 17, 17, 51, 51, 21, 21, 47, 47, 25, 25, 39, 37, 35, 29]
VARIANTS = {"pinned": (PINNED, "123"), "interior": ([g + 1 for g in ACTUATED], "123456")}


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """Each variant imported (MYSTRAN A-set, 20 modes): ``{name: folder}``."""
    root = tmp_path_factory.mktemp("offaxis_plate")
    out = {}
    for name, (reaction, dofs) in VARIANTS.items():
        cmap = {"components": {"plate": {"pids": [1], "mirror": True}},
                "actuators_added": [{"grids": ACTUATED, "direction": [0, 0, 1], "reacts_on": reaction}],
                "supports": [{"grids": [[1, 60]], "dofs": int(dofs)}]}
        (root / f"{name}.yaml").write_text(yaml.safe_dump(cmap))
        import_deck(DECK, out_dir=root / name, components=root / f"{name}.yaml", n_modes=20)
        out[name] = root / name
    return out


def _model(folder):
    return load_femodel(folder / "femodel.h5"), load_matrices(folder / "matrices.npz")


def _pair_loads(st, blocks, *, on_node: bool) -> np.ndarray:
    """(n, n_a) unit force pairs on the linearized coordinates: + on the mirror node, − on the reaction node
    (``on_node``, the MPC's) or on the reaction body's point at the mirror node (rigid with the reaction node)."""
    acts = st.actuators
    out = np.zeros((blocks[-1].stop, acts.n))
    for i in range(acts.n):
        mb, mn, bb, bn = (int(acts.mirror_body[i]), int(acts.mirror_node[i]), int(acts.base_body[i]),
                          int(acts.base_node[i]))
        t_m, _ = _node_rows(st.bodies[mb], mn)
        t_b, r_b = _node_rows(st.bodies[bb], bn)
        arm = st.global_position(mb, mn) - st.global_position(bb, bn)
        out[blocks[mb], i] += t_m.T @ acts.axis[i]
        out[blocks[bb], i] -= (t_b if on_node else t_b - skew(arm) @ r_b).T @ acts.axis[i]
    return out


def rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.fixture(scope="module")
def structures(folders):
    out = {}
    for name, folder in folders.items():
        fe, mats = _model(folder)
        out[name] = (fe, mats, structure_from_model(fe, mats))
    return out


@pytest.mark.parametrize("name", list(VARIANTS))
def test_reactions_apart_across_the_axis_on_a_held_plate(structures, name):
    fe, _, st = structures[name]
    acts = fe.actuators
    assert acts.mirror_grid_ids.tolist() == ACTUATED and acts.body_grid_ids.tolist() == VARIANTS[name][0]
    across = np.linalg.norm((fe.grid_xyz[fe.grid_index(acts.mirror_grid_ids)]
                             - fe.grid_xyz[fe.grid_index(acts.body_grid_ids)])[:, :2], axis=1)
    assert across.min() >= 0.1 - 1e-12              # the mesh pitch, across the z axis
    assert st.ground == (0,) and st.actuators.k_axial == 0.0   # one held body; bare force pairs (no element)


@pytest.mark.parametrize("name", list(VARIANTS))
def test_structure_statics_with_the_mpc_force_pairs_equal_the_a_set(structures, name, scipy_flexibility):
    fe, mats, st = structures[name]
    ref = scipy_flexibility(fe, mats)
    _, k, blocks = linearized_matrices(st)
    free = np.setdiff1d(np.arange(k.shape[0]), held_coordinates(st, blocks))
    kp = np.linalg.pinv(k[np.ix_(free, free)], rcond=1e-13)
    f = _pair_loads(st, blocks, on_node=True)[free]
    assert rel(f.T @ kp @ f, ref) < 1e-9              # measured 2e-14 (pinned), 6e-15 (interior)
    # the reaction at the reaction body's point of the mirror grid (the plant before it followed the MPC) is
    # far off: measured 0.79 (pinned) and 0.40 (interior)
    old = _pair_loads(st, blocks, on_node=False)[free]
    assert rel(old.T @ kp @ old, ref) > 0.3


@pytest.mark.parametrize("name", list(VARIANTS))
def test_ffrf_statics_equal_the_a_set_flexibility(structures, name, kernel_statics, scipy_flexibility):
    # Exudyn's stiffness Jacobian at rest (held frames projected out), the loads B of a unit force per
    # actuator from the compiled path kernel and C = ∂s/∂q by differences of the exact measurement: C K⁺ B
    fe, mats, st = structures[name]
    ref = scipy_flexibility(fe, mats)
    plant = ExudynPlant(st, SolverSettings(step_s=1 / 8000, newton_tolerance=None))
    c, b, k_moving = kernel_statics(plant)
    flex = c @ np.linalg.pinv(k_moving, rcond=1e-12) @ b
    assert rel(c, b.T) < 1e-9                         # collocated, as the MPC: C = Bᵀ on the held plate
    # s is linear in the modal coordinates of a held body, so forward differences are exact to round-off:
    # measured 2e-14 (pinned), 6e-15 (interior), the coincident-grid decks' 1e-9 bound of test_user_models
    assert rel(flex, ref) < 1e-9


@pytest.mark.parametrize("name", list(VARIANTS))
def test_ffrf_low_modes_equal_the_import_steps(structures, name):
    # the held plate's 20 fixed-interface modes are the A-set's own (no interface grids): Exudyn's dense
    # eigen-analysis on its numerical Jacobians against scipy's modes of the import step
    fe, mats, _ = structures[name]
    st = structure_from_model(fe, mats, cutoff_hz=None, n_modes=20)
    f, _ = ExudynPlant(st, SolverSettings(step_s=1 / 8000, newton_tolerance=None)).eigenfrequencies_hz(10, method="dense")
    assert np.max(np.abs(f / fe.modes.frequencies_hz[:10] - 1)) < 1e-8    # measured 1e-14 and 1.4e-9
