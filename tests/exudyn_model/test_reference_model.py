"""The Exudyn FFRF system of the coarse reference satellite against the full model's FE modes.

Bodies, joints and actuator paths come from the Craig–Bampton components of the reductions
(``structure_from_components`` on ``prepare_craig_bampton``, as in tests/reduction/test_cb_reference.py),
interface-reduced as ``structure_from_reference`` does by default (``reduce_interfaces``: 2026 → about 520
coordinates); here they are assembled by Exudyn (FFRF bodies, body-fixed compiled actuator paths, hinge
connectors) and linearized by Exudyn. Reference: the full model's free-free FE modes (scipy shift-invert slices
on MYSTRAN's assembled A-set K, M, each slice Sturm-checked; the build default), a different program on the
unreduced model.
"""

import numpy as np
import pytest

pytestmark = [pytest.mark.mystran, pytest.mark.slow]

@pytest.fixture(scope="module")
def craig_bampton(coarse_cb_components):
    """(FE model, Structure) of the coarse baseline reference model, Craig–Bampton bodies."""
    from activemirror.exudyn_model.from_fe import structure_from_components

    fe, prep, split, comps = coarse_cb_components
    los = [int(g) for g in fe.metadata["los_grids"].split()]
    return fe, structure_from_components(prep.fe, split, comps, los_grids=los, zeta=0.005)


@pytest.fixture(scope="module")
def reference(craig_bampton):
    """(FE model, Structure) of the coarse baseline reference model, interface-reduced by default."""
    from activemirror.exudyn_model.interface import reduce_interfaces

    fe, cb = craig_bampton
    structure = reduce_interfaces(cb)
    return fe, structure.with_(actuators=structure.actuators.with_(formulation="body"))


def test_default_reduction_keeps_the_influence_matrix(craig_bampton, reference, structure_flexibility):
    """The default interface reduction (its static tolerance) against the Craig–Bampton bodies it reduces: K̄⁻¹ at
    all 186 actuators within 1e-5 of its largest entry (measured 4.4e-6; 7e-7 with the tighter 1e-3), with far fewer
    modal coordinates (measured 2026 → 522 coordinates)."""
    (_, cb), (_, red) = craig_bampton, reference
    full = structure_flexibility(cb)
    assert np.abs(structure_flexibility(red) - full).max() < 1e-5 * np.abs(full).max()
    assert sum(b.n_modes for b in red.bodies) < 0.4 * sum(b.n_modes for b in cb.bodies)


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
    assert np.all(f[:6] < 0.05)                      # six rigid-body modes (free floating)
    full = fe.modes.frequencies_hz[6:36]             # FE modes of the full coarse model
    assert np.max(np.abs(f[6:36] / full - 1)) < 0.01  # requirement: first 30 elastic within 1 %
    names = name_modes(plant, vec, f)
    assert names[:6] == ["rigid"] * 6
    # the baseline petal-hinge modes (5.6-5.9 Hz on coarse) are named after the hinges,
    # the spike bending pair after the spike
    hinge = [k for k in range(6, 36) if names[k].startswith("joint:petal_backplane")]
    assert len(hinge) >= 5 and all(5.0 < f[k] < 6.5 for k in hinge)
    spike = [k for k in range(6, 36) if names[k] == "body:spike"]
    assert len(spike) == 2 and all(15.0 < f[k] < 25.0 for k in spike)


def test_exudyn_static_flexibility_is_the_influence_matrix(reference, linearized):
    """The static check on the reference: a unit force on one actuator, the static response of the Exudyn
    system (its own stiffness Jacobian at rest, Euler-parameter constraints projected out, bus clamped: the
    force pair is self-equilibrated, so the relative displacements do not depend on the support) equals the
    column of K̄⁻¹ at all 186 actuators. Reference: MYSTRAN SOL 101 influence functions (another deck and
    solution), for actuators 0, 40 and 100."""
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
        assert np.linalg.norm(s - flex[:, j]) / np.linalg.norm(flex[:, j]) < 1e-2   # requirement: within 1 %


def _elastic_frequencies(structure, below_hz=25.0):
    """Elastic frequencies [Hz] below ``below_hz`` of a structure's linearized matrices (the dense pencil)."""
    from activemirror.exudyn_model.interface import motion_basis
    from activemirror.exudyn_model.structure import linearized_matrices
    from activemirror.fem_import.reduction.craig_bampton import dense_modes

    m, k, blocks = linearized_matrices(structure)
    b = motion_basis(structure, blocks)
    w2, _ = dense_modes(b.T @ k @ b, b.T @ m @ b)
    f = np.sqrt(np.abs(np.sort(w2))) / (2 * np.pi)
    return f[(f > 0.05) & (f < below_hz)]


