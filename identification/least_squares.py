"""Least-squares identification of ``K̄_I`` and ``F₀`` from averaged positions and forces (eq. (85)–(93)).

Every settled command step ``k`` gives one row of the regression eq. (87)

.. math:: [\\bar p_k^T \\; 1] \\, [\\bar K_I \\; F_0]^T = \\bar F_k^T ,

stacked into ``A K̃_I = B`` (eq. (88)–(89)).  Three solvers share one scaling and one rank test:

``identify_ldl``   batch normal equations ``AᵀA K̃ = AᵀB`` through ``scipy.linalg.ldl`` (eq. (90)–(91))
``identify_qr``    column-pivoted QR of ``A`` (``scipy.linalg.qr``), the cross-check that never forms ``AᵀA``
``RecursiveLDL``   rank-1 updates of ``LDLᵀ`` started from ``εI`` (eq. (92)–(93)), usable on line
                   (in :mod:`.recursive`)

The columns are scaled to ``[(p̄ - o)/s, 1]`` (:class:`PositionScaling`: the same model and estimate, better
conditioned); fewer than ``n_act + 1`` commands or a rank below ``rcond`` raise
:class:`~activemirror.errors.IdentificationError`; the estimate is returned non-symmetric as computed
(:meth:`StiffnessEstimate.symmetrized` is the explicit option).  Why: ``docs/design/identification.md``.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from activemirror.errors import IdentificationError

__all__ = [
    "StiffnessEstimate",
    "PositionScaling",
    "design_matrix",
    "check_command_count",
    "identify_ldl",
    "identify_qr",
    "DEFAULT_RCOND",
]

logger = logging.getLogger(__name__)

#: Smallest accepted ratio of singular values of the scaled design matrix ``[(p̄ - o)/s, 1]``.
DEFAULT_RCOND = 1e-6


@dataclass(frozen=True)
class StiffnessEstimate:
    """An identified ``K̄_I`` and ``F₀`` with the facts needed to judge it.

    Attributes
    ----------
    stiffness_n_per_m : ndarray (n_act, n_act)
        ``K̄_I`` [N/m], row ``i`` the force of actuator ``i`` per metre at actuator ``j`` (eq. (85)).
    f0_n : ndarray (n_act,)
        ``F₀`` [N] of eq. (85).
    n_commands : int
        Number of averaged command steps (rows of eq. (88)) used.
    rank : int
        Numerical rank of the scaled design matrix (``n_act + 1`` when accepted).
    condition : float
        Condition number of the scaled design matrix ``[(p̄ - o)/s, 1]`` (2-norm).
    residual_rms_n : float
        RMS of ``F̄ - K̄_I p̄ - F₀`` over all rows and actuators [N]; NaN where the solver did not keep the data.
    p_centroid_m : ndarray (n_act,)
        Mean of the positions used [m]; :meth:`symmetrized` re-fits ``F₀`` there.
    method : str
        ``"ldl"``, ``"qr"`` or ``"recursive_ldl"``; ``"+sym"`` appended by :meth:`symmetrized`.
    """

    stiffness_n_per_m: np.ndarray
    f0_n: np.ndarray
    n_commands: int
    rank: int
    condition: float
    residual_rms_n: float
    p_centroid_m: np.ndarray
    method: str

    @property
    def asymmetry(self) -> float:
        """``‖K̄_I - K̄_Iᵀ‖_F / ‖K̄_I‖_F`` (0 for a symmetric estimate)."""
        k = self.stiffness_n_per_m
        return float(np.linalg.norm(k - k.T) / np.linalg.norm(k))

    def symmetrized(self) -> StiffnessEstimate:
        """A copy with ``K̄_s = (K̄_I + K̄_Iᵀ)/2`` and ``F₀`` re-fitted at the data centroid.

        For a fixed matrix the least-squares intercept is ``mean(F̄) - K p̄_c``; since
        ``mean(F̄) = K̄_I p̄_c + F₀`` this gives ``F₀_s = F₀ + (K̄_I - K̄_s) p̄_c``.  Averaging halves the variance of
        the off-diagonal estimates when the row errors are independent; it is an option, never applied silently.
        """
        k = self.stiffness_n_per_m
        k_s = 0.5 * (k + k.T)
        f0_s = self.f0_n + (k - k_s) @ self.p_centroid_m
        return dataclasses.replace(self, stiffness_n_per_m=k_s, f0_n=f0_s, method=self.method + "+sym")


@dataclass(frozen=True)
class PositionScaling:
    """Origin ``o`` [m] and scale ``s`` [m] per actuator of the scaled columns ``(p̄ - o)/s`` (module Notes).

    Examples
    --------
    >>> sc = PositionScaling(np.zeros(2), np.full(2, 1e-5))
    >>> sc.columns(np.array([[1e-5, -2e-5]])).tolist()
    [[1.0, -2.0, 1.0]]
    """

    origin_m: np.ndarray
    scale_m: np.ndarray

    @classmethod
    def from_data(cls, p_bar_m: np.ndarray) -> PositionScaling:
        """Centroid and standard deviation of the columns (a constant column keeps scale 1 m: rank test fails)."""
        std = p_bar_m.std(axis=0)
        return cls(p_bar_m.mean(axis=0), np.where(std > 0.0, std, 1.0))

    def columns(self, p_bar_m: np.ndarray) -> np.ndarray:
        """Scaled design matrix ``[(p̄ - o)/s, 1]`` (n, n_act + 1) of rows ``p̄`` (n, n_act)."""
        p = np.atleast_2d(p_bar_m)
        return np.hstack([(p - self.origin_m) / self.scale_m, np.ones((p.shape[0], 1))])

    def scale_unknowns(self, stiffness_n_per_m: np.ndarray, f0_n: np.ndarray) -> np.ndarray:
        """Scaled unknowns ``K̃ = [K̄ diag(s); (F₀ + K̄ o)ᵀ]`` (n_act + 1, n_act) of a given ``K̄``, ``F₀``."""
        return np.vstack([(stiffness_n_per_m * self.scale_m).T, (f0_n + stiffness_n_per_m @ self.origin_m)])

    def unscale(self, x_scaled: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(K̄_I [N/m], F₀ [N])`` from the scaled solution (inverse of :meth:`scale_unknowns`)."""
        k = x_scaled[:-1].T / self.scale_m
        return k, x_scaled[-1] - k @ self.origin_m


