"""Reference stiffness (eq. (108)/(109)), identification errors (Fig. 8) and their static effect (eq. (68)).

Off-diagonal elements
---------------------
The study's Fig. 8b divides each off-diagonal error by the element itself and notes the "significantly worse"
values of "approximately null elements" (weak petal–centre couplings).  :func:`stiffness_errors` returns that
element-wise percentage (NaN where the reference element is exactly zero) and, as the figure of merit, the
error relative to the diagonal scale, ``100 (K̂_ij - K_ij) / sqrt(K_ii K_jj)``, which stays meaningful for
near-null couplings and equals the element-wise value on the diagonal.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from activemirror.errors import IdentificationError
from activemirror.identification.static_response import NoiseModel

__all__ = [
    "reference_from_flexibility",
    "StiffnessErrors",
    "stiffness_errors",
    "format_error_table",
    "one_step_position_error",
    "residual_over_noise",
]

logger = logging.getLogger(__name__)


def reference_from_flexibility(flexibility_m_per_n: np.ndarray, rcond: float = 1e-12) -> np.ndarray:
    """Reference stiffness [N/m] of the truncated modal model: the inverse of ``X_l [ω_l²]⁻¹ X_lᵀ`` (eq. (108)).

    Eq. (108) names the flexibility; the stiffness the identification estimates is its inverse, which exists
    only if the kept modes span the actuator space (``l ≥ n_act`` and ``X_l`` of full row rank).  With
    residualization the reference is ``K̄`` itself (eq. (109)) and needs no function.

    Raises
    ------
    IdentificationError
        The flexibility is singular to ``rcond`` (too few modes): no stiffness to identify, and the static data
        would be rank deficient as well.

    Examples
    --------
    >>> reference_from_flexibility(np.array([[2e-3, 0.0], [0.0, 5e-4]])).tolist()
    [[500.0, 0.0], [0.0, 2000.0]]
    """
    g = 0.5 * (flexibility_m_per_n + flexibility_m_per_n.T)
    lam, vec = np.linalg.eigh(g)
    rank = int(np.sum(lam > rcond * lam.max()))
    if rank < g.shape[0]:
        raise IdentificationError(f"the truncated modal flexibility has rank {rank} < n_act = {g.shape[0]}: "
                                  f"keep at least n_act modes spanning the actuators (eq. (108))")
    return (vec / lam) @ vec.T


@dataclass(frozen=True)
class StiffnessErrors:
    """Percentage errors of an identified stiffness against a reference (Fig. 8a/b).

    Attributes
    ----------
    diagonal_pct : ndarray (n_act,)
        ``100 (K̂_ii - K_ii) / K_ii`` (Fig. 8a).
    off_diagonal_pct : ndarray (n_act, n_act)
        ``100 (K̂_ij - K_ij) / sqrt(K_ii K_jj)``, NaN on the diagonal (module Notes).
    elementwise_pct : ndarray (n_act, n_act)
        ``100 (K̂_ij - K_ij) / K_ij`` as in Fig. 8b; NaN where ``K_ij = 0``.
    frobenius_rel : float
        ``‖K̂ - K‖_F / ‖K‖_F``.
    """

    diagonal_pct: np.ndarray
    off_diagonal_pct: np.ndarray
    elementwise_pct: np.ndarray
    frobenius_rel: float

    @property
    def max_abs_diagonal_pct(self) -> float:
        return float(np.max(np.abs(self.diagonal_pct)))

    @property
    def rms_diagonal_pct(self) -> float:
        return float(np.sqrt(np.mean(self.diagonal_pct**2)))

    @property
    def max_abs_off_diagonal_pct(self) -> float:
        return float(np.nanmax(np.abs(self.off_diagonal_pct))) if self.off_diagonal_pct.size > 1 else 0.0


def stiffness_errors(k_identified: np.ndarray, k_reference: np.ndarray) -> StiffnessErrors:
    """Percentage errors of ``k_identified`` against ``k_reference`` (both (n_act, n_act) [N/m]).

    Examples
    --------
    >>> e = stiffness_errors(np.array([[101.0, 1.0], [0.0, 400.0]]), np.array([[100.0, 0.0], [0.0, 400.0]]))
    >>> e.diagonal_pct.tolist(), float(e.off_diagonal_pct[0, 1])
    ([1.0, 0.0], 0.5)
    """
    k_hat, k = np.asarray(k_identified, float), np.asarray(k_reference, float)
    if k_hat.shape != k.shape or k.ndim != 2 or k.shape[0] != k.shape[1]:
        raise IdentificationError(f"stiffness shapes {k_hat.shape} and {k.shape} must be equal and square")
    d = np.diag(k)
    if np.any(d <= 0.0):
        raise IdentificationError("the reference stiffness needs a positive diagonal")
    diff = k_hat - k
    off = 100.0 * diff / np.sqrt(np.outer(d, d))
    np.fill_diagonal(off, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        elem = np.where(k != 0.0, 100.0 * diff / k, np.nan)
    return StiffnessErrors(100.0 * np.diag(diff) / d, off, elem, float(np.linalg.norm(diff) / np.linalg.norm(k)))


def format_error_table(errors: StiffnessErrors, label: str = "K̄_I") -> str:
    """A short text table of the error summary (for CLIs and reports; the library never prints)."""
    lines = [f"{label}: percentage error against the reference",
             f"  diagonal      max |e| {errors.max_abs_diagonal_pct:10.4g} %   RMS {errors.rms_diagonal_pct:10.4g} %",
             f"  off-diagonal  max |e| {errors.max_abs_off_diagonal_pct:10.4g} %   (of sqrt(K_ii K_jj))",
             f"  Frobenius     {100.0 * errors.frobenius_rel:10.4g} %"]
    return "\n".join(lines)


def one_step_position_error(k_true: np.ndarray, k_identified: np.ndarray, kp_n_per_m: np.ndarray,
                            p_req_m: np.ndarray, p_prev_m: np.ndarray) -> np.ndarray:
    """Steady position error [m] after one step of incremental static feedforward (eq. (67)–(68)).

    ``p̄₁ - p_req = (K̄ + K_P)⁻¹ (K̄ - K̄_I)(p̄₀ - p_req)``: the precision floor an identification error leaves
    when, as on the LIDAR, sub-stepping is not possible (§8).  ``p_req_m`` and ``p_prev_m`` are (n_act,) or
    (n, n_act) [m]; the result has their shape.

    Examples
    --------
    >>> k = np.array([[2e3]])
    >>> e = one_step_position_error(k, 0.99 * k, np.array([1e3]), np.array([1e-5]), np.array([0.0]))
    >>> round(float(e[0]) * 1e9, 3)   # (2e3 - 1980) N/m × (-1e-5 m) / 3e3 N/m, in nm
    -66.667
    """
    a = k_true + np.diag(kp_n_per_m)
    dp = np.atleast_2d(np.asarray(p_prev_m, float) - np.asarray(p_req_m, float))
    out = np.linalg.solve(a, (k_true - k_identified) @ dp.T).T
    return out.reshape(np.shape(p_req_m))


def residual_over_noise(k_identified: np.ndarray, f0_n: np.ndarray, p_bar_m: np.ndarray, f_bar_n: np.ndarray,
                        noise: NoiseModel, n_averaged: int) -> float:
    """Fit residual of eq. (88) over what the eq. (102) averaging noise alone would leave (1 when settled).

    Row ``i`` of the data, ``F̄_i - K̄_I,i p̄ - F₀,i``, has the residual variance ``SS_i / (n - n_act - 1)``
    (unbiased: ``n_act + 1`` unknowns per row); averaging noise alone gives it
    ``σ_i² = σ_F̄² + Σ_j K̄_I,ij² σ_p̄²`` (a position error δ acts as a force error ``K̄_I δ``), with
    ``σ_p̄, σ_F̄`` of :meth:`NoiseModel.std_of_mean` over ``n_averaged`` samples (eq. (103)).  Returned:
    ``sqrt(mean_i(SS_i / ((n - n_act - 1) σ_i²)))``.  A value well above 1 says the averages hold something the
    static model of eq. (85) does not: motion still ringing in the averaging window (§9: "no attempt should be
    made to update the feedforward matrix with too noisy and not completely settled positions and forces").

    Raises
    ------
    IdentificationError
        Fewer than ``n_act + 2`` rows (no residual degree of freedom) or a noise-free model (nothing to compare).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> p = rng.uniform(-1e-5, 1e-5, (4000, 2)); k = np.array([[2e3, -5e2], [-5e2, 1e3]])
    >>> noise = NoiseModel(0.0, 1e-5)
    >>> f = p @ k.T + noise.std_of_mean(1)[1] * rng.standard_normal(p.shape)
    >>> round(residual_over_noise(k, np.zeros(2), p, f, noise, 1), 1)
    1.0
    """
    p, f = np.asarray(p_bar_m, float), np.asarray(f_bar_n, float)
    n, n_act = p.shape
    if n < n_act + 2:
        raise IdentificationError(f"{n} commands for n_act = {n_act}: the fit residual needs at least n_act + 2")
    sp, sf = noise.std_of_mean(n_averaged)
    var = sf**2 + (np.asarray(k_identified) ** 2).sum(axis=1) * sp**2
    if not np.all(var > 0):
        raise IdentificationError("residual_over_noise needs a noise model with σ_p or σ_F > 0")
    ss = ((f - p @ np.asarray(k_identified).T - f0_n) ** 2).sum(axis=0)
    return float(np.sqrt(np.mean(ss / ((n - n_act - 1) * var))))
