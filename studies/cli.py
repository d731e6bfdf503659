"""Subcommands of the studies stage: ``demo`` (the main job), ``run`` (one study file), ``campaign`` (the
reference campaign of §11), ``sweep`` (a design over study parameters on Dask), ``compare-plants``, and the
what-ifs on the modal engine ``control-limit`` (§7 control-frequency limit) and ``tune-gains`` (§7 gain tuning)."""

from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path

import activemirror.studies.demo as demo
import activemirror.studies.design.cli as design_cli
import activemirror.studies.design.control_limit as control_limit
import activemirror.studies.setup.study as setup_study
from activemirror.errors import ConfigError
from activemirror.fem_import.model import FEMODEL_FILE, load_femodel
from activemirror.studies.campaign.cases import run_campaign
from activemirror.studies.design.gain_tuning import TuneSettings, run_tune_gains
from activemirror.studies.setup.config import ModelConfig, apply_overrides, load_study_file, model_folder
from activemirror.studies.sweep import DEFAULT_MAX_POINTS, load_sweep, run_sweep
from activemirror.studies.whatif.compare_plants import ComparisonSettings, compare_plants

logger = logging.getLogger(__name__)

__all__ = ["register"]


def register(subparsers) -> None:
    """Add the subcommands of the module docstring to the top-level parser."""
    p = subparsers.add_parser(
        "demo", help="the main job: reference model, closed-loop step and ±2 µm random runs, figures, summary",
        description="The main job: builds (or reuses from the cache) the reference LIDAR satellite model with "
        "MYSTRAN, reduces it to modes up to 1000 Hz with static residualization, and runs in closed loop (Table 2 "
        "mirror controller at 4000 Hz, Table 1 attitude loop) a step response and a random ±2 µm history on the "
        "modal engine, and the step on the Exudyn FFRF plant. Writes results (HDF5), figures (PNG) and summary.md "
        "under OUT and prints the summary (precision per command step vs ±200 nm, max force vs 0.2 N, LOS range).")
    p.add_argument("--preset", choices=("coarse", "standard", "fine"), default="standard",
                   help="mesh preset of the reference model (default standard)")
    p.add_argument("--out", type=Path, default=Path("results/demo"), metavar="DIR", help="output folder")
    p.add_argument("--seed", type=int, default=2007, help="seed of the random history and the noise (default 2007)")
    p.add_argument("--no-exudyn", action="store_true", help="skip the Exudyn FFRF step response")
    p.add_argument("--model-dir", type=Path, default=None, metavar="DIR",
                   help="folder under which the model (model-<preset>/) is built or reused (default: OUT)")
    p.add_argument("--reuse-model", action="store_true",
                   help="take the femodel.h5 found under --model-dir as it is, without checking it against the deck")
    p.add_argument("--ffrf-step-s", type=float, default=None, metavar="S",
                   help="command step of the Exudyn FFRF run [s] (default 0.5, the study's step; the "
                   "interface-reduced FFRF system runs far slower than real time)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_demo_command)

    r = subparsers.add_parser(
        "run", help="run one study file (YAML) in closed loop",
        description="Run the study in STUDY.yaml (keys: name, model, reduction, controller, history, output; see "
        "activemirror.studies.setup.config) and write results (HDF5), figures and a summary row (JSON) under OUT. "
        "Unknown keys and out-of-range values are rejected with the key path and the unit.")
    r.add_argument("study", type=Path, help="study file (YAML)")
    r.add_argument("--plant", choices=("modal", "exudyn", "guyan"), default=None,
                   help="structure model: linear modal engine, Exudyn FFRF system, Exudyn Guyan path (default: the "
                   "file's plant key, modal)")
    r.add_argument("--out", type=Path, default=None, metavar="DIR", help="output folder (default results/<name>)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--variant", default=None, help="run only this variant of a file with variants")
    r.set_defaults(func=_run_command)
    _register_campaign(subparsers)
    _register_sweep(subparsers)
    _register_compare_plants(subparsers)
    _register_control_limit(subparsers)
    _register_tune_gains(subparsers)
    design_cli.register(subparsers)


def _register_tune_gains(subparsers) -> None:
    t = subparsers.add_parser(
        "tune-gains", help="PD² gains by Ziegler-Nichols then seeded Monte Carlo on the modal engine (study §7)",
        description="Tune the mirror PD² gains for STUDY.yaml's controller (any control_hz) and history on the modal "
        "engine: the Ziegler-Nichols ultimate gain and period of the proportional-only loop from its discrete "
        "eigenvalues, the ZN PD rule (K_P = 0.8 K_u, K_Da = K_P T_u/8), then seeded Monte Carlo steps "
        "(log-normal) accepted when they lower J = e_end/200 nm + s_max (largest settled error and settling "
        "fraction of the run). Writes OUT/tune_gains.json, .md and .png (atomically).")
    t.add_argument("study", type=Path, help="study file (YAML), e.g. studies/reference/sim01_step.yaml")
    t.add_argument("--variant", default=None, help="variant of a file with variants (default: its first case)")
    t.add_argument("--samples", type=int, default=30, metavar="N", help="Monte Carlo samples (default 30)")
    t.add_argument("--sigma", type=float, default=0.5,
                   help="initial log-normal spread of the steps, adapted by the one-fifth rule (default 0.5)")
    t.add_argument("--seed", type=int, default=2007, help="seed of the Monte Carlo samples (default 2007)")
    t.add_argument("--steps", type=int, default=None, metavar="N", help="command steps per run (default: study's)")
    t.add_argument("--stability-cutoff", type=float, default=None, metavar="HZ",
                   help="modes above HZ enter the eigenvalue analyses as static flexibility only (e.g. 100 on the "
                   "standard model, whose full loop would be a 9000-state eigenvalue problem); runs keep every mode")
    t.add_argument("--preset", choices=("coarse", "standard", "fine"), default=None,
                   help="mesh preset (default: the study's)")
    t.add_argument("--model-dir", type=Path, default=None, metavar="DIR",
                   help="folder of reference models model-<preset>[-<hinge>]/ (default OUT)")
    t.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output folder (the partial result is written there every 30 s while the samples run)")
    t.add_argument("--resume", action="store_true",
                   help="go on from OUT/tune_gains.json of a run of the same study and settings that stopped or had "
                   "fewer --samples (the result equals one uninterrupted run)")
    t.set_defaults(func=_tune_gains_command)


def _tune_gains_command(args: argparse.Namespace) -> int:
    cfg = _study_case(args.study, args.variant, args.preset)
    settings = TuneSettings(samples=args.samples, sigma=args.sigma, seed=args.seed,
                            stability_cutoff_hz=args.stability_cutoff)
    if args.steps is not None and args.steps < 1:
        raise ConfigError(f"tune-gains: --steps {args.steps} must be >= 1")
    fe = setup_study.load_model(cfg.model, args.model_dir or args.out, figures=False, reuse=True)
    run_tune_gains(cfg, fe, settings, args.out, steps=args.steps, resume=args.resume)
    sys.stdout.write((args.out / "tune_gains.md").read_text())
    return 0


def _register_control_limit(subparsers) -> None:
    c = subparsers.add_parser(
        "control-limit", help="lowest control frequency meeting ±200 nm per command rate (study §7), by bisection",
        description="For each command-step rate (study §7: 2800 Hz for 2 Hz steps, 1600 Hz for 1 Hz), find the "
        "lowest mirror control frequency at which STUDY.yaml's history meets ±200 nm at the end of every command "
        "step on the modal engine. The controller at each frequency is control.presets.mirror_preset (the Table 2 "
        "columns and their trend); the eigenvalue stability limit of the same loop is the lower bracket, then "
        "bisection on a grid of --resolution Hz. Writes OUT/control_limit.json, .md and .png (atomically).")
    c.add_argument("study", type=Path, help="study file (YAML), e.g. studies/reference/sim01_step.yaml")
    c.add_argument("--variant", default=None, help="variant of a file with variants (default: its first case)")
    c.add_argument("--command-hz", type=float, nargs="+", default=[2.0, 1.0], metavar="HZ",
                   help="command-step rates [Hz] (default 2 1)")
    c.add_argument("--f-max", type=float, default=4000.0, metavar="HZ",
                   help="upper end, must meet the requirement [Hz] (default 4000)")
    c.add_argument("--f-min", type=float, default=200.0, metavar="HZ",
                   help="lowest frequency the stability guide scans [Hz] (default 200)")
    c.add_argument("--resolution", type=float, default=40.0, metavar="HZ",
                   help="grid of trial frequencies [Hz] (default 40; a multiple of 4 keeps the 4 Hz attitude "
                   "loop whole)")
    c.add_argument("--steps", type=int, default=None, metavar="N", help="command steps per trial (default: study's)")
    c.add_argument("--stability-grid", type=int, default=6, metavar="N",
                   help="frequencies of the stability guide's scan before its bisection (default 6; each is one "
                   "eigenvalue problem of the whole loop)")
    c.add_argument("--stability-cutoff", type=float, default=None, metavar="HZ",
                   help="modes above HZ enter the stability guide as static flexibility only (a smaller eigenvalue "
                   "problem, e.g. 200 on the standard model; the guide's bracket is then simulated too)")
    c.add_argument("--min-duration", type=float, default=argparse.SUPPRESS, metavar="S",
                   help="shortest simulated time of a trial [s] (default 8: close to the stability limit the loop "
                   "can diverge slowly and still meet ±200 nm over a short history; 0: the study's steps only)")
    c.add_argument("--preset", choices=("coarse", "standard", "fine"), default=None,
                   help="mesh preset (default: the study's)")
    c.add_argument("--model-dir", type=Path, default=None, metavar="DIR",
                   help="folder of reference models model-<preset>[-<hinge>]/ (default OUT)")
    c.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    c.set_defaults(func=_control_limit_command)


def _study_case(path: Path, variant: str | None, preset: str | None):
    """One case of a study file (``variant``, or the first) with ``preset`` applied, checked for the modal engine
    (control-limit and tune-gains run on it whatever the file's plant key)."""
    study = load_study_file(path, plant="modal")
    cfg = study.variants[0][1] if variant is None else study.variant(variant)
    return cfg if preset is None else apply_overrides(cfg, {"model.preset": preset})


def _control_limit_command(args: argparse.Namespace) -> int:
    cfg = _study_case(args.study, args.variant, args.preset)
    duration = {} if not hasattr(args, "min_duration") else {"min_duration_s": args.min_duration or None}
    settings = control_limit.LimitSettings(
        command_hz=tuple(args.command_hz), f_max_hz=args.f_max, f_min_hz=args.f_min, resolution_hz=args.resolution,
        steps=args.steps, stability_grid=args.stability_grid, stability_cutoff_hz=args.stability_cutoff, **duration)
    fe = setup_study.load_model(cfg.model, args.model_dir or args.out, figures=False, reuse=True)
    results = control_limit.run_control_limit(cfg, fe, settings)
    paths = control_limit.write_control_limit(results, cfg, settings, args.out)
    sys.stdout.write(paths["md"].read_text())
    return 0


def _register_campaign(subparsers) -> None:
    c = subparsers.add_parser(
        "campaign", help="run the reference campaign (study §11) and write one report",
        description="Run every shipped study file (studies/reference/*.yaml: simulations 1-8 of §11 and the "
        "attitude cases, variants as separate runs) on the modal engine, and simulation 9 (identification noise levels 0-3 "
        "at ±100 µm, Fig. 39, and its 10 kHz / 3-sub-step variant, Fig. 40) through the identification noise study, "
        "compare each result with the study's "
        "statements, and write OUT/report.md (markdown + PNG figures) and OUT/campaign.json. Each study's results "
        "are kept as it completes (OUT/<study>/outcome.json); a failed study is reported and the others go on.")
    c.add_argument("--model-dir", type=Path, default=None, metavar="DIR",
                   help="folder of reference models model-<preset>[-<hinge>]/ (those there are used as they are, "
                   "missing ones are built there; e.g. results/demo), or a folder with one femodel.h5; default "
                   "OUT/models")
    c.add_argument("--preset", choices=("coarse", "standard", "fine"), default=None,
                   help="mesh preset of every study (default: the files', standard)")
    c.add_argument("--quick", action="store_true", help="few command steps on the coarse model (tests)")
    c.add_argument("--only", nargs="+", default=None, metavar="NAME", help="run only these studies (file stems)")
    c.add_argument("--resume", action="store_true",
                   help="keep the studies already in OUT that ran with the same settings without a failure")
    c.add_argument("--plant", choices=("modal", "exudyn", "guyan"), default=None,
                   help="structure model of every study (default: the files', modal)")
    c.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    c.add_argument("--no-progress", action="store_true", help="no progress bars")
    c.set_defaults(func=_campaign_command)


def _register_sweep(subparsers) -> None:
    s = subparsers.add_parser(
        "sweep", help="run a grid or seeded random design over study parameters on Dask",
        description="Expand the design of SWEEP.yaml (keys: name, study (a study file or mapping), variant, "
        "overrides, design {kind: grid|random, parameters: {dotted.path: values}, samples, seed}, metrics, plant) "
        "over study parameters given by dotted path (e.g. controller.delay_fraction), run the points on Dask "
        "distributed (a LocalCluster by default), write each point's result atomically under OUT/points/ as it "
        "completes, and the summary table and metric-vs-parameter plots. Re-running resumes: finished points are "
        "skipped. A point whose worker dies is retried and reported.")
    s.add_argument("sweep", type=Path, help="sweep file (YAML)")
    s.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="an existing Dask scheduler (workers must see OUT); default a LocalCluster here")
    s.add_argument("--workers", type=int, default=2, metavar="N", help="LocalCluster worker processes (default 2)")
    s.add_argument("--model-dir", type=Path, default=None, metavar="DIR",
                   help="folder of reference models model-<preset>[-<hinge>]/ (default OUT/models)")
    s.add_argument("--out", type=Path, required=True, metavar="DIR", help="sweep folder")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--max-points", type=int, default=DEFAULT_MAX_POINTS, metavar="N",
                   help=f"refuse a design of more than N points, checked before it is expanded (default "
                   f"{DEFAULT_MAX_POINTS})")
    s.set_defaults(func=_sweep_command)


