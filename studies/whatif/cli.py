"""``activemirror hinge-whatif``: the command line of the hinge what-if sweeps (:mod:`.hinge_sweep`)."""

from __future__ import annotations

import sys
from pathlib import Path

from activemirror.errors import ConfigError
from activemirror.studies.setup.config import ModelConfig, model_folder
from activemirror.studies.setup.study import load_model
from activemirror.studies.whatif.hinge_sweep import (
    base_study,
    model_preset,
    run_whatif,
    summary_markdown,
    whatif_points,
)

__all__ = ["register"]


def register(subparsers) -> None:
    """Add ``activemirror hinge-whatif``."""
    p = subparsers.add_parser(
        "hinge-whatif", help="petal-hinge stiffening and hinge dampers on the Exudyn FFRF system (§11 sim. 4)",
        description="Change the petal hinges of a built reference model's Exudyn FFRF system as connector "
        "parameters (no new MYSTRAN run): hinge stiffness from the single-DOF target frequency F, k = (2πF)²J "
        "(J: the petal inertia booked by the deck), and/or a rotational hinge damper from the single-DOF damping "
        "ratio ζ, c = 2ζ√(kJ), at the model's stiffness. Per point: the linearized hinge modes (frequencies, "
        "damping ratios) and the closed-loop rigid-motion history of §11 simulation 4 (±0.5 mm, 0.5 s steps) "
        "with its end-of-step error and settling fraction; OUT/summary.md/.json name the value from which ±200 "
        "nm is met. The FFRF system runs far slower than the modal engine (--linear-only: the modes alone).")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--model-dir", type=Path, default=None, metavar="DIR",
                     help="a reference model folder (femodel.h5, components.h5, deck/) with baseline hinges")
    src.add_argument("--preset", choices=("coarse", "standard", "fine"), default=None,
                     help="build (or reuse) this baseline reference preset under OUT/model-<preset> (default coarse)")
    p.add_argument("--stiffness-hz", type=float, nargs="+", default=(), metavar="F",
                   help="single-DOF hinge frequencies to sweep [Hz], e.g. 6 12 20 30")
    p.add_argument("--damping-ratio", type=float, nargs="+", default=(), metavar="Z",
                   help="single-DOF hinge damping ratios at the model's stiffness, e.g. 0.05 0.2 0.5")
    p.add_argument("--steps", type=int, default=1, metavar="N", help="command steps per point (default 1)")
    p.add_argument("--step-s", type=float, default=0.5, metavar="S", help="command step [s] (default 0.5, §11)")
    p.add_argument("--linear-only", action="store_true", help="only the linearized hinge modes (seconds per point)")
    p.add_argument("--noise-off", action="store_true",
                   help="sensor/actuator noise and quantization off (the plants' difference alone, e.g. with "
                   "--compare-modal)")
    p.add_argument("--compare-modal", type=Path, default=None, metavar="DIR",
                   help="also run the stiffness points on the modal engine of FE models rebuilt per target (built or "
                   "reused under DIR as model-<preset>-<F>hz)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="points in parallel on a Dask LocalCluster of N processes (default 1: one after the other)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder (re-running resumes)")
    p.set_defaults(func=_command)


def _command(args) -> int:
    if args.steps < 1 or not args.step_s > 0 or args.workers < 1:
        raise ConfigError(f"hinge-whatif: --steps {args.steps}, --step-s {args.step_s}, --workers {args.workers}: "
                          "all must be positive")
    points = whatif_points(args.stiffness_hz, args.damping_ratio)
    preset = args.preset or ("coarse" if args.model_dir is None else model_preset(args.model_dir))
    if args.model_dir is None:
        cfg = ModelConfig(preset=preset)
        load_model(cfg, args.out, figures=False, reuse=True)
        model_dir = model_folder(cfg, args.out)
    else:
        model_dir = args.model_dir
    config = base_study(args.steps, args.step_s, preset=preset, noise=not args.noise_off)
    summary = run_whatif(points, config, model_dir, args.out, closed_loop=not args.linear_only, workers=args.workers,
                         modal_models_dir=args.compare_modal)
    sys.stdout.write(summary_markdown(summary) + "\n")
    return 0 if all(r["status"] == "ok" for r in summary["stiffness"] + summary["damping"]) else 1
