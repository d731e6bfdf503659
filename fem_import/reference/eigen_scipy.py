"""Normal modes from the assembled A-set K and M with scipy: shift-invert Lanczos in spectrum slices, each
slice checked by Sturm counts.

The eigenproblem is the free-free ``K φ = λ M φ`` (λ = ω² [rad²/s²]) on MYSTRAN's A-set (printed by
:func:`~activemirror.fem_import.reduction.nastran.a_set_matrices`), the pencil MYSTRAN's SOL 103 hands to
ARPACK (study §3, eq. (1)). Every mode up to the cut-off is found in four steps (the reasoning is in
``docs/design/fem_import.md``, "The scipy eigen-solver"):

1. **Sturm counts.** The inertia of ``K − σM`` from one sparse factorisation with diagonal pivots gives the
   number S(σ) of eigenvalues below σ (Sylvester's law); a few counts plan overlapping windows.
2. **Slices.** At each shift ARPACK's shift-invert mode returns the ``n_per_slice`` nearest pairs, refined by
   Rayleigh–Ritz with K and M and kept below a normwise backward error; the first shift is σ₀ = −1 rad²/s²,
   so the rigid-body modes come without a singular factorisation.
3. **Join.** The roots two slices both found in their overlap must agree in number, value and cluster
   subspace; the roots between Sturm points must number exactly the counts' difference.
4. **Restarts.** A slice short of roots runs again on the operator deflated of its eigenvectors.

Slices run in ``workers`` spawned processes, one BLAS thread each. Seeded start vectors and a plan that depends
on K, M and the settings only make the modes independent of timing and of the number of workers.
"""

from __future__ import annotations

import contextlib
import logging
import math
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from threadpoolctl import threadpool_limits

from activemirror.errors import SolverRunError

__all__ = ["DEFAULT_ROOTS_PER_SLICE", "ScipySlice", "ScipyModes", "sturm_count", "sliced_eigsh",
           "grid_shapes_from_a_set"]

logger = logging.getLogger(__name__)

#: Roots per slice: about the cheapest CPU per root on the standard model with one BLAS thread (each slice pays
#: one factorisation; ARPACK's work grows as n·k²).
DEFAULT_ROOTS_PER_SLICE = 60
#: Lowest shift [rad²/s²]: negative, so K − σM is positive definite and holds the rigid-body modes (MYSTRAN's
#: default EIGRL shift).
SIGMA0 = -1.0
#: Roots closer than this (relative) are one cluster (the petals' near-double roots lie within it).
CLUSTER_RTOL = 1e-5
#: Planned roots per window gap, as a fraction of a slice: 20 % margin for the density varying within it.
_FILL = 0.8
#: ARPACK convergence tolerance (relative accuracy of the Ritz values of the inverted operator).
ARPACK_TOL = 1e-10
#: Relative gap below which roots form one cluster for the overlap's subspace check: their single vectors are
#: not defined to better than residual / gap, only the cluster's subspace is.
GROUP_RTOL = 1e-3
#: Largest sine of the principal angles between the two slices' subspaces of one cluster in an overlap
#: (``SUBSPACE_SIN_TOL``: a cluster found as different vectors gives a sine near 1).
SUBSPACE_SIN_TOL = 1e-3
#: Largest normwise backward error of a kept eigenpair (the accepted pairs of the reference models lie orders of
#: magnitude below it; ARPACK pairs drowned by the solves' rounding, as at a shift on a root, orders above).
BACKWARD_TOL = 1e-10
#: Deflated restarts of one slice before the solution stops with an error.
MAX_RESTARTS = 3
#: Directions of a Rayleigh–Ritz basis with ΦᵀMΦ eigenvalue below this (relative) repeat another column.
_RANK_RTOL = 1e-6
#: A root this close (relative) to a Sturm point may be counted on either side of it.
_ON_POINT_RTOL = 1e-10

_SHARED: dict = {}  # K, M (csc) of the running solution, in this process and in each worker



class ScipyEigenError(SolverRunError):
    """The scipy eigen route could not produce a complete, consistent spectrum (a singular shift, ARPACK failure,
    slices whose clusters disagree in subspace, roots still missing after the deflated restarts, a spurious
    root); the reference build then falls back to MYSTRAN's own SOL 103 slices."""


