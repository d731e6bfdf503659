"""Speed of the Exudyn plants: steps per second and wall-time / simulated-time (issue 5 benchmark).

For each model, in one run: the FFRF system with the mirror controller (Table 2, 4 kHz, delay ½ sample)
called from Exudyn's PreStep function and an FFRF open-loop run (forces held, no controller), each for
Craig–Bampton bodies, interface-reduced bodies and interface-reduced bodies with body-fixed actuators (with
modes per body and the accuracy of the first 30 elastic frequencies against the full FE); the Guyan path
(one dense GenericODE2) driven sample by sample with the same controller and the delay split. h = 1/8000 s.

Models: the reductions' synthetic toy satellite (``toy_satellite``) at two sizes, split into Craig–Bampton
bodies, with the study's 1 N/m axial actuator stiffness. The reference LIDAR model is used when
``activemirror.fem_import.reference`` can build its coarse variant (not yet: see the report).

Run: ``.venv/bin/python benchmarks/bench_exudyn.py [--duration 0.05]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.exudyn_model.from_fe import structure_from_components, structure_from_split
from activemirror.exudyn_model.guyan import GUYAN_SETTINGS, GuyanPlant
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.fem_import.reduction import component_models, guyan_model, split_components
from activemirror.fem_import.reduction.examples import toy_satellite

H = 1.0 / 8000.0
#: model sizes: mirror grillage n × n; Craig-Bampton fixed-interface modes; free-free modes of the
#: interface-reduced (attachment-mode) bodies
MODELS = {"coarse": dict(n=5, n_fixed=6, n_free=20), "standard": dict(n=9, n_fixed=20, n_free=20)}


def _controller(toy, mirror_mass):
    preset = table2(4000)
    k_bar = np.linalg.inv(toy.flexibility)
    n_a = toy.flexibility.shape[0]
    return MirrorController(preset.config, preset.dt_s, np.random.default_rng(1), np.zeros(n_a, dtype=int),
                            stiffness_n_per_m=k_bar, group_masses_kg=[mirror_mass])


def _report(label, steps, wall, simulated, extra=""):
    print(f"    {label:<26s} {steps / wall:8.0f} steps/s   wall/sim = {wall / simulated:7.2f}   {extra}")


def _ffrf(label, toy, structure, m_mirror, duration):
    settings = SolverSettings(step_s=H, newton_tolerance=1e-5)
    plant = ExudynPlant(structure, settings)
    f, _ = plant.eigenfrequencies_hz(36)
    f_fe = np.sqrt(np.abs(toy.fe.modes.eigenvalues[6:36])) / (2 * np.pi)
    err = np.max(np.abs(f[6:36] / f_fe - 1))
    modes = {b.name: b.n_modes for b in structure.bodies}
    print(f"  {label}: modes per body {modes}, {plant.mbs.systemData.ODE2Size()} ODE2 coordinates, "
          f"first 30 elastic frequencies vs full FE: max error {100 * err:.2f} %")
    steps = int(round(duration / H))
    mirror = _controller(toy, m_mirror)
    mirror.command(0.0, np.full(plant.n_actuators, 1e-7))
    plant.stepper.advance(1)                              # first Jacobian outside the timing
    t = time.perf_counter()
    samples = plant.run_controlled(mirror, duration)
    wall = time.perf_counter() - t
    _report("FFRF + PreStep 4 kHz", steps, wall, duration,
            f"({samples} samples, {plant.stepper.jacobian_count()} Jacobians)")
    plant.reset()
    plant.stepper.advance(1)
    t = time.perf_counter()
    plant.step(np.full(plant.n_actuators, 1e-3), np.zeros(3), steps * H)
    wall = time.perf_counter() - t
    _report("FFRF open loop", steps, wall, duration)


def bench(name, n, n_fixed, n_free, duration):
    t0 = time.perf_counter()
    toy = toy_satellite(n, k_axial=1.0)
    split = split_components(toy.fe, toy.matrices)
    comps = component_models(toy.fe, toy.matrices, n_modes=n_fixed)
    print(f"{name}: toy satellite n = {n}, {toy.flexibility.shape[0]} actuators (prep {time.perf_counter() - t0:.1f} s)")
    m_mirror = float(next(c.total_mass for c in comps if c.name == "mirror"))
    cb = structure_from_components(toy.fe, split, comps, los_grids=toy.los_grids, zeta=0.005)
    _ffrf(f"Craig-Bampton, {n_fixed} fixed-interface modes", toy, cb, m_mirror, duration)
    att = structure_from_split(toy.fe, split, n_modes=n_free, actuator_dofs="all", los_grids=toy.los_grids,
                               zeta=0.005)
    _ffrf(f"interface-reduced (hybrid), {n_free} modes + attachment modes", toy, att, m_mirror, duration)
    body = att.with_(actuators=att.actuators.with_(formulation="body"))
    _ffrf("interface-reduced, body-fixed actuators", toy, body, m_mirror, duration)

    gm = guyan_model(toy.fe, toy.matrices)
    gp = GuyanPlant.from_model(gm, GUYAN_SETTINGS.with_(step_s=H))
    mirror = _controller(toy, m_mirror)
    mirror.command(0.0, np.full(gp.n_actuators, 1e-7))
    gp.stepper.advance(1)
    meas = gp.measure()
    steps = int(round(duration / H))
    t = time.perf_counter()
    for k in range(int(round(duration * 4000))):
        cmd = mirror.step(k / 4000.0, meas.actuator_displacement)
        gp.step(cmd.force_held_n, np.zeros(3), cmd.delay_s)
        gp.step(cmd.force_n, np.zeros(3), 1 / 4000.0 - cmd.delay_s)
        meas = gp.measure()
    wall = time.perf_counter() - t
    print(f"  Guyan path: {gm.n_dofs} DOFs (dense GenericODE2, linear mode)")
    _report("Guyan + controller", steps, wall, duration, "(runner-style: step τ, step dt - τ, measure)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=0.05, help="simulated time per run [s]")
    args = parser.parse_args()
    for name, kw in MODELS.items():
        bench(name, kw["n"], kw["n_fixed"], kw["n_free"], args.duration)
    try:
        from activemirror.fem_import.reference import build  # noqa: F401
    except ImportError:
        print("reference model: not available")
    else:
        print("reference model: not benchmarked yet (its Craig-Bampton components are not part of this script)")


if __name__ == "__main__":
    main()