def _register_compare_plants(subparsers) -> None:
    c = subparsers.add_parser(
        "compare-plants", help="modal engine vs Exudyn Guyan path vs Exudyn FFRF system on one reference model",
        description="Run the same command steps (Table 2 controller at 4000 Hz, shaping over half a step) on the "
        "modal engine, the Exudyn Guyan path and the Exudyn FFRF system of one built reference model and write "
        "OUT/compare_plants.md and .json: first elastic frequencies vs the FE modes, static flexibility at the "
        "actuators vs K-bar^-1, end-of-step precision, LOS radii, CPU time per simulated second. The FFRF system "
        "runs far slower than real time, even on the coarse model.")
    src = c.add_mutually_exclusive_group()
    src.add_argument("--model-dir", type=Path, default=None, metavar="DIR",
                     help="a reference model folder written by `activemirror model build` (femodel.h5, "
                     "components.h5, deck/)")
    src.add_argument("--preset", choices=("coarse", "standard", "fine"), default=None,
                     help="build (or reuse) this reference preset under OUT/model-<preset> (default coarse)")
    c.add_argument("--steps", type=int, default=1, metavar="N", help="command steps (default 1)")
    c.add_argument("--step-s", type=float, default=0.5, metavar="S", help="command step duration [s] (default 0.5)")
    c.add_argument("--amplitude-um", type=float, default=1.0, metavar="UM", help="step amplitude [µm] (default 1)")
    c.add_argument("--kind", choices=("step", "random"), default="step", help="history kind (default step)")
    c.add_argument("--ideal", action="store_true", help="sensor/actuator noise and quantization off")
    c.add_argument("--modes", type=int, default=20, metavar="N", help="elastic frequencies compared (default 20)")
    c.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    c.set_defaults(func=_compare_plants_command)


