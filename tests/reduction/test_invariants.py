"""Invariants of the reductions, property-based (hypothesis, derandomized).

References: Rayleigh–Ritz (reduced frequencies bound the full ones from above) and the definitions
K̃ = TᵀKT, M̃ = TᵀMT recomputed from the returned T; the full eigensolution is scipy's dense ``eigh``.
"""

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
from hypothesis import Phase, given, settings
from hypothesis import strategies as st

from activemirror.fem_import.reduction.craig_bampton import component_models, split_components
from activemirror.fem_import.reduction.examples import toy_satellite
from activemirror.fem_import.reduction.guyan import guyan_model, guyan_reduce
from activemirror.fem_import.reduction.modal import select_modes

# no shrinking: a failing example is reported as drawn (shrinking 6-DOF models takes minutes)
PHASES = (Phase.explicit, Phase.reuse, Phase.generate)
SETTINGS = settings(derandomize=True, max_examples=25, deadline=None, phases=PHASES)
TOY_SETTINGS = settings(derandomize=True, max_examples=6, deadline=None, phases=PHASES)


@st.composite
def spring_mass_systems(draw):
    """A connected random spring–mass system held by a spring to ground at DOF 0 (K, M positive definite)."""
    n = draw(st.integers(3, 14))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    k = np.zeros((n, n))
    edges = [(i, i + 1) for i in range(n - 1)] + [tuple(rng.choice(n, 2, replace=False)) for _ in range(n // 2)]
    for i, j in edges:
        s = 10 ** rng.uniform(2, 6)
        k[np.ix_([i, j], [i, j])] += s * np.array([[1, -1], [-1, 1]])
    k[0, 0] += 10 ** rng.uniform(2, 6)
    m = np.diag(10 ** rng.uniform(-1, 1, n))
    masters = np.sort(rng.choice(n, draw(st.integers(1, n - 1)), replace=False))
    return k, m, masters


@SETTINGS
@given(spring_mass_systems())
def test_guyan_matrices_are_symmetric_definite_and_bound_the_frequencies(system):
    k, m, masters = system
    k_red, m_red, T = guyan_reduce(sp.csr_matrix(k), sp.csr_matrix(m), masters)
    eps = np.finfo(float).eps
    # T interpolates the masters, and the returned matrices are TᵀKT, TᵀMT (symmetric by construction)
    assert np.array_equal(T[masters], np.eye(masters.size))
    assert np.abs(k_red - T.T @ k @ T).max() <= 1e3 * eps * np.abs(k).max() * np.abs(T).max() ** 2
    assert np.array_equal(k_red, k_red.T) and np.array_equal(m_red, m_red.T)
    assert np.linalg.eigvalsh(m_red).min() > 0.0 and np.linalg.eigvalsh(k_red).min() > 0.0
    # Rayleigh–Ritz: each reduced eigenvalue is at least the full one of the same index
    full = sla.eigh(k, m, eigvals_only=True)
    red = sla.eigh(k_red, m_red, eigvals_only=True)
    assert np.all(red >= full[: red.size] * (1 - 1e-9))


toys = st.builds(
    lambda n, step, k_axial: toy_satellite(n, actuator_step=step, k_axial=k_axial),
    st.integers(3, 5), st.integers(1, 2), st.floats(1e2, 1e5),
)


@TOY_SETTINGS
@given(toys, st.one_of(st.integers(0, 25).map(lambda n: {"n_modes": n}),
                       st.floats(100.0, 3000.0).map(lambda f: {"cutoff_hz": f})))
def test_craig_bampton_components_are_symmetric_definite_and_mass_normalised(toy, modes):
    split = split_components(toy.fe, toy.matrices)
    comps = component_models(toy.fe, toy.matrices, cutoff_hz=modes.get("cutoff_hz"), n_modes=modes.get("n_modes"),
                             split=split)
    for comp, k_phys, m_phys in zip(comps, split.stiffness, split.mass, strict=True):
        k, m = comp.stiffness, comp.mass
        assert np.array_equal(k, k.T) and np.array_equal(m, m.T)
        assert np.linalg.eigvalsh(m).min() > 0.0
        # free component: exactly six rigid-body modes, the rest positive (scale: the component's K/M entries)
        w2 = np.sort(sla.eigh(k, m, eigvals_only=True))
        scale = abs(k_phys).max() / abs(m_phys).max()
        assert np.all(np.abs(w2[:6]) < 1e-8 * scale) and np.all(w2[6:] > 1e-8 * scale)
        # fixed-interface modes: ΦᵀMΦ = I and ΦᵀKΦ = diag(ω²) in the modal block
        # (round-off bound of ΦᵀKΦ: 100 ε ‖K‖₁ max‖φ‖², likewise for M)
        nb = comp.boundary_dofs.shape[0]
        if comp.fixed_interface_hz.size:
            w_fixed = (2 * np.pi * comp.fixed_interface_hz) ** 2
            phi2 = (np.linalg.norm(comp.basis[:, nb:], axis=0) ** 2).max()
            eps = 100 * np.finfo(float).eps * phi2
            assert np.abs(m[nb:, nb:] - np.eye(w_fixed.size)).max() < eps * abs(m_phys).sum(axis=0).max()
            assert np.abs(k[nb:, nb:] - np.diag(w_fixed)).max() < eps * abs(k_phys).sum(axis=0).max()


@TOY_SETTINGS
@given(toys, st.floats(50.0, 5000.0))
def test_modal_shapes_are_mass_orthonormal(toy, cutoff_hz):
    sel = select_modes(toy.fe, cutoff_hz=cutoff_hz)
    phi = sel.grid_shapes.reshape(sel.grid_shapes.shape[0], -1).T
    gram = phi.T @ toy.matrices.mass @ phi
    f = toy.fe.modes.frequencies_hz[6:]
    round_off = np.finfo(float).eps * (f.max() / f.min()) ** 2  # see conftest.round_off
    assert np.abs(gram - np.eye(gram.shape[0])).max() < 10 * round_off


@TOY_SETTINGS
@given(toys)
def test_guyan_model_matrices(toy):
    model = guyan_model(toy.fe, toy.matrices)
    assert np.array_equal(model.K, model.K.T) and np.array_equal(model.M, model.M.T)
    assert np.linalg.eigvalsh(model.M).min() > 0.0
    # K̃ annihilates the six rigid fields restricted to the masters (Guyan keeps rigid motion exactly)
    assert np.abs(model.K @ model.rigid_modes).max() < 1e-8 * np.abs(model.K).max() * np.abs(model.rigid_modes).max()


@st.composite
def free_systems(draw):
    """A connected, free-floating spring–mass chain with extra random springs (one rigid-body mode), some DOFs
    massless (M singular), and a random nonempty master set."""
    n = draw(st.integers(3, 14))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    k = np.zeros((n, n))
    edges = [(i, i + 1) for i in range(n - 1)] + [tuple(rng.choice(n, 2, replace=False)) for _ in range(n // 2)]
    for i, j in edges:
        k[np.ix_([i, j], [i, j])] += 10 ** rng.uniform(0, 8) * np.array([[1, -1], [-1, 1]])
    mass = 10 ** rng.uniform(-2, 2, n)
    mass[rng.random(n) < 0.3] = 0.0
    masters = np.sort(rng.choice(n, draw(st.integers(1, n - 1)), replace=False))
    mass[masters[0]] = max(mass[masters[0]], 1.0)  # some mass on the masters: M̃ ≠ 0
    return k, np.diag(mass), masters


@SETTINGS
@given(free_systems())
def test_guyan_of_a_free_system_keeps_its_rigid_mode_and_gives_orthonormal_modes(system):
    # stiffnesses over eight decades (the Jacobi-scaled test must accept them), free floating: K̃ symmetric with
    # exactly the one rigid mode (K̃ 1 = 0), M̃ symmetric positive semi-definite and positive on the rigid mode;
    # the reduced modes (generalized_eigh, also for singular M̃) satisfy ΦᵀM̃Φ = I
    from activemirror.fem_import.reduction.linalg import generalized_eigh

    k, m, masters = system
    k_red, m_red, T = guyan_reduce(sp.csr_matrix(k), sp.csr_matrix(m), masters)
    assert np.array_equal(k_red, k_red.T) and np.array_equal(m_red, m_red.T)
    ones = np.ones(masters.size)
    assert np.allclose(T @ ones, 1.0, rtol=0, atol=1e-8)  # the rigid translation is condensed exactly
    assert np.abs(k_red @ ones).max() <= 1e-8 * np.abs(k).max()  # round-off of the K-sized terms that cancel
    assert ones @ m_red @ ones == pytest.approx(m.trace(), rel=1e-8)  # M̃ carries the whole mass rigidly
    assert np.linalg.eigvalsh(m_red).min() >= -1e-10 * np.abs(m_red).max()
    w2, phi = generalized_eigh(k_red, m_red)
    finite = np.isfinite(w2)
    gram = phi[:, finite].T @ m_red @ phi[:, finite]
    assert np.abs(gram - np.eye(int(finite.sum()))).max() < 1e-6
