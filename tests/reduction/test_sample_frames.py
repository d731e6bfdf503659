"""The sample decks written in basic and in rectangular/cylindrical/spherical CP and CD frames, through
MYSTRAN's A-set K and M and the reduction: the same K̄⁻¹, modal frequencies, Guyan statics and actuator FRF.

MYSTRAN labels each A-set DOF in its grid's CD frame, and a SPOINT that is the independent term of its
actuator MPC is an A-set DOF printed ``id-1``. References, each independent of the reduction code: scipy on
the A-set K and M of each writing with the actuator map written out here from the decks' own actuators (SPOINT
rows where the SPOINT is a DOF, else n·(T_m u_m − T_b u_b)), and MYSTRAN's SOL 101 influence functions
(single-precision OP2). Agreement between the two writings and with scipy: 1e-9 relative (the printed
matrices carry more digits than that).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from activemirror.fem_import.reduction.guyan import guyan_model
from activemirror.fem_import.reduction.matrices import actuator_output_map
from activemirror.fem_import.reduction.nastran import deck_matrices
from activemirror.fem_import.reduction.report import direct_frf
from activemirror.fem_import.sample_decks import FRAMES, SAMPLES, sample_deck, write_sample
from activemirror.fem_import.solve import model_geometry, read_bulk, solve_deck

pytestmark = pytest.mark.mystran

RTOL = 1e-9
FRF_HZ = np.array([5.0, 45.0, 120.0, 600.0])


@pytest.fixture(scope="module")
def models(tmp_path_factory, mystran_exe):
    """``{(name, frames): (fe, A-set matrices)}``; fe has the geometry and actuators of the deck."""
    out = {}
    for name in SAMPLES:
        for frames in FRAMES:
            folder = tmp_path_factory.mktemp(f"{name}-{frames}")
            deck, _ = write_sample(sample_deck(name, frames), folder)
            geometry = model_geometry(read_bulk(deck))
            fe = solve_deck(deck, sol=103, n_modes=12).with_(**geometry)
            out[name, frames] = (fe, deck_matrices(deck, folder))
    return out


def _u_by_hand(fe, dofs) -> np.ndarray:
    """The actuator map from the deck's actuators, written out: the SPOINT row, or n·(T_m u_m − T_b u_b)."""
    act = fe.actuators
    u = np.zeros((act.count, dofs.shape[0]))
    row = {(int(i), int(c)): r for r, (i, c) in enumerate(dofs)}
    for a in range(act.count):
        if (int(act.spoint_ids[a]), 0) in row:
            u[a, row[int(act.spoint_ids[a]), 0]] = 1.0
            continue
        for grid, sign in ((act.mirror_grid_ids[a], 1.0), (act.body_grid_ids[a], -1.0)):
            t = fe.grid_cd_rotation[np.searchsorted(fe.grid_ids, grid)]
            for c, v in enumerate(sign * (t.T @ act.axes[a])):
                if (int(grid), c + 1) in row:
                    u[a, row[int(grid), c + 1]] += v
    return u


def _flexibility_by_scipy(k: np.ndarray, u: np.ndarray, clamped: bool, n_null: int = 0) -> np.ndarray:
    """U K⁻¹ Uᵀ; free-free: on the elastic eigenspace of K (the actuator loads are self-equilibrated), without
    its six rigid-body modes and ``n_null`` directions with neither stiffness nor mass (:func:`_energy_basis`)."""
    if clamped and not n_null:
        return u @ np.linalg.solve(k, u.T)
    n_zero = n_null + (0 if clamped else 6)
    w, v = sla.eigh(k)
    keep = np.argsort(np.abs(w))[n_zero:]
    # exactly n_zero roots at round-off of K (eps·λ_max·n, the backward error of eigh) below the elastic ones
    assert np.abs(w[np.argsort(np.abs(w))[:n_zero]]).max() < 1e-12 * w.max() < w[keep].min()
    x = u @ v[:, keep]
    return (x / w[keep]) @ x.T


def _lowest_eigenvalues(k: np.ndarray, m: np.ndarray, n: int, shift: float = 10.0) -> np.ndarray:
    """The n lowest ω² of K φ = ω² M φ with M singular (massless rotations): scipy on M φ = μ (K + sM) φ."""
    mu = sla.eigh(m, k + shift * m, eigvals_only=True, subset_by_index=[k.shape[0] - n, k.shape[0] - 1])
    return np.sort(1.0 / mu - shift)