def design_matrix(p_bar_m: np.ndarray) -> np.ndarray:
    """The unscaled ``A`` of eq. (88)–(89): rows ``[p̄_kᵀ 1]`` of positions ``p̄`` (n, n_act) [m].

    Examples
    --------
    >>> design_matrix(np.array([[1.0, 2.0], [3.0, 4.0]])).tolist()
    [[1.0, 2.0, 1.0], [3.0, 4.0, 1.0]]
    """
    p = np.atleast_2d(np.asarray(p_bar_m, dtype=float))
    return np.hstack([p, np.ones((p.shape[0], 1))])


def _check_data(p_bar_m, f_bar_n) -> tuple[np.ndarray, np.ndarray]:
    p = np.atleast_2d(np.asarray(p_bar_m, dtype=float))
    f = np.atleast_2d(np.asarray(f_bar_n, dtype=float))
    if p.shape != f.shape:
        raise IdentificationError(f"positions {p.shape} and forces {f.shape} must both be (n_commands, n_act)")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(f))):
        raise IdentificationError("positions or forces contain NaN or inf")
    n, n_act = p.shape
    check_command_count(n, n_act)
    return p, f


def check_command_count(n: int, n_act: int) -> None:
    """IdentificationError unless ``n >= n_act + 1``: eq. (88) has ``n_act + 1`` unknowns per row of [K̄_I F₀].

    Examples
    --------
    >>> check_command_count(187, 186)
    """
    if n < n_act + 1:
        raise IdentificationError(
            f"{n} commands for n_act = {n_act} actuators: eq. (88) has n_act + 1 = {n_act + 1} unknowns per "
            f"row of [K̄_I F₀], so at least {n_act + 1} independent commands are needed")


def _rank_from_singular(sv: np.ndarray, rcond: float, n: int, n_act: int) -> tuple[int, float]:
    """Numerical rank and condition from descending-sorted singular values; raise if below ``n_act + 1``."""
    rank = int(np.sum(sv > rcond * sv[0]))
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    if rank < n_act + 1:
        raise IdentificationError(
            f"rank-deficient identification data: the scaled design matrix [p̄ᵀ 1] of n = {n} commands has "
            f"numerical rank {rank} < n_act + 1 = {n_act + 1} (singular values below {rcond:g} × the largest; "
            f"condition {cond:.3g}); the commands leave {n_act + 1 - rank} direction(s) unexcited, e.g. an "
            f"actuator never moved independently or a position pattern shared by every command")
    return rank, cond


