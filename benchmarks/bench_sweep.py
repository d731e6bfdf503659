"""Sweep throughput on Dask (sweep issue), measured side by side in one run: the same design of closed-loop
step responses on the coarse reference model run on a LocalCluster of 1 worker and of 2 workers; prints one table
with both (wall time, points per minute, CPU time and CPU per point, machine load), then the speed-up, the
scaling efficiency (speed-up / workers) and the CPU-per-point ratio (the parallel overhead, which the load on a
shared machine does not distort the way it distorts the wall times).

Each sweep goes to a fresh folder (nothing resumed); the cluster start is outside the timed part, the model
load inside each worker is inside it (it is part of what a sweep costs).

Usage: python benchmarks/bench_sweep.py [--points 6] [--steps 2] [--model-dir DIR]
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from dask.distributed import Client, LocalCluster

from activemirror.fem_import.reference import build_reference_model
from activemirror.studies.sweep import run_sweep, sweep_from_dict


def _cpu_s(client) -> float:
    """CPU seconds of this process plus every worker process so far."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    return own.ru_utime + own.ru_stime + sum(client.run(time.process_time).values())


def _design(model_path: Path, points: int, steps: int, tag: str):
    values = [round(0.1 + 0.8 * i / max(points - 1, 1), 6) for i in range(points)]
    return sweep_from_dict({"name": f"bench_{tag}",
                            "study": {"name": "bench", "model": {"path": str(model_path)},
                                      "history": {"kind": "step", "steps": steps}, "output": {"decimate": 20}},
                            "design": {"parameters": {"controller.delay_fraction": values}}}, source="bench")


def time_sweep(model_path: Path, workers: int, points: int, steps: int, out: Path) -> tuple[float, float]:
    """Wall and CPU seconds of one sweep of ``points`` points on a LocalCluster of ``workers`` processes."""
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    try:
        client.wait_for_workers(workers)
        sweep = _design(model_path, points, steps, f"{workers}w")
        cpu0, t0 = _cpu_s(client), time.perf_counter()
        summary = run_sweep(sweep, out, client=client, progress=False)
        wall, cpu = time.perf_counter() - t0, _cpu_s(client) - cpu0
        if summary.done != points:
            raise RuntimeError(f"{summary.failed} of {points} points failed: {summary.table}")
    finally:
        client.close()
        cluster.close()
    return wall, cpu


def _table(points: int, rows: dict[int, tuple[float, float, float]]) -> list[str]:
    """Side-by-side lines: per worker count wall, points/min, CPU, CPU per point and load; then the ratios."""
    lines = ["| workers | wall [s] | points/min | CPU [s] (client + workers) | CPU per point [s] | load (1 min) |",
             "|---|---|---|---|---|---|"]
    for workers, (wall, cpu, load) in rows.items():
        lines.append(f"| {workers} | {wall:.1f} | {60 * points / wall:.2f} | {cpu:.1f} | {cpu / points:.2f} | "
                     f"{load:.2f} |")
    (w1, c1, _), (w2, c2, _) = rows[1], rows[2]
    speedup = w1 / w2
    lines += ["", f"speed-up 2 vs 1 worker (wall): {speedup:.2f}x, scaling efficiency {speedup / 2:.0%} "
              "(speed-up / workers)",
              f"CPU per point 2 vs 1 worker: {c2 / c1:.2f}x (parallel overhead; 1.00 = none)"]
    if max(r[2] for r in rows.values()) > (os.cpu_count() or 1):
        lines.append(f"load above the {os.cpu_count()} cores: the wall-time numbers (points/min, speed-up, "
                     "efficiency) are indicative only; the CPU columns are not affected by the load")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=6)
    ap.add_argument("--steps", type=int, default=2, help="command steps of 0.5 s per point")
    ap.add_argument("--model-dir", type=Path, default=None, help="folder for the coarse reference model")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        model_dir = args.model_dir or Path(tmp) / "model-coarse"
        model = build_reference_model("coarse", out_dir=model_dir, figures=False)
        print(f"sweep of {args.points} points x {args.steps} command steps (0.5 s each) on the coarse model, "
              f"{os.cpu_count()} cores; load before: {os.getloadavg()[0]:.2f}")
        rows = {}
        for workers in (1, 2):
            wall, cpu = time_sweep(model, workers, args.points, args.steps, Path(tmp) / f"sweep{workers}")
            rows[workers] = (wall, cpu, os.getloadavg()[0])
        print("\n".join(_table(args.points, rows)))


if __name__ == "__main__":
    main()
