"""Normal modes by spectrum slicing: several MYSTRAN SOL 103 runs with shifted Lanczos, stitched together.

MYSTRAN's Lanczos (ARPACK shift-invert) costs about n·NCV² per restart, so one run for all the modes up to
1000 Hz of the standard mesh (thousands) does not finish in time, and its band form fails on wide bands
(mystran.md §4). Runs of about a hundred roots each, shifted along the spectrum (EIGRL N with SIGMA in field
8, an eigenvalue in rad²/s²), are cheap; each returns the roots nearest its shift. The slices are placed so
that neighbouring windows overlap; the outer 10 % of each window is dropped (the least certain roots), the
rest are joined at the widest eigenvalue gap inside the overlap, and the modes found twice there are checked
to agree in number and value.

MYSTRAN is single-threaded, so ``workers`` slices run at once (one process each), in **rounds**: the shifts
of a round are planned from the slices of the earlier rounds only, and a round's results are taken in the
order of its plan, never in the order they finish. The slices run, and so the modes kept, depend on the
inputs alone, not on timing or on which runs the cache already holds. A round first fills the gaps left
between windows (a window that fell short of its neighbour), then advances beyond the highest window with
shifts predicted from the eigenvalue density of that window.

The off-diagonal generalized-mass check of MYSTRAN's eigen-solution takes N²/2 sparse products (most of a
long run on the standard mesh); ``DEBUG,48,1`` skips it (the diagonal, used for the mass normalisation, stays).
"""

from __future__ import annotations

import logging
import math
import re
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np

from activemirror.errors import SolverRunError
from activemirror.fem_import.mystran import MystranRun, run_mystran
from activemirror.fem_import.op2 import read_op2_modes
from activemirror.fem_import.results import ModalResult

__all__ = ["SliceRun", "sliced_modes", "mystran_slicer", "mystran_cpu_s", "SKIP_OFFDIAG_GENMASS"]

logger = logging.getLogger(__name__)

#: MYSTRAN bulk-data line that skips the O(N²) off-diagonal generalized-mass check (subr CALC_GEN_MASS).
SKIP_OFFDIAG_GENMASS = "DEBUG         48       1"
#: Fraction of a window's half-width |λ − σ| ≤ d dropped at each edge (:func:`_trusted`).
_EDGE = 0.1
#: The next shift lies this fraction of the expected half-window above the highest window's top (< 1 − _EDGE:
#: the trusted windows overlap by (1 − _EDGE − _ADVANCE) half-windows).
_ADVANCE = 0.7
#: Roots closer than this (relative) form one cluster: it covers the same root from two slices (float32 OP2
#: eigenvalues) and the near-double roots of the petals.
_CLUSTER_RTOL = 1e-5
_CPU_LINE = re.compile(r"Total CPU time\s*=\s*([0-9.Ee+\-]+)\s*seconds")


@dataclass(frozen=True)
class SliceRun:
    """One shifted Lanczos run.

    Attributes
    ----------
    sigma : float
        Shift [rad²/s²].
    n_roots : int
    lowest_hz, highest_hz : float
        Trusted frequency window [Hz].
    run : MystranRun or None
    round : int
        Scheduling round (slices of one round ran concurrently).
    cpu_s : float
        Solver CPU time [s] (MYSTRAN's own total; of the original run when cached; NaN when unknown).
    wall_s : float
        Solver wall time [s] (of the original run when cached; NaN when unknown).
    """

    sigma: float
    n_roots: int
    lowest_hz: float
    highest_hz: float
    run: MystranRun | None
    round: int = 0
    cpu_s: float = math.nan
    wall_s: float = math.nan


def _hz(lam):
    return np.sqrt(np.abs(lam)) / (2.0 * math.pi)


def _lo(result: ModalResult) -> float:
    return float(result.eigenvalues[0])


def _hi(result: ModalResult) -> float:
    return float(result.eigenvalues[-1])


def _agree(old: np.ndarray, new: np.ndarray) -> bool:
    return old.size == new.size and bool(np.allclose(np.sort(old), np.sort(new), rtol=1e-4, atol=1e-6))


def _clear_gap_mids(values: np.ndarray) -> np.ndarray:
    """Midpoints of the gaps of sorted ``values`` wider than _CLUSTER_RTOL·|λ|: boundaries that no copy of a
    root found twice (float32 eigenvalues from different shifts) can straddle."""
    gaps = np.diff(values)
    clear = gaps > _CLUSTER_RTOL * np.maximum(np.abs(values[1:]), 1.0)
    return 0.5 * (values[:-1] + values[1:])[clear]


def _compare(kept: ModalResult, new: ModalResult, lower: float, upper: float, what: str) -> None:
    old_in = kept.eigenvalues[(kept.eigenvalues > lower) & (kept.eigenvalues <= upper)]
    new_in = new.eigenvalues[(new.eigenvalues > lower) & (new.eigenvalues <= upper)]
    if not _agree(old_in, new_in):
        raise SolverRunError(f"{new.source}: {what} ({old_in.size} vs {new_in.size} roots in "
                             f"{_hz(lower):.2f} … {_hz(upper):.2f} Hz)")


