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

Models: the coarse and the standard reference LIDAR model (coarse built here, MYSTRAN cached; standard read
from ``--standard-dir``) with the default interface-reduced bodies of ``structure_from_reference``
(:func:`~activemirror.exudyn_model.interface.reduce_interfaces`) beside the unreduced Craig–Bampton bodies
of the reductions at a 150 Hz cutoff (short runs: about 15 steps/s), each with its first-30-frequency and
K̄⁻¹ check; then the Guyan path of each model (skipped, with the error, where the Guyan reduction fails).
With ``--toys`` also the reductions' synthetic toy satellites (connector variants, a 196-actuator toy).

Run: ``.venv/bin/python benchmarks/bench_exudyn.py [--duration 0.05] [--toys [--quick]]``.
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


def _reference_parts(preset, standard_dir, tmp):
    """(fe, matrices, prep, split, components) of the coarse (built here, MYSTRAN cached) or standard model."""
    from pathlib import Path

    from activemirror.fem_import.model import load_femodel
    from activemirror.fem_import.reduction.cli import deck_matrices
    from activemirror.fem_import.reference.build import build_reference_model
    from activemirror.fem_import.reference.components import prepare_craig_bampton

    if preset == "coarse":
        model_dir = Path(tmp)
        build_reference_model("coarse", hinge="baseline", out_dir=model_dir, figures=False)
    else:
        model_dir = Path(standard_dir)
        if not (model_dir / "femodel.h5").is_file():
            return None
    fe = load_femodel(model_dir / "femodel.h5")
    mats = deck_matrices(model_dir / "deck" / "reference_modes.bdf", Path(tmp))   # read only in model_dir
    prep = prepare_craig_bampton(model_dir, fe, mats)
    split = split_components(prep.fe, prep.matrices)
    comps = component_models(prep.fe, prep.matrices, cutoff_hz=150.0, split=split)
    return fe, mats, prep, split, comps


def _linear_checks(structure, fe) -> str:
    """First 30 elastic frequencies vs MYSTRAN SOL 103 and the static actuator response vs K̄⁻¹ (numpy
    linearization of the structure, :func:`~activemirror.exudyn_model.structure.linearized_matrices`)."""
    import scipy.linalg as sla

    from activemirror.exudyn_model.interface import actuator_pair_loads
    from activemirror.exudyn_model.structure import linearized_matrices

    m, k, blocks = linearized_matrices(structure)
    n = k.shape[0]
    mu = sla.eigh(m, k + m, eigvals_only=True, subset_by_index=[n - 36, n - 1])[::-1]
    f = np.sqrt(np.abs(1.0 / mu - 1.0)) / (2 * np.pi)
    f_fe = fe.modes.frequencies_hz[6:36]
    loads = actuator_pair_loads(structure, blocks)
    bus = np.arange(blocks[structure.bus].start, blocks[structure.bus].start + 6)
    free = np.setdiff1d(np.arange(n), bus)
    flex = loads[free].T @ np.linalg.solve(k[np.ix_(free, free)], loads[free])
    ref = fe.actuator_flexibility()
    err = np.linalg.norm(flex - ref, axis=0) / np.linalg.norm(ref, axis=0)
    return (f"first 30 elastic vs FE: max {100 * np.max(np.abs(f[6:36] / f_fe - 1)):.3f} %; "
            f"K̄⁻¹ columns: max {err.max():.1e}")


def bench_reference(preset, duration, full_duration, standard_dir):
    """The reference satellite: interface-reduced FFRF (default of ``structure_from_reference``) beside the
    unreduced Craig–Bampton bodies, then the Guyan path (skipped with its error if the reduction fails)."""
    import tempfile

    from activemirror.errors import SolverNotFoundError
    from activemirror.exudyn_model.interface import reduce_interfaces
    from activemirror.fem_import.mystran import find_mystran

    try:
        find_mystran()
    except SolverNotFoundError as err:
        print(f"reference model ({preset}): not benchmarked ({err})")
        return
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        parts = _reference_parts(preset, standard_dir, tmp)
    if parts is None:
        print(f"reference model ({preset}): no built model in {standard_dir} (activemirror model build --preset standard)")
        return
    fe, mats, prep, split, comps = parts
    los = [int(g) for g in fe.metadata["los_grids"].split()]
    full = structure_from_components(prep.fe, split, comps, los_grids=los, zeta=0.005)
    t1 = time.perf_counter()
    reduced = reduce_interfaces(full)
    t_red = time.perf_counter() - t1
    flex = fe.actuator_flexibility()
    m_mirror = float(sum(b.total_mass for b in full.bodies if b.name == "central_mirror" or
                         (b.name.startswith("petal_") and "backplane" not in b.name)))
    print(f"reference model ({preset}): {full.actuators.n} actuators, {len(full.joints)} joints "
          f"(prep {time.perf_counter() - t0:.0f} s, interface reduction {t_red:.0f} s)", flush=True)
    for label, st, dur in (("interface-reduced (default)", reduced, duration),
                           ("Craig-Bampton 150 Hz, not reduced (before)", full, full_duration)):
        print(f"  {label}: modes per body {({b.name: b.n_modes for b in st.bodies})}; {_linear_checks(st, fe)}",
              flush=True)
        _ffrf("body-fixed axes, compiled paths", st, AFTER, flex, m_mirror, dur)
    try:
        gm = guyan_model(fe, mats, bus_grid=int(fe.metadata["bus_grid"]), los_grids=los)
    except Exception as err:  # noqa: BLE001 - the benchmark reports any failure of the Guyan reduction and goes on
        print(f"  Guyan path: skipped, the Guyan reduction failed: {type(err).__name__}: {err}")
        return
    print(f"  Guyan path: {gm.n_dofs} DOFs (one GenericODE2, linear mode)")
    for label, modal, settings in (("before: physical, dense", False, GUYAN_SETTINGS.with_(sparse=False)),
                                   ("after: modal, diagonal", True, GUYAN_SETTINGS)):
        _guyan_run(label, GuyanPlant.from_model(gm, settings.with_(step_s=H), modal=modal), flex, m_mirror,
                   max(duration, 0.05))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=0.05, help="simulated time per run [s]")
    parser.add_argument("--full-duration", type=float, default=0.0025,
                        help="simulated time of the unreduced Craig-Bampton FFRF runs [s] (about 15 steps/s)")
    parser.add_argument("--standard-dir", default="results/demo/model-standard",
                        help="built standard model (read only)")
    parser.add_argument("--toys", action="store_true", help="also the toy satellites (connector variants)")
    parser.add_argument("--quick", action="store_true", help="toys: only the 'after' settings")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} (2-core machine; CPU time is the steadier figure)")
    if args.toys:
        bench_toy("coarse", 5, 6, 20, args.duration, args.quick)
        bench_toy("standard", 9, 20, 20, args.duration, args.quick)
        bench_many_actuators(args.duration)
    for preset in ("coarse", "standard"):
        bench_reference(preset, args.duration, args.full_duration, args.standard_dir)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
