"""Subcommands ``import``, ``modes``, ``solve`` and ``cache``, and ``model`` (:mod:`.reference.cli`)."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import numpy as np

from activemirror.errors import ConfigError
from activemirror.fem_import.actuators import read_component_map
from activemirror.fem_import.cache import CACHE_KINDS, cache_entries, prune_cache
from activemirror.fem_import.frequencies import frequencies_of
from activemirror.fem_import.importer import DEFAULT_CUTOFF_HZ, import_deck, import_op2, solve_modes
from activemirror.fem_import.model import FEMODEL_FILE, load_femodel, save_femodel
from activemirror.fem_import.mystran import cache_root
from activemirror.fem_import.reference.cli import register as register_reference
from activemirror.fem_import.solve import solve_deck

__all__ = ["register"]

logger = logging.getLogger(__name__)


def register(subparsers) -> None:
    """Add ``import``, ``modes``, ``solve`` and ``cache`` to the top-level parser."""
    _register_import(subparsers)
    p = subparsers.add_parser(
        "modes", help="print the natural frequencies [Hz] of a model folder, an FE model file, an OP2 or an F06",
        description="Print the natural frequencies [Hz] of a model folder (its femodel.h5) or FE model file (.h5), "
        "or those stored in a Nastran/MYSTRAN OP2 (eigenvector header or LAMA) or F06 (REAL EIGENVALUES table), "
        "with the mode normalization when it can be told.")
    p.add_argument("path", type=Path, help="a model folder, an FE model .h5, an .op2 or an .f06 file")
    p.add_argument("--n", type=int, default=None, metavar="N", help="only the first N modes")
    p.add_argument("--json", action="store_true",
                   help='print {"frequencies_hz": [...], "source": ..., "normalization": "mass|max|unknown"}')
    p.set_defaults(func=_modes_command)

    s = subparsers.add_parser(
        "solve", help="solve a Nastran deck with MYSTRAN and write the FEModel (HDF5)",
        description="Read a Nastran deck, run MYSTRAN and write DIR/femodel.h5. SOL 103: the lowest --n modes and the "
        "mass properties; by default (--eigen-solver scipy) the modes are solved as `import` solves them, by "
        "Sturm-checked shift-invert on MYSTRAN's A-set K and M; --eigen-solver mystran takes MYSTRAN's own Lanczos "
        "roots (single precision, near-double roots off by up to about 1e-4). SOL 101: a unit load on every SPOINT, "
        "i.e. the actuator influence functions K̄⁻¹ [m/N]. Results are cached by deck hash. For modes, influence "
        "functions and matrices in one model folder use `import`.")
    s.add_argument("deck", type=Path, help="Nastran deck (.bdf/.dat); its Case Control SPC/MPC requests are kept")
    s.add_argument("--sol", type=int, choices=(101, 103), required=True, help="103 = normal modes, 101 = influence functions")
    s.add_argument("--n", type=int, default=20, metavar="N", help="number of modes for SOL 103 (default 20)")
    s.add_argument("--eigen-solver", choices=("scipy", "mystran"), default="scipy",
                   help="SOL 103: scipy = Sturm-checked shift-invert on the A-set (default, the route of `import`); "
                   "mystran = MYSTRAN's own Lanczos (EIGRL)")
    s.add_argument("--components", type=Path, default=None, metavar="YAML",
                   help="component map: {components: {name: {pids: [...], grids: [...], connector: bool}}}, "
                   "optionally actuators_added and supports (see `import --help`)")
    s.add_argument("--timeout", type=float, default=1800.0, metavar="S", help="MYSTRAN time limit [s] (default 1800)")
    s.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder for femodel.h5")
    s.set_defaults(func=_solve_command)

    _register_cache(subparsers)
    register_reference(subparsers)


def _register_import(subparsers) -> None:
    p = subparsers.add_parser(
        "import", help="import a Nastran deck (or its OP2 results) into a complete model folder",
        description="Read a Nastran deck and write one model folder DIR that every other command takes: "
        "DIR/matrices.npz (MYSTRAN's A-set stiffness and mass), DIR/femodel.h5 (the modes up to --modes-up-to-hz, "
        "or the lowest --n, solved by Sturm-checked shift-invert on the A-set; the influence functions of a unit "
        "load [N] on every SPOINT, i.e. the actuator flexibility K̄⁻¹ [m/N]; the mass properties), "
        "DIR/components.yaml (the --components map) and DIR/mystran/ (the solver's decks, F06 and OP2). A "
        "free-free model is supported statically determinately for the influence functions (the reactions are "
        "checked to vanish); an ill-conditioned static solution is an error. With --op2 the modes (and with "
        "--static-op2 the influence functions) come from the user's own Nastran run instead, copied to "
        "DIR/nastran/. MYSTRAN runs are cached by deck hash.")
    p.add_argument("deck", type=Path, help="Nastran deck (.bdf/.dat); its Case Control SPC/MPC requests are kept")
    p.add_argument("--components", type=Path, default=None, metavar="MAP.yaml",
                   help="component map: {components: {name: {pids: [...], grids: [...], connector: bool}}}; "
                   "optionally actuators_added: [{grids: [...], direction: [x, y, z] | normal, reacts_on: GRID | "
                   "ground}] and supports: [{grids: [...], dofs: 123456}], written into the deck MYSTRAN solves "
                   "(DIR/mystran/NAME_with_map.bdf) and listed in DIR/map_additions.yaml")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--modes-up-to-hz", type=float, default=None, metavar="F",
                       help=f"every mode up to F [Hz] (default {DEFAULT_CUTOFF_HZ:g} Hz without --n)")
    which.add_argument("--n", type=int, default=None, metavar="N", help="the lowest N modes")
    p.add_argument("--op2", type=Path, default=None, metavar="MODES.op2",
                   help="modes from this OP2 of your own SOL 103 run (eigenvectors; GPWG when PARAM,GRDPNT was set)")
    p.add_argument("--static-op2", type=Path, default=None, metavar="STATIC.op2",
                   help="with --op2: influence functions from your SOL 101 run, one subcase per SPOINT in "
                   "ascending order, each a unit load on it")
    p.add_argument("--workers", type=int, default=1, metavar="W", help="eigen-slices solved at once (default 1)")
    p.add_argument("--timeout", type=float, default=1800.0, metavar="S", help="MYSTRAN time limit per run [s]")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="the model folder to write")
    p.set_defaults(func=_import_command)


def _import_command(args: argparse.Namespace) -> int:
    if args.static_op2 is not None and args.op2 is None:
        raise ConfigError("--static-op2 needs --op2 (the modes of the same run); without --op2 MYSTRAN solves both")
    if args.op2 is not None:
        if args.modes_up_to_hz is not None or args.n is not None:
            raise ConfigError("--modes-up-to-hz and --n choose MYSTRAN's modes; with --op2 the OP2's modes are kept")
        facts = import_op2(args.deck, out_dir=args.out, modes_op2=args.op2, static_op2=args.static_op2,
                           components=args.components)
    else:
        if args.n is not None and args.n < 1:
            raise ConfigError(f"--n {args.n}: ask for at least one mode")
        if args.modes_up_to_hz is not None and not args.modes_up_to_hz > 0:
            raise ConfigError(f"--modes-up-to-hz {args.modes_up_to_hz}: give a frequency above 0 Hz")
        facts = import_deck(args.deck, out_dir=args.out, components=args.components, cutoff_hz=args.modes_up_to_hz,
                            n_modes=args.n, timeout_s=args.timeout, workers=args.workers)
    model = load_femodel(facts.model_file)
    freqs = ", ".join(f"{f:.6g}" for f in model.modes.frequencies_hz[:12])
    lines = [f"{model.name}: {model.grid_ids.size} grids, {model.spoint_ids.size} SPOINTs -> {args.out}",
             f"  {facts.n_modes} modes ({facts.n_rigid} rigid-body), complete to {facts.complete_to_hz:.6g} Hz: "
             f"{freqs}{' …' if facts.n_modes > 12 else ''}"]
    if model.mass is not None:
        lines.append(f"  mass {model.mass.mass:.6g} kg, centre of mass {np.round(model.mass.center_of_mass, 6).tolist()} m")
    if model.influence is not None:
        support = f" on the automatic support {list(facts.support)}" if facts.support else ""
        lines.append(f"  influence functions: {model.influence.load_spoint_ids.size} unit loads{support}")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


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
    if args.n < 1:
        raise ConfigError(f"--n {args.n}: ask for at least one mode")
    if args.sol == 103 and args.eigen_solver == "scipy":
        model = solve_modes(args.deck, n_modes=args.n, components=args.components, work_dir=args.out,
                            timeout_s=args.timeout)
    else:
        components = read_component_map(args.components) if args.components else None
        if components is not None and components.additions:
            raise ConfigError(f"{args.components}: actuators_added and supports are written into the deck by "
                              "`import` and by `solve --sol 103` with the scipy eigen-solver; use `import`")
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
