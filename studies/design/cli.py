"""Subcommand ``margins`` of the design what-ifs: the loop margins of a study's mirror loop
(:mod:`activemirror.studies.design.margins`)."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import activemirror.studies.setup.study as setup_study
from activemirror.studies.design.margins import MarginSettings, run_margins
from activemirror.studies.setup.config import apply_overrides, load_study_file

logger = logging.getLogger(__name__)

__all__ = ["register"]


def register(subparsers) -> None:
    """Add ``margins`` to the top-level parser."""
    m = subparsers.add_parser(
        "margins", help="loop margins of a study's mirror loop: singular values, gain/phase/disk margins, poles",
        description="Cut the study's linear mirror loop (its modal model and controller: gains, filters, delay and "
        "its compensation) at the commanded forces and write the singular values of the loop gain, the "
        "sensitivity peaks, the gain, phase and disk margins of the whole decentralised loop and of each actuator "
        "group (the central mirror, each petal) with the other loops closed, the Nyquist verdict and the least "
        "damped closed-loop poles. Writes OUT/margins.json, margins.md and three figures (atomically).")
    m.add_argument("study", type=Path, help="study file (YAML), e.g. studies/reference/sim01_step.yaml")
    m.add_argument("--variant", default=None, help="variant of a file with variants (default: its first case)")
    m.add_argument("--preset", choices=("coarse", "standard", "fine"), default=None,
                   help="mesh preset (default: the study's)")
    m.add_argument("--at", choices=("input", "output"), default="input",
                   help="break point: the commanded forces (default) or the measured displacements")
    m.add_argument("--frequencies", type=int, default=400, metavar="N",
                   help="log-spaced frequencies up to the Nyquist frequency, besides those around each mode "
                   "(default 400)")
    m.add_argument("--poles", type=int, default=12, metavar="N",
                   help="least damped closed-loop poles to list (default 12; 0 skips the eigenvalue problem)")
    m.add_argument("--cutoff", type=float, default=None, metavar="HZ",
                   help="modes above HZ enter as static flexibility only (a smaller problem; default: every mode)")
    m.add_argument("--no-figures", action="store_true", help="write the JSON and Markdown only")
    m.add_argument("--model-dir", type=Path, default=None, metavar="DIR",
                   help="folder of reference models model-<preset>[-<hinge>]/ (default OUT)")
    m.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    m.set_defaults(func=_margins_command)


def _margins_command(args: argparse.Namespace) -> int:
    study = load_study_file(args.study)
    cfg = study.variants[0][1] if args.variant is None else study.variant(args.variant)
    if args.preset is not None:
        cfg = apply_overrides(cfg, {"model.preset": args.preset})
    settings = MarginSettings(at=args.at, n_base=args.frequencies, poles=args.poles, cutoff_hz=args.cutoff)
    fe = setup_study.load_model(cfg.model, args.model_dir or args.out, figures=False, reuse=True)
    _, paths = run_margins(cfg, fe, args.out, settings, figures=not args.no_figures)
    sys.stdout.write(paths["md"].read_text())
    return 0
