"""Closed-loop speed on the linear modal engine, measured side by side in one run.

For each model, the full chain (Table 2 4 kHz mirror controller with noise, 16-bit converters, saturation,
delay split and compensation; Table 1 attitude loop at 4 Hz; 186 actuators; recorder decimating by 8) runs

* **fused**: ``run_closed_loop`` with the compiled fused loop (:mod:`activemirror.studies.engine.fast_loop`);
* **generic**: the same objects, sample by sample in Python (``fused=False``);
* **dense**: the generic loop on a naive dense state-space plant ``x ← A_d x + B_d u``, ``y = C x + D u``
  (two products per sample for the delay split; A_d, B_d from
  :func:`~activemirror.studies.engine.modal_engine.dense_from_modal`).

Each is reported as wall and CPU time per simulated time (the inverse: the real-time factor), with the ratios
against the fused loop; the numba compile time (empty cache, in a subprocess) and the cache load are printed
apart, the set-up (transition coefficients, dense matrices) is excluded.

Models: a random 500-mode model of the reference size (as bench_modal_engine), and the standard reference model
(``--standard FEMODEL_H5``, read only) cut at its first 500 modes and with its full mode count.

Usage: python benchmarks/bench_closed_loop.py [--standard FEMODEL_H5] [--seconds 4] [--generic-seconds 1]
       [--dense-seconds 0.05] [--skip-full]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from bench_modal_engine import synthetic_model

from activemirror.control.attitude import AttitudeController
from activemirror.control.mirror import MirrorController
from activemirror.control.presets import reference_groups, table1, table2
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.plant import Measurement
from activemirror.studies.engine import histories
from activemirror.studies.engine.modal_engine import ModalEngine, dense_from_modal
from activemirror.studies.engine.recorder import Recorder
from activemirror.studies.engine.runner import run_closed_loop
from activemirror.studies.engine.warmup import compile_kernel

PRESET = table2(4000)
DT, TAU = PRESET.dt_s, PRESET.config.delay.fraction * PRESET.dt_s


class DensePlant:
    """The naive dense loop: x ← A_d(τ) x + B_d(τ) u_held, then x ← A_d(dt−τ) x + B_d(dt−τ) u."""

    def __init__(self, engine: ModalEngine):
        self.engine = engine
        self.n_actuators, self.n_los = engine.n_actuators, engine.n_los
        self.a1, self.b1 = dense_from_modal(engine, TAU)
        self.a2, self.b2 = dense_from_modal(engine, DT - TAU)
        model, n = engine.model, engine.model.omega.size
        self.c = np.hstack([model.C_q, np.zeros_like(model.C_q)])
        self.d = model.D
        att = model.outputs.slice("attitude")
        self.c_rate = np.hstack([np.zeros_like(model.C_q[att]), model.C_q[att]])
        self._force, self._torque = model.inputs.slice("actuator_force"), model.inputs.slice("attitude_torque")
        self.rows = (model.outputs.slice("actuator_displacement"), att, model.outputs.slice("los_points"))
        self.x = np.zeros(2 * n)
        self.u = np.zeros(model.inputs.total)

    def reset(self) -> None:
        self.x[:] = 0.0
        self.u[:] = 0.0

    def step_split(self, held, force, torque, tau, dt, next_force=None) -> None:
        u1 = self.u.copy()
        u1[self._force], u1[self._torque] = held, torque
        self.u[self._force], self.u[self._torque] = force, torque
        self.x = self.a1 @ self.x + self.b1 @ u1
        self.x = self.a2 @ self.x + self.b2 @ self.u

    def step(self, force, torque, dt) -> None:  # pragma: no cover  (the benchmark always has a delay)
        raise NotImplementedError

    def measure(self) -> Measurement:
        y = self.c @ self.x + self.d @ self.u
        act, att, los = self.rows
        return Measurement(y[act], y[att], self.c_rate @ self.x, y[los].reshape(self.n_los, 6))


def _set_up(n_act: int, groups, stiffness, seconds: float, seed: int = 1):
    rng = np.random.default_rng(seed)
    n_steps = max(int(round(seconds / 0.5)), 1)
    step_s = 0.5 if seconds >= 0.5 else round(seconds / DT) * DT
    hist = histories.random_shapes(rng, n_act, 2e-6, n_steps, step_s=step_s)
    mirror = MirrorController(PRESET.config, DT, rng, groups, stiffness_n_per_m=stiffness)
    attitude = AttitudeController(table1().config, table1().dt_s, rng)
    return hist, mirror, attitude


def time_loop(plant, groups, stiffness, seconds: float, fused: bool) -> tuple[float, float, float]:
    """``(wall s, CPU s, simulated s)`` of one closed-loop run."""
    hist, mirror, attitude = _set_up(plant.n_actuators, groups, stiffness, seconds)
    rec = Recorder(plant.n_actuators, DT, hist.step_s, decimate=8, n_los=plant.n_los)
    wall, cpu = time.perf_counter(), time.process_time()
    run_closed_loop(plant, mirror, hist, attitude=attitude, recorder=rec, progress=False, fused=fused)
    return time.perf_counter() - wall, time.process_time() - cpu, hist.duration_s


def fresh_compile_seconds() -> float:
    """Compile time of the kernel from an empty numba cache, in a subprocess."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", "from activemirror.studies.engine.warmup import compile_kernel; "
                              "print(compile_kernel())"], env=env, capture_output=True, text=True,
                             check=True)
    return float(out.stdout.strip().splitlines()[-1])