def _compare_plants_command(args: argparse.Namespace) -> int:
    if args.steps < 1 or args.step_s <= 0 or args.amplitude_um <= 0 or args.modes < 1:
        raise ConfigError(f"compare-plants: --steps {args.steps}, --step-s {args.step_s}, --amplitude-um "
                          f"{args.amplitude_um}, --modes {args.modes}: all must be positive")
    if args.model_dir is not None:
        model_dir = args.model_dir
        fe = load_femodel(model_dir / FEMODEL_FILE)
    else:

        cfg = ModelConfig(preset=args.preset or "coarse")
        fe = setup_study.load_model(cfg, args.out, figures=False, reuse=True)
        model_dir = model_folder(cfg, args.out)
    settings = ComparisonSettings(steps=args.steps, step_s=args.step_s, amplitude_m=args.amplitude_um * 1e-6,
                                  kind=args.kind, ideal=args.ideal, n_modes=args.modes)
    compare_plants(fe, model_dir, settings, out_dir=args.out)
    sys.stdout.write((args.out / "compare_plants.md").read_text())
    return 0


def _campaign_command(args: argparse.Namespace) -> int:
    report = run_campaign(args.out, model_dir=args.model_dir, preset=args.preset, quick=args.quick, only=args.only,
                          plant=args.plant, resume=args.resume, progress=not args.no_progress)
    sys.stdout.write(f"campaign report: {report}\n")
    return 0


