"""MYSTRAN CPU time per eigen-slice of the standard reference model: roots per slice, and two slices at once.

One shifted Lanczos run (EIGRL N with SIGMA) of the standard deck per setting, all at the same shift, timed by
MYSTRAN's own CPU total, in one invocation so that the ratios do not depend on another time's machine load:

* ``n`` roots alone for each ``--roots`` value: CPU seconds per root (the slice planner keeps about 0.62 n new
  roots per slice, whatever n, so the cheapest CPU per root is the best n);
* two slices of ``--pair`` roots at two shifts at once (one process each, as ``sliced_modes`` with
  ``workers=2`` runs them), against the same slice alone: the slowdown from sharing the machine.

Runs go to a temporary folder, never to the cache. Usage:
``python benchmarks/bench_eigen_slices.py [--roots 80 100 150] [--pair 100] [--shift-hz 500]``.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import threading
import time
from pathlib import Path

from activemirror.fem_import.reference.deck import build_deck, modal_deck_text
from activemirror.fem_import.reference.eigen import mystran_cpu_s
from activemirror.fem_import.reference.params import reference_params


def _run(text: str, folder: Path, name: str) -> tuple[float, float]:
    """(CPU, wall) [s] of one uncached MYSTRAN run in its own cache folder."""
    from activemirror.fem_import.mystran import run_mystran  # noqa: PLC0415

    t0 = time.perf_counter()
    run = run_mystran(text, name=name, cache=False, cache_dir=folder, timeout_s=1800.0)
    return mystran_cpu_s(run), time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--roots", type=int, nargs="+", default=[80, 100, 150])
    parser.add_argument("--pair", type=int, default=100)
    parser.add_argument("--shift-hz", type=float, default=500.0)
    args = parser.parse_args()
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
