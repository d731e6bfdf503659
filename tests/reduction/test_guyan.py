"""Irons–Guyan condensation (study §5, eq. (44)–(45)) against closed forms and the full toy FE solution."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from activemirror.errors import ConfigError
from activemirror.fem_import.reduction.guyan import (
    AXIAL_COMPONENT,
    MasterSelection,
    guyan_model,
    guyan_reduce,
)
from activemirror.fem_import.reduction.linalg import elastic_frequencies_hz


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def chain(n, k=2.0e4, m=3.0):
    """n equal masses m [kg] on n equal springs k [N/m], the first spring to ground (fixed-free chain)."""
    K = sp.diags([2 * k * np.ones(n), -k * np.ones(n - 1), -k * np.ones(n - 1)], [0, 1, -1]).tolil()
    K[n - 1, n - 1] = k
    return K.tocsr(), sp.identity(n, format="csr") * m


@pytest.mark.parametrize("n", [1, 2, 7, 40])
def test_chain_condensed_to_its_tip(n):
    # closed form: springs in series, K̃ = k/n; static shape u_i = i/n, M̃ = m Σ (i/n)² = m (n+1)(2n+1)/(6n)
    k, m = 2.0e4, 3.0
    K, M = chain(n, k, m)
    k_red, m_red, T = guyan_reduce(K, M, [n - 1])
    assert k_red[0, 0] == pytest.approx(k / n, rel=1e-13)
    assert m_red[0, 0] == pytest.approx(m * (n + 1) * (2 * n + 1) / (6 * n), rel=1e-13)
    assert np.allclose(T[:, 0], np.arange(1, n + 1) / n, rtol=1e-13, atol=0)


def test_all_dofs_as_masters_is_the_identity():
    K, M = chain(6)
    k_red, m_red, T = guyan_reduce(K, M, np.arange(6))
    assert np.array_equal(T, np.eye(6))
    assert np.array_equal(k_red, K.toarray()) and np.array_equal(m_red, M.toarray())


def test_static_flexibility_equals_the_influence_functions(toy, round_off):
    model = guyan_model(toy.fe, toy.matrices)
    assert rel(model.static_response(), toy.flexibility) < round_off
    assert model.rigid_modes.shape[1] == 6  # free-floating: the six rigid fields survive the condensation


def test_default_masters(toy):
    model = guyan_model(toy.fe, toy.matrices)
    n_a = toy.fe.actuators.count
    # 2 axial DOFs per actuator (mirror and back-plane grid), 3 bus rotations, 6 per line-of-sight grid
    assert model.n_dofs == 2 * n_a + 3 + 6 * len(toy.los_grids)
    assert model.inputs.sizes == (n_a, 3) and model.outputs.sizes == (n_a, 3, 24)
    assert np.all(model.master_dofs[: 2 * n_a, 1] == 3)


def _mirror_t3(toy):
    return tuple((int(g), 3) for g in toy.fe.grid_ids if 1000 <= g < 2000)


def _backplane_t3(toy):
    return tuple((int(g), 3) for g in toy.fe.grid_ids if 2000 <= g < 3000)


def test_frequencies_converge_to_the_full_model_as_masters_are_added(toy, round_off):
    # nested master sets give nested Guyan subspaces, so by Rayleigh-Ritz every frequency is an upper bound
    # of the full one and does not rise as masters are added; with every DOF a master it is the full model.
    full = toy.fe.modes.frequencies_hz[6:26]
    all_dofs = tuple(map(tuple, toy.matrices.dofs.tolist()))
    stages = [(), _mirror_t3(toy), _mirror_t3(toy) + _backplane_t3(toy), all_dofs]
    freqs = []
    for extra in stages:
        model = guyan_model(toy.fe, toy.matrices, masters=MasterSelection(extra=extra))
        freqs.append(elastic_frequencies_hz(model.eigenvalues(), 6)[:20])
    for f in freqs:
        assert np.all(f >= full * (1 - round_off))
    for coarse, fine in zip(freqs, freqs[1:], strict=False):
        assert np.all(fine <= coarse * (1 + round_off))
    errors = [np.abs(f / full - 1).max() for f in freqs]
    assert errors[0] > errors[1] > errors[2] > errors[3]
    assert errors[3] < round_off


def test_stiffness_proportional_damping_ratio(toy):
    # eq. (46) state matrix: λ = −ξω ± jω√(1−ξ²); with C̃ = βK̃, β = 2ξ_ref/ω_ref: ξ_i = ξ_ref f_i / f_ref
    model = guyan_model(toy.fe, toy.matrices, damping=0.005, reference_hz=500.0)
    minv = np.linalg.inv(model.M)
    n = model.n_dofs
    a = np.block([[-minv @ model.C, -minv @ model.K], [np.eye(n), np.zeros((n, n))]])
    lam = np.linalg.eigvals(a)
    lam = lam[(lam.imag > 0) & (np.abs(lam) > 2 * np.pi * 1.0)]
    f = np.abs(lam) / (2 * np.pi)
    zeta = -lam.real / np.abs(lam)
    keep = f < 2000.0
    assert np.allclose(zeta[keep], 0.005 * f[keep] / 500.0, rtol=1e-6)  # eigvals of the 2n-state matrix


def test_rayleigh_damping_coefficients(toy):
    # ξ(ω) = α/(2ω) + βω/2 equals ξ at both frequencies (closed form)
    model = guyan_model(toy.fe, toy.matrices, damping=0.01, rayleigh_hz=(10.0, 800.0))
    for f in (10.0, 800.0):
        w = 2 * np.pi * f
        assert model.alpha / (2 * w) + model.beta * w / 2 == pytest.approx(0.01, rel=1e-13)
    assert np.allclose(model.C, model.alpha * model.M + model.beta * model.K, rtol=0, atol=1e-12 * np.abs(model.C).max())


def _rotated(toy, q):
    """The toy turned rigidly by the rotation q: geometry, actuator axes, mass properties and K, M."""
    fe = toy.fe
    q6 = sla.block_diag(q, q)
    big = sp.block_diag([q6] * fe.grid_ids.size, format="csr")
    mats = toy.matrices.with_(stiffness=(big @ toy.matrices.stiffness @ big.T).tocsr(),
                              mass=(big @ toy.matrices.mass @ big.T).tocsr())
    act = dataclasses.replace(fe.actuators, axes=fe.actuators.axes @ q.T)
    mass = dataclasses.replace(fe.mass, center_of_mass=q @ fe.mass.center_of_mass, inertia=q @ fe.mass.inertia @ q.T)
    return fe.with_(grid_xyz=fe.grid_xyz @ q.T, actuators=act, mass=mass, modes=None), mats


def test_inclined_actuator_axes(toy, round_off):
    # turning the whole model leaves K̄⁻¹ and the frequencies unchanged; the actuator axes are then not basic
    # axes, so the masters become translations along the axis (component 7)
    q = sla.expm(np.array([[0, -0.3, 0.2], [0.3, 0, -0.5], [-0.2, 0.5, 0]]))
    fe, mats = _rotated(toy, q)
    turned = guyan_model(fe, mats)
    plain = guyan_model(toy.fe, toy.matrices)
    n_a = toy.fe.actuators.count
    assert np.all(turned.master_dofs[: 2 * n_a, 1] == AXIAL_COMPONENT)
    assert rel(turned.static_response(), toy.flexibility) < round_off
    assert rel(elastic_frequencies_hz(turned.eigenvalues(), 6), elastic_frequencies_hz(plain.eigenvalues(), 6)) \
        < round_off


def test_singular_slave_stiffness_is_refused(toy):
    # actuator masters alone let the slaves translate freely in x and y and turn about z: three mechanisms,
    # named in the error when they are not to be held
    with pytest.raises(ConfigError, match=r"K_ss is singular .*: 3 mechanism\(s\)"):
        guyan_model(toy.fe, toy.matrices, masters=MasterSelection(bus_rotations=False, los_points=False,
                                                                  hold_mechanisms=False))


def test_mechanisms_are_held_by_added_masters(toy, round_off):
    # the same masters, mechanisms held (default): exactly one master per free direction (x, y, rz) is added,
    # and the statics stay exact
    model = guyan_model(toy.fe, toy.matrices, masters=MasterSelection(bus_rotations=False, los_points=False))
    n_a = toy.fe.actuators.count
    assert model.n_dofs == 2 * n_a + 3
    assert model.master_sources.count("mechanism") == 3 and model.master_sources.count("actuator") == 2 * n_a
    assert rel(model.static_response(), toy.flexibility) < round_off
    # the three added DOFs are in-plane: they hold the in-plane rigid motions the actuator (T3) masters leave free
    added = model.master_dofs[np.array(model.master_sources) == "mechanism"]
    assert set(added[:, 1].tolist()) <= {1, 2, 6}


def test_mechanism_shapes_are_the_free_rigid_motions(toy):
    # slave_mechanisms on K_ss with the T3 actuator masters: its basis spans x, y translation and z rotation
    from activemirror.fem_import.reduction.guyan import slave_mechanisms
    from activemirror.fem_import.reduction.matrices import rigid_body_modes
    model = guyan_model(toy.fe, toy.matrices, masters=MasterSelection(bus_rotations=False, los_points=False))
    mats = toy.matrices.without_null_dofs()
    keys = {tuple(x) for x in model.master_dofs[np.array(model.master_sources) == "actuator"].tolist()}
    slaves = np.array([i for i, d in enumerate(mats.dofs.tolist()) if tuple(d) not in keys])
    shapes = slave_mechanisms(mats.stiffness, slaves)
    assert shapes.shape[1] == 3
    rigid = rigid_body_modes(mats.dofs, toy.fe.grid_ids, toy.fe.grid_xyz)[slaves][:, [0, 1, 5]]
    # each rigid field lies in the span of the mechanisms (least-squares residual at round-off)
    coef, *_ = np.linalg.lstsq(shapes, rigid, rcond=None)
    assert np.abs(shapes @ coef - rigid).max() < 1e-9 * np.abs(rigid).max()


def test_jacobi_scaling_makes_the_test_unit_free(toy, round_off):
    # the same model in mm for rotations (K rows/columns of R1-R3 scaled by 1e-6): a raw pivot ratio would see
    # 12 orders of magnitude more spread; the scaled test and the statics are unchanged
    mats = toy.matrices
    d = np.where(mats.dofs[:, 1] >= 4, 1e-6, 1.0)
    dm = sp.diags(d)
    scaled = mats.with_(stiffness=(dm @ mats.stiffness @ dm).tocsr(), mass=(dm @ mats.mass @ dm).tocsr())
    plain, odd = guyan_model(toy.fe, mats), guyan_model(toy.fe, scaled)
    assert plain.master_sources == odd.master_sources
    assert rel(elastic_frequencies_hz(odd.eigenvalues(), 6), elastic_frequencies_hz(plain.eigenvalues(), 6)) \
        < 10 * round_off


def test_bad_damping_settings(toy):
    with pytest.raises(ConfigError, match="rayleigh_hz"):
        guyan_model(toy.fe, toy.matrices, rayleigh_hz=(100.0, 10.0))
    with pytest.raises(ConfigError, match="reference_hz"):
        guyan_model(toy.fe, toy.matrices, reference_hz=0.0)
