"""``activemirror reduce MODEL_DIR --report OUT [--json]``: build the reduced models and report their accuracy.

MODEL_DIR holds the FE model as ``femodel.h5`` (written by ``activemirror solve`` and by the reference-model
builder) or ``model.h5``. The Guyan and Craig–Bampton models also need K and M, taken from

1. ``MODEL_DIR/matrices.npz`` (:func:`~activemirror.fem_import.reduction.matrices.save_matrices`), else
2. MYSTRAN's sparse A-set printout of the model's deck (:func:`~.nastran.deck_matrices`): the deck given with
   ``--deck``, else ``MODEL_DIR/deck/reference_modes.bdf`` (reference model), else the FE model's ``source`` when
   it is a deck; the matrices are saved as ``OUT/matrices.npz``. ``--no-mystran`` skips this step.

Without matrices only the modal models are reported. For a reference model (``components.h5`` beside the FE
model) the Craig–Bampton bodies are the reference model's components: RBE2s inside one body, the actuator
paths condensed (:func:`~activemirror.fem_import.reference.components.prepare_craig_bampton`). The bus grid and the line-of-sight grids come from the
options, else the FE model's metadata (``bus_grid``, ``los_grids``), else the reference model's
``components.h5`` (LOS: the secondary-mirror triangle and the image-sensor grid; bus: its heaviest grid).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from activemirror.fem_import.model import MODEL_FILES, load_femodel, model_file
from activemirror.fem_import.reduction.matrices import MATRICES_FILE, load_matrices
from activemirror.fem_import.reduction.nastran import deck_matrices, find_deck
from activemirror.fem_import.reduction.report import (
    DEFAULT_CB_CUTOFF_HZ,
    MODAL,
    STRUCTURAL,
    reduction_report,
    write_report,
)
from activemirror.fem_import.reference.components import reference_cb_prepare, reference_grids

__all__ = ["register"]

logger = logging.getLogger(__name__)


def register(subparsers) -> None:
    """Add the ``reduce`` subcommand."""
    p = subparsers.add_parser("reduce", help="build modal, Guyan and Craig-Bampton models and report their accuracy",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("model_dir", metavar="MODEL_DIR", type=Path, help=f"folder with {MODEL_FILES[0]} (or {MODEL_FILES[1]})")
    p.add_argument("--report", metavar="OUT", type=Path, required=True, help="folder for report.md/json and figures")
    p.add_argument("--json", action="store_true", help="also print the report numbers as JSON on stdout")
    p.add_argument("--cutoff-hz", type=float, default=1000.0, help="modal cutoff [Hz] (default 1000)")
    p.add_argument("--cb-cutoff-hz", type=float, default=DEFAULT_CB_CUTOFF_HZ,
                   help="fixed-interface mode cutoff of the Craig-Bampton components [Hz] (default 500, the "
                        "controller band of study section 3; the boundary DOFs carry the statics exactly)")
    p.add_argument("--guyan-slave-hz", type=float, nargs="*", default=(), metavar="HZ",
                   help="for each HZ, one more Guyan model with masters added until the lowest fixed-interface "
                        "frequency is at least HZ (the study's masters are always reported)")
    p.add_argument("--reference-hz", type=float, default=500.0,
                   help="frequency where the Guyan stiffness-proportional damping is 0.005 [Hz] (default 500)")
    p.add_argument("--bus-grid", type=int, default=None, help="bus grid (attitude outputs and torques)")
    p.add_argument("--los-grids", type=int, nargs="*", default=None, help="line-of-sight grids")
    p.add_argument("--frf-actuators", type=int, nargs=3, default=None, help="actuator indices of the FRFs")
    p.add_argument("--frf-points", type=int, default=150, help="frequencies of the FRF grid (log-spaced from 1 Hz)")
    p.add_argument("--frf-max-hz", type=float, default=1000.0,
                   help="highest FRF frequency [Hz] (default 1000: twice the controller band, study section 3)")
    p.add_argument("--frf-damping", choices=(STRUCTURAL, MODAL), default=None,
                   help="damping model of every FRF in the comparison: structural K(1+2jξ) or modal 2ξωΩ "
                        "(default: the full-model reference's: structural when the full model is solved "
                        "directly, modal when it is the sum over all its modes)")
    p.add_argument("--deck", type=Path, default=None, help="Nastran deck for MYSTRAN's K and M (see above)")
    p.add_argument("--no-mystran", action="store_true", help="do not run MYSTRAN for K and M")
    p.set_defaults(func=_run)


def _run(args) -> int:
    fe = load_femodel(model_file(args.model_dir))
    bus, los = args.bus_grid, args.los_grids
    if bus is None and not fe.metadata.get("bus_grid") or los is None and not fe.metadata.get("los_grids"):
        ref_bus, ref_los = reference_grids(args.model_dir)
        bus = bus if bus is not None or fe.metadata.get("bus_grid") else ref_bus
        los = los if los is not None or fe.metadata.get("los_grids") else ref_los
    matrices = None
    if (args.model_dir / MATRICES_FILE).is_file():
        matrices = load_matrices(args.model_dir / MATRICES_FILE)
    elif not args.no_mystran:
        deck = find_deck(args.model_dir, fe, args.deck)
        if deck is not None:
            args.report.mkdir(parents=True, exist_ok=True)
            matrices = deck_matrices(deck, args.report)
    if matrices is None:
        logger.warning("no K and M for %s: reporting the modal models only", args.model_dir)
    report = reduction_report(fe, matrices, cutoff_hz=args.cutoff_hz, cb_cutoff_hz=args.cb_cutoff_hz,
                              guyan_slave_hz=tuple(args.guyan_slave_hz),
                              reference_hz=args.reference_hz, bus_grid=bus, los_grids=los,
                              frf_actuators=args.frf_actuators, n_frf=args.frf_points, frf_max_hz=args.frf_max_hz,
                              cb_prepare=reference_cb_prepare(args.model_dir), frf_damping=args.frf_damping)
    write_report(report, args.report)
    if args.json:
        sys.stdout.write(json.dumps(report.to_dict(), indent=1) + "\n")
    return 0
