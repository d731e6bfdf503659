"""Subcommands of the studies stage: ``demo`` (the main job)."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

logger = logging.getLogger(__name__)

__all__ = ["register"]


def register(subparsers) -> None:
    """Add ``demo`` to the top-level parser."""
    p = subparsers.add_parser(
        "demo", help="the main job: build (or reuse) the reference LIDAR model and summarise it",
        description="The main job. At this stage of the project it builds (or reuses from the cache) the reference "
        "LIDAR telescope satellite model with MYSTRAN and writes its summary (mass budget, frequencies [Hz], "
        "actuator flexibility checks) under OUT; closed-loop studies join it as they land.")
    p.add_argument("--preset", choices=("coarse", "standard", "fine"), default="coarse",
                   help="mesh preset of the reference model (default coarse)")
    p.add_argument("--out", type=Path, default=Path("results/demo"), metavar="DIR", help="output folder")
    p.set_defaults(func=_demo_command)


def _demo_command(args: argparse.Namespace) -> int:
    from activemirror.fem_import import reference  # noqa: PLC0415

    build = getattr(reference, "build_reference_model", None)
    info = getattr(reference, "model_info", None)
    if build is None or info is None:
        from activemirror.errors import ActiveMirrorError  # noqa: PLC0415

        raise ActiveMirrorError("the reference model generator is not installed in this version")
    model_dir = build(args.preset, out_dir=args.out / f"model-{args.preset}")
    summary = info(model_dir)
    path = args.out / "summary.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(summary, indent=2))
    sys.stdout.write(json.dumps(summary, indent=2) + "\n")
    logger.info("summary written to %s", path)
    return 0
