"""Actuator bushes between grids apart across the axis: the spring keeps the element's kinematics.

A glass mirror plate (5 × 5 grids, 0.2 m, 6 mm) on five CBUSH actuators (basic axes, PBUSH K = 5e6, 5e6, 2e4 N/m,
S = 0.5) to an aluminium back-plate clamped at its corners, each bush and its SPOINT MPC S = n·(u_mirror −
u_reaction) (study §2, n = z) joining mirror grid (i, j) to back-plate grid (i, j + 1): 0.05 m across the axis,
30 mm along it, with a reaction grid that moves and turns. The FFRF plant's path is the bush at the mirror grid
(its base point rigid with the reaction grid, the `actuator` joint carrying the rest), while the force pair and
the measurement follow the MPC. References: K̄⁻¹ = U K⁻¹ Uᵀ from a dense solve on the folder's A-set K (U the MPC
rows), the import step's modes (scipy on the A-set K and M).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from activemirror.exudyn_model.from_map import (
    _component_stiffness,
    connector_joints,
    prepared_split,
    structure_from_model,
)
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.exudyn_model.structure import (
    _node_rows,
    _point_rows,
    actuator_frame,
    actuator_motion,
    held_coordinates,
    linearized_matrices,
)
from activemirror.fem_import.importer import import_deck
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.matrices import load_matrices, rigid_body_modes
from activemirror.fem_import.sample_decks import _K_AXIAL, _K_LATERAL, _materials, _plate, _Writer

pytestmark = [pytest.mark.slow, pytest.mark.mystran]

#: (mirror grid, back-plate grid) index pairs: each reaction one grid (0.05 m) on along y.
PAIRS = (((1, 1), (1, 2)), ((1, 3), (1, 4)), ((3, 1), (3, 2)), ((3, 3), (3, 4)), ((2, 2), (2, 3)))
COMPONENTS = """components:
  mirror:    {pids: [11], mirror: true}
  backplate: {pids: [21]}
  bushes:    {pids: [31], connector: true}
