"""Modal engine speed, measured side by side in one run:

* the engine alone per 4 kHz control sample (delay split of Fig. 4a included) and the naive dense state-space
  loop x ← A_d x + B_d u with full matrices doing the same split, and their ratio;
* the closed loop (engine + Table 2 mirror controller, full chain, 186 actuators) as a real-time factor, with
  the fused compiled loop (``activemirror.studies.engine.fast_loop``, the default) and the generic per-sample loop.

``benchmarks/bench_closed_loop.py`` has the full comparison (attitude loop, naive dense closed loop, CPU times,
the standard model).

Usage: python benchmarks/bench_modal_engine.py [--modes 500 1000] [--seconds 1.0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import reference_groups, table2
from activemirror.fem_import.reduction.modal import ModalModel
from activemirror.fem_import.reduction.signals import Signals
from activemirror.studies.engine import histories
from activemirror.studies.engine.modal_engine import ModalEngine, dense_discrete_state_space
from activemirror.studies.engine.recorder import Recorder
from activemirror.studies.engine.runner import run_closed_loop
from activemirror.studies.engine.warmup import compile_kernel

RATE_HZ = 4000.0
DT = 1 / RATE_HZ
TAU = 0.5 * DT  # half-sample A/D/A + computation delay (study §11)


def synthetic_model(n_modes: int, n_act: int = 186, n_los: int = 4, seed: int = 0) -> ModalModel:
    """Random mass-normalised modal model of the reference size (3 rigid rotations, 0.5 % damping), with a
    stiffness scale like the reference mirrors (actuator flexibility ~1e-4 m/N)."""
    rng = np.random.default_rng(seed)
    omega = np.r_[np.zeros(3), np.sort(rng.uniform(2 * np.pi * 20, 2 * np.pi * 1000, n_modes - 3))]
    x = rng.normal(size=(n_act, n_modes)) * 0.3
    x[:, :3] = 0.0
    b = np.hstack([x.T, np.r_[np.eye(3) * 0.03, np.zeros((n_modes - 3, 3))]])
    c = np.vstack([x, np.c_[np.eye(3) * 0.03, np.zeros((3, n_modes - 3))], rng.normal(size=(6 * n_los, n_modes)) * 1e-3])
    d = np.zeros((c.shape[0], b.shape[1]))
    d[:n_act, :n_act] = np.eye(n_act) * 1e-6
    return ModalModel(omega=omega, zeta=np.full(n_modes, 0.005), B=b, C_q=c, D=d,
                      inputs=Signals(("actuator_force", "attitude_torque"), (n_act, 3)),
                      outputs=Signals(("actuator_displacement", "attitude", "los_points"), (n_act, 3, 6 * n_los)),
                      mode_numbers=np.arange(n_modes), rigid=omega == 0, cutoff_hz=1000.0, residualized=True)


def time_engine(model: ModalModel, samples: int) -> float:
    engine = ModalEngine(model)
    f1, f2, torque = np.full(186, 1e-3), np.full(186, 2e-3), np.zeros(3)
    engine.step_split(f1, f2, torque, TAU, DT)
    start = time.perf_counter()
    for _ in range(samples):
        engine.step_split(f1, f2, torque, TAU, DT)
        engine.measure()
    return (time.perf_counter() - start) / samples


def time_dense(model: ModalModel, samples: int) -> float:
    a1, b1 = dense_discrete_state_space(model, TAU)
    a2, b2 = dense_discrete_state_space(model, DT - TAU)
    n = model.omega.size
    c = np.hstack([model.C_q, np.zeros_like(model.C_q)])
    x, u1, u2 = np.zeros(2 * n), np.full(b1.shape[1], 1e-3), np.full(b1.shape[1], 2e-3)
    start = time.perf_counter()
    for _ in range(samples):
        x = a1 @ x + b1 @ u1
        x = a2 @ x + b2 @ u2
        _ = c @ x + model.D @ u2
    return (time.perf_counter() - start) / samples


def time_closed_loop(model: ModalModel, seconds: float, fused: bool) -> float:
    preset = table2(4000)
    rng = np.random.default_rng(1)
    n_steps = max(int(round(seconds / 0.5)), 1)
    history = histories.random_shapes(rng, 186, 2e-6, n_steps)
    stiffness = np.eye(186) * 1e4
    mirror = MirrorController(preset.config, preset.dt_s, rng, reference_groups(), stiffness_n_per_m=stiffness)
    recorder = Recorder(186, preset.dt_s, 0.5, decimate=8)
    engine = ModalEngine(model)
    engine.split_coefficients(TAU, DT)  # setup outside the timing
    start = time.perf_counter()
    run_closed_loop(engine, mirror, history, recorder=recorder, progress=False, fused=fused)
    return (time.perf_counter() - start) / history.duration_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--modes", type=int, nargs="*", default=[500, 1000])
    parser.add_argument("--seconds", type=float, default=1.0, help="simulated time of the closed-loop runs [s]")
    args = parser.parse_args()
    compile_kernel()  # numba: compile or load the cache outside the timings
    print(f"{'modes':>6} {'engine µs/sample':>17} {'dense µs/sample':>16} {'dense/engine':>13} "
          f"{'fused loop x real time':>23} {'generic loop x real time':>25}")
    for n in args.modes:
        model = synthetic_model(n)
        with threadpool_limits(limits=1, user_api="blas"):
            t_engine = time_engine(model, 4000)
            t_dense = time_dense(model, 400)
        fused = time_closed_loop(model, args.seconds, True)
        generic = time_closed_loop(model, args.seconds, False)
        print(f"{n:6d} {t_engine * 1e6:17.1f} {t_dense * 1e6:16.1f} {t_dense / t_engine:13.1f} {1 / fused:23.2f} "
              f"{1 / generic:25.2f}")


if __name__ == "__main__":
    main()