@dataclass(frozen=True)
class ScipySlice:
    """One shift-invert run.

    Attributes
    ----------
    sigma : float
        Shift [rad²/s²].
    n_roots : int
        Eigenpairs computed.
    sturm_count : int
        Eigenvalues below ``sigma`` (inertia of K − σM).
    lowest_hz, highest_hz : float
        Trusted window [Hz].
    round : int
        Planning round of its last run (0 = the initial plan, then gap fills and restarts).
    cpu_s, wall_s : float
        CPU and wall time of the factorisations and the eigen-solutions [s] (in its worker, restarts included).
    restarts : int
        Deflated restarts (roots the Sturm count or the neighbouring slice showed missing).
    """

    sigma: float
    n_roots: int
    sturm_count: int
    lowest_hz: float
    highest_hz: float
    round: int
    cpu_s: float
    wall_s: float
    restarts: int = 0


@dataclass(frozen=True)
class ScipyModes:
    """Joined modes of all slices.

    Attributes
    ----------
    eigenvalues : (n_modes,) float64
        λ = ω² [rad²/s²], ascending.
    vectors : (n_modes, n_dof) float64
        Mass-normalised mode shapes on the A-set (φᵀ M φ = 1), one row per mode; sign: largest |entry| > 0.
    complete_to : float
        Every eigenvalue below this [rad²/s²] is in ``eigenvalues`` (Sturm-checked).
    sturm_points : (k, 2) float64
        ``(λ, S(λ))`` of every count the result was checked against.
    slices : tuple of ScipySlice
        In the order of their shifts.
    overlap_sine : float
        Largest sine of the principal angles between two neighbouring slices' subspaces of a root cluster in
        their overlap (at most ``SUBSPACE_SIN_TOL``).
    """

    eigenvalues: np.ndarray
    vectors: np.ndarray
    complete_to: float
    sturm_points: np.ndarray
    slices: tuple[ScipySlice, ...]
    overlap_sine: float = 0.0


def _hz(lam) -> np.ndarray:
    return np.sqrt(np.abs(lam)) / (2.0 * math.pi)


def _factor(k: sp.csc_matrix, m: sp.csc_matrix, sigma: float):
    """SuperLU factors of K − σM with diagonal pivots and a symmetric permutation, and S(σ)."""
    a = (k - sigma * m).tocsc()
    try:
        lu = sla.splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError as err:
        raise ScipyEigenError(f"K − σM is singular at σ = {sigma:.6g} rad²/s² ({_hz(sigma):.4f} Hz): {err}; an "
                             "eigenvalue lies on the shift or the model has a mechanism with no mass") from err
    if not np.array_equal(lu.perm_r, lu.perm_c):
        raise ScipyEigenError(f"K − σM at σ = {sigma:.6g} rad²/s² needed off-diagonal pivots: no Sturm count "
                             "(the matrix is not symmetric or a pivot vanished)")
    d = lu.U.diagonal()
    if not np.all(np.isfinite(d)) or np.any(d == 0.0):
        raise ScipyEigenError(f"K − σM is singular at σ = {sigma:.6g} rad²/s²: a zero or non-finite pivot")
    return lu, int(np.count_nonzero(d < 0.0))


def sturm_count(stiffness, mass, sigma: float) -> int:
    """Number of eigenvalues of ``K φ = λ M φ`` below ``sigma`` [rad²/s²] (inertia of K − σM).

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> sturm_count(sp.diags([1.0, 4.0, 9.0]), sp.identity(3), 5.0)
    2
    """
    return _factor(sp.csc_matrix(stiffness), sp.csc_matrix(mass), float(sigma))[1]


