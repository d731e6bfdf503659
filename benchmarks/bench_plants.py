"""Real-time factor of every plant in the same closed loop (issue 7's benchmark), coarse and standard models.

The closed loop of the main job (Table 2 at 4000 Hz, Table 1 attitude loop, noise and quantization on, a 1 µm
step on all actuators) through :func:`activemirror.studies.runner.run_closed_loop` on: the modal engine (fused
compiled loop), the Exudyn Guyan path and the Exudyn FFRF system, each built by
:mod:`activemirror.studies.plants` (reductions cached). Printed per plant: wall and CPU time per simulated
second (> 1 = slower than real time) and the ratio to the modal engine, all measured in this one run; the
load average is printed because the machine is shared.

Usage::

    python benchmarks/bench_plants.py --model-dir results/demo/model-standard --model-dir /tmp/coarse-model

A model folder is one written by ``activemirror model build`` (read only). The FFRF run is short (default
0.05 s simulated, its first Jacobian included): with the interface-reduced bodies that
``structure_from_reference`` builds by default it costs about 30–55 CPU s per simulated second (measured at
load 13–18; the unreduced Craig–Bampton bodies about 420–480).
"""

from __future__ import annotations

import argparse
import logging
import os
import time
from pathlib import Path


def _run(kind, fe, model_dir, duration_s):
    from activemirror.studies import plants
    from activemirror.studies.config import ControllerConfig, HistoryConfig, ReductionConfig
    from activemirror.studies.demo import with_shaping
    from activemirror.studies.runner import run_closed_loop
    from activemirror.studies.study import make_controllers, make_history, make_plant

    history = make_history(HistoryConfig(kind="step", amplitude_m=1e-6, steps=1, step_s=duration_s), fe)
    mirror, attitude = make_controllers(ControllerConfig(), fe, duration_s)
    mirror = with_shaping(mirror, 2.0 / duration_s)
    t0 = time.perf_counter()
    if kind == "modal":
        plant = make_plant("modal", fe, ReductionConfig(), Path("."))
    else:
        plant = plants.exudyn_plant(kind, fe, model_dir, control_dt_s=mirror.dt, delay_fraction=0.5)
    build = time.perf_counter() - t0
    w, c = time.perf_counter(), time.process_time()
    run_closed_loop(plant, mirror, history, attitude=attitude, progress=False)
    return build, (time.perf_counter() - w) / duration_s, (time.process_time() - c) / duration_s


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model-dir", type=Path, action="append", required=True, help="built reference model")
    parser.add_argument("--duration", type=float, default=0.5, help="simulated time, modal and Guyan [s]")
    parser.add_argument("--ffrf-duration", type=float, default=0.05,
                        help="simulated time, FFRF [s] (includes its first Jacobian, ~5 s CPU on the reference)")
    parser.add_argument("--plants", default="modal,guyan,exudyn")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    from activemirror.fem_import.model import load_femodel

    print(f"load average at start: {os.getloadavg()[0]:.2f} (2-core machine; CPU time is the steadier figure)")
    for folder in args.model_dir:
        fe = load_femodel(folder / "femodel.h5")
        print(f"\n{fe.name} ({folder}): {fe.modes.frequencies_hz.size} FE modes")
        base = None
        for kind in args.plants.split(","):
            duration = args.ffrf_duration if kind == "exudyn" else args.duration
            try:
                build, wall, cpu = _run(kind, fe, folder, duration)
            except Exception as err:  # noqa: BLE001 (a benchmark reports what fails and goes on)
                print(f"  {kind:7s}: not run ({type(err).__name__}: {err})")
                continue
            if kind == "modal":
                base = (wall, cpu)
            ratio = "" if base is None else f"  ×{wall / base[0]:.0f} wall, ×{cpu / base[1]:.0f} CPU vs modal"
            print(f"  {kind:7s}: {duration:g} s simulated, wall/sim {wall:8.2f}, CPU/sim {cpu:8.2f} "
                  f"(plant built in {build:.1f} s){ratio}")
    print(f"\nload average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