"""


def _deck() -> str:
    w = _Writer("basic")
    _materials(w, {11: (1, 0.006), 21: (2, 0.010)})
    w.bulk.add_pbush(31, [_K_LATERAL, _K_LATERAL, _K_AXIAL, 0.0, 0.0, 0.0], [], [])
    s = np.linspace(-0.1, 0.1, 5)
    points = np.stack([*np.meshgrid(s, s, indexing="ij"), np.zeros((5, 5))], axis=-1)
    mirror = _plate(w, 1000, 1000, 11, points + [0.0, 0.0, 0.03], 0, 0)
    body = _plate(w, 1500, 1500, 21, points, 0, 0)
    for a, (m, b) in enumerate(PAIRS, start=1):
        w.bulk.add_spoint(900000 + a)
        w.cbush(800 + a, 31, body[b], mirror[m])          # CID = 0: K3 along z, the actuator axis
        w.relative_displacement(2, 900000 + a, mirror[m], body[b], np.array([0.0, 0.0, 1.0]), spoint_first=True,
                                mirror_first=True)
    w.bulk.add_spc1(1, "123456", sorted(body[c] for c in ((0, 0), (0, 4), (4, 0), (4, 4))))
    w.bulk.add_param("K6ROT", [1.0])
    w.bulk.add_param("AUTOSPC", ["Y", 1.0e-8, 3])
    w.bulk.add_eigrl(10, nd=30)
    return w.text("mirror plate on bushes apart across their axis", ["SPC = 1", "MPC = 2", "METHOD = 10"])


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    root = tmp_path_factory.mktemp("offaxis_bush")
    (root / "deck.bdf").write_text(_deck())
    (root / "components.yaml").write_text(COMPONENTS)
    import_deck(root / "deck.bdf", out_dir=root / "model", components=root / "components.yaml", cutoff_hz=3000.0)
    fe, mats = load_femodel(root / "model" / "femodel.h5"), load_matrices(root / "model" / "matrices.npz")
    return fe, mats, structure_from_model(fe, mats, cutoff_hz=2000.0)


def rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


def _mpc_pair_loads(st, blocks):
    """(n, n_a): + n on the mirror node, − n on the reaction node (the MPC's grids)."""
    acts = st.actuators
    out = np.zeros((blocks[-1].stop, acts.n))
    for i in range(acts.n):
        mb, bb = int(acts.mirror_body[i]), int(acts.base_body[i])
        out[blocks[mb], i] += _node_rows(st.bodies[mb], int(acts.mirror_node[i]))[0].T @ acts.axis[i]
        out[blocks[bb], i] -= _node_rows(st.bodies[bb], int(acts.base_node[i]))[0].T @ acts.axis[i]
    return out


def test_the_bushes_are_paths_apart_across_the_axis(model):
    fe, _, st = model
    acts = st.actuators
    assert acts.n == len(PAIRS) and st.ground == (1,)                  # the back-plate is held, the mirror not
    assert acts.k_axial == pytest.approx(_K_AXIAL, rel=1e-9) and acts.k_transverse == pytest.approx(_K_LATERAL, rel=1e-9)
    r = fe.grid_xyz[fe.grid_index(fe.actuators.mirror_grid_ids)] - fe.grid_xyz[fe.grid_index(fe.actuators.body_grid_ids)]
    np.testing.assert_allclose(r, np.tile([0.0, -0.05, 0.03], (len(PAIRS), 1)), atol=1e-12)


def test_structure_statics_equal_the_a_set_and_a_spring_at_the_reaction_node_does_not(model, scipy_flexibility):
    fe, mats, st = model
    ref = scipy_flexibility(fe, mats)
    _, k, blocks = linearized_matrices(st)
    free = np.setdiff1d(np.arange(k.shape[0]), held_coordinates(st, blocks))
    f = _mpc_pair_loads(st, blocks)[free]
    # measured 1.6e-7 (the coincident-grid decks: 1e-9): the structure leaves the mirror's turn about the axis
    # nearly free (3.8e-3 Hz, the A-set's first mode is 18.6 Hz, test_the_first_mode_is_carried_by_the_fe_models_drilling_residual below)
    assert rel(f.T @ np.linalg.pinv(k[np.ix_(free, free)], rcond=1e-13) @ f, ref) < 1e-6
    # the spring taken from the reaction node's translation (rotation not carried): not the bush
    acts = st.actuators
    k_alt = k.copy()
    for i in range(acts.n):
        mb, mn, bb, bn = (int(acts.mirror_body[i]), int(acts.mirror_node[i]), int(acts.base_body[i]),
                          int(acts.base_node[i]))
        frame = actuator_frame(acts.axis[i])
        kp = frame @ np.diag([acts.k_transverse, acts.k_transverse, acts.k_axial]) @ frame.T
        d = actuator_motion(st, i, blocks)
        d_alt = _point_rows(st, blocks, mb, mn, st.global_position(mb, mn))[:3]
        d_alt[:, blocks[bb]] -= _node_rows(st.bodies[bb], bn)[0]
        k_alt += d_alt.T @ kp @ d_alt - d.T @ kp @ d
    alt = f.T @ np.linalg.pinv(k_alt[np.ix_(free, free)], rcond=1e-13) @ f
    assert rel(alt, ref) > 0.3                        # measured 0.58


def test_ffrf_statics_and_modes_equal_the_a_set(model, kernel_statics, scipy_flexibility):
    # C K⁺ B from Exudyn's Jacobian at rest, the compiled kernel's loads B and differences of the measurement
    fe, mats, st = model
    ref = scipy_flexibility(fe, mats)
    plant = ExudynPlant(st, SolverSettings(step_s=1 / 8000, newton_tolerance=None))
    (group,) = plant.system.paths.groups
    assert group.across.all()
    c, b, k_moving = kernel_statics(plant)
    flex = c @ np.linalg.pinv(k_moving, rcond=1e-12) @ b
    assert rel(flex, ref) < 1e-6                      # measured 1.6e-7, as the structure's own (above)
    f, _ = plant.eigenfrequencies_hz(12, method="dense")
    f_fe = fe.modes.frequencies_hz[:12]
    # modes 2-12 (40 Hz - 1.2 kHz): measured within 1.1 %, some below the A-set's (the stiffness the first
    # mode misses, test_the_first_mode_is_carried_by_the_fe_models_drilling_residual)
    assert np.max(np.abs(f[1:] / f_fe[1:] - 1)) < 2e-2


def test_the_first_mode_is_carried_by_the_fe_models_drilling_residual(model):
    """The A-set's first mode (18.6 Hz: the mirror turning about the axis, its grids' drilling rotations levering
    the bushes' offsets) stands on MYSTRAN's K6ROT drilling stiffness, which is not rigid-body invariant: a
    rigid turn of the mirror about z meets a residual force of 2.2e-9 of its largest stiffness term. With the
    mirror's block made invariant (P K P, P = I - R R+) the FE model's first mode drops below 1 Hz (measured
    0.64 Hz); the FFRF bodies are invariant by construction and put it below 1 Hz too (measured 3.8e-3 Hz)."""
    fe, mats, st = model
    prep, split, _ = prepared_split(fe, mats)
    pfe = prep.fe
    bodies_k = _component_stiffness(pfe, split, connector_joints(pfe, split))
    c = split.names.index("mirror")
    rows = split.rows[c]
    r = rigid_body_modes(split.matrices.dofs[rows], pfe.grid_ids, pfe.grid_xyz, grid_rotation=pfe.grid_cd_rotation)
    kc = bodies_k[c].toarray()
    residual = np.abs(kc @ r).max(axis=0) / (np.abs(kc).max() * np.abs(r).max(axis=0))
    assert residual[:5].max() < 1e-12 and 1e-10 < residual[5] < 1e-8           # only about z (the drilling axis)
    k = split.matrices.stiffness.toarray()
    m = split.matrices.mass.toarray()
    m_definite = m + 1e-12 * np.abs(m).max() * np.eye(m.shape[0])               # massless drilling DOFs
    k_invariant = k.copy()
    p = np.eye(rows.size) - r @ np.linalg.pinv(r)
    k_invariant[np.ix_(rows, rows)] += p @ kc @ p - kc

    def first_hz(stiffness):
        return float(np.sqrt(max(sla.eigh(stiffness, m_definite, eigvals_only=True)[0], 0.0)) / (2 * np.pi))

    assert first_hz(k) == pytest.approx(fe.modes.frequencies_hz[0], rel=1e-3)   # the A-set's 18.6 Hz
    assert first_hz(k_invariant) < 1.0
    f, _ = ExudynPlant(st, SolverSettings(step_s=1 / 8000, newton_tolerance=None)).eigenfrequencies_hz(2, method="dense")
    assert f[0] < 1.0
