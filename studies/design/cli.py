"""Subcommands ``margins`` and ``robustness`` of the design what-ifs: the loop margins of a study's mirror loop
(:mod:`activemirror.studies.design.margins`) and their robustness to damping, hinge frequency, delay and
identification error (:mod:`activemirror.studies.design.robustness`)."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import activemirror.studies.setup.study as setup_study
from activemirror.errors import ConfigError
from activemirror.studies.design.margins import MarginSettings, run_margins
from activemirror.studies.design.robustness import RobustnessSettings, default_bands, study_robustness
from activemirror.studies.setup.config import apply_overrides, load_study_file

logger = logging.getLogger(__name__)

__all__ = ["register"]


def register(subparsers) -> None:
    """Add ``margins`` and ``robustness`` to the top-level parser."""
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
    _register_robustness(subparsers)


def _common(p) -> None:
    p.add_argument("study", type=Path, help="study file (YAML), e.g. studies/reference/sim01_step.yaml")
    p.add_argument("--variant", default=None, help="variant of a file with variants (default: its first case)")
    p.add_argument("--preset", choices=("coarse", "standard", "fine"), default=None,
                   help="mesh preset (default: the study's)")
    p.add_argument("--model-dir", type=Path, default=None, metavar="DIR",
                   help="folder of reference models model-<preset>[-<hinge>]/ (default OUT)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")


def _register_robustness(subparsers) -> None:
    r = subparsers.add_parser(
        "robustness", help="how much damping the mirror loop needs; hinge frequency, delay, identification error",
        description="Closed-loop eigenvalues of the study's linear mirror loop as the modal damping of every mode "
        "and of the modes in frequency bands (default: around the petal hinges), the frequencies of those bands, "
        "the delay fraction and the identified stiffness change; the smallest damping above which the loop is "
        "stable, bisected. Each point is one eigenvalue problem of the whole loop. Writes OUT/robustness.json, "
        ".md and .png (atomically).")
    _common(r)
    d = RobustnessSettings()
    r.add_argument("--damping", type=float, nargs="+", default=list(d.damping), metavar="XI",
                   help="damping ratios of every mode (default %(default)s)")
    r.add_argument("--band", nargs=3, action="append", default=None, metavar=("NAME", "F_LO", "F_HI"),
                   help="a band of modes [Hz] treated apart (repeatable; default: the hinge band of the model)")
    r.add_argument("--band-damping", type=float, nargs="+", default=list(d.band_damping), metavar="XI",
                   help="damping ratios of the band's modes (default %(default)s)")
    r.add_argument("--band-scale", type=float, nargs="+", default=list(d.band_scale), metavar="S",
                   help="factors on the band's frequencies (default %(default)s)")
    r.add_argument("--delay", type=float, nargs="+", default=list(d.delay_fraction), metavar="F",
                   help="delay fractions of the sample period (default %(default)s)")
    r.add_argument("--identification-error", type=float, nargs="+", default=list(d.identification_error),
                   metavar="E", help="relative errors of the identified stiffness (default %(default)s)")
    r.add_argument("--cutoff", type=float, default=None, metavar="HZ",
                   help="modes above HZ enter as static flexibility only (smaller eigenvalue problems)")
    r.add_argument("--no-figures", action="store_true", help="write the JSON and Markdown only")
    r.add_argument("--workers", type=int, default=1, metavar="N",
                   help="points in parallel on a Dask LocalCluster of N processes (default 1: one after the other; "
                   "the same numbers)")
    r.set_defaults(func=_robustness_command)


def _case(args):
    study = load_study_file(args.study)
    cfg = study.variants[0][1] if args.variant is None else study.variant(args.variant)
    return cfg if args.preset is None else apply_overrides(cfg, {"model.preset": args.preset})


def _robustness_command(args: argparse.Namespace) -> int:
    if args.workers < 1:
        raise ConfigError(f"robustness: --workers {args.workers}: at least one process")
    cfg = _case(args)
    fe = setup_study.load_model(cfg.model, args.model_dir or args.out, figures=False, reuse=True)
    try:
        bands = (default_bands(fe) if args.band is None else
                 tuple((name, float(lo), float(hi)) for name, lo, hi in args.band))
    except ValueError as err:
        raise ConfigError(f"robustness: --band {args.band}: NAME F_LO F_HI with frequencies in Hz ({err})") from err
    settings = RobustnessSettings(damping=tuple(args.damping), bands=bands, band_damping=tuple(args.band_damping),
                                  band_scale=tuple(args.band_scale), delay_fraction=tuple(args.delay),
                                  identification_error=tuple(args.identification_error))
    paths = study_robustness(cfg, fe, args.out, settings, cutoff_hz=args.cutoff, figures=not args.no_figures,
                             workers=args.workers)
    sys.stdout.write(paths["md"].read_text())
    return 0


def _margins_command(args: argparse.Namespace) -> int:
    cfg = _case(args)
    settings = MarginSettings(at=args.at, n_base=args.frequencies, poles=args.poles, cutoff_hz=args.cutoff)
    fe = setup_study.load_model(cfg.model, args.model_dir or args.out, figures=False, reuse=True)
    _, paths = run_margins(cfg, fe, args.out, settings, figures=not args.no_figures)
    sys.stdout.write(paths["md"].read_text())
    return 0