def _ldl_solve(a: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve ``a x = rhs`` for symmetric ``a`` with ``scipy.linalg.ldl`` (Bunch–Kaufman ``LDLᵀ``, eq. (91))."""
    lu, d, perm = sla.ldl(a, lower=True)
    lt = lu[perm]  # lower triangular with unit diagonal after the row permutation
    y = sla.solve_triangular(lt, rhs[perm], lower=True, unit_diagonal=True)
    # d is block diagonal with 1x1 and 2x2 blocks: a tridiagonal solve
    n = d.shape[0]
    ab = np.zeros((3, n))
    ab[0, 1:] = np.diag(d, 1)
    ab[1] = np.diag(d)
    ab[2, :-1] = np.diag(d, -1)
    z = sla.solve_banded((1, 1), ab, y)
    x = np.empty_like(z)
    x[perm] = sla.solve_triangular(lt.T, z, lower=False, unit_diagonal=True)
    return x


def _estimate(x_scaled, scaling, p, f, rank, cond, method) -> StiffnessEstimate:
    k, f0 = scaling.unscale(x_scaled)
    resid = f - p @ k.T - f0
    est = StiffnessEstimate(k, f0, p.shape[0], rank, cond, float(np.sqrt(np.mean(resid**2))),
                            p.mean(axis=0), method)
    logger.info("%s: n = %d, n_act = %d, condition %.3g, residual RMS %.3g N", method, p.shape[0],
                p.shape[1], cond, est.residual_rms_n)
    return est


def identify_ldl(p_bar_m: np.ndarray, f_bar_n: np.ndarray, *, rcond: float = DEFAULT_RCOND) -> StiffnessEstimate:
    """Batch least squares of eq. (88) through the ``LDLᵀ`` factorization of the normal matrix (eq. (90)–(91)).

    Parameters
    ----------
    p_bar_m : ndarray (n, n_act)
        Averaged steady positions ``p̄_k`` [m], one row per command step.
    f_bar_n : ndarray (n, n_act)
        Averaged steady actuator forces ``F̄_k`` [N].
    rcond : float
        Smallest accepted singular-value ratio of the scaled design matrix (module Notes).

    Returns
    -------
    StiffnessEstimate

    Raises
    ------
    IdentificationError
        ``n < n_act + 1``, or numerical rank below ``n_act + 1``.

    Notes
    -----
    ``R = ÃᵀÃ = L D Lᵀ`` and ``Z = ÃᵀB`` (eq. (91)) on the scaled columns; the rank is read from the
    eigenvalues of ``R`` (squares of the singular values of ``Ã``).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> k = np.array([[3e3, -1e3], [-1e3, 2e3]]); f0 = np.array([1e-3, -2e-3])
    >>> p = rng.uniform(-1e-5, 1e-5, (10, 2))
    >>> est = identify_ldl(p, p @ k.T + f0)
    >>> bool(np.allclose(est.stiffness_n_per_m, k, rtol=1e-10)), bool(np.allclose(est.f0_n, f0, atol=1e-14))
    (True, True)
    """
    p, f = _check_data(p_bar_m, f_bar_n)
    scaling = PositionScaling.from_data(p)
    a = scaling.columns(p)
    r = a.T @ a
    lam = np.linalg.eigvalsh(r)[::-1]
    rank, cond = _rank_from_singular(np.sqrt(np.clip(lam, 0.0, None)), rcond, *p.shape)
    x = _ldl_solve(r, a.T @ f)
    return _estimate(x, scaling, p, f, rank, cond, "ldl")


def identify_qr(p_bar_m: np.ndarray, f_bar_n: np.ndarray, *, rcond: float = DEFAULT_RCOND) -> StiffnessEstimate:
    """Least squares of eq. (88) by column-pivoted QR of the scaled design matrix (cross-check of the LDL route).

    Same parameters, returns and errors as :func:`identify_ldl`; the rank and the condition number are read
    from the singular values of the triangular factor ``R`` (those of ``Ã``), never from ``ÃᵀÃ``.
    """
    p, f = _check_data(p_bar_m, f_bar_n)
    scaling = PositionScaling.from_data(p)
    a = scaling.columns(p)
    q, rr, piv = sla.qr(a, mode="economic", pivoting=True)
    rank, cond = _rank_from_singular(sla.svdvals(rr), rcond, *p.shape)  # R has the singular values of Ã
    x = np.empty((a.shape[1], f.shape[1]))
    x[piv] = sla.solve_triangular(rr, q.T @ f, lower=False)
    return _estimate(x, scaling, p, f, rank, cond, "qr")
