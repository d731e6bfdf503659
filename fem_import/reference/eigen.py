"""Normal modes by spectrum slicing: several MYSTRAN SOL 103 runs with shifted Lanczos, stitched together.

MYSTRAN's Lanczos (ARPACK shift-invert) costs about n·NCV² per restart, so one run for all the modes up to
1000 Hz of the standard mesh (thousands) does not finish in time, and its band form fails on wide bands
(mystran.md §4). Runs of a few hundred roots each, shifted along the spectrum (EIGRL N with SIGMA in field 8,
an eigenvalue in rad²/s²), are cheap; each returns the roots nearest its shift. The slices are placed so that
neighbouring windows overlap; the outer 10 % of each window is dropped (the least certain roots), the rest
are joined at the widest eigenvalue gap inside the overlap, and the modes found twice there are checked to
agree in number and value.

The off-diagonal generalized-mass check of MYSTRAN's eigen-solution takes N²/2 sparse products (most of a
600-root run at 31 k DOF); ``DEBUG,48,1`` skips it (the diagonal, used for the mass normalisation, is kept).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from activemirror.errors import SolverRunError
from activemirror.fem_import.mystran import MystranRun, run_mystran
from activemirror.fem_import.op2 import read_op2_modes
from activemirror.fem_import.results import ModalResult

__all__ = ["SliceRun", "sliced_modes", "mystran_slicer", "SKIP_OFFDIAG_GENMASS"]

logger = logging.getLogger(__name__)

#: MYSTRAN bulk-data line that skips the O(N²) off-diagonal generalized-mass check (subr CALC_GEN_MASS).
SKIP_OFFDIAG_GENMASS = "DEBUG         48       1"
#: The next shift lies this fraction of the expected half-window above the joined top (< 1: overlap).
_ADVANCE = 0.7


@dataclass(frozen=True)
class SliceRun:
    """One shifted Lanczos run.

    Attributes
    ----------
    sigma : float
        Shift [rad²/s²].
    n_roots : int
    lowest_hz, highest_hz : float
        Frequency window found [Hz].
    run : MystranRun or None
    """

    sigma: float
    n_roots: int
    lowest_hz: float
    highest_hz: float
    run: MystranRun | None


def _hz(lam):
    return np.sqrt(np.abs(lam)) / (2.0 * math.pi)


def _join(kept: ModalResult | None, new: ModalResult, source: str) -> ModalResult:
    """Append the modes of ``new`` above the widest gap of the overlap with ``kept``."""
    if kept is None:
        return new
    lo_new = float(new.eigenvalues.min())
    hi_old = float(kept.eigenvalues.max())
    if lo_new >= hi_old:
        raise SolverRunError(f"{source}: slice windows do not overlap ({_hz(hi_old):.2f} Hz < {_hz(lo_new):.2f} Hz); "
                             "modes may be missing between them")
    both = np.sort(np.concatenate([kept.eigenvalues[kept.eigenvalues >= lo_new], new.eigenvalues[new.eigenvalues <= hi_old]]))
    gaps = np.diff(both)
    cut = float(0.5 * (both[np.argmax(gaps)] + both[np.argmax(gaps) + 1])) if gaps.size else 0.5 * (lo_new + hi_old)
    old_in = np.sort(kept.eigenvalues[(kept.eigenvalues >= lo_new) & (kept.eigenvalues <= cut)])
    new_in = np.sort(new.eigenvalues[(new.eigenvalues >= lo_new) & (new.eigenvalues <= cut)])
    if old_in.size != new_in.size or not np.allclose(old_in, new_in, rtol=1e-4, atol=1e-6):
        raise SolverRunError(f"{source}: the overlapping slices disagree below the join at {_hz(cut):.2f} Hz "
                             f"({old_in.size} vs {new_in.size} roots)")
    keep_old = kept.eigenvalues <= cut
    take_new = new.eigenvalues > cut
    return ModalResult(
        eigenvalues=np.concatenate([kept.eigenvalues[keep_old], new.eigenvalues[take_new]]),
        point_ids=kept.point_ids, point_types=kept.point_types,
        shapes=np.concatenate([kept.shapes[keep_old], new.shapes[take_new]]),
        normalization=kept.normalization, generalized_mass=None, frame=kept.frame, source=kept.source)


def _sorted(result: ModalResult) -> ModalResult:
    order = np.argsort(result.eigenvalues, kind="stable")
    return ModalResult(eigenvalues=np.asarray(result.eigenvalues, dtype=float)[order], point_ids=result.point_ids,
                       point_types=result.point_types, shapes=result.shapes[order],
                       normalization=result.normalization, generalized_mass=None, frame=result.frame,
                       source=result.source)


def _trusted(result: ModalResult, sigma: float | None, edge: float = 0.1) -> ModalResult:
    """Drop the roots in the outer ``edge`` fraction of a slice's window |λ − σ| ≤ d: ARPACK's outermost
    Ritz values are the least certain to be complete (a near pair can straddle the window edge)."""
    lam = result.eigenvalues
    if sigma is None:
        keep = lam <= lam[-1] - edge * (lam[-1] - lam[0])
    else:
        d = float(np.max(np.abs(lam - sigma)))
        keep = np.abs(lam - sigma) <= (1.0 - edge) * d
    return ModalResult(eigenvalues=lam[keep], point_ids=result.point_ids, point_types=result.point_types,
                       shapes=result.shapes[keep], normalization=result.normalization, generalized_mass=None,
                       frame=result.frame, source=result.source)


def mystran_slicer(deck_for, *, name: str, timeout_s: float):
    """A slice solver for :func:`sliced_modes` that runs MYSTRAN on ``deck_for(n_roots, sigma)``.

    Returns a callable ``(n_roots, sigma, index) -> (ModalResult, MystranRun)``.
    """
    def solve(n_roots: int, sigma: float | None, index: int):
        run = run_mystran(deck_for(n_roots, sigma), name=f"{name}_s{index}", timeout_s=timeout_s)
        return read_op2_modes(run.op2), run

    return solve


def sliced_modes(solve, *, cutoff_hz: float, n_per_slice: int, max_slices: int,
                 budget_s: float) -> tuple[ModalResult, list[SliceRun]]:
    """All modes up to ``cutoff_hz`` (or as far as ``max_slices``/``budget_s`` allow) from shifted runs.

    Parameters
    ----------
    solve : callable (n_roots, sigma, index) -> (ModalResult, run)
        Solves one slice: the ``n_roots`` eigenpairs nearest ``sigma`` [rad²/s²] (None: σ = −1, the lowest),
        e.g. :func:`mystran_slicer`; ``run`` may carry ``wall_s`` and ``from_cache``.
    cutoff_hz : float
        Stop once the joined modes reach this frequency [Hz].
    n_per_slice : int
        Roots per run.
    max_slices : int
    budget_s : float
        Planned solver time [s]: exceeding it only logs a warning (the result must not depend on timing).

    Returns
    -------
    ModalResult
        Sorted, mass-normalised modes of all slices joined.
    list of SliceRun
    """
    kept: ModalResult | None = None
    runs: list[SliceRun] = []
    spent = 0.0
    lam_cut = (2.0 * math.pi * cutoff_hz) ** 2
    pending: list[float | None] = [None]
    parked: ModalResult | None = None
    while pending and len(runs) < max_slices:
        sigma = pending.pop(0)
        t0 = time.perf_counter()
        raw, run = solve(n_per_slice, sigma, len(runs))
        spent += 0.0 if getattr(run, "from_cache", False) else time.perf_counter() - t0
        result = _trusted(_sorted(raw), sigma)
        lam = result.eigenvalues
        runs.append(SliceRun(sigma if sigma is not None else -1.0, n_per_slice, float(_hz(lam[0])),
                             float(_hz(lam[-1])), run))
        logger.info("slice %d (sigma %.4g rad²/s²): %d roots kept, %.2f … %.2f Hz (%.0f s)", len(runs) - 1,
                    runs[-1].sigma, lam.size, runs[-1].lowest_hz, runs[-1].highest_hz, getattr(run, "wall_s", 0.0))
        if kept is not None and lam[0] >= kept.eigenvalues.max():
            # the window fell short of the previous one: fill the gap first, then retry this slice's range
            pending = [0.5 * (float(kept.eigenvalues.max()) + float(lam[0]))]
            parked = result
            continue
        kept = _join(kept, result, result.source)
        if parked is not None:
            if parked.eigenvalues[0] >= kept.eigenvalues.max():
                pending = [0.5 * (float(kept.eigenvalues.max()) + float(parked.eigenvalues[0]))]
                continue
            kept, parked = _join(kept, parked, parked.source), None
        top = float(kept.eigenvalues.max())
        if top >= lam_cut:
            break
        # The slice count alone ends the search (max_slices): a wall-clock budget would make the kept modes
        # depend on machine load and on which slices the cache already held.
        upper = lam[lam >= 0.5 * (lam[0] + lam[-1])]  # the density grows with frequency: use the upper half
        density = (upper.size - 1) / max(float(upper[-1] - upper[0]), 1e-12)  # roots per rad²/s²
        pending = [top + _ADVANCE * 0.5 * n_per_slice / density]
    if kept is None:
        raise SolverRunError(f"no eigen-solution was run (max_slices = {max_slices})")
    if spent > budget_s:
        logger.warning("the eigen-solution took %.0f s of solver time, more than the %.0f s planned", spent, budget_s)
    return kept, runs