def _energy_basis(k: np.ndarray, m: np.ndarray, shift: float = 10.0) -> tuple[np.ndarray, np.ndarray, float]:
    """(basis, null directions, their accuracy): an orthonormal basis of the complement of the directions with
    neither stiffness nor mass (the identity where there are none). In the basic writing a flat shell's drilling rotation about an axis that is no basic one is
    no single DOF, so the set keeps a combination of its DOFs that K and M both annihilate: ω² is undefined
    there, it is not a rigid-body mode, and K + sM is not definite. Those directions carry no energy and no
    actuator load (asserted), so the statics, modes and FRF are those on the complement. The null directions
    are known to eps·λ_max/gap (Davis–Kahan, the gap the smallest kept eigenvalue of K + sM)."""
    lam, vec = sla.eigh(k + shift * m)
    null = lam <= 1e-12 * lam.max()  # eigenvalues of a definite K + sM stay above cond·eps; these are round-off
    accuracy = np.finfo(float).eps * lam.max() / lam[~null].min()
    return (vec[:, ~null] if null.any() else np.eye(k.shape[0])), vec[:, null], float(accuracy)


def _rel(a, b) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_a_set_spoints_and_frames(models, name):
    for frames in FRAMES:
        fe, mats = models[name, frames]
        independent = mats.dofs[mats.dofs[:, 1] == 0, 0]
        assert independent.size > 0  # actuator SPOINTs that are the independent DOF of their MPC
        assert set(independent.tolist()) <= set(fe.actuators.spoint_ids.tolist())
        assert set(mats.dofs[mats.dofs[:, 1] > 0, 0].tolist()) <= set(fe.grid_ids.tolist())
        u = actuator_output_map(mats.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                                grid_rotation=fe.grid_cd_rotation).toarray()
        assert np.abs(u - _u_by_hand(fe, mats.dofs)).max() < 1e-12


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_flexibility_guyan_frequencies_and_frf_agree_between_frames(models, name):
    clamped = sample_deck(name).clamped
    flex, w2, frf, n_null, lam_max = {}, {}, {}, {}, 0.0
    for frames in FRAMES:
        fe, mats = models[name, frames]
        mats = mats.without_null_dofs()
        k, m = mats.stiffness.toarray(), mats.mass.toarray()
        u = _u_by_hand(fe, mats.dofs)
        basis, null, accuracy = _energy_basis(k, m)
        assert np.abs(u @ null).max(initial=0.0) < accuracy * np.abs(u).max()  # no load on a null direction
        flex[frames] = _flexibility_by_scipy(k, u, clamped, null.shape[1])
        n_null[frames] = null.shape[1]
        k, m, u = basis.T @ k @ basis, basis.T @ m @ basis, u @ basis
        gm = guyan_model(fe, mats)
        assert _rel(gm.static_response(), flex[frames]) < RTOL  # Guyan is exact in statics at its masters
        w2[frames] = _lowest_eigenvalues(k, m, 20)
        lam_max = max(lam_max, float(sla.eigvalsh(k + 10.0 * m, subset_by_index=[k.shape[0] - 1] * 2)[0]))
        ut = actuator_output_map(mats.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                                 grid_rotation=fe.grid_cd_rotation).T.toarray()
        frf[frames] = direct_frf(mats.stiffness, mats.mass, ut, FRF_HZ, 0.005)
        for i, f in enumerate(FRF_HZ):
            ref = np.diag(u @ np.linalg.solve(k * (1 + 0.01j) - (2 * np.pi * f) ** 2 * m, u.T))
            assert _rel(frf[frames][i], ref) < RTOL
    assert _rel(flex["local"], flex["basic"]) < RTOL
    assert _rel(frf["local"], frf["basic"]) < RTOL
    elastic = slice(0, 20) if clamped else slice(6, 20)
    # Weyl: round-off of the dense solves (a perturbation of norm eps·λ_max of K + sM, λ_max ≈ 2.6e9 rad²/s² on
    # the free spacecraft) moves every eigenvalue by as much, which reaches RTOL on a hinge mode of 109 rad²/s²
    floor = 16 * np.finfo(float).eps * lam_max
    assert np.all(np.abs(w2["local"][elastic] - w2["basic"][elastic]) < RTOL * w2["basic"][elastic] + floor)
    # MYSTRAN's own SOL 103 (single-precision eigenvalues) on the same deck, in each writing whose K + sM is
    # definite: where directions with neither stiffness nor mass remain (the free
    # spacecraft in basic frames), MYSTRAN's eigensolver is off scipy on its own A-set by more than its precision
    regular = [frames for frames in FRAMES if not n_null[frames]]
    assert "local" in regular
    for frames in regular:
        f_sol103 = models[name, frames][0].modes.frequencies_hz
        f_scipy = np.sqrt(np.abs(w2[frames][: f_sol103.size])) / (2 * np.pi)
        assert np.abs(f_sol103[elastic][:6] / f_scipy[elastic][:6] - 1.0).max() < 1e-6


def test_flexibility_matches_mystran_sol101(models, mystran_exe, tmp_path):
    fe, mats = models["segmented-mirror", "local"]
    deck, _ = write_sample(sample_deck("segmented-mirror", "local"), tmp_path)
    sol101 = solve_deck(deck, sol=101).actuator_flexibility()
    mats = mats.without_null_dofs()
    got = _flexibility_by_scipy(mats.stiffness.toarray(), _u_by_hand(fe, mats.dofs), True)
    assert _rel(got, sol101) < 1e-6  # float32 OP2
