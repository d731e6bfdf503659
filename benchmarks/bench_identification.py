"""Static-response identification speed (issue 8 target: 3000 commands under 10 s) and accuracy per phase.

A synthetic stiffness of the reference layout (n_act = 186: a central mirror of 36 actuators and six petals
of 25, ``activemirror.control.reference_groups``): per mirror an elastic block with eigenvalues in
[2e3, 1e4] N/m whose null space is the piston, 1 N/m bearings on every actuator, and a weak SPD coupling
between mirrors.  Table 3 settings: K_P = 1000 N/m, 3000 steps of 0.5 s at 4 kHz with the second half of
each step averaged (eq. (103): n = 1000), §11 noise level 1 with 16-bit quantization.

``--model femodel.h5`` uses instead the residualized flexibility K̄⁻¹ (eq. (99)) and the groups of a saved
FEModel, e.g. the coarse reference model (``activemirror.fem_import.reference``).

``--simulated-seconds S`` (default 10) also times the simulated process (closed loop without feedforward on
the modal engine, Table 2 controller with level-1 noise, Table 1 attitude loop where the model has one,
settled-end averaging) for S simulated seconds on the modal model of ``--model`` (or a random modal model of
``--modes`` modes) and extrapolates to Table 3's 3000 × 0.5 s (target: under 15 minutes); with a runner that
offers ``fused=`` the generic and the fused loop are timed side by side.

Usage: python benchmarks/bench_identification.py [--commands N] [--levels 0 1 2 3] [--seed S] [--model H5]
       [--simulated-seconds S] [--modes M]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from activemirror.control import reference_groups
from activemirror.identification import (
    RecursiveLDL,
    StaticPlant,
    add_averaging_errors,
    identify_ldl,
    identify_qr,
    n_averaged,
    noise_level,
    one_step_position_error,
    optimized_commands,
    random_commands,
    steady_response,
    stiffness_errors,
)

KP, STROKE = 1000.0, 5e-4


def synthetic_stiffness(groups: np.ndarray, rng: np.random.Generator, k_bearing: float = 1.0) -> np.ndarray:
    """Block stiffness with nearly free pistons (K̄ r_g ≈ k_b r_g) and a weak inter-mirror coupling [N/m]."""
    n = groups.size
    k = np.zeros((n, n))
    for g in np.unique(groups):
        idx = np.flatnonzero(groups == g)
        m = idx.size
        q, _ = np.linalg.qr(np.c_[np.ones(m), rng.standard_normal((m, m - 1))])
        k[np.ix_(idx, idx)] = (q * np.r_[0.0, rng.uniform(2e3, 1e4, m - 1)]) @ q.T
    w = rng.standard_normal((n, 12)) * 3.0  # petal–centre couplings of a few N/m
    centred = w - (groups[:, None] == np.unique(groups)) @ (
        ((groups[:, None] == np.unique(groups)).T @ w) / np.bincount(groups)[:, None])
    return k + centred @ centred.T + k_bearing * np.eye(n)


def timed(label: str, times: dict, fn, *args, **kwargs):
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    times[label] = time.perf_counter() - start
    return out


def load_model(path: str) -> tuple[np.ndarray, np.ndarray]:
    """``(K̄ [N/m], groups)`` of a saved FEModel: the inverse of its symmetrized actuator flexibility."""
    from activemirror.fem_import.model import load_femodel

    fe = load_femodel(path)
    flex = fe.actuator_flexibility()
    return np.linalg.inv(0.5 * (flex + flex.T)), np.asarray(fe.actuators.group)


def run(n_commands: int, seed: int, level: int, optimized: bool, model: tuple | None = None) -> dict:
    rng = np.random.default_rng(seed)
    times: dict[str, float] = {}
    if model is None:
        groups = reference_groups()
        k = synthetic_stiffness(groups, rng)
    else:
        k, groups = model
    f0 = rng.uniform(-2e-2, 0.0, groups.size)
    plant = timed("flexibility K̄⁻¹", times, lambda: StaticPlant(np.full(groups.size, KP), np.linalg.inv(k), f0))
    if optimized:
        oc = timed("optimized commands", times, optimized_commands, rng, plant, n_commands, 0.1, 0.18, groups,
                   STROKE)
        clean = oc.steady
    else:
        p_req = timed("random commands", times, random_commands, rng, n_commands, groups.size, 1e-5)
        clean = timed("steady state (1 LU)", times, steady_response, plant, p_req)
    n_avg = n_averaged(0.5, 4000.0, 0.5)
    data = timed("eq. (102) errors", times, add_averaging_errors, clean, noise_level(level), n_avg, rng)
    est = timed("LDL solve", times, identify_ldl, data.p_bar_m, data.f_bar_n)
    static_total = sum(times.values())
    qr = timed("QR solve", times, identify_qr, data.p_bar_m, data.f_bar_n)
    # on line the scale must be known before the data: the command amplitude (±10 µm, or half the stroke)
    rls = RecursiveLDL(groups.size, position_scale_m=STROKE / 2 if optimized else 1e-5)
    start = time.perf_counter()
    for row_p, row_f in zip(data.p_bar_m, data.f_bar_n, strict=True):
        rls.update(row_p, row_f)
    rec = rls.estimate()
    times["recursive LDL"] = time.perf_counter() - start
    p_test = rng.uniform(-1e-4, 1e-4, (20, groups.size))  # §11 Fig. 39: ±100 µm random commands
    floor = one_step_position_error(k, est.stiffness_n_per_m, plant.kp_n_per_m, p_test, np.zeros_like(p_test))
    return {"times": times, "static_total": static_total, "ldl": est, "qr": qr, "rec": rec, "k": k,
            "f_rms": float(np.sqrt(np.mean(clean.f_bar_n**2))), "n_avg": n_avg, "floor": floor}


def report(res: dict, n_commands: int, level: int, optimized: bool) -> None:
    print(f"\nn_act = {res['k'].shape[0]}, {n_commands} commands ({'optimized' if optimized else 'random ±10 µm'}), "
          f"noise level {level}, n = {res['n_avg']} averaged samples, RMS force {res['f_rms']:.3g} N")
    for label, t in res["times"].items():
        print(f"  {label:<22s} {t:8.3f} s")
    ok = "meets" if res["static_total"] < 10.0 else "MISSES"
    print(f"  static-response identification total {res['static_total']:.3f} s ({ok} the 10 s target)")
    print(f"  batch LDL {res['times']['LDL solve']:.3f} s | QR {res['times']['QR solve']:.3f} s | "
          f"recursive LDL, {n_commands} rank-1 updates + estimate {res['times']['recursive LDL']:.3f} s")
    for name in ("ldl", "qr", "rec"):
        e = stiffness_errors(res[name].stiffness_n_per_m, res["k"])
        print(f"  {name:<4s} diag max |e| {e.max_abs_diagonal_pct:9.3g} %  RMS {e.rms_diagonal_pct:9.3g} %  "
              f"off-diag max {e.max_abs_off_diagonal_pct:9.3g} %  Frobenius {100 * e.frobenius_rel:9.3g} %")
    gap = np.linalg.norm(res["rec"].stiffness_n_per_m - res["ldl"].stiffness_n_per_m) / np.linalg.norm(res["k"])
    print(f"  recursive vs batch: relative difference {gap:.2e}")
    print(f"  one-step position error on ±100 µm commands (eq. (68)): RMS {np.sqrt(np.mean(res['floor']**2)):.3g} m,"
          f" max {np.abs(res['floor']).max():.3g} m")


def synthetic_modal(n_modes: int, n_act: int = 186, seed: int = 0):
    """Random mass-normalised modal model of the reference size: elastic modes 5–1000 Hz, 0.5 % damping."""
    from activemirror.fem_import.reduction.modal import ModalModel
    from activemirror.fem_import.reduction.signals import Signals

    rng = np.random.default_rng(seed)
    omega = np.sort(rng.uniform(2 * np.pi * 5, 2 * np.pi * 1000, n_modes))
    x = rng.normal(size=(n_act, n_modes)) * 0.3
    n_los = 4
    b = np.hstack([x.T, np.zeros((n_modes, 3))])
    c = np.vstack([x, np.zeros((3 + 6 * n_los, n_modes))])
    return ModalModel(omega=omega, zeta=np.full(n_modes, 0.005), B=b, C_q=c, D=np.zeros((c.shape[0], b.shape[1])),
                      inputs=Signals(("actuator_force", "attitude_torque"), (n_act, 3)),
                      outputs=Signals(("actuator_displacement", "attitude", "los_points"), (n_act, 3, 6 * n_los)),
                      mode_numbers=np.arange(1, n_modes + 1), rigid=np.zeros(n_modes, bool), cutoff_hz=1000.0,
                      residualized=True)


def _simulated_loop(fe_groups, modal, seconds: float, seed: int, fused):
    """One simulated-process run (pre-operational loop of level 1, attitude loop where the model has one)."""
    from activemirror.control.mirror import MirrorController
    from activemirror.control.presets import table2
    from activemirror.identification.closed_loop import attitude_controller, pre_operational_config
    from activemirror.identification.simulated import SettledAverages
    from activemirror.studies.modal_engine import ModalEngine
    from activemirror.studies.runner import CommandHistory, run_closed_loop

    preset = table2(4000)
    rng = np.random.default_rng(seed)
    steps = max(1, int(round(seconds / 0.5)))
    history = CommandHistory(0.5, random_commands(rng, steps, fe_groups.size, 1e-5), np.zeros((steps, 3)))
    engine = ModalEngine(modal)
    mirror = MirrorController(pre_operational_config(preset.config, 1, 0.5), preset.dt_s, rng, fe_groups)
    rec = SettledAverages(fe_groups.size, preset.dt_s, 0.5, 0.5)
    kwargs = {} if fused is None else {"fused": fused}
    wall, cpu = time.perf_counter(), time.process_time()
    run_closed_loop(engine, mirror, history, attitude=attitude_controller(modal, rng), recorder=rec, progress=False,
                    **kwargs)
    return history.duration_s, time.perf_counter() - wall, time.process_time() - cpu, rec.steady_data()


def time_simulated(seconds: float, n_modes: int, seed: int, model_path: str | None) -> None:
    """Wall and CPU time of the simulated identification process, extrapolated to 3000 steps of 0.5 s.

    With a fused runner (``run_closed_loop(..., fused=...)``) the generic and the fused loop run side by side
    on the same commands and seeds, and their steady data are compared.
    """
    import inspect

    from activemirror.studies.runner import run_closed_loop

    if model_path is None:
        modal, groups, label = synthetic_modal(n_modes, seed=seed), reference_groups(), f"synthetic, {n_modes} modes"
    else:
        from activemirror.identification.workflow import load_setup

        setup = load_setup(model_path)
        modal, groups = setup.modal, np.asarray(setup.fe.actuators.group)
        label = f"{setup.fe.name}, {modal.omega.size} modes"
    has_fused = "fused" in inspect.signature(run_closed_loop).parameters
    variants = (("generic loop", False), ("fused loop", True)) if has_fused else (("current loop", None),)
    results = {}
    for name, fused in variants:
        _simulated_loop(groups, modal, 0.5, seed, fused)  # warm-up: compilation and caches are not timed
        duration, wall, cpu, data = _simulated_loop(groups, modal, seconds, seed, fused)
        results[name] = (wall, data)
        full = wall / duration * 1500.0
        ok = "meets" if full < 900.0 else "MISSES"
        print(f"\nsimulated process ({name}), {label}, {groups.size} actuators: {duration:g} s simulated in "
              f"{wall:.2f} s wall, {cpu:.2f} s CPU ({duration / wall:.2f} × real time); 3000 × 0.5 s = 25 min "
              f"simulated would take {full / 60:.1f} min wall ({ok} the 15 min target), "
              f"{cpu / duration * 1500.0 / 60:.1f} min CPU")
    if len(results) == 2:
        (w0, d0), (w1, d1) = results.values()
        diff = np.abs(d1.p_bar_m - d0.p_bar_m).max()
        print(f"  fused / generic wall-time ratio {w0 / w1:.2f}; largest difference of the averaged positions "
              f"{diff:.2e} m")
    print(f"  load average {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} CPUs")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--commands", type=int, default=3000)
    parser.add_argument("--levels", type=int, nargs="*", default=[1])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model", default=None, help="FEModel HDF5 (default: the synthetic stiffness)")
    parser.add_argument("--simulated-seconds", type=float, default=10.0,
                        help="simulated seconds of the timed simulated process (0: skip)")
    parser.add_argument("--modes", type=int, default=500, help="modes of the simulated-process model")
    args = parser.parse_args()
    model = None if args.model is None else load_model(args.model)
    print(f"stiffness: {'synthetic' if model is None else args.model}")
    for optimized in (False, True):
        for level in args.levels:
            report(run(args.commands, args.seed, level, optimized, model), args.commands, level, optimized)
    if args.simulated_seconds > 0:
        time_simulated(args.simulated_seconds, args.modes, args.seed, args.model)


if __name__ == "__main__":
    main()
