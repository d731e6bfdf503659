"""Small linear-algebra helpers shared by the reductions: generalized eigenvalues, constrained statics, FRFs."""

from __future__ import annotations

import logging

import numpy as np
import scipy.linalg as sla

__all__ = ["generalized_eigh", "frequencies_hz", "elastic_frequencies_hz", "constrained_static", "dense_frf",
           "free_rigid_modes"]

logger = logging.getLogger(__name__)


def generalized_eigh(K: np.ndarray, M: np.ndarray, *, shift: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """All eigenpairs of K φ = ω² M φ for dense symmetric K, M (M may be singular).

    With M positive definite this is ``scipy.linalg.eigh(K, M)``. Otherwise the massless subspace of M
    (eigenvalues below 1e-13 of its largest) is condensed statically, which is exact for the eigenproblem:
    with M = V_m D V_mᵀ, K_c = K_mm − K_m0 K_00⁻¹ K_0m and K_c q = ω² D q, φ = V_m q − V_0 K_00⁻¹ K_0m q; the
    massless DOFs get ω² = ∞ (K_00⁻¹ on the range of K_00: massless directions that K does not touch at all
    carry no energy). Eigenvectors are mass-normalised (ΦᵀMΦ = I) for finite ω². If K_00 is singular
    otherwise (a massless mechanism) the inverted pencil M φ = μ (K + s M) φ is used instead, μ = 1/(ω² + s).

    Returns
    -------
    eigenvalues : (n,) ascending ω² [rad²/s²]
    vectors : (n, n)
    """
    K, M = 0.5 * (K + K.T), 0.5 * (M + M.T)
    try:
        return sla.eigh(K, M)
    except np.linalg.LinAlgError:
        logger.debug("mass matrix not positive definite: condensing its massless subspace")
    try:
        return _condensed_eigh(K, M)
    except np.linalg.LinAlgError:
        logger.debug("massless subspace not held by K; inverting the pencil with shift %g", shift)
    scale = shift * np.abs(np.diag(K)).max() / max(np.abs(np.diag(M)).max(), np.finfo(float).tiny) * 1e-6
    mu, vec = sla.eigh(M, K + scale * M)
    with np.errstate(divide="ignore"):
        w2 = np.where(mu > 0.0, 1.0 / np.maximum(mu, np.finfo(float).tiny) - scale, np.inf)
    order = np.argsort(w2)
    vec = vec[:, order]
    gm = np.einsum("ij,ik,kj->j", vec, M, vec)
    vec = vec / np.sqrt(np.where(gm > 0.0, gm, 1.0))
    return w2[order], vec


def _condensed_eigh(K: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenpairs with the massless subspace of M condensed (see :func:`generalized_eigh`)."""
    d, V = np.linalg.eigh(M)
    massless = d <= 1e-13 * max(d.max(), np.finfo(float).tiny)
    vm, v0 = V[:, ~massless], V[:, massless]
    k00 = v0.T @ K @ v0
    km0 = vm.T @ K @ v0
    if massless.any():
        # massless directions with no stiffness either (e.g. shell drilling rotations that MYSTRAN's AUTOSPC
        # skips at MPC grids) carry no energy: left out of the condensation, they are vectors of ω² = ∞ too
        e, q = np.linalg.eigh(0.5 * (k00 + k00.T))
        null = e <= 1e-12 * max(float(np.abs(e).max()), np.finfo(float).tiny)
        if null.any() and np.abs(km0 @ q[:, null]).max(initial=0.0) > 1e-9 * max(np.abs(K).max(), 1e-300):
            raise np.linalg.LinAlgError("a massless mechanism coupled to the massive DOFs")
        if (e[~null] <= 0.0).any():
            raise np.linalg.LinAlgError("the massless stiffness block is not positive semi-definite")
        qk = q[:, ~null]
        x = qk @ ((qk.T @ km0.T) / e[~null, None])
    else:
        x = np.zeros((0, vm.shape[1]))
    kc = vm.T @ K @ vm - km0 @ x
    w2, q = sla.eigh(0.5 * (kc + kc.T), np.diag(d[~massless]))
    phi = vm @ q - v0 @ (x @ q)
    n0 = int(massless.sum())
    return np.r_[w2, np.full(n0, np.inf)], np.hstack([phi, v0])


def frequencies_hz(eigenvalues: np.ndarray) -> np.ndarray:
    """√|ω²| / 2π [Hz]."""
    return np.sqrt(np.abs(eigenvalues)) / (2.0 * np.pi)


def elastic_frequencies_hz(eigenvalues: np.ndarray, n_rigid: int) -> np.ndarray:
    """Frequencies [Hz] of the ascending ω² after dropping the ``n_rigid`` lowest (rigid-body) ones."""
    return frequencies_hz(np.sort(eigenvalues)[n_rigid:])


def free_rigid_modes(K, R: np.ndarray, tol: float = 1e-8) -> np.ndarray:
    """The combinations of the geometric rigid fields R (n, 6) that K annihilates: (n, k) with k ≤ 6.

    A support (SPC) shows up as fewer than six free combinations.
    """
    if R.shape[1] == 0:
        return R
    kr = K @ R
    # only V is needed: the full U would be n × n (gigabytes on the standard reference model)
    _, s, vt = np.linalg.svd(kr, full_matrices=kr.shape[0] < R.shape[1])
    scale = max(abs(K).max() * np.linalg.norm(R, axis=0).max(), np.finfo(float).tiny)
    s_full = np.r_[s, np.zeros(R.shape[1] - s.size)]
    free = s_full < tol * scale
    return R @ vt[free].T


def constrained_static(K: np.ndarray, M: np.ndarray, R: np.ndarray, F: np.ndarray) -> np.ndarray:
    r"""Static response of a possibly free-floating model to self-equilibrated loads.

    Solves :math:`\begin{bmatrix}K & MR\\ R^TM & 0\end{bmatrix}\begin{Bmatrix}x\\ \lambda\end{Bmatrix} =
    \begin{Bmatrix}F\\ 0\end{Bmatrix}`: the response in mean axes (Rᵀ M x = 0). Relative displacements,
    such as the actuator SPOINTs, do not depend on that choice (study end of §4).
    """
    n, k = K.shape[0], R.shape[1]
    if k == 0:
        return np.linalg.solve(K, F)
    mr = M @ R
    big = np.block([[K, mr], [mr.T, np.zeros((k, k))]])
    rhs = np.vstack([F, np.zeros((k, F.shape[1]))])
    return np.linalg.solve(big, rhs)[:n]


def dense_frf(K, C, M, B, Cq, frequencies_hz_, D=None) -> np.ndarray:
    """H(jΩ) = C_q (K − Ω²M + jΩC)⁻¹ B (+ D) for dense matrices; (n_f, n_out, n_in) complex."""
    out = np.empty((len(frequencies_hz_), Cq.shape[0], B.shape[1]), dtype=complex)
    for i, f in enumerate(frequencies_hz_):
        w = 2.0 * np.pi * f
        out[i] = Cq @ np.linalg.solve(K - w * w * M + 1j * w * C, B)
    if D is not None:
        out += D
    return out
