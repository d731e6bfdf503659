"""The ``identify`` subcommand: argument parsing over :mod:`.workflow` (``register(subparsers)``).

``activemirror identify MODEL_DIR --method static|simulated [--commands N] [--step-s T] [--noise LEVEL]
[--optimized] --out DIR`` writes ``DIR/stiffness.h5``, ``DIR/errors.txt`` and ``DIR/figures/*.png`` and prints
the error table (and, with ``--precision-steps``, the closed-loop precision with the estimate).

``activemirror identify MODEL_DIR --noise-study [--levels 0,1,2,3] --out DIR`` runs the Fig. 39 sweep of
:mod:`.noise_study` instead (static-response identification per level, closed loop at ±100 µm) and writes
``DIR/noise_study.h5``, ``DIR/noise_study.json`` and ``DIR/figures/fig39_noise_study.png``.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from pathlib import Path

from activemirror.errors import ConfigError
from activemirror.studies.identify.noise_study import NoiseStudyOptions, format_noise_table, noise_study
from activemirror.studies.identify.workflow import (
    FULL_CUTOFF_HZ,
    SIMULATED_CUTOFF_HZ,
    IdentifyOptions,
    run_identify,
)

__all__ = ["register"]

logger = logging.getLogger(__name__)


def register(subparsers) -> None:
    """Add ``identify`` to the top-level parser."""
    p = subparsers.add_parser(
        "identify", help="identify the stiffness matrix K̄_I and F₀ of a saved model (study §9)",
        description="Identify K̄_I and F₀ of eq. (85) by least squares (LDLᵀ) from the settled ends of command "
        "steps without feedforward: 'static' solves the steady states directly (eq. (94)-(103)), 'simulated' "
        "runs the closed loop on the modal engine. Writes stiffness.h5, errors.txt and figures under OUT and "
        "prints the percentage errors against the reference of eq. (108)/(109).")
    p.add_argument("model", type=Path, metavar="MODEL_DIR", help="folder holding femodel.h5 (or the file)")
    p.add_argument("--method", choices=("static", "simulated"), default="static")
    p.add_argument("--commands", type=int, default=3000, help="number of command steps (default 3000, Table 3)")
    p.add_argument("--step-s", type=float, default=0.5, help="command step length [s] (default 0.5, Table 3)")
    p.add_argument("--noise", type=int, choices=(0, 1, 2, 3), default=1, help="§11 noise level (default 1)")
    p.add_argument("--optimized", action="store_true", help="optimized commands, eq. (104)-(107)")
    p.add_argument("--amplitude-m", type=float, default=1e-5, help="half range of random commands [m]")
    p.add_argument("--settle-fraction", type=float, default=0.5, help="y of eq. (103) (default 0.5)")
    p.add_argument("--no-residualization", action="store_true", help="static: eq. (100) instead of (99)")
    p.add_argument("--symmetrize", action="store_true", help="store (K̄_I + K̄_Iᵀ)/2")
    p.add_argument("--sigma-from-run", action="store_true",
                   help="static: σ_p, σ_F of eq. (102) from a §9 reference run instead of the level's values")
    p.add_argument("--precision-steps", type=int, default=None,
                   help="then run this many closed-loop steps of 0.5 s with K̄_I in the feedforward (default: none; "
                        "10 with --noise-study)")
    p.add_argument("--precision-amplitude-m", type=float, default=1e-4,
                   help="half range of those random shapes [m] (default 1e-4, §11)")
    sat = p.add_mutually_exclusive_group()
    sat.add_argument("--lift-saturation", action="store_true",
                     help="precision check: widen the actuator range, same 16-bit resolution (default with "
                          "--noise-study)")
    sat.add_argument("--keep-saturation", action="store_true",
                     help="precision check: keep Table 3's ±0.2 N saturation (default without --noise-study)")
    p.add_argument("--noise-study", action="store_true",
                   help="Fig. 39: identify at each of --levels and check the closed-loop precision with each K̄_I")
    p.add_argument("--levels", default="0,1,2,3", help="noise study: comma-separated §11 levels (default 0,1,2,3)")
    p.add_argument("--reference-steps", type=int, default=4,
                   help="noise study: command steps of each §9 reference run (default 4)")
    p.add_argument("--cutoff-hz", type=float, default=None, metavar="HZ",
                   help=f"elastic modes of the modal engine up to HZ (default {SIMULATED_CUTOFF_HZ:g} with --method "
                   f"simulated, {FULL_CUTOFF_HZ:g} (§3) otherwise; the precision check always keeps "
                   f"{FULL_CUTOFF_HZ:g}); outputs stay residualized, so the static response is exact at any "
                   "cut-off, and the settled averages of the simulated process differ from the full model's by "
                   "far less than their noise (docs/design/identification-workflow.md)")
    p.add_argument("--seed", type=int, default=2007)
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_identify_command)


def _identify_command(args: argparse.Namespace) -> int:
    opts = IdentifyOptions(method=args.method, commands=args.commands, step_s=args.step_s, noise=args.noise,
                           optimized=args.optimized, amplitude_m=args.amplitude_m,
                           settle_fraction=args.settle_fraction, residualized=not args.no_residualization,
                           symmetrize=args.symmetrize, seed=args.seed, progress=not args.no_progress,
                           precision_steps=args.precision_steps or 0,
                           precision_amplitude_m=args.precision_amplitude_m, lift_saturation=args.lift_saturation,
                           sigma_from_run=args.sigma_from_run, cutoff_hz=args.cutoff_hz)
    if args.noise_study:
        return _noise_study_command(args, opts)
    result = run_identify(args.model, args.out, opts)
    sys.stdout.write(result.table + "\n")
    sys.stdout.write(f"K̄_I and F₀ in {Path(args.out) / 'stiffness.h5'}, figures in {Path(args.out) / 'figures'}\n")
    return 0


def _levels(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(item) for item in text.split(","))
    except ValueError as err:
        raise ConfigError(f"--levels = {text!r}: give comma-separated §11 noise levels, e.g. 0,1,2,3") from err


def _noise_study_command(args: argparse.Namespace, opts: IdentifyOptions) -> int:
    if args.method != "static":
        raise ConfigError("--noise-study identifies by the static-response approach (§11); drop --method simulated")
    study = NoiseStudyOptions(levels=_levels(args.levels), identify=dataclasses.replace(opts, progress=False),
                              reference_steps=args.reference_steps,
                              precision_steps=10 if args.precision_steps is None else args.precision_steps,
                              precision_amplitude_m=args.precision_amplitude_m,
                              lift_saturation=not args.keep_saturation, progress=not args.no_progress)
    result = noise_study(args.model, args.out, study)
    sys.stdout.write(format_noise_table(result) + "\n")
    out = Path(args.out)
    sys.stdout.write(f"results in {out / 'noise_study.h5'} and {out / 'noise_study.json'}, figure in "
                     f"{out / 'figures' / 'fig39_noise_study.png'}\n")
    return 0
