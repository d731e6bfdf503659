"""Static-response identification speed (target: 3000 commands under 10 s) and accuracy per phase.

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
``--modes`` modes, 5–1000 Hz) and extrapolates to Table 3's 3000 × 0.5 s (target: under 15 minutes).  The
fused loop runs side by side with all modes and with the simulated method's default cut-off
(``studies.identify.workflow.SIMULATED_CUTOFF_HZ``); the ratios to the 15 min target are printed for both, with
the difference of their averaged positions in units of the noise (``--generic`` adds the per-sample loop).

Usage: python benchmarks/bench_identification.py [--commands N] [--levels 0 1 2 3] [--seed S] [--model H5]
       [--simulated-seconds S] [--modes M] [--generic]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import time

import numpy as np

from activemirror.control import reference_groups
from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.modal import ModalModel, modal_model
from activemirror.fem_import.reduction.signals import Signals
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
from activemirror.identification.simulated import SettledAverages
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.runner import CommandHistory, run_closed_loop
from activemirror.studies.identify.closed_loop import attitude_controller, pre_operational_config
from activemirror.studies.identify.workflow import FULL_CUTOFF_HZ, SIMULATED_CUTOFF_HZ, load_setup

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


def _truncated(modal, cutoff_hz: float):
    """``modal`` without the elastic modes above ``cutoff_hz`` (synthetic model: timing only, no residual)."""

    keep = modal.rigid | (modal.omega <= 2 * np.pi * cutoff_hz)
    return dataclasses.replace(modal, omega=modal.omega[keep], zeta=modal.zeta[keep], B=modal.B[keep],
                               C_q=modal.C_q[:, keep], mode_numbers=modal.mode_numbers[keep], rigid=modal.rigid[keep],
                               cutoff_hz=cutoff_hz)


def _models(n_modes: int, seed: int, model_path: str | None):
    """``(groups, [(label, modal)])``: the full modal model and the one of the simulated method's cut-off."""

    if model_path is None:
        full, groups, name = synthetic_modal(n_modes, seed=seed), reference_groups(), "synthetic"
        cut = _truncated(full, SIMULATED_CUTOFF_HZ)
    else:

        setup = load_setup(model_path, cutoff_hz=FULL_CUTOFF_HZ)
        full, groups, name = setup.modal, np.asarray(setup.fe.actuators.group), setup.fe.name
        cut = modal_model(setup.fe, cutoff_hz=SIMULATED_CUTOFF_HZ)
    return groups, [(f"{name}, all {full.omega.size} modes (cut-off {FULL_CUTOFF_HZ:g} Hz)", full),
                    (f"{name}, {cut.omega.size} modes (default simulated cut-off {SIMULATED_CUTOFF_HZ:g} Hz)", cut)]


def time_simulated(seconds: float, n_modes: int, seed: int, model_path: str | None, generic: bool = False) -> None:
    """Wall and CPU time of the simulated identification process, extrapolated to 3000 steps of 0.5 s.

    Each variant runs ``seconds`` and ``2 seconds`` of simulated time; the difference gives the cost per
    simulated second and the fixed per-run part, and the extrapolation uses both (a short run alone would
    charge the set-up to every second).

    The fused loop runs side by side on the full modal model and on the one of the simulated method's default
    cut-off (``studies.identify.workflow.SIMULATED_CUTOFF_HZ``), same commands and seeds; printed: each one's time
    against the 15 min target (3000 × 0.5 s = 25 min simulated), the speed ratio, and how far the two
    runs' averaged positions differ in units of their level-1 noise ``σ_p̄`` (eq. (102)).  ``generic`` adds the
    generic per-sample loop on the cut model.
    """

    groups, models = _models(n_modes, seed, model_path)
    variants = [(label, modal, True) for label, modal in models]
    if generic:
        variants.append((models[1][0] + ", generic loop", models[1][1], False))
    target_s, table3_s = 900.0, 1500.0
    results = []
    for label, modal, fused in variants:
        _simulated_loop(groups, modal, 0.5, seed, fused)  # warm-up: compilation and caches are not timed
        d1, w1, c1, _ = _simulated_loop(groups, modal, seconds, seed, fused)
        d2, w2, c2, data = _simulated_loop(groups, modal, 2 * seconds, seed, fused)
        # a run costs a fixed part (per-run set-up) plus a rate per simulated second: two lengths separate them
        rate_w, rate_c = (w2 - w1) / (d2 - d1), (c2 - c1) / (d2 - d1)
        full_wall, full_cpu = w1 + rate_w * (table3_s - d1), c1 + rate_c * (table3_s - d1)
        results.append((label, rate_w, rate_c, data))
        print(f"\nsimulated process, {label}, {groups.size} actuators, fused loop {fused}: {d1:g} s simulated in "
              f"{w1:.2f} s wall, {c1:.2f} s CPU; {d2:g} s in {w2:.2f} s wall, {c2:.2f} s CPU; marginal "
              f"{rate_c:.3f} CPU s per simulated s, per-run fixed part {c1 - rate_c * d1:.2f} s CPU")
        print(f"  3000 × 0.5 s (25 min simulated): {full_wall / 60:.1f} min wall, {full_cpu / 60:.1f} min CPU; "
              f"15 min target / time = {target_s / full_wall:.2f} (wall), {target_s / full_cpu:.2f} (CPU) "
              f"({'meets' if full_cpu < target_s else 'MISSES'} the target in CPU)")
    (_, w_full, c_full, d_full), (_, w_cut, c_cut, d_cut) = results[:2]
    sp, _ = noise_level(1).std_of_mean(n_averaged(0.5, 4000.0, 0.5))
    diff = np.abs(d_cut.p_bar_m - d_full.p_bar_m)
    print(f"\n  cut-off / all modes, per simulated second: {w_full / w_cut:.2f}× faster in wall, {c_full / c_cut:.2f}× "
          f"in CPU; averaged "
          f"positions differ by {diff.max():.2e} m at most = {diff.max() / sp:.3f} σ_p̄ (RMS "
          f"{np.sqrt(np.mean(diff**2)) / sp:.3f} σ_p̄, level-1 noise of the average {sp:.2e} m)")
    usage = resource.getrusage(resource.RUSAGE_SELF)
    print(f"  load average {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} CPUs; process CPU "
          f"{usage.ru_utime + usage.ru_stime:.1f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--commands", type=int, default=3000)
    parser.add_argument("--levels", type=int, nargs="*", default=[1])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model", default=None, help="FEModel HDF5 (default: the synthetic stiffness)")
    parser.add_argument("--simulated-seconds", type=float, default=10.0,
                        help="simulated seconds of the timed simulated process (0: skip)")
    parser.add_argument("--modes", type=int, default=3809,
                        help="modes of the synthetic simulated-process model (default: the standard model's count)")
    parser.add_argument("--generic", action="store_true", help="also time the generic per-sample loop")
    args = parser.parse_args()
    model = None if args.model is None else load_model(args.model)
    print(f"stiffness: {'synthetic' if model is None else args.model}")
    for optimized in (False, True):
        for level in args.levels:
            report(run(args.commands, args.seed, level, optimized, model), args.commands, level, optimized)
    if args.simulated_seconds > 0:
        time_simulated(args.simulated_seconds, args.modes, args.seed, args.model, args.generic)


if __name__ == "__main__":
    main()
