"""System-level interface reduction of the FFRF bodies (``exudyn_model.interface``) on the toy satellite."""

import numpy as np
import pytest
import scipy.linalg as sla

from activemirror.errors import ConfigError
from activemirror.exudyn_model.from_fe import structure_from_components
from activemirror.exudyn_model.interface import (
    InterfaceReduction,
    reduce_body,
    reduce_interfaces,
)
from activemirror.exudyn_model.structure import linearized_matrices


def _frequencies(st, n=36):
    """The first ``n`` frequencies [Hz] of a free structure's linearized matrices (rigid-body modes first)."""
    m, k, _ = linearized_matrices(st)
    mu = sla.eigh(m, k + m, eigvals_only=True)[::-1][:n]
    return np.sqrt(np.abs(1.0 / mu - 1.0)) / (2 * np.pi)


@pytest.fixture(scope="module")
def full_and_reduced(toy, toy_parts_fine):
    split, comps, _ = toy_parts_fine
    st = structure_from_components(toy.fe, split, comps, los_grids=toy.los_grids, zeta=0.005)
    # system modes up to 1.5 × the 30th elastic FE frequency (125.3 Hz), default tolerances
    return st, reduce_interfaces(st, InterfaceReduction(max_hz=190.0))


def test_reduction_keeps_the_static_actuator_response_and_the_frequencies(toy, full_and_reduced,
                                                                          structure_flexibility):
    st, red = full_and_reduced
    n_full = sum(b.n_modes for b in st.bodies)
    n_red = sum(b.n_modes for b in red.bodies)
    assert n_red < 0.4 * n_full
    flex, f = structure_flexibility(red), _frequencies(red)
    # reference: K̄⁻¹ of the full 6-DOF FE model (examples.toy_satellite, bus clamped)
    assert np.max(np.abs(flex - toy.flexibility)) < 1e-6 * np.abs(toy.flexibility).max()
    f_fe = np.sqrt(np.abs(toy.fe.modes.eigenvalues[:36])) / (2 * np.pi)
    assert np.all(f[:6] < 0.05)
    assert np.max(np.abs(f[6:36] / f_fe[6:36] - 1)) < 1e-2  # requirement: first 30 elastic within 1 %
    # and nearly what the unreduced Craig–Bampton bodies give (Rayleigh–Ritz on a subspace holding the modes)
    f_cb = _frequencies(st)
    assert np.max(np.abs(f[6:36] / f_cb[6:36] - 1)) < 5e-3
    assert np.all(f[6:36] >= f_cb[6:36] * (1 - 1e-9))     # a Ritz subspace never lowers a frequency


def test_reduced_body_terms_are_those_of_the_reduced_basis(full_and_reduced, rng):
    st, _ = full_and_reduced
    body = next(b for b in st.bodies if b.n_modes > 4)
    t = rng.standard_normal((body.n_modes, 3))
    red = reduce_body(body, t)
    np.testing.assert_allclose(red.basis, body.basis @ t)
    np.testing.assert_allclose(red.mass_reduced, t.T @ body.mass_reduced @ t, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(red.stiffness_reduced, t.T @ body.stiffness_reduced @ t, rtol=1e-12,
                               atol=1e-9 * np.abs(body.stiffness_reduced).max())
    np.testing.assert_allclose(red.m_xref_tilde_psi, body.m_xref_tilde_psi @ t)
    assert red.total_mass == body.total_mass and np.array_equal(red.inertia_local, body.inertia_local)


@pytest.mark.parametrize("bad", [dict(max_hz=0.0), dict(static_tol=1.0), dict(mode_tol=-1e-3)])
def test_bad_reduction_settings_are_refused(bad):
    with pytest.raises(ConfigError, match=next(iter(bad))):
        InterfaceReduction(**bad)


def test_free_free_modes_with_massless_nodes_equal_the_condensed_solution(toy, toy_parts):
    """The dense eigen solution of the bases (``free_free_body``) accepts a semi-definite M₆ (massless
    RBE2-dependent grids of the reference model). Reference: exact static condensation of the massless DOFs,
    K_c = K_mm − K_m0 K_00⁻¹ K_0m on M_mm, then scipy ``eigh`` (M_mm definite)."""
    from activemirror.exudyn_model.bases import free_free_body
    from activemirror.exudyn_model.from_fe import _component_6dof

    split = toy_parts[0]
    c = split.names.index("mirror")
    _, xyz, k6, m6 = _component_6dof(toy.fe, split, c)
    k6, m6 = k6.toarray(), m6.toarray()
    massless = np.arange(6 * 3, 6 * 5)          # nodes 3 and 4 lose their mass (still stiff)
    m6[massless, :] = 0.0
    m6[:, massless] = 0.0
    body = free_free_body("mirror", k6, m6, xyz - xyz.mean(axis=0), 10)
    keep = np.setdiff1d(np.arange(k6.shape[0]), massless)
    kc = k6[np.ix_(keep, keep)] - k6[np.ix_(keep, massless)] @ np.linalg.solve(
        k6[np.ix_(massless, massless)], k6[np.ix_(massless, keep)])
    w2 = sla.eigh(kc, m6[np.ix_(keep, keep)], eigvals_only=True)[6:16]
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(body.stiffness_reduced)), w2, rtol=1e-8)
    np.testing.assert_allclose(body.mass_reduced, np.eye(10), atol=1e-10)