def _rayleigh_ritz(k: sp.csc_matrix, m: sp.csc_matrix, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rayleigh–Ritz on span(Φ) with K and M themselves: ascending λ and M-orthonormal vectors.

    The Ritz values of the inverted operator carry the error of the triangular solves, amplified by
    θ_max / θ for the roots far from the shift (enough to fail the overlap check, while their Rayleigh quotients
    agree with the next slice): the projected pencil ``(ΦᵀKΦ, ΦᵀMΦ)`` gives them to second order in the residual, and a cluster of near-equal
    roots as the exact pencil's restriction to the cluster's subspace, whatever basis Lanczos returned. Directions
    of Φ that another column repeats (ΦᵀMΦ eigenvalue below ``_RANK_RTOL``) are dropped.
    """
    b = phi.T @ (m @ phi)
    s, u = np.linalg.eigh(0.5 * (b + b.T))
    keep = s > _RANK_RTOL * s[-1]
    q = phi @ (u[:, keep] / np.sqrt(s[keep]))
    a = q.T @ (k @ q)
    lam, y = np.linalg.eigh(0.5 * (a + a.T))
    return lam, q @ y


def _backward_errors(k: sp.csc_matrix, m: sp.csc_matrix, lam: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Normwise backward errors ‖Kφ − λMφ‖₁ / ((‖K‖₁ + |λ| ‖M‖₁) ‖φ‖₁) of the eigenpairs (Higham & Higham,
    *Structured backward error and condition of generalized eigenvalue problems*, SIMAX 20 (1998), eq. (2.3))."""
    r = k @ phi - (m @ phi) * lam
    nk, nm = sla.norm(k, 1), sla.norm(m, 1)
    return np.abs(r).sum(axis=0) / ((nk + np.abs(lam) * nm) * np.abs(phi).sum(axis=0))


def _deflated(solve, m: sp.csc_matrix, vectors: np.ndarray):
    """``x ↦ P solve(x)`` with the M-orthogonal projector ``P = I − D Dᵀ M`` off the M-orthonormal columns D."""
    md = m @ vectors

    def op(x):
        y = solve(x)
        return y - vectors @ (md.T @ y)

    return op, (lambda x: x - vectors @ (md.T @ x))


def _solve_slice(task):
    """Worker: the ``n_roots`` eigenpairs nearest ``sigma`` and S(σ); (σ, λ, Φ (n_dof, k), S, cpu, wall,
    backward errors).

    ``task = (sigma, n_roots, seed[, deflate])``; with ``deflate`` (n_dof, j) M-orthonormal eigenvectors found
    before at this shift, Lanczos runs on the operator deflated of them (explicit deflation: the copies of a
    multiple root, or roots a first run skipped, are then the nearest roots left) and the result is the
    Rayleigh–Ritz union of both sets.
    """
    sigma, n_roots, seed, *rest = task
    deflate = rest[0] if rest else None
    k, m = _SHARED["K"], _SHARED["M"]
    t0, c0 = time.perf_counter(), time.process_time()
    with threadpool_limits(1):
        if n_roots is None:
            count = _factor(k, m, sigma)[1]
            return sigma, None, None, count, time.process_time() - c0, time.perf_counter() - t0
        lam, phi, count, errors = _lanczos(k, m, sigma, n_roots, seed, deflate)
        dist = np.abs(lam - sigma)
        if np.any(errors > BACKWARD_TOL) and dist.min() < _ON_POINT_RTOL * max(abs(sigma), 1.0):
            # the shift is on a root: the near-singular solves drown the other Ritz pairs; move it off (the
            # caller logs the move: this may run in a spawned worker, whose log records do not reach the build log)
            sigma -= 1e-3 * float(dist.max())
            lam, phi, count, errors = _lanczos(k, m, sigma, n_roots, seed, deflate)
    return sigma, lam, phi, count, time.process_time() - c0, time.perf_counter() - t0, errors


def _lanczos(k, m, sigma: float, n_roots: int, seed: int, deflate: np.ndarray | None):
    """Shift-invert Lanczos at ``sigma`` (deflated of ``deflate``), Rayleigh–Ritz refined: (λ, Φ, S(σ),
    backward errors)."""
    lu, count = _factor(k, m, sigma)
    n = k.shape[0]
    solve, project = lu.solve, (lambda x: x)
    n_known = 0
    if deflate is not None:
        solve, project = _deflated(lu.solve, m, deflate)
        n_known = deflate.shape[1]
    op = sla.LinearOperator((n, n), matvec=solve, dtype=float)
    v0 = project(np.random.default_rng(seed).standard_normal(n))
    try:
        _, phi = sla.eigsh(k, k=min(n_roots, n - 2 - n_known), M=m, sigma=sigma, OPinv=op, v0=v0, tol=ARPACK_TOL,
                           mode="normal")
    except sla.ArpackError as err:
        raise ScipyEigenError(f"ARPACK failed at σ = {sigma:.6g} rad²/s² ({_hz(sigma):.2f} Hz): {err}") from err
    if deflate is not None:
        phi = np.hstack([deflate, phi])
    lam, phi = _rayleigh_ritz(k, m, phi)
    return lam, phi, count, _backward_errors(k, m, lam, phi)


def _init_worker(stiffness, mass) -> None:
    _SHARED.update(K=stiffness, M=mass)


def _run(tasks, pool: ProcessPoolExecutor | None) -> list:
    """Results of ``tasks`` in their order (in ``pool`` when given); a shift the slice moved off a root is
    logged here, in the calling process."""
    if pool is None or len(tasks) <= 1:
        results = [_solve_slice(t) for t in tasks]
    else:
        results = list(pool.map(_solve_slice, tasks))
    for task, result in zip(tasks, results, strict=True):
        if result[0] != task[0]:
            logger.warning("shift σ = %.9g rad²/s² lies on a root: moved by %.3g", task[0], result[0] - task[0])
    return results


def _pool(workers: int, stiffness, mass):
    """``workers`` spawned processes, each given K and M once (not fork: the caller may hold threads)."""
    if workers <= 1:
        return contextlib.nullcontext()
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_init_worker, initargs=(stiffness, mass))


