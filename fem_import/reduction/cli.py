"""``activemirror reduce MODEL_DIR --report OUT [--json]``: build the reduced models and report their accuracy.

MODEL_DIR holds ``model.h5`` (an :class:`~activemirror.fem_import.model.FEModel`) and, for the Guyan and
Craig–Bampton models, ``matrices.npz`` (:func:`~activemirror.fem_import.reduction.matrices.save_matrices`).
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

from activemirror.errors import ModelFileError
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.matrices import load_matrices
from activemirror.fem_import.reduction.report import reduction_report, write_report

__all__ = ["register", "MODEL_FILE", "MATRICES_FILE"]

logger = logging.getLogger(__name__)

MODEL_FILE = "model.h5"
MATRICES_FILE = "matrices.npz"


def register(subparsers) -> None:
    """Add the ``reduce`` subcommand."""
    p = subparsers.add_parser("reduce", help="build modal, Guyan and Craig-Bampton models and report their accuracy",
                              description=__doc__)
    p.add_argument("model_dir", metavar="MODEL_DIR", type=Path, help=f"folder with {MODEL_FILE} [and {MATRICES_FILE}]")
    p.add_argument("--report", metavar="OUT", type=Path, required=True, help="folder for report.md/json and figures")
    p.add_argument("--json", action="store_true", help="also print the report numbers as JSON on stdout")
    p.add_argument("--cutoff-hz", type=float, default=1000.0, help="modal cutoff [Hz] (default 1000)")
    p.add_argument("--cb-cutoff-hz", type=float, default=2000.0,
                   help="fixed-interface mode cutoff of the Craig-Bampton components [Hz] (default 2000)")
    p.add_argument("--reference-hz", type=float, default=500.0,
                   help="frequency where the Guyan stiffness-proportional damping is 0.005 [Hz] (default 500)")
    p.add_argument("--bus-grid", type=int, default=None, help="bus grid (default: the model's metadata)")
    p.add_argument("--los-grids", type=int, nargs="*", default=None, help="line-of-sight grids (default: metadata)")
    p.add_argument("--frf-actuators", type=int, nargs=3, default=None, help="actuator indices of the FRFs")
    p.set_defaults(func=_run)


def _run(args) -> int:
    model_path = args.model_dir / MODEL_FILE
    if not model_path.is_file():
        raise ModelFileError(f"{args.model_dir}: no {MODEL_FILE} (write the FEModel with save_femodel)")
    fe = load_femodel(model_path)
    matrices_path = args.model_dir / MATRICES_FILE
    matrices = load_matrices(matrices_path) if matrices_path.is_file() else None
    if matrices is None:
        logger.warning("%s not found: reporting the modal models only (Guyan and Craig-Bampton need K and M)",
                       matrices_path)
    report = reduction_report(fe, matrices, cutoff_hz=args.cutoff_hz, cb_cutoff_hz=args.cb_cutoff_hz,
                              reference_hz=args.reference_hz, bus_grid=args.bus_grid, los_grids=args.los_grids,
                              frf_actuators=args.frf_actuators)
    write_report(report, args.report)
    if args.json:
        sys.stdout.write(json.dumps(report.to_dict(), indent=1) + "\n")
    return 0
