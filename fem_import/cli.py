"""Subcommands ``modes``, ``solve`` and ``cache``, and the reference model's ``model`` (:mod:`.reference.cli`)."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import numpy as np

from activemirror.fem_import.actuators import read_component_map
from activemirror.fem_import.cache import CACHE_KINDS, cache_entries, prune_cache
from activemirror.fem_import.frequencies import frequencies_of
from activemirror.fem_import.model import FEMODEL_FILE, save_femodel
from activemirror.fem_import.mystran import cache_root
from activemirror.fem_import.reference.cli import register as register_reference
from activemirror.fem_import.solve import solve_deck

__all__ = ["register"]

logger = logging.getLogger(__name__)


def register(subparsers) -> None:
    """Add ``modes`` and ``solve`` to the top-level parser."""
    p = subparsers.add_parser(
        "modes", help="print the natural frequencies [Hz] of a Nastran OP2 or F06 file",
        description="Print the natural frequencies [Hz] stored in a Nastran/MYSTRAN OP2 (eigenvector header or "
        "LAMA) or F06 (REAL EIGENVALUES table), with the mode normalization when it can be told.")
    p.add_argument("path", type=Path, help="an .op2 or .f06 file")
    p.add_argument("--n", type=int, default=None, metavar="N", help="only the first N modes")
    p.add_argument("--json", action="store_true",
                   help='print {"frequencies_hz": [...], "source": ..., "normalization": "mass|max|unknown"}')
    p.set_defaults(func=_modes_command)

    s = subparsers.add_parser(
        "solve", help="solve a Nastran deck with MYSTRAN and write the FEModel (HDF5)",
        description="Read a Nastran deck, run MYSTRAN (SOL 103: modes and mass properties; SOL 101: a unit load on "
        "every SPOINT, i.e. the actuator influence functions K̄⁻¹ [m/N]) and write DIR/femodel.h5. Results are "
        "cached by deck hash.")
    s.add_argument("deck", type=Path, help="Nastran deck (.bdf/.dat); its Case Control SPC/MPC requests are kept")
    s.add_argument("--sol", type=int, choices=(101, 103), required=True, help="103 = normal modes, 101 = influence functions")
    s.add_argument("--n", type=int, default=20, metavar="N", help="number of modes for SOL 103 (default 20)")
    s.add_argument("--components", type=Path, default=None, metavar="YAML",
                   help="component map: {components: {name: {pids: [...], grids: [...], connector: bool}}}")
    s.add_argument("--timeout", type=float, default=1800.0, metavar="S", help="MYSTRAN time limit [s] (default 1800)")
    s.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder for femodel.h5")
    s.set_defaults(func=_solve_command)

    _register_cache(subparsers)
    register_reference(subparsers)


def _modes_command(args: argparse.Namespace) -> int:
    info = frequencies_of(args.path)
    if args.n is not None:
        info["frequencies_hz"] = info["frequencies_hz"][: max(args.n, 0)]
    if args.json:
        sys.stdout.write(json.dumps(info) + "\n")
        return 0
    sys.stdout.write(f"{info['source']}  (normalization: {info['normalization']})\n")
    sys.stdout.write(f"{'mode':>5}  {'frequency [Hz]':>16}\n")
    for k, f in enumerate(info["frequencies_hz"], start=1):
        sys.stdout.write(f"{k:5d}  {f:16.6g}\n")
    return 0


def _solve_command(args: argparse.Namespace) -> int:
    components = read_component_map(args.components) if args.components else None
    model = solve_deck(args.deck, sol=args.sol, n_modes=args.n, components=components, timeout_s=args.timeout)
    path = save_femodel(model, args.out / FEMODEL_FILE)
    lines = [f"{model.name}: {model.grid_ids.size} grids, {model.spoint_ids.size} SPOINTs -> {path}"]
    if model.modes is not None:
        freqs = ", ".join(f"{f:.4g}" for f in model.modes.frequencies_hz[:12])
        lines.append(f"  {model.modes.count} modes [Hz]: {freqs}{' …' if model.modes.count > 12 else ''}")
    if model.mass is not None:
        lines.append(f"  mass {model.mass.mass:.6g} kg, centre of mass {np.round(model.mass.center_of_mass, 6).tolist()} m")
    if model.influence is not None:
        flex = model.influence.spoint_displacements
        lines.append(f"  influence functions: {flex.shape[0]} unit loads, max |flexibility| {np.abs(flex).max():.4g} m/N")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def _register_cache(subparsers) -> None:
    c = subparsers.add_parser(
        "cache", help="show or prune the cache of MYSTRAN runs and reduced plants",
        description="The cache ($ACTIVEMIRROR_CACHE, default ~/.cache/activemirror) holds MYSTRAN run folders by "
        "deck hash and the studies' reduced plants. Everything in it can be rebuilt. 'info' lists its size; "
        "'prune' removes least recently used entries first, skipping MYSTRAN runs in use by another process.")
    c.add_argument("action", choices=("info", "prune"), help="info: sizes per kind; prune: remove entries")
    c.add_argument("--max-gb", type=float, default=None, metavar="GB",
                   help="prune: keep at most GB gigabytes (10^9 bytes), removing the oldest first")
    c.add_argument("--older-than-days", type=float, default=None, metavar="D",
                   help="prune: remove entries last used more than D days ago")
    c.add_argument("--incomplete", action="store_true",
                   help="prune: also remove failed MYSTRAN runs (kept for inspection)")
    c.add_argument("--dry-run", action="store_true", help="prune: only list what would be removed")
    c.add_argument("--json", action="store_true", help="info: print JSON")
    c.set_defaults(func=_cache_command)


def _cache_command(args) -> int:
    root = cache_root()
    if args.action == "prune":
        removed = prune_cache(
            root, max_bytes=None if args.max_gb is None else int(args.max_gb * 1e9),
            older_than_s=None if args.older_than_days is None else args.older_than_days * 86400.0,
            incomplete=args.incomplete, dry_run=args.dry_run)
        freed = sum(e.size_bytes for e in removed)
        verb = "would remove" if args.dry_run else "removed"
        for e in removed:
            sys.stdout.write(f"{verb} {e.path} ({e.size_bytes / 1e6:.1f} MB)\n")
        sys.stdout.write(f"{verb} {len(removed)} entries, {freed / 1e9:.2f} GB, from {root}\n")
        return 0
    entries = cache_entries(root)
    summary = {kind: {"entries": sum(e.kind == kind for e in entries),
                      "bytes": sum(e.size_bytes for e in entries if e.kind == kind),
                      "incomplete": sum(e.kind == kind and not e.complete for e in entries)} for kind in CACHE_KINDS}
    if args.json:
        sys.stdout.write(json.dumps({"root": str(root), "kinds": summary}, indent=1) + "\n")
        return 0
    sys.stdout.write(f"cache root: {root}\n")
    for kind, row in summary.items():
        sys.stdout.write(f"  {kind:8s} {row['entries']:5d} entries  {row['bytes'] / 1e9:8.2f} GB"
                         f"  ({row['incomplete']} incomplete)\n")
    return 0