def standard_models(path: str, skip_full: bool):
    """(name, ModalModel, groups, K̄) of the standard model cut at 500 modes and with its full count."""
    fe = load_femodel(path)
    flex = fe.actuator_flexibility()
    stiffness = np.linalg.inv(0.5 * (flex + flex.T))
    groups = np.asarray(fe.actuators.group)
    full = modal_model(fe)
    f = np.sort(full.omega) / (2 * np.pi)
    cut = 0.5 * (f[499] + f[500])
    out = [("standard 500 modes", modal_model(fe, cutoff_hz=cut), groups, stiffness)]
    if not skip_full:
        out.append((f"standard full ({full.omega.size} modes)", full, groups, stiffness))
    return out


def report(name: str, n_modes: int, rows: dict) -> None:
    print(f"\n{name}: {n_modes} modes, 186 actuators, Table 2 4 kHz + Table 1 attitude, load "
          f"{os.getloadavg()[0]:.2f}")
    print(f"  {'loop':<8} {'sim s':>6} {'wall s':>8} {'CPU s':>8} {'wall/sim':>9} {'CPU/sim':>8} "
          f"{'x real time (wall)':>19} {'(CPU)':>7} {'vs fused (wall)':>16} {'(CPU)':>7}")
    fw, fc = rows["fused"][0] / rows["fused"][2], rows["fused"][1] / rows["fused"][2]
    for loop, (wall, cpu, sim) in rows.items():
        w, c = wall / sim, cpu / sim
        print(f"  {loop:<8} {sim:6.3g} {wall:8.2f} {cpu:8.2f} {w:9.3f} {c:8.3f} {1 / w:19.2f} {1 / c:7.2f} "
              f"{w / fw:16.1f} {c / fc:7.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--standard", default=None, help="standard FEModel HDF5 (read only)")
    parser.add_argument("--seconds", type=float, default=4.0, help="simulated time of the fused runs [s]")
    parser.add_argument("--generic-seconds", type=float, default=1.0)
    parser.add_argument("--dense-seconds", type=float, default=0.05)
    parser.add_argument("--full-seconds", type=float, default=1.0, help="fused and generic on the full model [s]")
    parser.add_argument("--skip-full", action="store_true", help="leave out the full standard mode count")
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()}")
    print(f"numba kernel compile from an empty cache (subprocess): {fresh_compile_seconds():.1f} s")
    print(f"numba kernel load from the disk cache (this process): {compile_kernel():.2f} s")
    models = [("synthetic", synthetic_model(500), reference_groups(), np.eye(186) * 1e4)]
    if args.standard:
        start = time.perf_counter()
        models += standard_models(args.standard, args.skip_full)
        print(f"standard model loaded and reduced in {time.perf_counter() - start:.1f} s")
    for name, model, groups, stiffness in models:
        engine = ModalEngine(model)
        engine.split_coefficients(TAU, DT)  # setup, outside the timings
        big = model.omega.size > 1000
        fused_s = args.full_seconds if big else args.seconds
        generic_s = min(args.full_seconds, args.generic_seconds) if big else args.generic_seconds
        rows = {"fused": time_loop(engine, groups, stiffness, fused_s, True),
                "generic": time_loop(engine, groups, stiffness, generic_s, False)}
        dense = DensePlant(engine)
        rows["dense"] = time_loop(dense, groups, stiffness, args.dense_seconds / (10 if big else 1), False)
        del dense
        report(name, model.omega.size, rows)
    print(f"\nload average at the end {os.getloadavg()}")


if __name__ == "__main__":
    main()