@dataclass(frozen=True)
class _Window:
    sigma: float
    lam: np.ndarray
    phi: np.ndarray
    count: int
    radius: float
    record: ScipySlice

    @property
    def lo(self) -> float:
        return self.sigma - self.radius

    @property
    def hi(self) -> float:
        return self.sigma + self.radius


def _window(result, round_index: int, previous: _Window | None = None) -> _Window:
    """Window of a slice result; ``previous``: the window of the same shift that a deflated restart extends."""
    sigma, lam, phi, count, cpu, wall, errors = result
    if lam.size == 0:
        raise ScipyEigenError(f"the slice at σ = {sigma:.6g} rad²/s² found no roots")
    dist = np.abs(lam - sigma)
    bad = errors > BACKWARD_TOL
    if bad.any():  # e.g. a shift within rounding of a root: the solves' error drowns the other Ritz pairs
        logger.warning("slice at σ = %.6g rad²/s²: %d of %d Ritz pairs with backward error above %g (worst %.2g); "
                       "the window ends before the nearest", sigma, int(bad.sum()), lam.size, BACKWARD_TOL,
                       float(errors.max()))
    d = float(np.min(dist[bad])) if bad.any() else float(np.max(dist))
    radius = d - CLUSTER_RTOL * max(abs(sigma) + d, 1.0)  # a cluster member just outside may be missing
    keep = (dist <= radius) & ~bad
    restarts = 0
    if previous is not None:
        p = previous.record
        cpu, wall, restarts = cpu + p.cpu_s, wall + p.wall_s, p.restarts + 1
    rec = ScipySlice(float(sigma), int(lam.size), int(count), float(_hz(max(sigma - radius, 0.0))),
                     float(_hz(sigma + radius)), round_index, float(cpu), float(wall), restarts)
    return _Window(float(sigma), lam[keep], phi[:, keep], int(count), radius, rec)


def _plan(probes: np.ndarray, lam_end: float, n_per_slice: int) -> list[float]:
    """Initial shifts from Sturm counts ``probes`` (k, 2) = (λ, S): the first window (σ₀, rigid modes up)
    holds about 1.5 slices' worth of gap, every later gap ``_FILL`` slices, the last window's upper half
    reaches ``lam_end``."""
    f = _hz(probes[:, 0])
    counts = probes[:, 1]
    n_end = float(np.interp(_hz(lam_end), f, counts))
    shifts = [SIGMA0]
    target = _FILL * 1.5 * n_per_slice
    while target < n_end - 0.5 * _FILL * n_per_slice:
        shifts.append(float((2.0 * math.pi * np.interp(target, counts, f)) ** 2))
        target += _FILL * n_per_slice
    if n_end > 0.5 * _FILL * 1.5 * n_per_slice:
        shifts.append(float((2.0 * math.pi * np.interp(max(target, n_end - 0.5 * _FILL * n_per_slice),
                                                        counts, f)) ** 2))
    return sorted(set(shifts))


def _overlap_cut(a: _Window, b: _Window) -> float:
    """Cut between windows ``a`` < ``b``: in the widest gap of the overlap limited to [σ_a, σ_b]."""
    lo, hi = max(b.lo, a.sigma), min(a.hi, b.sigma)
    pts = np.sort(np.concatenate([[lo], a.lam[(a.lam >= lo) & (a.lam <= hi)], [hi]]))
    j = int(np.argmax(np.diff(pts)))
    return float(0.5 * (pts[j] + pts[j + 1]))


def _isolated(w: _Window, idx: np.ndarray) -> bool:
    """The roots ``w.lam[idx]`` (consecutive) are more than ``GROUP_RTOL`` from the window's other roots and
    not its outermost (beyond which a close neighbour may lie unseen)."""
    i0, i1 = int(idx[0]), int(idx[-1])
    if i0 == 0 or i1 == w.lam.size - 1:
        return False
    tol = GROUP_RTOL * max(abs(w.lam[i1]), 1.0)
    return w.lam[i0] - w.lam[i0 - 1] > tol and w.lam[i1 + 1] - w.lam[i1] > tol


