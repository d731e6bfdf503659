"""Real-time factor of every plant in the same closed loop, on one or more built models.

The closed loop of the main job (Table 2 at 4000 Hz, Table 1 attitude loop, noise and quantization on, a 1 µm
step on all actuators) through :func:`activemirror.studies.engine.runner.run_closed_loop` on the modal engine
(fused compiled loop, after an untimed ``--warmup`` run that computes its exact-ZOH coefficients), the Exudyn
Guyan path and the Exudyn FFRF system (``exudyn-bodies``: without its system modal damper), each built by
:mod:`activemirror.studies.setup.plants`. Printed per plant: wall and CPU time per simulated second, the ratio
to the modal engine; for the FFRF system its CPU per simulated second, whole and in steady state (after the
first control sample, which holds the first Jacobian), and both ratios to the modal engine and to the Guyan
path, all from this one run, with the integrator step and Newton mode its accuracy check chose.

Usage::

    python benchmarks/bench_plants.py --model results/demo/model-standard --model results/demo/model-coarse

A model folder is one written by ``activemirror model build`` (read only). ``--guyan-ref FILE`` adds the Guyan
plant of another revision's ``exudyn_model/guyan.py`` as plant ``guyan-ref``; ``--repeats`` runs every plant
that many times, alternating, and prints medians (and the largest history difference of ``guyan`` to
``guyan-ref`` relative to each channel's peak). The load average is printed: the machine may be shared.
"""

from __future__ import annotations

import argparse
import importlib.util
import logging
import os
import time
from pathlib import Path

import numpy as np

import activemirror.studies.setup.plants as plants
from activemirror.exudyn_model import GUYAN_SETTINGS
from activemirror.fem_import.model import load_femodel
from activemirror.studies.engine.recorder import HISTORY_FIELDS
from activemirror.studies.engine.runner import run_closed_loop
from activemirror.studies.setup.config import ControllerConfig, HistoryConfig, ReductionConfig
from activemirror.studies.setup.study import make_controllers, make_history, make_plant, with_shaping


