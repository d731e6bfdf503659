"""Speed of the Exudyn plants: steps per second and wall-time / simulated-time.

Toy satellites (``--toys``): the FFRF system with the mirror controller (Table 2, 4 kHz, delay ½ sample) in
Exudyn's PreStep function and open loop, for ``before`` (one Exudyn connector per actuator, spring-offset
forces, 6-node triad markers) and ``after`` (the defaults: compiled actuator paths and forces, 3-node
markers), each with global ("cartesian") and body-fixed ("body") axes; then the Guyan path (before: physical
coordinates, dense; after: its own modes) driven sample by sample with the same controller.

Reference models: the coarse (built here, MYSTRAN cached) and the standard reference model (read from
``--standard-dir``) as the study runs them (:func:`activemirror.studies.setup.plants.reduced_structure` /
``reduced_guyan``, h = 1/8000 s). Printed per model: modes and ODE2 coordinates per body; the linearized
frequency check against the FE modes (:func:`~activemirror.exudyn_model.verification.linearized_check`);
FFRF with the controller hook for ``before`` (numpy outputs, Exudyn joints) and ``after`` (compiled outputs
and joints) in alternating repeats (CPU time: median), open loop and runner-style; the Guyan path; steps/s,
wall/simulated and CPU/simulated time against the targets (FFRF and Guyan path at most
:data:`TARGET_FFRF` and :data:`TARGET_GUYAN` times real time, judged on the CPU ratio). ``--unreduced``: also
the unreduced Craig–Bampton bodies; ``--profile``: where a step's CPU goes.

Run: ``.venv/bin/python benchmarks/bench_exudyn.py [--duration 0.05] [--repeats 2] [--unreduced] [--profile]
[--toys [--quick]]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.errors import SolverNotFoundError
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
from activemirror.exudyn_model.verification import linearized_check
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.mystran import find_mystran
from activemirror.fem_import.reduction import component_models, guyan_model, split_components
from activemirror.fem_import.reduction.examples import toy_satellite
from activemirror.fem_import.reduction.nastran import deck_matrices
from activemirror.fem_import.reference.build import build_reference_model
from activemirror.fem_import.reference.components import prepare_craig_bampton
from activemirror.studies.setup.plants import integrator_step, reduced_guyan, reduced_structure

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


def _guyan_run(label, gp, flexibility, m_mirror, duration, target=None):
    mirror = _controller(flexibility, m_mirror)
    mirror.command(0.0, np.full(gp.n_actuators, 1e-7))
    gp.stepper.advance(1)
    steps = int(round(duration / H))

    def run():
        meas = gp.measure()
        for k in range(int(round(duration * 4000))):
            cmd = mirror.step(k / 4000.0, meas.actuator_displacement)
            gp.step_split(cmd.force_held_n, cmd.force_n, np.zeros(3), cmd.delay_s, 1 / 4000.0,
                          next_force=cmd.force_next_held_n)
            meas = gp.measure()

    _, wall, cpu = _timed(run)
    verdict = "" if target is None else f"; {_verdict(cpu / duration, target)} on CPU"
    _report("Guyan + controller", steps, wall, cpu, duration,
            f"({label}; runner-style: step_split(τ, dt, next_force), measure{verdict})")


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


#: Speed targets: FFRF and Guyan path at most this many times slower than real time (CPU time).
TARGET_FFRF = 40.0
TARGET_GUYAN = 1.5


def _reference_model(preset, standard_dir, tmp):
    """(fe, model folder) of the coarse (built in ``tmp``, MYSTRAN cached) or standard model (read only)."""
    if preset == "coarse":
        model_dir = Path(tmp)
        build_reference_model("coarse", hinge="baseline", out_dir=model_dir, figures=False)
    else:
        model_dir = Path(standard_dir)
        if not (model_dir / "femodel.h5").is_file():
            return None
    return load_femodel(model_dir / "femodel.h5"), model_dir


def _per_body(structure) -> str:
    """'name modes/coordinates' of every body (an FFRF body has 7 frame coordinates + its modes)."""
    return ", ".join(f"{b.name} {b.n_modes}/{7 + b.n_modes}" for b in structure.bodies)


def _exudyn_frequency_check(plant, fe):
    """The check of the Exudyn system linearised at rest against the FE modes (six rigid, first 30 elastic
    within 1 %, hinge and spike modes named): :func:`activemirror.exudyn_model.verification.linearized_check`."""
    return linearized_check(plant, fe.modes.frequencies_hz)


def _hooked_run(plant, flexibility, m_mirror, duration) -> tuple[float, float, int, int]:
    """(wall [s], CPU [s], Newton iterations, Jacobians) of ``duration`` of FFRF with the 4 kHz controller in the
    PreStep hook (first Jacobian before the timing)."""
    plant.reset()
    plant.stepper.advance(1)                              # first Jacobian outside the timing
    mirror = _controller(flexibility, m_mirror)
    mirror.command(0.0, np.full(plant.n_actuators, 1e-7))
    it = plant.stepper.solver.it
    n0, j0 = it.newtonStepsCount, it.newtonJacobiCount
    _, wall, cpu = _timed(lambda: plant.run_controlled(mirror, duration))
    return wall, cpu, it.newtonStepsCount - n0, it.newtonJacobiCount - j0


def _profile_step(plant, n: int = 50) -> None:
    """Where a step's CPU goes (``--profile``): Exudyn's Newton evaluates the residual twice per step at one
    iteration (start of step and after the update), each = FFRF mass matrix + ODE2 right-hand side (bodies, user
    functions) + constraints; the user functions are called once per object and residual, and once per object
    coordinate column in a (numerical) Jacobian. Timed at the current state, CPU per call; the user-function
    shares are measured through a counting wrapper, which is left out of the plant afterwards."""
    sy, solver, mbs, s = plant.system, plant.stepper.solver, plant.mbs, plant.stepper.simulation_settings
    groups = [("paths", g) for g in (sy.paths.groups if sy.paths is not None else [])]
    groups += [("joints", g) for g in (sy.joints.groups if sy.joints is not None else [])]
    stats = {kind: [0, 0.0] for kind, _ in groups}
    for kind, g in groups:
        def counted(q, q_t, orig=g.user_force, acc=stats[kind]):
            c = time.process_time()
            out = orig(q, q_t)
            acc[0] += 1
            acc[1] += time.process_time() - c
            return out
        g.user_force = counted
    calls = (("Newton residual", lambda: solver.ComputeNewtonResidual(mbs, s), n),
             ("  FFRF mass matrix", lambda: solver.ComputeMassMatrix(mbs), n),
             ("  ODE2 right-hand side", lambda: solver.ComputeODE2RHS(mbs), n),
             ("Jacobian (numerical)", lambda: solver.ComputeNewtonJacobian(mbs, s), 1))
    try:
        for label, fn, reps in calls:
            for acc in stats.values():
                acc[0], acc[1] = 0, 0.0
            _, _, c = _timed(lambda fn=fn, reps=reps: [fn() for _ in range(reps)])
            uf = ", ".join(f"{k} {a[0] / reps:.0f} calls {1e3 * a[1] / reps:.3f} ms" for k, a in stats.items())
            print(f"      profile: {label:<22s} {1e3 * c / reps:8.3f} ms CPU per call (user functions: {uf})",
                  flush=True)
    finally:
        for _, g in groups:
            del g.user_force                               # back to the class method


def _runner_run(plant, flexibility, m_mirror, duration) -> tuple[float, float]:
    """(wall, CPU) [s] of ``duration`` of FFRF driven like the study runner (``studies.runner``, generic path): per
    sample the controller, ``step_split`` (the held force over the delay, the new one over the rest, the next
    sample's held force for the centred node that ends it), ``measure`` (actuator displacements, attitude, rate,
    LOS points)."""
    plant.reset()
    plant.stepper.advance(1)                              # first Jacobian outside the timing
    mirror = _controller(flexibility, m_mirror)
    mirror.command(0.0, np.full(plant.n_actuators, 1e-7))
    torque = np.zeros(3)

    def run():
        meas = plant.measure()
        for k in range(int(round(duration / mirror.dt))):
            cmd = mirror.step(k * mirror.dt, meas.actuator_displacement)
            plant.step_split(cmd.force_held_n, cmd.force_n, torque, cmd.delay_s, mirror.dt,
                             next_force=cmd.force_next_held_n)
            meas = plant.measure()

    _, wall, cpu = _timed(run)
    return wall, cpu


def _verdict(ratio, target) -> str:
    return f"target {target:g}x: {'MET' if ratio <= target else 'NOT met'}"


def bench_reference(preset, duration, repeats, standard_dir, unreduced, full_duration, profile=False):
    """The reference satellite as the study runs it: FFRF (before/after side by side), open loop, Guyan path."""
    try:
        find_mystran()
    except SolverNotFoundError as err:
        print(f"reference model ({preset}): not benchmarked ({err})")
        return
    h = integrator_step(1 / 4000.0, 0.5)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        found = _reference_model(preset, standard_dir, tmp)
        if found is None:
            print(f"reference model ({preset}): no built model in {standard_dir} (activemirror model build --preset standard)")
            return
        fe, model_dir = found
        st = reduced_structure(fe, model_dir)
        gm = reduced_guyan(fe, model_dir)
    flex = fe.actuator_flexibility()
    m_mirror = float(sum(b.total_mass for b in st.bodies if b.name == "central_mirror" or
                         (b.name.startswith("petal_") and "backplane" not in b.name)))
    steps = int(round(duration / h))
    print(f"reference model ({preset}): {st.actuators.n} actuators, {len(st.joints)} joints, h = 1/{1 / h:.0f} s "
          f"(prep {time.perf_counter() - t0:.0f} s, load {os.getloadavg()[0]:.1f})", flush=True)
    print(f"  FFRF bodies, modes/coordinates: {_per_body(st)}", flush=True)
    plants = {"before": ExudynPlant(st, AFTER.with_(step_s=h, compiled_measurement=False, compiled_joints=False)),
              "after": ExudynPlant(st, AFTER.with_(step_s=h))}
    after = plants["after"]
    check = _exudyn_frequency_check(after, fe)
    print(f"  FFRF: {after.mbs.systemData.ODE2Size()} ODE2 coordinates; first 30 elastic frequencies of the "
          f"linearised Exudyn system vs FE: max error {100 * check.max_relative_error:.3f} % "
          f"({'PASS' if check.passed else 'FAIL'} at 1 %); {check.summary()}", flush=True)
    cpu = {k: [] for k in plants}
    wall = {k: [] for k in plants}
    newton = {}
    for _ in range(repeats):                              # alternating, so that the load drifts on both alike
        for key, plant in plants.items():
            w, c, n_it, n_jac = _hooked_run(plant, flex, m_mirror, duration)
            wall[key].append(w)
            cpu[key].append(c)
            newton[key] = (n_it, n_jac)
    for key in plants:
        w, c = float(np.median(wall[key])), float(np.median(cpu[key]))
        label = ("before: numpy outputs, Exudyn joint connectors" if key == "before" else "after: defaults")
        n_it, n_jac = newton[key]
        _report(f"FFRF + hook 4 kHz, {key}", steps, w, c, duration,
                f"({label}; median of {repeats}; {n_it / steps:.2f} Newton iterations/step, {n_jac} Jacobians; "
                f"{_verdict(c / duration, TARGET_FFRF)} on CPU)")
    c_b, c_a = (float(np.median(cpu[k])) for k in ("before", "after"))
    print(f"      after/before CPU: {c_a / c_b:.3f}", flush=True)
    if profile:
        _profile_step(after)
    after.reset()
    after.stepper.advance(1)
    _, w, c = _timed(lambda: after.step(np.full(after.n_actuators, 1e-3), np.zeros(3), steps * h))
    _report("FFRF open loop", steps, w, c, duration)
    w, c = _runner_run(after, flex, m_mirror, duration)
    _report("FFRF runner-style", steps, w, c, duration,
            f"(after; step_split + measure per sample as studies.runner; {_verdict(c / duration, TARGET_FFRF)} on CPU)")
    if unreduced:
        _unreduced(preset, standard_dir, fe, flex, m_mirror, full_duration)
    gp = GuyanPlant.from_model(gm, GUYAN_SETTINGS.with_(step_s=h))
    print(f"  Guyan path: {gm.n_dofs} DOFs (one GenericODE2, modal, linear mode)", flush=True)
    _guyan_run("after: modal, diagonal", gp, flex, m_mirror, max(duration, 0.05), TARGET_GUYAN)
    print(f"  load average now {os.getloadavg()[0]:.1f}", flush=True)


def _unreduced(preset, standard_dir, fe, flex, m_mirror, full_duration):
    """The unreduced Craig–Bampton bodies (150 Hz) of the reductions: why the interface reduction is used."""
    with tempfile.TemporaryDirectory() as tmp:
        model_dir = Path(tmp) if preset == "coarse" else Path(standard_dir)
        if preset == "coarse":
            build_reference_model("coarse", hinge="baseline", out_dir=model_dir, figures=False)
        mats = deck_matrices(model_dir / "deck" / "reference_modes.bdf", Path(tmp))
        prep = prepare_craig_bampton(model_dir, fe, mats)
    split = split_components(prep.fe, prep.matrices)
    comps = component_models(prep.fe, prep.matrices, cutoff_hz=150.0, split=split)
    los = [int(g) for g in fe.metadata["los_grids"].split()]
    full = structure_from_components(prep.fe, split, comps, los_grids=los, zeta=0.005)
    full = full.with_(actuators=full.actuators.with_(formulation="body"))
    print(f"  unreduced Craig-Bampton 150 Hz: modes/coordinates {_per_body(full)}", flush=True)
    _ffrf("body-fixed axes, compiled paths", full, AFTER, flex, m_mirror, full_duration)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=0.05, help="simulated time per run [s]")
    parser.add_argument("--repeats", type=int, default=2, help="alternating before/after FFRF runs per model")
    parser.add_argument("--full-duration", type=float, default=0.0025,
                        help="simulated time of the unreduced Craig-Bampton FFRF runs [s] (they are slow)")
    parser.add_argument("--standard-dir", default="results/demo/model-standard",
                        help="built standard model (read only)")
    parser.add_argument("--presets", default="coarse,standard", help="reference models, comma separated")
    parser.add_argument("--unreduced", action="store_true", help="also the unreduced Craig-Bampton FFRF bodies")
    parser.add_argument("--profile", action="store_true", help="reference models: where a step's CPU goes (after)")
    parser.add_argument("--toys", action="store_true", help="also the toy satellites (connector variants)")
    parser.add_argument("--quick", action="store_true", help="toys: only the 'after' settings")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} (CPU time is the steadier figure)")
    if args.toys:
        bench_toy("coarse", 5, 6, 20, args.duration, args.quick)
        bench_toy("standard", 9, 20, 20, args.duration, args.quick)
        bench_many_actuators(args.duration)
    # one BLAS thread, as studies.runner runs every closed loop: the per-sample products are small (the Guyan
    # path's 186 x 387 ones), and more threads cost CPU and wall time
    with threadpool_limits(limits=1, user_api="blas"):
        for preset in args.presets.split(","):
            bench_reference(preset.strip(), args.duration, args.repeats, args.standard_dir, args.unreduced,
                            args.full_duration, args.profile)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
