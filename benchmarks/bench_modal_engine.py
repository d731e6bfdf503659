"""Modal engine speed: real-time factor at 4 kHz and the ratio to a naive dense state-space loop, measured side
by side in one run (issue: closed-loop simulation). Usage: python benchmarks/bench_modal_engine.py [--modes N]."""

from __future__ import annotations

import argparse
import time

import numpy as np

from activemirror.fem_import.reduction.modal import ModalModel
from activemirror.fem_import.reduction.signals import Signals
from activemirror.studies.modal_engine import ModalEngine, dense_discrete_state_space

RATE_HZ = 4000.0


def synthetic_model(n_modes: int, n_act: int = 186, n_los: int = 4, seed: int = 0) -> ModalModel:
    """Random mass-normalised modal model of the reference size (3 rigid rotations, 0.5 % damping)."""
    rng = np.random.default_rng(seed)
    omega = np.r_[np.zeros(3), np.sort(rng.uniform(2 * np.pi * 1, 2 * np.pi * 1000, n_modes - 3))]
    x = rng.normal(size=(n_act, n_modes))
    b = np.hstack([x.T, rng.normal(size=(n_modes, 3))])
    c = np.vstack([x, rng.normal(size=(3 + 6 * n_los, n_modes))])
    d = np.zeros((c.shape[0], b.shape[1]))
    d[:n_act, :n_act] = np.eye(n_act) * 1e-7
    return ModalModel(omega=omega, zeta=np.full(n_modes, 0.005), B=b, C_q=c, D=d,
                      inputs=Signals(("actuator_force", "attitude_torque"), (n_act, 3)),
                      outputs=Signals(("actuator_displacement", "attitude", "los_points"), (n_act, 3, 6 * n_los)),
                      mode_numbers=np.arange(n_modes), rigid=omega == 0, cutoff_hz=1000.0, residualized=True)


def time_engine(model: ModalModel, steps: int) -> float:
    engine = ModalEngine(model)
    force, torque = np.full(186, 1e-3), np.zeros(3)
    dt = 1 / RATE_HZ
    engine.advance(force, torque, dt)
    start = time.perf_counter()
    for _ in range(steps):
        engine.advance(force, torque, dt)
    return (time.perf_counter() - start) / steps


def time_dense(model: ModalModel, steps: int) -> float:
    a_d, b_d = dense_discrete_state_space(model, 1 / RATE_HZ)
    n = model.omega.size
    c = np.hstack([model.C_q, np.zeros_like(model.C_q)])
    x, u = np.zeros(2 * n), np.full(b_d.shape[1], 1e-3)
    start = time.perf_counter()
    for _ in range(steps):
        x = a_d @ x + b_d @ u
        _ = c @ x + model.D @ u
    return (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--modes", type=int, nargs="*", default=[500, 1000])
    parser.add_argument("--steps", type=int, default=4000)
    args = parser.parse_args()
    print(f"{'modes':>6} {'engine µs/step':>15} {'dense µs/step':>14} {'dense/engine':>13} {'engine x real time':>19}")
    for n in args.modes:
        model = synthetic_model(n)
        t_engine = time_engine(model, args.steps)
        t_dense = time_dense(model, max(args.steps // 10, 200))
        print(f"{n:6d} {t_engine * 1e6:15.1f} {t_dense * 1e6:14.1f} {t_dense / t_engine:13.1f} "
              f"{1 / (RATE_HZ * t_engine):19.1f}")


if __name__ == "__main__":
    main()
