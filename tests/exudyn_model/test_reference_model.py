"""The Exudyn FFRF system of the coarse reference satellite (issue 5) against MYSTRAN's own modes.

Bodies, joints and actuator paths come from the Craig–Bampton components of the reductions
(``structure_from_components`` on ``prepare_craig_bampton``, as in tests/reduction/test_cb_reference.py),
interface-reduced as ``structure_from_reference`` does by default (``reduce_interfaces``: 2026 → about 630
coordinates); here they are assembled by Exudyn (FFRF bodies, body-fixed compiled actuator paths, hinge
connectors) and linearized by Exudyn. Reference: the full model's free-free modes from MYSTRAN SOL 103 (Lanczos), a different
program on the unreduced model.
"""

import numpy as np
import pytest

pytestmark = [pytest.mark.mystran, pytest.mark.slow]

@pytest.fixture(scope="module")
def reference(coarse_cb_components):
    """(FE model, Structure) of the coarse baseline reference model."""
    from activemirror.exudyn_model.from_fe import structure_from_components
    from activemirror.exudyn_model.interface import reduce_interfaces

    fe, prep, split, comps = coarse_cb_components
    los = [int(g) for g in fe.metadata["los_grids"].split()]
    structure = reduce_interfaces(structure_from_components(prep.fe, split, comps, los_grids=los, zeta=0.005))
    return fe, structure.with_(actuators=structure.actuators.with_(formulation="body"))


@pytest.fixture(scope="module")
def linearized(reference):
    """(plant, (M, K, constraint Jacobian)) of the Exudyn system of the reference at rest (one Jacobian)."""
    from activemirror.exudyn_model.plant import ExudynPlant, linearized_system

    plant = ExudynPlant(reference[1])
    return plant, linearized_system(plant.exu, plant.mbs, plant.stepper.simulation_settings)


def test_exudyn_linearized_reference_matches_the_fe_modes(reference, linearized):
    from activemirror.exudyn_model.modes import name_modes
    from activemirror.exudyn_model.plant import linearized_modes

    fe, _ = reference
    plant, matrices = linearized
    w2, vec = linearized_modes(plant.exu, plant.mbs, plant.stepper.simulation_settings, 40, matrices=matrices)
    f = np.sqrt(np.abs(w2)) / (2 * np.pi)
    assert np.all(f[:6] < 0.05)                      # six rigid-body modes (free floating; measured ≤ 3.1e-3 Hz)
    full = fe.modes.frequencies_hz[6:36]             # MYSTRAN SOL 103 of the full coarse model
    assert np.max(np.abs(f[6:36] / full - 1)) < 0.01  # issue: first 30 elastic within 1 % (measured 1.5e-3)
    names = name_modes(plant, vec, f)
    assert names[:6] == ["rigid"] * 6
    # the baseline petal-hinge modes (5.6-5.9 Hz, issue 3: 5.63 Hz on standard) are named after the hinges,
    # the spike bending pair after the spike
    hinge = [k for k in range(6, 36) if names[k].startswith("joint:petal_backplane")]
    assert len(hinge) >= 5 and all(5.0 < f[k] < 6.5 for k in hinge)
    spike = [k for k in range(6, 36) if names[k] == "body:spike"]
    assert len(spike) == 2 and all(15.0 < f[k] < 25.0 for k in spike)


def test_exudyn_static_flexibility_is_the_influence_matrix(reference, linearized):
    """Issue 5 static check on the reference: a unit force on one actuator, the static response of the Exudyn
    system (its own stiffness Jacobian at rest, Euler-parameter constraints projected out, bus clamped: the
    force pair is self-equilibrated, so the relative displacements do not depend on the support) equals the
    column of K̄⁻¹ at all 186 actuators. Reference: MYSTRAN SOL 101 influence functions (another deck and
    solution). Measured 1.1e-7 for actuators 0, 40, 100."""
    import scipy.linalg as sla

    fe, structure = reference
    flex = fe.actuator_flexibility()
    plant, (_, k, c_ae) = linearized
    sy = plant.system
    n2 = k.shape[0]
    bus = sy.bodies[structure.bus].rigid_coords
    keep = np.setdiff1d(np.arange(n2), bus)
    basis = sla.null_space(c_ae[np.ix_(np.flatnonzero(np.abs(c_ae[:, bus]).sum(axis=1) == 0), keep)])
    k_n = basis.T @ k[np.ix_(keep, keep)] @ basis
    # outputs: the exact actuator displacements, linearized by finite differences
    q0 = sy.q_total()
    y0 = sy.actuator_displacement(q0)
    step = 1e-8
    c_out = np.column_stack([(sy.actuator_displacement(q0 + step * e) - y0) / step for e in np.eye(n2)])
    for j in (0, 40, 100):          # central mirror, petal 1, petal 3
        u = np.zeros(plant.n_actuators)
        u[j] = 1.0
        sy.paths.set_force(u)
        q = np.zeros(n2)
        for g in sy.paths.groups:   # the generalized forces of the unit force pair at rest
            q[g.ltg] += g.user_force(np.zeros(g.ltg.size), np.zeros(g.ltg.size))
        x = np.zeros(n2)
        x[keep] = basis @ np.linalg.solve(k_n, basis.T @ q[keep])
        s = c_out @ x
        assert np.linalg.norm(s - flex[:, j]) / np.linalg.norm(flex[:, j]) < 1e-2   # issue: within 1 %