def _subspace_sine(a: _Window, b: _Window, ia: np.ndarray, ib: np.ndarray, m) -> tuple[float, float]:
    """Largest sine of the principal angles between the two windows' M-orthonormal subspaces of each cluster
    of the roots ``a.lam[ia]`` = ``b.lam[ib]`` (split at relative gaps above ``GROUP_RTOL``; clusters with a
    close neighbour outside the compared roots are skipped), and the λ of the worst cluster [rad²/s²]."""
    lam = a.lam[ia]
    if lam.size == 0:
        return 0.0, math.nan
    split = np.flatnonzero(np.diff(lam) > GROUP_RTOL * np.maximum(np.abs(lam[1:]), 1.0)) + 1
    worst, where = 0.0, math.nan
    for g in np.split(np.arange(ia.size), split):
        if not (_isolated(a, ia[g]) and _isolated(b, ib[g])):
            continue
        ca, cb = a.phi[:, ia[g]], b.phi[:, ib[g]]
        r = cb - ca @ (ca.T @ (m @ cb))  # the part of b's cluster M-orthogonal to a's: ‖r‖_M = sines
        sine = math.sqrt(max(0.0, float(np.linalg.eigvalsh(r.T @ (m @ r))[-1])))
        if sine > worst:
            worst, where = sine, float(lam[g[0]])
    return worst, where


def _check_overlap(a: _Window, b: _Window, m) -> tuple[list[float], float]:
    """Shifts of the windows to restart (deflated) so that ``a`` < ``b`` agree in their overlap, and the
    largest principal-angle sine of the overlap's clusters (0 before they agree):
    [] when both found the same number of roots there, equal to 1e-8 (after Rayleigh–Ritz both are far more
    accurate), the window with fewer roots when the numbers differ (a copy of a multiple root that
    Lanczos missed), both when the values differ.

    Raises
    ------
    ScipyEigenError
        Equal roots but a cluster's subspaces differ (sine of the largest principal angle above
        ``SUBSPACE_SIN_TOL``).
    """
    lo, hi = max(a.lo, b.lo), min(a.hi, b.hi)
    margin = CLUSTER_RTOL * max(abs(hi), 1.0)
    ia = np.flatnonzero((a.lam > lo + margin) & (a.lam < hi - margin))
    ib = np.flatnonzero((b.lam > lo + margin) & (b.lam < hi - margin))
    where = f"slices at σ = {a.sigma:.6g} and {b.sigma:.6g} rad²/s² disagree in their overlap " \
            f"{_hz(lo):.3f} … {_hz(hi):.3f} Hz"
    if ia.size != ib.size:
        logger.warning("%s (%d vs %d roots): deflated restart of the slice with fewer", where, ia.size, ib.size)
        return [a.sigma if ia.size < ib.size else b.sigma], 0.0
    if not np.allclose(a.lam[ia], b.lam[ib], rtol=1e-8, atol=1e-9):
        logger.warning("%s (%d roots, values differ): deflated restart of both", where, ia.size)
        return [a.sigma, b.sigma], 0.0
    sine, lam = _subspace_sine(a, b, ia, ib, m)
    if sine > SUBSPACE_SIN_TOL:
        raise ScipyEigenError(f"{where}: the same {ia.size} roots, but the subspaces of the cluster at "
                             f"{_hz(lam):.4f} Hz differ (principal angle sine {sine:.2g} > {SUBSPACE_SIN_TOL:g})")
    return [], sine


def _found(lam: np.ndarray, lo: float, hi: float) -> tuple[int, int]:
    """Fewest and most of the roots ``lam`` that may lie in [lo, hi): a root within ``_ON_POINT_RTOL`` of an end
    (as close as the computed roots are accurate) may be on either side of that Sturm point."""
    dlo, dhi = (_ON_POINT_RTOL * max(abs(x), 1.0) for x in (lo, hi))
    return (int(np.count_nonzero((lam >= lo + dlo) & (lam < hi - dhi))),
            int(np.count_nonzero((lam >= lo - dlo) & (lam < hi + dhi))))


