"""Sweep throughput on Dask (sweep issue), measured side by side in one run: the same design of closed-loop
step responses on the coarse reference model run on a LocalCluster of 1 worker and of 2 workers; prints points
per minute, the speed-up and the scaling efficiency (speed-up / workers), with CPU time and the machine load.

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
    from dask.distributed import Client, LocalCluster  # noqa: PLC0415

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
        results = {}
        for workers in (1, 2):
            wall, cpu = time_sweep(model, workers, args.points, args.steps, Path(tmp) / f"sweep{workers}")
            results[workers] = wall
            print(f"{workers} worker(s): {wall:7.1f} s wall, {60 * args.points / wall:6.2f} points/min, "
                  f"{cpu:7.1f} s CPU (client + workers); load {os.getloadavg()[0]:.2f}")
        speedup = results[1] / results[2]
        print(f"speed-up 2 vs 1 worker: {speedup:.2f}x, scaling efficiency {speedup / 2:.0%}")


if __name__ == "__main__":
    main()
