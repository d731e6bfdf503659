"""Speed of the Exudyn plants: steps per second and wall-time / simulated-time (issue 5 benchmark).

For each model, in one run and side by side: the FFRF system with the mirror controller (Table 2, 4 kHz, delay
½ sample) called from Exudyn's PreStep function and an FFRF open-loop run (forces held, no controller), for
the actuator-path variants

* ``before``: one Exudyn connector per actuator, forces through one spring-offset call per actuator, 6-node
  triad markers (the settings of the first issue-5 session);
* ``after``: the default settings: compiled actuator paths and forces (``actuator_paths = "kernel"``, no
  connector per actuator and no Exudyn call to set forces), 3-node triangle markers on the joints;

each with global-axis ("cartesian") and body-fixed ("body") actuator axes; then the Guyan path (one
GenericODE2, before: physical coordinates with dense matrices, after: its own modes, diagonal) driven sample by
sample with the same controller and the delay split. h = 1/8000 s. Printed:
modes per body, ODE2 coordinates, the first 30 elastic frequencies against the full FE (where the bodies are
meant to meet the 1 % check), steps/s, wall/simulated and CPU/simulated time, Jacobians, load average.

Models: the reductions' synthetic toy satellite (``toy_satellite``) at two sizes split into Craig–Bampton or
interface-reduced bodies, a toy with 196 actuators (14 × 14, one per grid) on free-free bodies of 30 modes
(the study's actuator count is 186), and the coarse reference LIDAR model (MYSTRAN, cached) with the
Craig–Bampton bodies of the reductions at a 150 Hz cutoff (short runs: it integrates at a few steps/s).

Run: ``.venv/bin/python benchmarks/bench_exudyn.py [--duration 0.05] [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.exudyn_model.bases import free_free_body
from activemirror.exudyn_model.from_fe import (
    _assemble,
    _component_6dof,
    structure_from_components,
    structure_from_split,
)
from activemirror.exudyn_model.guyan import GUYAN_SETTINGS, GuyanPlant
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.fem_import.reduction import component_models, guyan_model, split_components
from activemirror.fem_import.reduction.examples import toy_satellite

H = 1.0 / 8000.0
BEFORE = SolverSettings(step_s=H, actuator_paths="connectors", actuator_input="offset", rigid_marker_nodes=6)
AFTER = SolverSettings(step_s=H)


def _controller(flexibility, mirror_mass):
    preset = table2(4000)
    n_a = flexibility.shape[0]
    return MirrorController(preset.config, preset.dt_s, np.random.default_rng(1), np.zeros(n_a, dtype=int),
                            stiffness_n_per_m=np.linalg.inv(flexibility), group_masses_kg=[mirror_mass])


def _report(label, steps, wall, cpu, simulated, extra=""):
    print(f"      {label:<22s} {steps / wall:7.0f} steps/s   wall/sim = {wall / simulated:7.2f}   "
          f"cpu/sim = {cpu / simulated:7.2f}   {extra}", flush=True)


def _timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def _frequency_check(plant, toy) -> str:
    f, _ = plant.eigenfrequencies_hz(36)
    f_fe = np.sqrt(np.abs(toy.fe.modes.eigenvalues[6:36])) / (2 * np.pi)
    return f"first 30 elastic frequencies vs full FE: max error {100 * np.max(np.abs(f[6:36] / f_fe - 1)):.2f} %"


def _ffrf(label, structure, settings, flexibility, m_mirror, duration, check=None):
    plant = ExudynPlant(structure, settings)
    extra = f"; {check(plant)}" if check is not None else ""
    print(f"    {label}: {plant.mbs.systemData.ODE2Size()} ODE2 coordinates{extra}", flush=True)
    steps = int(round(duration / H))
    mirror = _controller(flexibility, m_mirror)
    mirror.command(0.0, np.full(plant.n_actuators, 1e-7))
    plant.stepper.advance(1)                              # first Jacobian outside the timing
    samples, wall, cpu = _timed(lambda: plant.run_controlled(mirror, duration))
    _report("FFRF + PreStep 4 kHz", steps, wall, cpu, duration,
            f"({samples} samples, {plant.stepper.jacobian_count()} Jacobians)")
    plant.reset()
    plant.stepper.advance(1)
    _, wall, cpu = _timed(lambda: plant.step(np.full(plant.n_actuators, 1e-3), np.zeros(3), steps * H))
    _report("FFRF open loop", steps, wall, cpu, duration)


def _variants(label, structure, flexibility, m_mirror, duration, check=None, before=True):
    print(f"  {label}: modes per body {({b.name: b.n_modes for b in structure.bodies})}", flush=True)
    for form in ("cartesian", "body"):
        st = structure.with_(actuators=structure.actuators.with_(formulation=form))
        if before:
            _ffrf(f"{form} axes, before (connectors, offsets, triads)", st, BEFORE, flexibility, m_mirror, duration)
        _ffrf(f"{form} axes, after (compiled paths)", st, AFTER, flexibility, m_mirror, duration,
              check if form == "body" else None)


def _guyan(toy, m_mirror, duration):
    gm = guyan_model(toy.fe, toy.matrices)
    print(f"  Guyan path: {gm.n_dofs} DOFs (one GenericODE2, linear mode)")
    for label, modal, settings in (("before: physical, dense", False, GUYAN_SETTINGS.with_(sparse=False)),
                                   ("after: modal, diagonal", True, GUYAN_SETTINGS)):
        _guyan_run(label, GuyanPlant.from_model(gm, settings.with_(step_s=H), modal=modal), toy.flexibility, m_mirror,
                   duration)


def _guyan_run(label, gp, flexibility, m_mirror, duration):
    mirror = _controller(flexibility, m_mirror)
    mirror.command(0.0, np.full(gp.n_actuators, 1e-7))
    gp.stepper.advance(1)
    steps = int(round(duration / H))

    def run():
        meas = gp.measure()
        for k in range(int(round(duration * 4000))):
            cmd = mirror.step(k / 4000.0, meas.actuator_displacement)
            gp.step(cmd.force_held_n, np.zeros(3), cmd.delay_s)
            gp.step(cmd.force_n, np.zeros(3), 1 / 4000.0 - cmd.delay_s)
            meas = gp.measure()

    _, wall, cpu = _timed(run)
    _report("Guyan + controller", steps, wall, cpu, duration, f"({label}; runner-style: step τ, step dt - τ, measure)")


def bench_toy(name, n, n_fixed, n_free, duration, quick):
    t0 = time.perf_counter()
    toy = toy_satellite(n, k_axial=1.0)
    split = split_components(toy.fe, toy.matrices)
    comps = component_models(toy.fe, toy.matrices, n_modes=n_fixed)
    print(f"{name}: toy satellite n = {n}, {toy.flexibility.shape[0]} actuators (prep {time.perf_counter() - t0:.1f} s)")
    m_mirror = float(next(c.total_mass for c in comps if c.name == "mirror"))
    check = lambda plant: _frequency_check(plant, toy)  # noqa: E731
    cb = structure_from_components(toy.fe, split, comps, los_grids=toy.los_grids, zeta=0.005)
    _variants(f"Craig-Bampton, {n_fixed} fixed-interface modes", cb, toy.flexibility, m_mirror, duration, check,
              before=not quick and n <= 5)
    hyb = structure_from_split(toy.fe, split, n_modes=n_free, actuator_dofs="all", los_grids=toy.los_grids, zeta=0.005)
    _variants(f"interface-reduced (hybrid), {n_free} modes + attachment modes", hyb, toy.flexibility, m_mirror,
              duration, check, before=not quick)
    _guyan(toy, m_mirror, duration)


def bench_many_actuators(duration, n=14, n_modes=30):
    """196 actuators (one per grid of a 14 × 14 mirror) on free-free bodies: the cost of the actuator count."""
    t0 = time.perf_counter()
    toy = toy_satellite(n, actuator_step=1, k_axial=1.0)
    split = split_components(toy.fe, toy.matrices)
    bodies, where = [], {}
    for c, name in enumerate(split.names):
        nodes, xyz, k6, m6 = _component_6dof(toy.fe, split, c)
        for i, g in enumerate(nodes):
            where[int(g)] = (c, i)
        origin = xyz.mean(axis=0)
        bodies.append(free_free_body(name, k6, m6, xyz - origin, min(n_modes, 6 * len(nodes) - 6), origin=origin,
                                     grid_ids=nodes, zeta=0.005))
    st = _assemble(toy.fe, split, bodies, where, rigid=(), bus=None, los_grids=toy.los_grids,
                   actuator_damping=(0.0, 0.0), name="many")
    m_mirror = float(bodies[split.names.index("mirror")].total_mass)
    print(f"many actuators: toy satellite n = {n}, {st.actuators.n} actuators, free-free bodies "
          f"(no attachment modes: statics and the 1 % check are not the point here; prep {time.perf_counter() - t0:.1f} s)")
    _variants(f"free-free, {n_modes} modes per body", st, toy.flexibility, m_mirror, duration)
    _guyan(toy, m_mirror, duration)


def bench_reference(duration, preset="coarse"):
    """The reference satellite: Craig–Bampton bodies of the reductions (as tests/reduction/test_cb_reference.py)."""
    import tempfile
    from pathlib import Path

    from activemirror.errors import SolverNotFoundError
    from activemirror.fem_import.model import load_femodel
    from activemirror.fem_import.mystran import find_mystran
    from activemirror.fem_import.reduction.cli import deck_matrices
    from activemirror.fem_import.reference.build import build_reference_model
    from activemirror.fem_import.reference.components import prepare_craig_bampton

    try:
        find_mystran()
    except SolverNotFoundError as err:
        print(f"reference model: not benchmarked ({err})")
        return
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        build_reference_model(preset, hinge="baseline", out_dir=out, figures=False)   # MYSTRAN runs are cached
        fe = load_femodel(out / "femodel.h5")
        mats = deck_matrices(out / "deck" / "reference_modes.bdf", out)
        prep = prepare_craig_bampton(out, fe, mats)
    split = split_components(prep.fe, prep.matrices)
    comps = component_models(prep.fe, prep.matrices, cutoff_hz=150.0, split=split)
    los = [int(g) for g in fe.metadata["los_grids"].split()]
    st = structure_from_components(prep.fe, split, comps, los_grids=los, zeta=0.005)
    flex = fe.actuator_flexibility()
    m_mirror = float(sum(b.total_mass for b in st.bodies if b.name == "central_mirror" or
                         (b.name.startswith("petal_") and "backplane" not in b.name)))
    print(f"reference model ({preset}): {st.actuators.n} actuators, {len(st.joints)} joints, Craig-Bampton bodies "
          f"at a 150 Hz fixed-interface cutoff (prep {time.perf_counter() - t0:.0f} s)")
    print(f"  modes per body {({b.name: b.n_modes for b in st.bodies})}")
    for form in ("cartesian", "body"):
        s_ = st.with_(actuators=st.actuators.with_(formulation=form))
        _ffrf(f"{form} axes, after (compiled paths)", s_, AFTER, flex, m_mirror, duration)
    gm = guyan_model(fe, mats, bus_grid=int(fe.metadata["bus_grid"]), los_grids=los)
    print(f"  Guyan path: {gm.n_dofs} DOFs (one GenericODE2, linear mode)")
    for label, modal, settings in (("before: physical, dense", False, GUYAN_SETTINGS.with_(sparse=False)),
                                   ("after: modal, diagonal", True, GUYAN_SETTINGS)):
        _guyan_run(label, GuyanPlant.from_model(gm, settings.with_(step_s=H), modal=modal), flex, m_mirror,
                   max(duration, 0.05))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=0.05, help="simulated time per run [s]")
    parser.add_argument("--quick", action="store_true", help="only the 'after' settings on the toy satellites")
    parser.add_argument("--reference-duration", type=float, default=0.0025,
                        help="simulated time of the reference-model FFRF runs [s] (about 7 steps/s)")
    parser.add_argument("--only-reference", action="store_true", help="skip the toy models")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} (2-core machine; CPU time is the steadier figure)")
    if not args.only_reference:
        bench_toy("coarse", 5, 6, 20, args.duration, args.quick)
        bench_toy("standard", 9, 20, 20, args.duration, args.quick)
        bench_many_actuators(args.duration)
    bench_reference(args.reference_duration)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