def _sturm_restarts(windows: list[_Window], cuts: list[float], lam: np.ndarray, points: list[tuple[float, int]],
                    count_at) -> list[float]:
    """Shifts of the windows to restart where the joined roots ``lam`` fall short of the Sturm counts
    ``points`` [(λ, S)]: a short interval between two points is split at the cuts inside it (one Sturm count
    each, ``count_at``) to name the window that misses roots.

    Raises
    ------
    ScipyEigenError
        More roots than the Sturm count between two points (a spurious root).
    """
    points = sorted(points)
    redo = set()
    for (p, sp_), (q, sq) in zip(points[:-1], points[1:], strict=True):
        fewest, most = _found(lam, p, q)
        if fewest > sq - sp_:
            raise ScipyEigenError(f"{fewest} roots found between {_hz(p):.4f} and {_hz(q):.4f} Hz, the Sturm counts "
                                 f"say {sq - sp_}: a spurious root")
        if most >= sq - sp_:
            continue
        inner = [c for c in cuts[1:-1] if p < c < q]
        edges = [(p, sp_), *((c, count_at(c)) for c in inner), (q, sq)]
        for (x, sx), (y, sy) in zip(edges[:-1], edges[1:], strict=True):
            if _found(lam, x, y)[1] < sy - sx:
                j = int(np.searchsorted(cuts, 0.5 * (x + y))) - 1  # the window whose roots lie in [x, y)
                logger.warning("%d roots found between %.4f and %.4f Hz, the Sturm counts say %d: deflated "
                               "restart of the slice at σ = %.6g", _found(lam, x, y)[1], _hz(x), _hz(y), sy - sx,
                               windows[j].sigma)
                redo.add(windows[j].sigma)
    return sorted(redo)


def _join(windows: list[_Window], lam_end: float, count_end: int, m, count_at):
    """Joined λ, the roots each window contributes (masks), the shifts to add and the shifts whose windows to
    restart (both [] when complete, in agreement and every Sturm count matches; else λ and the masks are
    None), and the overlaps' largest principal-angle sine."""
    add = []
    for a, b in zip(windows[:-1], windows[1:], strict=True):
        if b.lo > a.hi:
            add.append(0.5 * (a.hi + b.lo))
    last = windows[-1]
    if last.hi < lam_end:
        add.append(last.hi + 0.7 * last.radius)
    if add:
        return None, None, add, [], 0.0
    checks = [_check_overlap(a, b, m) for a, b in zip(windows[:-1], windows[1:], strict=True)]
    redo = sorted({s for r, _ in checks for s in r})
    if redo:
        return None, None, [], redo, 0.0
    cuts = [-np.inf, *(_overlap_cut(a, b) for a, b in zip(windows[:-1], windows[1:], strict=True)), np.inf]
    sels = [(w.lam >= lo) & (w.lam < hi) for w, lo, hi in zip(windows, cuts[:-1], cuts[1:], strict=True)]
    lam = np.concatenate([w.lam[sel] for w, sel in zip(windows, sels, strict=True)])
    points = [(w.sigma, w.count) for w in windows] + [(lam_end, count_end)]
    redo = _sturm_restarts(windows, cuts, lam, points, count_at)
    if redo:
        return None, None, [], redo, 0.0
    return lam, sels, [], [], max((sine for _, sine in checks), default=0.0)


def _canonical_sign(phi: np.ndarray) -> np.ndarray:
    """Rows scaled by ±1 so that each row's largest-magnitude entry is positive (in place)."""
    idx = np.argmax(np.abs(phi), axis=1)
    sign = np.sign(phi[np.arange(phi.shape[0]), idx])
    sign[sign == 0] = 1.0
    phi *= sign[:, None]
    return phi


def sliced_eigsh(stiffness, mass, *, cutoff_hz: float, n_per_slice: int = DEFAULT_ROOTS_PER_SLICE,
                 workers: int = 1, max_slices: int = 400, max_roots: int | None = None, n_probes: int = 8,
                 seed: int = 0) -> ScipyModes:
    """All eigenpairs of ``K φ = λ M φ`` up to ``cutoff_hz`` by Sturm-checked shift-invert slices.

    Parameters
    ----------
    stiffness, mass : (n, n) sparse
        Symmetric K [N/m …] and positive semi-definite M [kg …] (e.g. MYSTRAN's A-set KAA, MAA).
    cutoff_hz : float
        Every mode up to this frequency [Hz] is returned (and the last window's roots above it).
    n_per_slice : int
        Eigenpairs per shift.
    workers : int
        Slices solved at once (processes).
    max_slices : int
        Stop with an error beyond this many slices.
    max_roots : int, optional
        Return at most the lowest ``max_roots`` eigenpairs when there are more up to the cut-off (then
        ``complete_to`` is the highest returned eigenvalue).
    n_probes : int
        Sturm counts that plan the initial shifts.
    seed : int
        Seed of ARPACK's start vector (the same for every slice).

    Returns
    -------
    ScipyModes

    Raises
    ------
    SolverRunError
        Negative eigenvalues (S(σ₀) > 0), a singular factorisation, ARPACK failure, disagreeing overlaps, or
        no complete, Sturm-consistent result within ``max_slices``.
    """
    if cutoff_hz <= 0 or n_per_slice < 2 or workers < 1:
        raise ScipyEigenError(f"sliced_eigsh: cutoff_hz > 0, n_per_slice >= 2 and workers >= 1 needed (got "
                             f"{cutoff_hz}, {n_per_slice}, {workers})")
    k, m = sp.csc_matrix(stiffness), sp.csc_matrix(mass)
    if k.shape != m.shape or k.shape[0] != k.shape[1]:
        raise ScipyEigenError(f"sliced_eigsh: K is {k.shape}, M is {m.shape}; both must be square and alike")
    _SHARED.update(K=k, M=m)
    try:
        with _pool(workers, k, m) as pool:
            return _sliced(k, cutoff_hz, n_per_slice, pool, max_slices, max_roots, n_probes, seed)
    finally:
        _SHARED.clear()


