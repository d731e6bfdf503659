"""ExudynSystem.los_points (the line-of-sight grids' displacements and rotations) at a turned, deformed, spinning state.

References: (i) Exudyn's own mesh-node output (``GetObjectOutputSuperElement``, Position: its C++
``R + A(x + Ψζ)``) for the translations; (ii) the formula evaluated from all body frames and the mode basis of
each call (the implementation before the per-point cache, rebuilt here from the public structure data) for the
whole 6-vector, which the cached rows must reproduce exactly (same operations in the same order).
"""

import numpy as np
from scipy.spatial.transform import Rotation

from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.exudyn_model.system import rotation_vector


def _reference(sy, q):
    r, a = sy.frames(q)
    out = []
    for body, node in sy.structure.los:
        bd, data = sy.bodies[body], sy.structure.bodies[body]
        x0, a0 = data.origin + data.rotation @ data.positions[node], data.rotation
        x, rot = data.positions[node], rotation_vector(a[body] @ a0.T)
        if bd.flexible:
            zeta = q[bd.modal_coords]
            x = x + data.translation_rows([node]) @ zeta
            rot = rot + a[body] @ (data.rotation_rows([node]) @ zeta)
        out.append(np.r_[r[body] + a[body] @ x - x0, rot])
    return np.array(out)


def test_los_points_at_a_turned_deformed_spinning_state(toy, toy_parts):
    split, comps, _ = toy_parts
    st = structure_from_components(toy.fe, split, comps, los_grids=toy.los_grids, zeta=0.01)
    st = st.rotated(Rotation.from_rotvec([0.3, 0.2, 0.1]).as_matrix(), toy.fe.mass.center_of_mass)
    plant = ExudynPlant(st, SolverSettings(), angular_velocity=(0.02, -0.01, 0.03))
    plant.step(np.random.default_rng(4).normal(size=plant.n_actuators), np.array([0.1, 0.0, -0.2]), 40 / 8000)
    sy = plant.system
    q = sy.q_total()
    got = sy.los_points(q)
    assert got.shape == (len(st.los), 6) and len(st.los) >= 1
    assert np.max(np.abs(got[:, 3:])) > 1e-4                       # turned by the spin: a real rotation
    assert np.array_equal(got, _reference(sy, q))                  # same operations: bit for bit
    out = plant.exu.OutputVariableType.Position
    checked = 0
    for k, (body, node) in enumerate(st.los):
        data = st.bodies[body]
        if not sy.bodies[body].flexible:
            continue
        p = np.asarray(plant.mbs.GetObjectOutputSuperElement(sy.bodies[body].obj, out, int(node)))
        x0 = data.origin + data.rotation @ data.positions[node]
        assert np.max(np.abs(got[k, :3] - (p - x0))) < 1e-12            # Exudyn's C++ position: round-off
        checked += 1
    assert checked >= 1