def _join(kept: ModalResult, new: ModalResult) -> ModalResult:
    """Join the trusted window ``new`` onto ``kept`` (contiguous from the lowest root) above the widest gap of
    their overlap; a window inside ``kept`` only has its roots checked. Both are sorted.

    The roots found twice are compared between two clear gaps: the lowest one above ``new``'s lowest root
    (a near-double root may have only one member inside ``new``'s window) and the join (or, for a window
    inside ``kept``, the highest clear gap below its highest root)."""
    lo_new, hi_new, hi_old = _lo(new), _hi(new), _hi(kept)
    if lo_new >= hi_old:
        raise SolverRunError(f"{new.source}: slice windows do not overlap ({_hz(hi_old):.2f} Hz < "
                             f"{_hz(lo_new):.2f} Hz); modes may be missing between them")
    margin = _CLUSTER_RTOL * max(abs(lo_new), 1.0)
    top = min(hi_new, hi_old)
    both = np.sort(np.concatenate([kept.eigenvalues[(kept.eigenvalues >= lo_new - margin)
                                                    & (kept.eigenvalues <= top + margin)],
                                   new.eigenvalues[new.eigenvalues <= top + margin]]))
    mids = _clear_gap_mids(both)
    if hi_new <= hi_old:
        if mids.size >= 2:
            _compare(kept, new, float(mids[0]), float(mids[-1]), "the slice disagrees with the joined modes")
        return kept
    gaps = np.diff(both)
    cut = float(0.5 * (both[np.argmax(gaps)] + both[np.argmax(gaps) + 1])) if gaps.size else 0.5 * (lo_new + hi_old)
    if mids.size and mids[0] < cut:
        _compare(kept, new, float(mids[0]), cut, "the overlapping slices disagree below the join")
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


def _trusted(result: ModalResult, sigma: float | None, edge: float = _EDGE) -> ModalResult:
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


def _absorb(kept: ModalResult | None, parked: list[ModalResult]) -> tuple[ModalResult, list[ModalResult]]:
    """Join every parked window that overlaps the contiguous ``kept`` (lowest window first); return the new
    ``kept`` and the windows still above a gap."""
    parked = sorted(parked, key=_lo)
    if kept is None:
        kept, parked = parked[0], parked[1:]
    while parked and _lo(parked[0]) < _hi(kept):
        kept = _join(kept, parked.pop(0))
    return kept, parked


def _covered(kept: ModalResult, parked: list[ModalResult]) -> list[tuple[float, float]]:
    """Eigenvalue intervals [lowest, highest root] known complete, overlapping windows merged, ascending."""
    spans = [(_lo(kept), _hi(kept))]
    for w in parked:  # sorted by lowest root, all above kept
        if _lo(w) < spans[-1][1]:
            spans[-1] = (spans[-1][0], max(spans[-1][1], _hi(w)))
        else:
            spans.append((_lo(w), _hi(w)))
    return spans


def _half_window(window: ModalResult, n_roots: int) -> float:
    """Expected half-width [rad²/s²] of an ``n_roots`` window just above ``window``, from the root density of
    its upper half (the density of this spectrum falls with λ above the lowest modes, so this is on the
    short side: more overlap, not a gap)."""
    lam = window.eigenvalues
    upper = lam[lam >= 0.5 * (lam[0] + lam[-1])]
    density = max(upper.size - 1, 1) / max(float(upper[-1] - upper[0]), 1e-12)  # roots per rad²/s²
    return 0.5 * n_roots / density


def _plan(kept: ModalResult, parked: list[ModalResult], top_window: ModalResult, *, n_roots: int, slots: int,
          lam_cut: float) -> list[float]:
    """Shifts of the next round: the midpoints of the gaps between known windows first, then shifts above the
    highest window, each trusted window expected to overlap the previous one, until one is expected to pass
    the cut-off."""
    spans = _covered(kept, parked)
    shifts = [0.5 * (a[1] + b[0]) for a, b in zip(spans[:-1], spans[1:], strict=True)][:slots]
    top = spans[-1][1]
    hw = _half_window(top_window, n_roots)
    while top < lam_cut and len(shifts) < slots:
        shifts.append(top + _ADVANCE * hw)
        top = shifts[-1] + (1.0 - _EDGE) * hw
    return shifts


def _solve_round(solve, n_roots: int, shifts: list, first_index: int, pool: ThreadPoolExecutor | None) -> list:
    """Results of one round in the order of ``shifts`` (not of completion), each with its wall time [s]."""
    def one(k):
        t0 = time.perf_counter()
        raw, run = solve(n_roots, shifts[k], first_index + k)
        return raw, run, time.perf_counter() - t0

    if pool is None or len(shifts) == 1:
        return [one(k) for k in range(len(shifts))]
    return list(pool.map(one, range(len(shifts))))