def _reference_guyan_class(path: Path):
    """``GuyanPlant`` of a guyan.py file of another revision, imported inside ``activemirror.exudyn_model``."""
    spec = importlib.util.spec_from_file_location("activemirror.exudyn_model._guyan_reference", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.GuyanPlant


def _plant(kind, fe, model_dir, guyan_ref):
    """The plant ``kind`` for Table 2's controller (its control period and delay fraction)."""
    ctrl = ControllerConfig()
    dt, delay = 1.0 / ctrl.control_hz, ctrl.delay_fraction

    if kind == "modal":
        return make_plant("modal", fe, ReductionConfig(), Path("."))
    if kind == "guyan-ref":
        gm = plants.reduced_guyan(fe, model_dir)
        plant = _reference_guyan_class(guyan_ref).from_model(
            gm, GUYAN_SETTINGS.with_(step_s=plants.integrator_step(dt, delay)))
        plant.n_los = gm.outputs.sizes[gm.outputs.names.index("los_points")] // 6
        return plant
    if kind == "exudyn-bodies":   # the FFRF system with its bodies' own modal damping only (no system damper)
        return plants.exudyn_plant("exudyn", fe, model_dir, control_dt_s=dt, delay_fraction=delay,
                                   damping_cutoff_hz=None)
    return plants.exudyn_plant(kind, fe, model_dir, control_dt_s=dt, delay_fraction=delay)


def _closed_loop(plant, fe, duration_s):
    """The closed loop of the module docstring on ``plant`` for ``duration_s`` [s]: (wall/sim, CPU/sim, steady
    CPU/sim, recorder); steady: after the first control sample, None where the plant's samples are not seen
    (the modal engine's fused loop)."""
    history = make_history(HistoryConfig(kind="step", amplitude_m=1e-6, steps=1, step_s=duration_s), fe)
    mirror, attitude = make_controllers(ControllerConfig(), fe, duration_s)
    mirror = with_shaping(mirror, 2.0 / duration_s)
    marks = []
    if hasattr(plant, "stepper"):           # the Exudyn plants: the CPU time at each measurement (once per sample)
        measure = plant.measure

        def timed_measure():
            out = measure()
            marks.append(time.process_time())
            return out

        plant.measure = timed_measure
    w, c = time.perf_counter(), time.process_time()
    try:
        rec = run_closed_loop(plant, mirror, history, attitude=attitude, progress=False)
    finally:
        if marks:
            del plant.measure
    wall, cpu = (time.perf_counter() - w) / duration_s, (time.process_time() - c) / duration_s
    steady = None
    if len(marks) > 2:                      # marks[0]: before the first sample, marks[1]: after it
        steady = (marks[-1] - marks[1]) / (duration_s * (len(marks) - 2) / (len(marks) - 1))
    return wall, cpu, steady, rec


def _run(kind, fe, model_dir, duration_s, guyan_ref=None, warmup_s=0.0):
    """(build wall s, (wall/sim, CPU/sim, steady CPU/sim), histories, plant) of one closed loop.

    The modal engine first runs ``warmup_s`` untimed (counted in the build): its exact-ZOH transition
    coefficients (one matrix exponential per mode, seconds on the reference models) are computed at its first
    sample for the control period and cached, and its fused loop's numba kernels are compiled or loaded.
    """
    t0 = time.perf_counter()
    plant = _plant(kind, fe, model_dir, guyan_ref)
    if kind == "modal" and warmup_s > 0:
        _closed_loop(plant, fe, warmup_s)
    build = time.perf_counter() - t0
    wall, cpu, steady, rec = _closed_loop(plant, fe, duration_s)
    return build, (wall, cpu, steady), {k: np.asarray(rec.history(k), float) for k in HISTORY_FIELDS if k != "time_s"}, plant


def _history_difference(new: dict, ref: dict) -> float:
    """Largest |new − ref| over all samples and channels, relative to the channel's peak in ``ref``."""
    worst = 0.0
    for k, r in ref.items():
        r2, n2 = r.reshape(r.shape[0], -1), new[k].reshape(r.shape[0], -1)
        peak = np.abs(r2).max(axis=0)
        d = np.abs(n2 - r2).max(axis=0)
        worst = max(worst, float(np.max(np.where(peak > 0, d / np.where(peak > 0, peak, 1.0), d))))
    return worst


def _model(folder, kinds, args):
    fe = load_femodel(folder / "femodel.h5")
    print(f"\n{fe.name} ({folder}): {fe.modes.frequencies_hz.size} FE modes")
    runs = {k: [] for k in kinds}
    hist, builds, steady, notes = {}, {}, {k: [] for k in kinds}, {}
    for r in range(args.repeats):
        for kind in kinds if r % 2 == 0 else kinds[::-1]:
            if runs[kind] is None:
                continue
            duration = args.ffrf_duration if kind.startswith("exudyn") else args.duration
            try:
                builds[kind], (wall, cpu, cpu_steady), hist[kind], plant = _run(kind, fe, folder, duration,
                                                                                 args.guyan_ref, args.warmup)
            except Exception as err:  # noqa: BLE001 (a benchmark reports what fails and goes on)
                print(f"  {kind:9s}: not run ({type(err).__name__}: {err})")
                runs[kind] = None
                continue
            runs[kind].append((wall, cpu))
            if cpu_steady is not None:
                steady[kind].append(cpu_steady)
            if kind.startswith("exudyn"):
                s = plant.settings
                newton = "one iteration on the Jacobian at rest" if s.newton_tolerance is None else \
                    f"converged to {s.newton_tolerance:g}"
                notes[kind] = (f"h = {s.step_s:.4g} s, Newton {newton}, "
                               f"{plant.stepper.jacobian_count()} Jacobian(s), "
                               f"{plant.mbs.systemData.ODE2Size()} ODE2 coordinates")
    base = np.median(np.array(runs["modal"]), axis=0) if runs.get("modal") else None
    for kind in kinds:
        if not runs[kind]:
            continue
        a = np.array(runs[kind])
        wall, cpu = np.median(a, axis=0)
        ratio = "" if base is None else f"  ×{wall / base[0]:.3g} wall, ×{cpu / base[1]:.3g} CPU vs modal"
        listed = f" [CPU runs {', '.join(f'{x:.2f}' for x in a[:, 1])}]" if len(a) > 1 else ""
        duration = args.ffrf_duration if kind.startswith("exudyn") else args.duration
        st = f", steady {np.median(steady[kind]):.2f}" if steady[kind] else ""
        print(f"  {kind:9s}: {duration:g} s simulated, wall/sim {wall:8.2f}, CPU/sim {cpu:8.2f}{st} "
              f"(plant built in {builds[kind]:.1f} s){ratio}{listed}")
        if kind in notes:
            print(f"  {'':9s}  {notes[kind]}")
    guyan = np.median(np.array(runs["guyan"]), axis=0) if runs.get("guyan") else None
    for kind in (k for k in kinds if k.startswith("exudyn") and runs[k]):
        c = np.median(np.array(runs[kind]), axis=0)[1]
        for what, x in (("", c), (" in steady state", np.median(steady[kind]) if steady[kind] else None)):
            if x is None:
                continue
            vs = [f"×{x / base[1]:.3g} the modal engine"] if base is not None else []
            vs += [f"×{x / guyan[1]:.3g} the Guyan path"] if guyan is not None else []
            print(f"  {kind} CPU per simulated second{what}: {x:.2f}" + (", " if vs else "") + ", ".join(vs))
    if runs.get("guyan") and runs.get("guyan-ref"):
        g, gr = np.median(np.array(runs["guyan"]), axis=0), np.median(np.array(runs["guyan-ref"]), axis=0)
        print(f"  guyan / guyan-ref: CPU ×{g[1] / gr[1]:.3f}, wall ×{g[0] / gr[0]:.3f}; histories differ by at most "
              f"{_history_difference(hist['guyan'], hist['guyan-ref']):.2g} of each channel's peak")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", "--model-dir", dest="model_dir", type=Path, action="append", required=True,
                        help="built model folder (repeat for several)")
    parser.add_argument("--duration", type=float, default=0.5, help="simulated time, modal and Guyan [s]")
    parser.add_argument("--ffrf-duration", type=float, default=0.05,
                        help="simulated time, FFRF [s] (includes its first Jacobian)")
    parser.add_argument("--plants", default="modal,guyan,exudyn",
                        help="comma-separated: modal, guyan, exudyn (FFRF), exudyn-bodies (FFRF without the system "
                        "modal damper), guyan-ref")
    parser.add_argument("--guyan-ref", type=Path, help="guyan.py of another revision, run as plant guyan-ref")
    parser.add_argument("--repeats", type=int, default=1, help="runs per plant, alternating; medians printed")
    parser.add_argument("--warmup", type=float, default=0.02,
                        help="untimed modal run on the same plant first [simulated s]: its ZOH coefficients and "
                        "numba kernels (counted in its build time); 0 = none")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    kinds = args.plants.split(",")
    if args.guyan_ref is not None and "guyan-ref" not in kinds:
        kinds.insert(kinds.index("guyan") + 1 if "guyan" in kinds else len(kinds), "guyan-ref")

    print(f"load average at start: {os.getloadavg()[0]:.2f} (CPU time is the steadier figure)")
    for folder in args.model_dir:
        _model(folder, kinds, args)
    print(f"\nload average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