def _sweep_command(args: argparse.Namespace) -> int:
    if args.max_points < 1:
        raise ConfigError(f"sweep: --max-points {args.max_points} must be >= 1")
    sweep = load_sweep(args.sweep, max_points=args.max_points)
    summary = run_sweep(sweep, args.out, scheduler=args.scheduler, workers=args.workers, model_dir=args.model_dir,
                        progress=not args.no_progress)
    sys.stdout.write(summary.table + "\n")
    sys.stdout.write(f"{summary.done} points done, {summary.skipped} skipped (already finished), "
                     f"{summary.failed} failed, {summary.retried} retried after a lost worker; summary in "
                     f"{args.out / 'summary.md'}\n")
    return 0 if summary.failed == 0 else 1


def _demo_command(args: argparse.Namespace) -> int:
    ffrf_step_s = demo.FFRF_STEP_S if args.ffrf_step_s is None else float(args.ffrf_step_s)
    if not (math.isfinite(ffrf_step_s) and ffrf_step_s > 0.0):
        raise ConfigError(f"--ffrf-step-s = {args.ffrf_step_s} s must be a positive number of seconds (e.g. 0.5)")
    table = demo.run_demo(args.out, preset=args.preset, seed=args.seed, exudyn=not args.no_exudyn,
                     progress=not args.no_progress, model_dir=args.model_dir, reuse_model=args.reuse_model,
                     ffrf_step_s=ffrf_step_s)
    sys.stdout.write(table + "\n")
    sys.stdout.write(f"results, figures and summary.md in {args.out}\n")
    return 0


def _run_command(args: argparse.Namespace) -> int:
    study = load_study_file(args.study, plant=args.plant)
    cases = [(v, cfg) for v, cfg in study.variants if args.variant in (None, v)]
    if not cases:
        study.variant(args.variant)  # raises with the variant names
    out = args.out or Path("results") / study.base.name
    models: dict = {}
    rows = []
    for _, cfg in cases:
        if cfg.model not in models:
            models[cfg.model] = setup_study.load_model(cfg.model, out)
        rows.append(setup_study.run_study(cfg, out, plant=args.plant, fe=models[cfg.model],
                                          progress=not args.no_progress, source=str(args.study)))
    sys.stdout.write(setup_study.summary_table(rows) + "\n")
    return 0
