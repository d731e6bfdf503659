"""Recursive least squares of eq. (85): rank-1 updates of the ``LDLᵀ`` factors (eq. (92)–(93)), on line.

Shares the scaling, the rank test and the result type with :mod:`.least_squares`; see :class:`RecursiveLDL`
for the meaning of ``ε``.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.linalg as sla
from scipy.linalg.blas import dtrsv as _trsv

from activemirror.errors import IdentificationError
from activemirror.identification.least_squares import (
    DEFAULT_RCOND,
    PositionScaling,
    StiffnessEstimate,
    _rank_from_singular,
)

__all__ = ["RecursiveLDL", "DEFAULT_EPSILON"]

logger = logging.getLogger(__name__)

#: Prior weight of :class:`RecursiveLDL`: ``R₀ = ε I`` in scaled units (see its Notes).
DEFAULT_EPSILON = 1e-12


def _ldl_rank1_update(lower: np.ndarray, d: np.ndarray, z: np.ndarray) -> None:
    """In place ``L D Lᵀ ← L D Lᵀ + z zᵀ`` for unit lower ``L`` and ``d > 0`` (Gill et al. 1974, method C1).

    Method C1 runs, for ``j = 0 … m-1`` with ``α₀ = 1`` and ``w = z``::

        p_j = w_j;  d̃_j = d_j + α_j p_j²;  β_j = p_j α_j / d̃_j;  α_{j+1} = α_j d_j / d̃_j
        w ← w - p_j L[:, j];  L̃[:, j] = L[:, j] + β_j w        (rows below j)

    Its recurrences have closed forms that this function evaluates with whole-array operations:
    ``p = L⁻¹ z``; ``t_j = 1 + Σ_{i<j} p_i²/d_i`` gives ``α_j = 1/t_j``, ``d̃_j = d_j t_{j+1}/t_j`` and
    ``β_j = p_j / (d_j t_{j+1})``; the ``w`` after step ``j`` is ``z - Σ_{i≤j} p_i L[:, i]`` (a cumulative sum).
    Every term of ``t`` is positive, so no cancellation enters the pivots: ``d̃_j ≥ d_j`` as in C1.
    """
    p = _trsv(lower, z, lower=1, diag=1)  # BLAS forward substitution with the unit lower L
    t = np.empty(d.size + 1)
    t[0] = 1.0
    np.cumsum(p * p / d, out=t[1:])
    t[1:] += 1.0
    beta = p / (d * t[1:])
    d *= t[1:] / t[:-1]
    w = np.cumsum(lower * p, axis=1)
    np.subtract(z[:, None], w, out=w)
    w *= beta
    lower += np.tril(w, -1)


class RecursiveLDL:
    """On-line least squares of eq. (85): rank-1 updates of ``R = LDLᵀ`` and of ``Z`` (eq. (92)–(93)).

    Parameters
    ----------
    n_act : int
        Number of actuators.
    position_scale_m : float or ndarray (n_act,)
        Scale ``s`` [m] of the positions (about their expected spread; default 10 µm, the command amplitudes
        of §11).  It only conditions the arithmetic; the estimate with ``ε → 0`` does not depend on it.
    origin_m : ndarray (n_act,), optional
        Origin ``o`` [m] of the positions (default 0): put it near the centre of the commands when they share a
        large offset (e.g. a rigid shift), which keeps the constant column far from collinear.
    epsilon : float
        Prior weight ``ε`` (dimensionless): the factorization starts from ``R₀ = ε I`` in scaled units.
    prior_stiffness_n_per_m, prior_f0_n : ndarray, optional
        Prior estimate ``K̄₀`` [N/m], ``F₀,₀`` [N] (default zero) the ``ε`` term pulls towards.

    Notes
    -----
    After ``k`` updates the estimate minimizes ``‖Ã K̃ - B‖² + ε ‖K̃ - K̃₀‖²`` in scaled unknowns, i.e.
    ``(εI + ÃᵀÃ) K̃ = ÃᵀB + ε K̃₀``.  The study starts from "``K̃ = εI`` with ε of the order of 1e4" without
    stating units or whether ``ε`` weights the information ``R`` or its inverse.  In SI units one row adds
    ``|p̄|² ≈ 1e-10 m²`` to the position block of ``R``, so ``R₀ = 1e4 I`` would outweigh any realistic data set
    and ``R₀ = 1e-4 I`` (a covariance ``1e4 I``) would still outweigh ``1e6`` steps.  Here ``ε`` is measured in
    the scaled columns ``(p̄ - o)/s``, where one row adds ``O(1)``: ``ε`` is the weight of ``ε`` virtual rows
    at unit scaled amplitude per direction.  The default ``ε = 1e-12`` keeps ``R`` positive definite from the
    first update (the factorization exists before ``n_act + 1`` rows) and biases the estimate by a relative
    ``ε / (ε + λ_min(ÃᵀÃ))`` at most (``λ_min`` is ``O(n)`` for well-spread commands: about 1e-13 for
    ``n = 2 n_act``).  Larger ``ε`` (e.g. 1e-6) is a deliberate shrinkage towards the prior.

    Each update costs ``O(n_act²)`` (a triangular solve and a few whole-matrix operations);
    :meth:`estimate` costs two triangular solves with ``n_act`` right-hand sides plus an eigenvalue rank check.

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> k = np.array([[3e3, -1e3], [-1e3, 2e3]]); f0 = np.array([1e-3, -2e-3])
    >>> rls = RecursiveLDL(2)
    >>> for p in rng.uniform(-1e-5, 1e-5, (8, 2)):
    ...     rls.update(p, k @ p + f0)
    >>> bool(np.allclose(rls.estimate().stiffness_n_per_m, k, rtol=1e-8))
    True
    """

    def __init__(self, n_act: int, *, position_scale_m: float | np.ndarray = 1e-5,
                 origin_m: np.ndarray | None = None, epsilon: float = DEFAULT_EPSILON,
                 prior_stiffness_n_per_m: np.ndarray | None = None, prior_f0_n: np.ndarray | None = None,
                 rcond: float = DEFAULT_RCOND):
        if not (epsilon > 0.0 and np.isfinite(epsilon)):
            raise IdentificationError(f"epsilon = {epsilon!r} must be positive and finite (R₀ = ε I)")
        self.n_act = int(n_act)
        scale = np.broadcast_to(np.asarray(position_scale_m, dtype=float), (self.n_act,)).copy()
        if np.any(scale <= 0.0):
            raise IdentificationError("position_scale_m must be positive [m]")
        origin = np.zeros(self.n_act) if origin_m is None else np.asarray(origin_m, dtype=float)
        self.scaling = PositionScaling(origin, scale)
        self.epsilon = float(epsilon)
        self.rcond = float(rcond)
        k0 = np.zeros((self.n_act, self.n_act)) if prior_stiffness_n_per_m is None else prior_stiffness_n_per_m
        f00 = np.zeros(self.n_act) if prior_f0_n is None else prior_f0_n
        m = self.n_act + 1
        self._lower = np.eye(m)
        self._d = np.full(m, self.epsilon)
        self._z = self.epsilon * self.scaling.scale_unknowns(np.asarray(k0, float), np.asarray(f00, float))
        self._gram = np.zeros((m, m))  # data part ÃᵀÃ, kept only for the rank diagnosis
        self._psum = np.zeros(self.n_act)
        self._n = 0

    @property
    def n_updates(self) -> int:
        """Number of rows (command steps) added."""
        return self._n

    def factors(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of ``(L, d)`` with ``εI + ÃᵀÃ = L diag(d) Lᵀ`` in scaled units."""
        return self._lower.copy(), self._d.copy()

    def update(self, p_bar_m: np.ndarray, f_bar_n: np.ndarray) -> None:
        """Add one settled step (``p̄`` (n_act,) [m], ``F̄`` (n_act,) [N]) or a block of rows (k, n_act).

        Eq. (92) ``Z ← Z + ã F̄ᵀ`` and eq. (93) ``R ← R + ã ãᵀ`` with ``ã = [(p̄ - o)/s, 1]``, the latter as a
        rank-1 update of the ``LDLᵀ`` factors.
        """
        p = np.atleast_2d(np.asarray(p_bar_m, dtype=float))
        f = np.atleast_2d(np.asarray(f_bar_n, dtype=float))
        if p.shape != f.shape or p.shape[1] != self.n_act:
            raise IdentificationError(f"update expects positions and forces of n_act = {self.n_act} "
                                      f"entries (or (k, {self.n_act}) blocks); got {p.shape} and {f.shape}")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(f))):
            raise IdentificationError("positions or forces contain NaN or inf")
        a = self.scaling.columns(p)
        for row in a:
            _ldl_rank1_update(self._lower, self._d, row)
        self._z += a.T @ f
        self._gram += a.T @ a
        self._psum += p.sum(axis=0)
        self._n += p.shape[0]

    def estimate(self) -> StiffnessEstimate:
        """The current ``K̄_I``, ``F₀`` by forward/backward substitution on the factors (eq. (91)).

        Raises
        ------
        IdentificationError
            Fewer than ``n_act + 1`` rows so far, or rank-deficient data (the prior alone would fix the
            unexcited directions: that is not an identification).
        """
        n, n_act = self._n, self.n_act
        if n < n_act + 1:
            raise IdentificationError(
                f"{n} commands for n_act = {n_act} actuators: at least n_act + 1 = {n_act + 1} independent "
                f"commands are needed before the recursive estimate means anything")
        lam = np.linalg.eigvalsh(self._gram)[::-1]
        rank, cond = _rank_from_singular(np.sqrt(np.clip(lam, 0.0, None)), self.rcond, n, n_act)
        y = sla.solve_triangular(self._lower, self._z, lower=True, unit_diagonal=True)
        x = sla.solve_triangular(self._lower, y / self._d[:, None], trans="T", lower=True, unit_diagonal=True)
        k, f0 = self.scaling.unscale(x)
        est = StiffnessEstimate(k, f0, n, rank, cond, float("nan"), self._psum / n, "recursive_ldl")
        logger.info("recursive_ldl: n = %d, n_act = %d, condition %.3g", n, n_act, cond)
        return est
