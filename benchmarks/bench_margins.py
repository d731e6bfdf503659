"""Time of the loop-margin analysis of the study's mirror loop on a reference model, in one run.

``activemirror margins`` on ``sim01_step`` (Table 2 at 4 kHz, delay ½ sample with eq. (63)): the cut loop,
the frequency grid, the margins of the whole loop and of the seven actuator groups, the Nyquist verdict, and
the closed-loop eigenvalue problem that gives the spectral radius and the least damped poles; both
stability verdicts are printed side by side.  The variants compared in the same run: the plant response in
its modal form (:func:`~activemirror.control.loopsplit.plant_response`) against the dense state-space
evaluation (:meth:`~activemirror.control.loopsplit.StateSpace.response`) on a few frequencies (a ratio).

Default the standard reference model (built under ``--model-dir`` or reused; MYSTRAN results are cached;
``--model DIR`` reads the ``femodel.h5`` of a folder as it is), with the modes above ``--cutoff`` Hz as static
flexibility; ``--preset coarse`` for a quick run.

Run: ``.venv/bin/python benchmarks/bench_margins.py [--preset standard|coarse] [--cutoff 300]
[--frequencies 300] [--per-mode 5] [--model-dir DIR | --model DIR]``.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from activemirror.control.loopsplit import plant_response
from activemirror.fem_import.model import FEMODEL_FILE, load_femodel
from activemirror.fem_import.reference import build_reference_model
from activemirror.studies.design.margins import MarginSettings, actuator_groups, analyse, study_loop
from activemirror.studies.setup.catalogue import reference_study_files
from activemirror.studies.setup.config import apply_overrides, load_study_file


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=("coarse", "standard"), default="standard")
    ap.add_argument("--cutoff", type=float, default=300.0, metavar="HZ",
                    help="modes above HZ as static flexibility (default 300; 0: every mode)")
    ap.add_argument("--frequencies", type=int, default=300, metavar="N", help="log-spaced frequencies")
    ap.add_argument("--per-mode", type=int, default=5, metavar="N", help="frequencies around each mode")
    ap.add_argument("--model-dir", type=Path, default=Path("results/bench"), metavar="DIR",
                    help="folder where the reference model is built or reused as model-<preset>-baseline/")
    ap.add_argument("--model", type=Path, default=None, metavar="DIR",
                    help="a folder holding a built femodel.h5 of the preset, read as it is (nothing is written there)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    start = time.perf_counter()
    if args.model is not None:
        path = args.model / FEMODEL_FILE
    else:
        path = build_reference_model(args.preset, out_dir=args.model_dir / f"model-{args.preset}-baseline",
                                     figures=False)
    fe = load_femodel(path)
    step = next(p for p in reference_study_files() if p.stem == "sim01_step")
    study = apply_overrides(load_study_file(step).variants[0][1], {"model.preset": args.preset})
    print(f"model {args.preset}: {fe.modes.count} FE modes, {fe.actuators.count} actuators "
          f"(built or read in {time.perf_counter() - start:.1f} s)")
    settings = MarginSettings(n_base=args.frequencies, per_mode=args.per_mode, cutoff_hz=args.cutoff or None)
    with threadpool_limits(limits=1, user_api="blas"):
        t0 = time.perf_counter()
        loop = study_loop(study, fe, cutoff_hz=settings.cutoff_hz)
        t1 = time.perf_counter()
        report = analyse(loop, actuator_groups(fe), settings)
        t2 = time.perf_counter()
        w = report.loop.omega_rad_s[1:4]
        modal = time.perf_counter()
        p_modal = plant_response(loop.split, w)
        modal = time.perf_counter() - modal
        dense = time.perf_counter()
        p_dense = loop.split.plant_ss().response(w)
        dense = time.perf_counter() - dense
    lm = report.loop
    print(f"loop: {loop.plant.n_modes} modes (cut-off {args.cutoff or 'none'} Hz), {lm.omega_rad_s.size} frequencies; "
          f"cut {t1 - t0:.1f} s, margins + eigenvalues {t2 - t1:.1f} s (analysis {report.wall_s:.1f} s)")
    print(f"stability: Nyquist {lm.nyquist_stable} ({lm.winding:.3f} turns), eigenvalues {report.eigen_stable} "
          f"(max |z| = {report.spectral_radius:.9f})")
    print(f"|S|inf = {lm.peak_s:.4g}, |T|inf = {lm.peak_t:.4g}")
    for g in (lm.whole, *lm.groups):
        print(f"  {g.name:>10}: GM {g.common.gain_margin:.4g} at {g.common.phase_crossover_rad_s / 2 / np.pi:.4g} Hz, "
              f"PM {g.common.phase_margin_deg:.4g} deg at {g.common.gain_crossover_rad_s / 2 / np.pi:.4g} Hz, "
              f"disk {g.disk_margin:.4g}, loop-at-a-time disk {g.loop_at_a_time_disk:.4g}")
    for p in report.poles[:5]:
        print(f"  pole {p.frequency_hz:.5g} Hz, damping {p.damping_ratio:.4g}")
    agree = np.abs(p_modal - p_dense).max() / np.abs(p_dense).max()
    print(f"plant response on {w.size} frequencies: modal form {modal:.3f} s, dense state space {dense:.3f} s "
          f"(ratio {dense / max(modal, 1e-9):.0f}); largest relative difference {agree:.2e}")
    print(f"total {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
