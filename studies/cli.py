"""Subcommands of the studies stage: ``demo`` (the main job)."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

logger = logging.getLogger(__name__)

__all__ = ["register"]


def register(subparsers) -> None:
    """Add ``demo`` to the top-level parser."""
    p = subparsers.add_parser(
        "demo", help="the main job: reference model, closed-loop step and ±2 µm random runs, figures, summary",
        description="The main job: builds (or reuses from the cache) the reference LIDAR satellite model with "
        "MYSTRAN, reduces it to modes up to 1000 Hz with static residualization, and runs in closed loop (Table 2 "
        "mirror controller at 4000 Hz, Table 1 attitude loop) a step response and a random ±2 µm history on the "
        "modal engine. Writes results (HDF5), figures (PNG) and summary.md under OUT and prints the summary "
        "(precision per command step vs ±200 nm, max force vs 0.2 N, line-of-sight range).")
    p.add_argument("--preset", choices=("coarse", "standard", "fine"), default="standard",
                   help="mesh preset of the reference model (default standard)")
    p.add_argument("--out", type=Path, default=Path("results/demo"), metavar="DIR", help="output folder")
    p.add_argument("--seed", type=int, default=2007, help="seed of the random history and the noise (default 2007)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_demo_command)


def _demo_command(args: argparse.Namespace) -> int:
    from .demo import run_demo  # noqa: PLC0415

    table = run_demo(args.out, preset=args.preset, seed=args.seed, progress=not args.no_progress)
    sys.stdout.write(table + "\n")
    sys.stdout.write(f"results, figures and summary.md in {args.out}\n")
    return 0