def _budget_end(probes: np.ndarray, max_roots: int, pool, seed: int) -> tuple[float, int]:
    """A Sturm point (λ, S) with S ≥ ``max_roots``, λ interpolated from the probes, raised by 25 % until."""
    lam = float((2.0 * math.pi * np.interp(1.05 * max_roots, probes[:, 1], _hz(probes[:, 0]))) ** 2)
    while True:
        count = _run([(lam, None, seed)], pool)[0][3]
        if count >= max_roots:
            return lam, int(count)
        lam *= 1.25


def _solve_round(windows: list[_Window], shifts: list[float], redo: list[float], n_per_slice: int, seed: int,
                 pool, round_index: int) -> list[_Window]:
    """``windows`` with the slices at the new ``shifts`` added and those at ``redo`` replaced by their deflated
    restarts (Lanczos again at the same shift, deflated of the window's eigenvectors), sorted by shift."""
    old = {w.sigma: w for w in windows}
    for s in redo:
        if old[s].record.restarts >= MAX_RESTARTS:
            raise ScipyEigenError(f"the slice at σ = {s:.6g} rad²/s² ({_hz(s):.3f} Hz) still misses roots after "
                                 f"{MAX_RESTARTS} deflated restarts (Sturm counts or its neighbour's overlap)")
    tasks = [(s, n_per_slice, seed) for s in shifts] + [(s, n_per_slice, seed, old[s].phi) for s in redo]
    results = _run(tasks, pool)
    previous = [None] * len(shifts) + [old[s] for s in redo]  # (a restart's shift may have moved off a root)
    new = [_window(r, round_index, p) for r, p in zip(results, previous, strict=True)]
    del results  # the untrimmed vectors
    for w in new:
        logger.debug("slice σ = %.6g: %d roots, window %.2f … %.2f Hz (restart %d)", w.sigma, w.lam.size,
                     w.record.lowest_hz, w.record.highest_hz, w.record.restarts)
    return sorted([w for w in windows if w.sigma not in set(redo)] + new, key=lambda w: w.sigma)


