"""Subcommands of the studies stage: ``demo`` (the main job) and ``run`` (one study file)."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

logger = logging.getLogger(__name__)

__all__ = ["register"]


def register(subparsers) -> None:
    """Add ``demo`` and ``run`` to the top-level parser."""
    p = subparsers.add_parser(
        "demo", help="the main job: reference model, closed-loop step and ±2 µm random runs, figures, summary",
        description="The main job: builds (or reuses from the cache) the reference LIDAR satellite model with "
        "MYSTRAN, reduces it to modes up to 1000 Hz with static residualization, and runs in closed loop (Table 2 "
        "mirror controller at 4000 Hz, Table 1 attitude loop) a step response and a random ±2 µm history on the "
        "modal engine, and the step on the Exudyn FFRF plant. Writes results (HDF5), figures (PNG) and summary.md "
        "under OUT and prints the summary (precision per command step vs ±200 nm, max force vs 0.2 N, LOS range).")
    p.add_argument("--preset", choices=("coarse", "standard", "fine"), default="standard",
                   help="mesh preset of the reference model (default standard)")
    p.add_argument("--out", type=Path, default=Path("results/demo"), metavar="DIR", help="output folder")
    p.add_argument("--seed", type=int, default=2007, help="seed of the random history and the noise (default 2007)")
    p.add_argument("--no-exudyn", action="store_true", help="skip the Exudyn FFRF step response")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_demo_command)

    r = subparsers.add_parser(
        "run", help="run one study file (YAML) in closed loop",
        description="Run the study in STUDY.yaml (keys: name, model, reduction, controller, history, output; see "
        "activemirror.studies.config) and write results (HDF5), figures and a summary row (JSON) under OUT. "
        "Unknown keys and out-of-range values are rejected with the key path and the unit.")
    r.add_argument("study", type=Path, help="study file (YAML)")
    r.add_argument("--plant", choices=("modal", "exudyn", "guyan"), default="modal",
                   help="structure model: linear modal engine (default), Exudyn FFRF system, Exudyn Guyan path")
    r.add_argument("--out", type=Path, default=None, metavar="DIR", help="output folder (default results/<name>)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_run_command)


def _demo_command(args: argparse.Namespace) -> int:
    from .demo import run_demo  # noqa: PLC0415

    table = run_demo(args.out, preset=args.preset, seed=args.seed, exudyn=not args.no_exudyn,
                     progress=not args.no_progress)
    sys.stdout.write(table + "\n")
    sys.stdout.write(f"results, figures and summary.md in {args.out}\n")
    return 0


def _run_command(args: argparse.Namespace) -> int:
    from .config import load_study  # noqa: PLC0415
    from .study import run_study, summary_table  # noqa: PLC0415

    config = load_study(args.study)
    out = args.out or Path("results") / config.name
    row = run_study(config, out, plant=args.plant, progress=not args.no_progress)
    sys.stdout.write(summary_table([row]) + "\n")
    return 0
