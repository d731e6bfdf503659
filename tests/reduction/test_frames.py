"""Every reduction stage honours the grids' output (CD) frames: the toy satellite with its DOFs in rotated,
cylindrical and spherical frames (``examples.in_cd_frames``: K and M become BᵀKB, BᵀMB) against the same
model in basic.

References, all independent of the reduction code: scipy on the basic K and M (the actuator flexibility K̄⁻¹
with the bus clamped, ``toy.flexibility``; the direct FRF solve; the dense eigenvalues), and U formed by hand
in basic (S = u_z(mirror) − u_z(body)). On the framed model the old maps (U and the rigid-body fields formed in
basic and applied to CD-frame DOFs) miss these by order one; each check asks for 1e-9 (relative).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from activemirror.errors import NastranImportError
from activemirror.fem_import.reduction.craig_bampton import (
    assemble_components,
    component_models,
    split_components,
)
from activemirror.fem_import.reduction.examples import in_cd_frames, toy_satellite
from activemirror.fem_import.reduction.guyan import guyan_model
from activemirror.fem_import.reduction.matrices import (
    actuator_output_map,
    motion_map,
    rigid_body_modes,
    set_rows_from_basic,
)
from activemirror.fem_import.reduction.report import direct_frf, mass_normalised, reduction_report

RTOL = 1e-9


@pytest.fixture(scope="module")
def toys():
    basic = toy_satellite(4)
    return basic, in_cd_frames(basic)


def _hand_u(toy) -> np.ndarray:
    """U in basic by hand: +1 at u_z of the mirror grid, −1 at u_z of the body grid."""
    fe, dofs = toy.fe, toy.matrices.dofs
    u = np.zeros((fe.actuators.count, dofs.shape[0]))
    for a in range(fe.actuators.count):
        u[a, np.flatnonzero((dofs[:, 0] == fe.actuators.mirror_grid_ids[a]) & (dofs[:, 1] == 3))] = 1.0
        u[a, np.flatnonzero((dofs[:, 0] == fe.actuators.body_grid_ids[a]) & (dofs[:, 1] == 3))] = -1.0
    return u


def _b(framed) -> sp.csr_matrix:
    """u_basic = B u_cd for the framed toy."""
    return sp.block_diag([sla.block_diag(t, t) for t in framed.fe.grid_cd_rotation], format="csr")


def test_frames_are_not_trivial(toys):
    _, framed = toys
    off = np.abs(framed.fe.grid_cd_rotation - np.eye(3)).max(axis=(1, 2))
    assert np.mean(off > 0.1) > 0.7


def test_actuator_map_in_cd_frames(toys):
    basic, framed = toys
    fe = framed.fe
    u = actuator_output_map(framed.matrices.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                            grid_rotation=fe.grid_cd_rotation).toarray()
    assert np.abs(u - _hand_u(basic) @ _b(framed)).max() < 1e-12  # S = U_b u_b = U_b B u_cd


def test_rigid_fields_in_cd_frames(toys):
    _, framed = toys
    fe, m = framed.fe, framed.matrices
    r = rigid_body_modes(m.dofs, fe.grid_ids, fe.grid_xyz, about=(0.1, -0.2, 0.3), grid_rotation=fe.grid_cd_rotation)
    k = m.stiffness
    assert np.abs(k @ r).max() < 1e-9 * abs(k).max() * np.abs(r).max()
    # the old fields (basic components on CD-frame DOFs) are not rigid motions of the framed model
    old = rigid_body_modes(m.dofs, fe.grid_ids, fe.grid_xyz, about=(0.1, -0.2, 0.3))
    assert np.abs(k @ old).max() > 1e-3 * abs(k).max() * np.abs(old).max()


def test_motion_map_and_basic_rows_invert(toys):
    _, framed = toys
    fe, dofs = framed.fe, framed.matrices.dofs
    shapes = fe.modes.grid_shapes[6:9]  # basic
    q = set_rows_from_basic(shapes, dofs, fe.grid_ids, fe.grid_cd_rotation)  # on the CD-frame DOFs
    grids = fe.grid_ids[::3]
    back = motion_map(dofs, fe.grid_ids, fe.grid_xyz, grids, grid_rotation=fe.grid_cd_rotation) @ q
    want = shapes[:, np.searchsorted(fe.grid_ids, grids), :].reshape(3, -1).T
    assert np.abs(back - want).max() < 1e-12 * np.abs(want).max()


def test_mass_normalisation_reads_basic_shapes_on_cd_dofs(toys):
    _, framed = toys
    fe = framed.fe
    scaled = fe.with_(modes=fe.modes.__class__(eigenvalues=fe.modes.eigenvalues, grid_shapes=3.0 * fe.modes.grid_shapes,
                                               spoint_shapes=3.0 * fe.modes.spoint_shapes, normalization="max"))
    back = mass_normalised(scaled, framed.matrices)
    assert np.abs(back.modes.grid_shapes - fe.modes.grid_shapes).max() < 1e-9 * np.abs(fe.modes.grid_shapes).max()


def test_guyan_statics_and_frequencies_in_cd_frames(toys):
    basic, framed = toys
    gm = {name: guyan_model(t.fe, t.matrices, bus_grid=t.bus_grid, los_grids=t.los_grids)
          for name, t in (("basic", basic), ("framed", framed))}
    flex = basic.flexibility  # scipy solve on the basic K with the bus clamped
    for g in gm.values():
        got = g.static_response()
        assert np.abs(got - flex).max() < RTOL * np.abs(flex).max()
    w_b, w_f = gm["basic"].eigenvalues(), gm["framed"].eigenvalues()
    elastic = w_b > 1.0
    assert np.abs(w_f[elastic] / w_b[elastic] - 1.0).max() < RTOL
    # the bus rotations and line-of-sight outputs are basic motions in both writings (mean axes)
    for name in ("attitude", "los_points"):
        want = gm["basic"].static_response(outputs=name)
        got = gm["framed"].static_response(outputs=name)
        assert np.abs(got - want).max() < RTOL * np.abs(want).max()


def test_full_frf_at_actuators_in_cd_frames(toys):
    basic, framed = toys
    fe = framed.fe
    freqs = np.array([3.0, 40.0, 170.0, 650.0])
    ut = actuator_output_map(framed.matrices.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                             grid_rotation=fe.grid_cd_rotation).T.toarray()
    h = direct_frf(framed.matrices.stiffness, framed.matrices.mass, ut, freqs, 0.01)
    k, m, u = basic.matrices.stiffness.toarray(), basic.matrices.mass.toarray(), _hand_u(basic)
    for i, f in enumerate(freqs):
        ref = np.diag(u @ np.linalg.solve(k * (1 + 0.02j) - (2 * np.pi * f) ** 2 * m, u.T))  # scipy, basic K, M
        assert np.abs(h[i] - ref).max() < RTOL * np.abs(ref).max()


def test_craig_bampton_in_cd_frames(toys):
    basic, framed = toys
    out = {}
    for name, t in (("basic", basic), ("framed", framed)):
        split = split_components(t.fe, t.matrices)
        comps = component_models(t.fe, t.matrices, cutoff_hz=400.0, split=split)
        out[name] = (assemble_components(t.fe, split, comps), comps)
    flex = basic.flexibility
    for asm, _ in out.values():
        assert np.abs(asm.static_response() - flex).max() < RTOL * np.abs(flex).max()  # boundary DOFs: exact
    w_b, w_f = out["basic"][0].eigenvalues(40), out["framed"][0].eigenvalues(40)
    full = sla.eigh(basic.matrices.stiffness.toarray(), basic.matrices.mass.toarray(), eigvals_only=True)
    for w in (w_b, w_f):
        assert np.all(w[6:40] >= full[6:40] * (1 - 1e-9))  # Rayleigh-Ritz upper bounds of scipy's full modes
    # a grid in a rotated frame takes its whole rotation triple as boundary where a bush turns two rotations
    # in basic, so the higher Ritz values differ a little; the lowest modes agree to round-off
    assert np.abs(w_f[6:10] / w_b[6:10] - 1.0).max() < RTOL
    assert np.abs(w_f[6:40] / w_b[6:40] - 1.0).max() < 1e-4
    # the bodies' bases, masses and inertias are in basic whichever frames the DOFs used
    for cb, cf in zip(out["basic"][1], out["framed"][1], strict=True):
        assert cb.total_mass == pytest.approx(cf.total_mass, rel=RTOL)
        assert np.abs(cb.inertia_local - cf.inertia_local).max() < RTOL * np.abs(cb.inertia_local).max()
        assert np.abs(cb.chi_u - cf.chi_u).max() < RTOL * max(np.abs(cb.chi_u).max(), 1e-3)


def test_report_names_what_a_model_lacks(toys):
    """A model folder written from SOL 101 alone has no modes: the report says so instead of a traceback."""
    basic, _ = toys
    with pytest.raises(NastranImportError, match=r"has no modes \(SOL 103\).*activemirror import"):
        reduction_report(basic.fe.with_(modes=None), basic.matrices)
