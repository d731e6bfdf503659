"""Eigen-solutions of the reference model: MYSTRAN SOL 103 slices against scipy on MYSTRAN's A-set, side by side.

Each mode runs its variants in one invocation, so that the ratios compare runs under the same conditions:

* ``side-by-side`` (default): the coarse preset's modes up to ``--cutoff-hz`` both ways, with empty caches (a
  temporary ``ACTIVEMIRROR_CACHE``): MYSTRAN :func:`~activemirror.fem_import.reference.eigen.sliced_modes` (CPU
  from MYSTRAN's totals, plus reading the OP2s) against the SOL 101 run printing KAA/MAA, its F06 parse and
  :func:`~activemirror.fem_import.reference.eigen_scipy.sliced_eigsh` (one worker); the modes found, the
  largest relative eigenvalue difference, the CPU and wall ratios;
* ``roots``: MYSTRAN CPU per root of one shifted Lanczos run of the standard deck for each ``--roots`` value
  (the slice planner keeps a fixed share of n new roots per slice, so the cheapest CPU per root is the best
  n), and two ``--pair`` slices at once against one alone: the slowdown from sharing the machine;
* ``refine``: on a stored A-set (``--matrices``, default the standard stiffened-hinge demo model's
  ``matrices.npz``), one scipy slice against the same slice with the Rayleigh–Ritz refinement and the
  backward-error check of ``sliced_eigsh``, at each ``--shift-hz`` (one BLAS thread).

Runs go to a temporary folder, never to the cache. Usage:
``python benchmarks/bench_eigen_slices.py [side-by-side] [--preset coarse] [--cutoff-hz 300] [--roots 150]`` or
``python benchmarks/bench_eigen_slices.py roots [--roots 80 100 150] [--pair 100] [--shift-hz 500]`` or
``python benchmarks/bench_eigen_slices.py refine [--matrices PATH] [--shift-hz 20 300 800] [--roots 60]``.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import scipy.sparse.linalg as sla
from threadpoolctl import threadpool_limits

import activemirror.fem_import.reference.eigen_scipy as es
from activemirror.fem_import.mystran import run_mystran
from activemirror.fem_import.reduction.matrices import load_matrices
from activemirror.fem_import.reference.build import _a_set_matrices
from activemirror.fem_import.reference.deck import build_deck, modal_deck_text
from activemirror.fem_import.reference.eigen import mystran_cpu_s, mystran_slicer, sliced_modes
from activemirror.fem_import.reference.eigen_scipy import sliced_eigsh
from activemirror.fem_import.reference.params import reference_params


def _run(text: str, folder: Path, name: str) -> tuple[float, float]:
    """(CPU, wall) [s] of one uncached MYSTRAN run in its own cache folder."""
    t0 = time.perf_counter()
    run = run_mystran(text, name=name, cache=False, cache_dir=folder, timeout_s=1800.0)
    return mystran_cpu_s(run), time.perf_counter() - t0


def side_by_side(preset: str, cutoff_hz: float, roots: int) -> None:
    """MYSTRAN slices and scipy to ``cutoff_hz`` on one preset, fresh caches, printed side by side."""
    p = reference_params(preset)
    rd = build_deck(p)
    print(f"{preset} deck, modes to {cutoff_hz:g} Hz, load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory(prefix="bench-eigen-") as tmp:
        os.environ["ACTIVEMIRROR_CACHE"] = tmp
        t0, c0 = time.perf_counter(), time.process_time()
        solve = mystran_slicer(lambda n, sigma: modal_deck_text(rd, n, sigma), name="bench_modes", timeout_s=1800.0)
        joined, slices = sliced_modes(solve, cutoff_hz=cutoff_hz, n_per_slice=roots, max_slices=60, budget_s=1e9)
        my_wall, my_py = time.perf_counter() - t0, time.process_time() - c0
        my_cpu = sum(mystran_cpu_s(sl.run) for sl in slices)
        t0, c0 = time.perf_counter(), time.process_time()
        deck = Path(tmp) / "deck" / "reference_modes.bdf"
        deck.parent.mkdir()
        deck.write_text(modal_deck_text(rd, p.solve.n_modes))
        mats = _a_set_matrices(deck, Path(tmp))
        kaa = next((Path(tmp) / "mystran").glob("reference_modes_kaa-*"))
        kaa_cpu = mystran_cpu_s(SimpleNamespace(folder=kaa))
        c1 = time.process_time()
        res = sliced_eigsh(mats.stiffness, mats.mass, cutoff_hz=cutoff_hz)
        sp_wall, sp_eigen, sp_parse = time.perf_counter() - t0, time.process_time() - c1, c1 - c0
    lam_cut = (2 * math.pi * cutoff_hz) ** 2
    a, b = joined.eigenvalues[joined.eigenvalues <= lam_cut], res.eigenvalues[res.eigenvalues <= lam_cut]
    diff = float(np.max(np.abs(a[6:] - b[6:]) / a[6:])) if a.size == b.size else math.nan
    print(f"{'':22s}{'MYSTRAN slices':>18s}{'scipy':>18s}")
    print(f"{'slices':22s}{len(slices):18d}{len(res.slices):18d}")
    print(f"{'modes <= cut-off':22s}{a.size:18d}{b.size:18d}")
    print(f"{'solver CPU [s]':22s}{my_cpu:18.1f}{kaa_cpu:13.1f} (A-set run)")
    print(f"{'Python CPU [s]':22s}{my_py:18.1f}{sp_parse:13.1f} (parse) + {sp_eigen:.1f} (eigsh)")
    total_my, total_sp = my_cpu + my_py, kaa_cpu + sp_parse + sp_eigen
    print(f"{'total CPU [s]':22s}{total_my:18.1f}{total_sp:18.1f}   ratio {total_my / total_sp:.2f}")
    print(f"{'wall [s]':22s}{my_wall:18.1f}{sp_wall:18.1f}   ratio {my_wall / sp_wall:.2f}")
    print(f"max relative eigenvalue difference (elastic): {diff:.2e}; load average {os.getloadavg()[0]:.2f}")


def refine(matrices: Path, shifts_hz: list[float], roots: int) -> None:
    """CPU of a plain slice and of the refined one (Rayleigh–Ritz + backward errors) at each shift."""
    mats = load_matrices(matrices)
    k, m = mats.stiffness.tocsc(), mats.mass.tocsc()
    print(f"{matrices}: {k.shape[0]} DOFs, {roots} roots per slice, load average {os.getloadavg()[0]:.2f}")
    n = k.shape[0]
    with threadpool_limits(1):
        for hz in shifts_hz:
            sigma = (2.0 * math.pi * hz) ** 2
            c0 = time.process_time()
            lu, _ = es._factor(k, m, sigma)
            op = sla.LinearOperator((n, n), matvec=lu.solve, dtype=float)
            v0 = np.random.default_rng(0).standard_normal(n)
            sla.eigsh(k, k=roots, M=m, sigma=sigma, OPinv=op, v0=v0, tol=es.ARPACK_TOL, mode="normal")
            plain = time.process_time() - c0
            c0 = time.process_time()
            _, _, _, err = es._lanczos(k, m, sigma, roots, 0, None)
            refined = time.process_time() - c0
            print(f"shift {hz:7.1f} Hz: plain {plain:6.2f} s CPU, refined {refined:6.2f} s CPU, ratio "
                  f"{refined / plain:.3f}; largest backward error {err.max():.1e}")
    print(f"load average {os.getloadavg()[0]:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", nargs="?", choices=("side-by-side", "roots", "refine"), default="side-by-side")
    parser.add_argument("--matrices", type=Path,
                        default=Path("results/demo/model-standard-stiffened/matrices.npz"))
    parser.add_argument("--preset", default="coarse")
    parser.add_argument("--cutoff-hz", type=float, default=300.0)
    parser.add_argument("--roots", type=int, nargs="+", default=None)
    parser.add_argument("--pair", type=int, default=100)
    parser.add_argument("--shift-hz", type=float, nargs="+", default=None)
    args = parser.parse_args()
    if args.mode == "refine":
        refine(args.matrices, args.shift_hz or [20.0, 300.0, 800.0], (args.roots or [60])[0])
        return
    args.shift_hz = (args.shift_hz or [500.0])[0]
    if args.mode == "side-by-side":
        side_by_side(args.preset, args.cutoff_hz, (args.roots or [150])[0])
        return
    args.roots = args.roots or [80, 100, 150]
    rd = build_deck(reference_params("standard"))
    sigma = (2.0 * math.pi * args.shift_hz) ** 2
    print(f"standard deck, shift {args.shift_hz:g} Hz, load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory(prefix="bench-eigen-") as tmp:
        folder = Path(tmp)
        alone = {}
        for n in args.roots:
            cpu, wall = _run(modal_deck_text(rd, n, sigma), folder, f"alone{n}")
            alone[n] = cpu
            print(f"{n:4d} roots alone: CPU {cpu:6.1f} s  wall {wall:6.1f} s  CPU/root {cpu / n:.3f} s")
        best = min(alone, key=lambda n: alone[n] / n)
        for n in args.roots:
            print(f"{n:4d} roots: CPU per root / best ({best}) = {alone[n] / n / (alone[best] / best):.2f}")
        texts = [modal_deck_text(rd, args.pair, s) for s in (sigma, 0.6 * sigma)]
        solo, _ = _run(texts[0], folder, "solo")
        out = [None, None]

        def one(k):
            out[k] = _run(texts[k], folder, f"pair{k}")

        threads = [threading.Thread(target=one, args=(k,)) for k in range(2)]
        t0 = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        both = time.perf_counter() - t0
        print(f"pair of {args.pair}: CPU {out[0][0]:.1f} + {out[1][0]:.1f} s in {both:.1f} s wall; same slice alone "
              f"{solo:.1f} s CPU; slowdown of the shared slice {out[0][0] / solo:.2f}, load average "
              f"{os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