def test_stiffened_hinge_bases_keep_a_hinge_whatifs_modes(craig_bampton, coarse_cb_folder):
    """A hinge what-if (single-DOF targets 12-60 Hz, k = (2πF)²J) on the interface-reduced bodies against the same
    change on the Craig–Bampton bodies (the reduction's own error): with the stiffened petal hinges' modes in the
    bases (the plant of a what-if), every elastic mode below 25 Hz within 0.5 % (measured at most 0.25 %, at
    30 Hz); the bases of the model's own hinges alone are 1.7-2.0 % high at 30-60 Hz (measured)."""
    from activemirror.exudyn_model.from_fe import hinge_joint_names
    from activemirror.exudyn_model.interface import reduce_interfaces
    from activemirror.fem_import.reference.components import COMPONENTS_FILE, load_components
    from activemirror.studies.setup.hinges import hinge_lines_of, single_dof_stiffness, with_hinges

    _, cb = craig_bampton
    names = hinge_joint_names(cb, load_components(coarse_cb_folder / COMPONENTS_FILE)["hinges"])
    red = reduce_interfaces(cb, stiffened_joints=names)
    plain = reduce_interfaces(cb)
    assert sum(b.n_modes for b in red.bodies) < 1.1 * sum(b.n_modes for b in plain.bodies)
    hinges = hinge_lines_of(coarse_cb_folder, cb)
    worst_plain = 0.0
    for f_hz in (12.0, 20.0, 30.0, 60.0):
        k = single_dof_stiffness(f_hz, hinges.inertia_kgm2)
        ref = _elastic_frequencies(with_hinges(cb, hinges, k))
        f = _elastic_frequencies(with_hinges(red, hinges, k), 30.0)[:ref.size]
        assert np.all(f >= ref * (1 - 1e-9))                       # a Ritz subspace never lowers a frequency
        assert np.max(f / ref - 1) < 5e-3, f"{f_hz} Hz"
        g = _elastic_frequencies(with_hinges(plain, hinges, k), 30.0)[:ref.size]
        worst_plain = max(worst_plain, float(np.max(g / ref - 1)))
    assert worst_plain > 1e-2


def test_rbe2_hinge_patches_keep_the_fe_modes(reference, linearized):
    """Hinge joints on the deck's own hinge RBE2 grids (system.hinge_patches with rbe2): the petal side on its
    hinge grid and the three back-plane grids the grid's RBE2 ties, the central side on the repository grid and
    its RBE2 back-plane grids (where that is only two grids, the nearest nodes). The linearized system keeps the
    first 30 elastic frequencies within 1 % of the FE modes of the full coarse model (the requirement), and
    the hinge modes within 1e-3 of the single-node-marker
    system's (second method)."""
    from activemirror.exudyn_model.from_fe import rbe2_dependents
    from activemirror.exudyn_model.modes import name_modes
    from activemirror.exudyn_model.plant import ExudynPlant, linearized_modes
    from activemirror.exudyn_model.system import RBE2_DEPENDENT_WEIGHT, hinge_patches

    fe, structure = reference
    bodies = [b.name for b in structure.bodies]
    names = [j.name for j in structure.joints if "central_backplane" in (bodies[j.body_a], bodies[j.body_b])
             and any(bodies[x].startswith("petal_backplane") for x in (j.body_a, j.body_b))]
    assert len(names) == 12                              # two hinge CBUSHes per petal (study §2)
    rbe2 = rbe2_dependents(fe)
    patched = hinge_patches(structure, rbe2=rbe2, names=names)
    n_rbe2 = 0
    for j in patched.joints:
        if j.name not in names:
            assert j.patch_a == () and j.patch_b == ()
            continue
        for side in (0, 1):
            body = patched.bodies[(j.body_a, j.body_b)[side]]
            node = (j.node_a, j.node_b)[side]
            patch, w = (j.patch_a, j.patch_b)[side], (j.patch_weights_a, j.patch_weights_b)[side]
            grids = sorted(int(body.grid_ids[k]) for k in patch)
            if w:                                        # an RBE2 patch: joint grid + its RBE2 grids
                assert grids == sorted([int(body.grid_ids[node]), *rbe2[int(body.grid_ids[node])]])
                assert w[0] == pytest.approx(1 - RBE2_DEPENDENT_WEIGHT * (len(w) - 1)) and patch[0] == node
                n_rbe2 += 1
            else:                                        # fallback: nearest nodes
                assert len(patch) >= 4
    assert n_rbe2 == 23                                  # all but one central-side RBE2 (a single back-plane grid)
    plant = ExudynPlant(patched)
    w2, vec = linearized_modes(plant.exu, plant.mbs, plant.stepper.simulation_settings, 40)
    f = np.sqrt(np.abs(w2)) / (2 * np.pi)
    assert np.all(f[:6] < 0.05)
    full = fe.modes.frequencies_hz[6:36]                 # FE modes of the full coarse model
    assert np.max(np.abs(f[6:36] / full - 1)) < 0.01
    p0, mats0 = linearized
    w0, vec0 = linearized_modes(p0.exu, p0.mbs, p0.stepper.simulation_settings, 40, matrices=mats0)
    f0 = np.sqrt(np.abs(w0)) / (2 * np.pi)
    hinge = [k for k, n in enumerate(name_modes(plant, vec, f)) if n.startswith("joint:petal_backplane")]
    hinge0 = [k for k, n in enumerate(name_modes(p0, vec0, f0)) if n.startswith("joint:petal_backplane")]
    assert len(hinge) == len(hinge0) >= 5
    assert np.max(np.abs(f[hinge] / f0[hinge0] - 1)) < 1e-3