def mystran_cpu_s(run: MystranRun | None) -> float:
    """MYSTRAN's own total CPU time of a run [s] (its standard output's last line; NaN when not found)."""
    if run is None:
        return math.nan
    stdout = run.folder / "mystran.stdout"
    if not stdout.is_file():
        return math.nan
    found = _CPU_LINE.findall(stdout.read_text(errors="replace"))
    return float(found[-1]) if found else math.nan


def mystran_slicer(deck_for, *, name: str, timeout_s: float):
    """A slice solver for :func:`sliced_modes` that runs MYSTRAN on ``deck_for(n_roots, sigma)``.

    Returns a callable ``(n_roots, sigma, index) -> (ModalResult, MystranRun)``, safe to call from several
    threads at once: ``deck_for`` runs under a lock (the reference deck writer edits one shared BDF model
    while it writes a deck), the solver runs do not (each slice has its own deck, hence its own run folder).
    """
    lock = threading.Lock()

    def solve(n_roots: int, sigma: float | None, index: int):
        with lock:
            text = deck_for(n_roots, sigma)
        run = run_mystran(text, name=f"{name}_s{index}", timeout_s=timeout_s)
        return read_op2_modes(run.op2), run

    return solve


def _slice_record(sigma, n_roots, window, run, round_index, elapsed_s) -> SliceRun:
    wall = getattr(run, "wall_s", math.nan) if run is not None else elapsed_s
    return SliceRun(sigma if sigma is not None else -1.0, n_roots, float(_hz(_lo(window))), float(_hz(_hi(window))),
                    run, round_index, mystran_cpu_s(run) if isinstance(run, MystranRun) else math.nan, float(wall))


def sliced_modes(solve, *, cutoff_hz: float, n_per_slice: int, max_slices: int, budget_s: float,
                 workers: int = 1) -> tuple[ModalResult, list[SliceRun]]:
    """All modes up to ``cutoff_hz`` (or as far as ``max_slices`` allows) from shifted runs.

    Parameters
    ----------
    solve : callable (n_roots, sigma, index) -> (ModalResult, run)
        Solves one slice: the ``n_roots`` eigenpairs nearest ``sigma`` [rad²/s²] (None: σ = −1, the lowest),
        e.g. :func:`mystran_slicer`; ``run`` may carry ``wall_s`` and ``from_cache``. Called from ``workers``
        threads at once when ``workers`` > 1.
    cutoff_hz : float
        Stop once the joined modes reach this frequency [Hz].
    n_per_slice : int
        Roots per run.
    max_slices : int
    budget_s : float
        Planned solver CPU time [s]: exceeding it only logs a warning (the result must not depend on timing).
    workers : int
        Slices per round, run concurrently. The slices (and so the result) depend on it, not on timing.

    Returns
    -------
    ModalResult
        Sorted, mass-normalised modes of all slices joined.
    list of SliceRun
        In the order the slices were planned (their ``index``).
    """
    if workers < 1 or max_slices < 1:
        raise SolverRunError(f"sliced_modes needs workers >= 1 and max_slices >= 1 (got {workers}, {max_slices})")
    lam_cut = (2.0 * math.pi * cutoff_hz) ** 2
    runs: list[SliceRun] = []
    kept, parked, top_window = None, [], None
    shifts: list[float | None] = [None]
    with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="eigen-slice") if workers > 1 else nullcontext() as pool:
        while shifts:
            round_index = runs[-1].round + 1 if runs else 0
            for sigma, (raw, run, elapsed) in zip(shifts, _solve_round(solve, n_per_slice, shifts, len(runs), pool),
                                                  strict=True):
                window = _trusted(_sorted(raw), sigma)
                runs.append(_slice_record(sigma, n_per_slice, window, run, round_index, elapsed))
                logger.info("slice %d (round %d, sigma %.4g rad²/s²): %d roots kept, %.2f … %.2f Hz (%.0f s)",
                            len(runs) - 1, round_index, runs[-1].sigma, window.eigenvalues.size, runs[-1].lowest_hz,
                            runs[-1].highest_hz, runs[-1].wall_s)
                parked.append(window)
                if top_window is None or _hi(window) > _hi(top_window):
                    top_window = window
            kept, parked = _absorb(kept, parked)
            slots = min(workers, max_slices - len(runs))
            # The slice count alone ends the search (max_slices): a wall-clock budget would make the kept modes
            # depend on machine load and on which slices the cache already held.
            if _hi(kept) >= lam_cut or slots <= 0:
                break
            shifts = _plan(kept, parked, top_window, n_roots=n_per_slice, slots=slots, lam_cut=lam_cut)
    cpu = float(np.nansum([r.cpu_s for r in runs if not getattr(r.run, "from_cache", False)]))
    if cpu > budget_s:
        logger.warning("the eigen-solution took %.0f s of solver CPU time, more than the %.0f s planned", cpu, budget_s)
    return kept, runs
