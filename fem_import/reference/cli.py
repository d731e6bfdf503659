"""``activemirror model build`` (the reference LIDAR satellite, study §2) and ``activemirror model info`` (any model
folder: the reference model's full report, or :mod:`activemirror.fem_import.info` for an imported one)."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from activemirror.fem_import.info import folder_info, format_folder_info
from activemirror.fem_import.reference.build import build_reference_model
from activemirror.fem_import.reference.components import COMPONENTS_FILE
from activemirror.fem_import.reference.info import format_info, model_info

__all__ = ["register"]

logger = logging.getLogger(__name__)


def register(subparsers) -> None:
    """Add ``model`` with its ``build`` and ``info`` subcommands to the top-level parser."""
    model = subparsers.add_parser(
        "model", help="build the reference LIDAR telescope satellite model; inspect any model folder (info)",
        description="Build and inspect activemirror's reference LIDAR telescope satellite: a parametric stand-in "
        "for the study's Nastran model (4 m primary of seven 1 mm Zerodur mirrors, 186 actuators, sandwich "
        "back-planes, petal hinges, bus, solar panels, baffle, spike). SI units throughout.")
    sub = model.add_subparsers(dest="model_command", metavar="SUBCOMMAND")
    b = sub.add_parser(
        "build", help="write the deck, solve it (MYSTRAN SOL 101, modes with scipy or MYSTRAN SOL 103) and save the FEModel",
        description="Write the reference deck (pyNastran), solve the modes (free-free, up to 1000 Hz or as many as "
        "the preset requests: scipy on MYSTRAN's A-set K and M, or MYSTRAN SOL 103) and the actuator influence "
        "functions (MYSTRAN SOL 101, a unit SLOAD [N] on each of the 186 SPOINTs, i.e. K̄⁻¹ [m/N]), and write DIR/femodel.h5, DIR/components.h5, "
        "DIR/info.json, figures and VTU files. Re-running with the same inputs reuses the results.")
    b.add_argument("--preset", choices=("coarse", "standard", "fine"), default="coarse",
                   help="mesh preset: coarse (quick, for tests), standard (≥ 4 elements between actuators), fine "
                   "(mesh-convergence reference)")
    hinge = b.add_mutually_exclusive_group()
    hinge.add_argument("--hinge", choices=("baseline", "stiffened"), default="baseline",
                       help="petal hinges: baseline (first petal mode 6 Hz, study §2) or stiffened (single-DOF estimate "
                       "45 Hz: first petal modes ≥ 20 Hz as study §11 requires)")
    hinge.add_argument("--petal-hinge-hz", type=float, default=None, metavar="F",
                       help="hinge stiffness from the single-DOF estimate k = (2πF)²J for F [Hz] (0.5 < F ≤ 200) "
                       "instead of --hinge (the solved frequency is reported by `model info`)")
    hinge.add_argument("--hinge-stiffness", type=float, default=None, metavar="K",
                       help="rotational stiffness K [N·m/rad] of each petal's hinge line instead of a frequency")
    b.add_argument("--eigen-solver", choices=("scipy", "mystran"), default="scipy",
                   help="modes from MYSTRAN's assembled A-set K and M with scipy's shift-invert Lanczos in Sturm-checked "
                   "slices (default; also writes DIR/matrices.npz for the Craig-Bampton step), or from MYSTRAN SOL 103 "
                   "spectrum slices")
    b.add_argument("--no-figures", action="store_true", help="skip the PNG figures and VTU files")
    b.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    b.set_defaults(func=_build)
    i = sub.add_parser(
        "info", help="mass properties, frequencies and K̄⁻¹ checks of any model folder",
        description="Print the mass properties (total from MYSTRAN's grid-point weight generator, centre of mass "
        "[m], principal inertias [kg·m²]), the grid, SPOINT and actuator counts per component, the modes (how "
        "many, how many rigid-body, complete to which frequency) with the first 30 frequencies [Hz] and their "
        "dominant component, and the symmetry error and eigenvalue range [m/N] of the actuator flexibility "
        "K̄⁻¹. For the reference model (a folder with components.h5) also the mass budget per component, "
        "petal_hinge_hz and spike_bending_hz.")
    i.add_argument("dir", type=Path, metavar="DIR",
                   help="model folder: written by `activemirror import`, `solve` or `model build`")
    i.add_argument("--json", action="store_true", help="print the facts as JSON")
    i.set_defaults(func=_info)
    model.set_defaults(func=lambda args: (model.print_help(), 2)[1])


def _build(args: argparse.Namespace) -> int:
    hinge = args.hinge if args.petal_hinge_hz is None and args.hinge_stiffness is None else "baseline"
    path = build_reference_model(args.preset, hinge=hinge, petal_hinge_hz=args.petal_hinge_hz,
                                 hinge_stiffness=args.hinge_stiffness, out_dir=args.out,
                                 figures=not args.no_figures, eigen_solver=args.eigen_solver)
    sys.stdout.write(f"{path}\n")
    return 0


def _info(args: argparse.Namespace) -> int:
    reference = (args.dir / COMPONENTS_FILE).is_file()
    info = model_info(args.dir) if reference else folder_info(args.dir)
    if args.json:
        sys.stdout.write(json.dumps(info, indent=1) + "\n")
    else:
        sys.stdout.write((format_info(info) if reference else format_folder_info(info)) + "\n")
    return 0