def test_linearized_check_of_the_coarse_reference(reference, linearized):
    """exudyn_model.verification.linearized_check (what benchmarks/bench_exudyn.py can print for the standard
    model): on coarse, six rigid modes, the first 30 elastic within 1 % of the FE modes of the full model
    (as test_exudyn_linearized_reference_matches_the_fe_modes), the petal hinge modes at 5.6–5.9 Hz and the spike pair named; a tolerance below the error fails."""
    from activemirror.exudyn_model.verification import linearized_check

    fe, _ = reference
    plant, matrices = linearized
    check = linearized_check(plant, fe.modes.frequencies_hz, matrices=matrices)
    assert check.passed and check.max_relative_error < 0.01
    assert np.all(check.rigid_hz < 0.05) and check.elastic_hz.size == check.fe_hz.size == 30
    assert np.allclose(check.fe_hz, fe.modes.frequencies_hz[6:36])
    assert check.hinge_hz.size >= 5 and np.all((check.hinge_hz > 5.0) & (check.hinge_hz < 6.5))
    assert check.spike_hz.size == 2 and np.all((check.spike_hz > 15.0) & (check.spike_hz < 25.0))
    assert "pass" in check.summary()
    strict = linearized_check(plant, fe.modes.frequencies_hz, matrices=matrices, tolerance=1e-5)
    assert not strict.passed and "FAIL" in strict.summary()


def test_linearized_check_reports_a_pair_cut_by_the_window(reference, linearized):
    """On standard the first 30 elastic modes end between the two spike bending modes (FE modes 36 and 37,
    FE modes 18.874 / 18.948 Hz; Exudyn 18.879 / 18.956 Hz, both named after the spike), so only one
    spike mode lies in the window: linearized_check names and reports the modes just beyond it. Reproduced on
    coarse (spike pair = elastic modes 24 and 25, Exudyn 19.25 / 19.27 Hz) by ending the window at the first
    spike mode: the second is reported beyond it, at the frequency of the full window's second spike mode (same
    linearization), and within 1 % of the FE mode of that index."""
    from activemirror.exudyn_model.verification import linearized_check

    fe, _ = reference
    plant, matrices = linearized
    fe_hz = fe.modes.frequencies_hz
    full = linearized_check(plant, fe_hz, matrices=matrices)
    assert full.beyond_hz.size == full.beyond_fe_hz.size == len(full.beyond_names) == 8
    assert np.array_equal(full.beyond_fe_hz, fe_hz[36:44])
    first = full.names.index("body:spike")
    cut = linearized_check(plant, fe_hz, matrices=matrices, n_elastic=first + 1)
    assert cut.passed and cut.spike_hz.size == 1 and cut.spike_beyond_hz.size >= 1
    # same matrices, another eigsh call (k = 30 + 8 vs 24 + 8): equal to ARPACK's convergence
    assert cut.spike_hz[0] == pytest.approx(full.spike_hz[0], rel=1e-6)
    assert cut.spike_beyond_hz[0] == pytest.approx(full.spike_hz[1], rel=1e-6)
    k = int(np.flatnonzero(cut.beyond_hz == cut.spike_beyond_hz[0])[0])
    assert cut.beyond_fe_hz[k] == fe_hz[6 + first + 1 + k]
    assert abs(cut.beyond_hz[k] / cut.beyond_fe_hz[k] - 1) < 0.01
    assert f"spike beyond the first {first + 1}, not checked: elastic mode {first + 2 + k} " in cut.summary()
    none = linearized_check(plant, fe_hz, matrices=matrices, n_elastic=first + 1, n_beyond=0)
    assert none.beyond_hz.size == 0 and "beyond" not in none.summary()


def test_linearized_check_needs_enough_fe_modes():
    from activemirror.errors import ConfigError
    from activemirror.exudyn_model.verification import linearized_check

    with pytest.raises(ConfigError, match="36 needed"):
        linearized_check(None, np.zeros(20))