def _sliced(k, cutoff_hz, n_per_slice, pool, max_slices, max_roots, n_probes, seed) -> ScipyModes:
    lam_end = (2.0 * math.pi * cutoff_hz) ** 2
    probe_lam = [(2.0 * math.pi * cutoff_hz * (j + 1) / n_probes) ** 2 for j in range(n_probes)]
    counted = _run([(s, None, seed) for s in [SIGMA0, *probe_lam]], pool)
    probes = np.array([(r[0], r[3]) for r in counted], dtype=float)
    if probes[0, 1] > 0:
        raise ScipyEigenError(f"{int(probes[0, 1])} eigenvalues below σ₀ = {SIGMA0} rad²/s²: K is not positive "
                             "semi-definite (spurious negative modes from singular DOFs, mystran.md §0.5)")
    count_end = int(probes[-1, 1])
    probes[0, 0] = 0.0
    budget = max_roots is not None and count_end > max_roots
    if budget:
        lam_end, count_end = _budget_end(probes, max_roots, pool, seed)
        logger.info("%d roots below %.1f Hz, more than max_roots = %d: solving up to %.2f Hz", int(probes[-1, 1]),
                    cutoff_hz, max_roots, _hz(lam_end))
    shifts, redo, windows, round_index = _plan(probes, lam_end, n_per_slice), [], [], 0
    extra: dict[float, int] = {}  # Sturm counts at cuts, taken to name the window that misses roots

    def count_at(sigma: float) -> int:
        if sigma not in extra:
            extra[sigma] = int(_run([(sigma, None, seed)], pool)[0][3])
        return extra[sigma]

    while shifts or redo:
        if len(windows) + len(shifts) > max_slices:
            raise ScipyEigenError(f"the eigen-solution needs more than max_slices = {max_slices} slices of "
                                 f"{n_per_slice} roots to reach {cutoff_hz:g} Hz")
        windows = _solve_round(windows, shifts, redo, n_per_slice, seed, pool, round_index)
        lam, sels, shifts, redo, sine = _join(windows, lam_end, count_end, _SHARED["M"], count_at)
        shifts = [s for s in shifts if not any(math.isclose(s, w.sigma, rel_tol=1e-9) for w in windows)]
        if lam is None and not shifts and not redo:
            raise ScipyEigenError("the slices could not be joined into a Sturm-consistent spectrum")
        round_index += 1
    n_keep = min(lam.size, max_roots) if budget else lam.size
    points = np.array(sorted([(w.sigma, w.count) for w in windows] + [(lam_end, count_end)] + list(extra.items())),
                      dtype=float)
    records = tuple(w.record for w in windows)
    phi = np.empty((n_keep, k.shape[0]))
    row = 0
    for j, sel in enumerate(sels):  # each window's vectors are released once copied (peak memory)
        take = min(int(np.count_nonzero(sel)), n_keep - row)
        phi[row:row + take] = windows[j].phi[:, sel][:, :take].T
        windows[j] = None
        row += take
    _canonical_sign(phi)
    lam = lam[:n_keep]
    complete_to = float(lam[-1]) if budget else lam_end
    logger.info("scipy eigen-solution: %d modes up to %.2f Hz (complete to %.2f Hz) from %d slices in %d rounds",
                lam.size, _hz(lam[-1]), _hz(complete_to), len(records), round_index)
    logger.info("overlaps agree: largest principal-angle sine between the slices' cluster subspaces %.2g", sine)
    return ScipyModes(eigenvalues=lam, vectors=phi, complete_to=complete_to, sturm_points=points, slices=records,
                      overlap_sine=float(sine))


def grid_shapes_from_a_set(vectors: np.ndarray, dofs: np.ndarray, grid_ids: np.ndarray, grid_xyz: np.ndarray,
                           rigid_links: np.ndarray | None) -> np.ndarray:
    """Mode shapes on every grid (n_modes, n_grids, 6) [m, rad] in basic from A-set vectors.

    DOFs outside the A-set are zero (SPC'd and AUTOSPC'd DOFs), except the grids that depend on another by an
    RBE2 with all six components, which move rigidly with their independent grid:
    ``u_dep = u_ind + θ_ind × (x_dep − x_ind)``, ``θ_dep = θ_ind`` (MYSTRAN's G-set recovery).

    Parameters
    ----------
    vectors : (n_modes, n_dof)
    dofs : (n_dof, 2) int
        ``(grid id, component 1…6)`` of each A-set DOF, global = basic (grids with CD = 0).
    grid_ids : (n_grids,) int, ascending
    grid_xyz : (n_grids, 3) [m]
    rigid_links : (k, 2) int or None
        ``(dependent grid, independent grid)`` with chains followed to the root
        (:func:`~activemirror.fem_import.reduction.nastran.rbe2_links`).

    Raises
    ------
    SolverRunError
        An A-set DOF that is a SPOINT or on a grid not in ``grid_ids``.
    """
    dofs = np.asarray(dofs, dtype=np.int64)
    gi = np.searchsorted(grid_ids, dofs[:, 0])
    bad = (gi >= grid_ids.size) | (grid_ids[np.minimum(gi, grid_ids.size - 1)] != dofs[:, 0]) | (dofs[:, 1] < 1)
    if bad.any():
        raise ScipyEigenError(f"A-set DOFs {dofs[bad][:5].tolist()} are not grid components of the model (SPOINTs "
                             "or unknown grids): the G-set recovery handles grids only")
    out = np.zeros((vectors.shape[0], grid_ids.size, 6))
    out[:, gi, dofs[:, 1] - 1] = vectors
    if rigid_links is not None and np.size(rigid_links):
        links = np.asarray(rigid_links, dtype=np.int64).reshape(-1, 2)
        dep, ind = np.searchsorted(grid_ids, links[:, 0]), np.searchsorted(grid_ids, links[:, 1])
        r = grid_xyz[dep] - grid_xyz[ind]
        theta = out[:, ind, 3:]
        out[:, dep, :3] = out[:, ind, :3] + np.cross(theta, r[None, :, :])
        out[:, dep, 3:] = theta
    return out
