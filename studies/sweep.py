"""Sweeps: a grid or seeded random design over study parameters, run on Dask distributed.

A sweep file names a study (a study file, ``reference:<name>`` for a shipped one, or an inline mapping), an
optional variant and fixed ``overrides``, and a design over any study parameters by dotted path::

    name: delay_vs_damping
    study: reference:sim01_step
    overrides: {model.preset: coarse, history.steps: 2}
    design:
      kind: grid                      # every combination; or kind: random, samples, seed (uniform, ...)
      parameters:
        controller.delay_fraction: [0.25, 0.5, 0.75]
        reduction.damping: [0.002, 0.005]
    metrics: [max_error_end_nm, settle_fraction_max, max_force_n]

Every point is validated when the file is read (:func:`~.config.check_study`).  Finished points are written
atomically under ``OUT/points/``, so re-running the same file resumes; points run on a ``LocalCluster`` or an
existing scheduler, and the points of a lost worker are rescheduled and reported as retried.  The random
design, the folder layout and the retry rule: ``docs/design/sweeps.md``.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import hashlib
import io
import itertools
import json
import logging
import math
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from dask.distributed import Client, LocalCluster, as_completed
from tqdm import tqdm

from activemirror.atomic import atomic_write_text
from activemirror.errors import ConfigError
from activemirror.studies.engine import figures
from activemirror.studies.engine.metrics import METRICS
from activemirror.studies.setup.catalogue import reference_study_files
from activemirror.studies.setup.config import (
    StudyConfig,
    apply_overrides,
    check_study,
    load_study_file,
    replace_path,
    resolve_paths,
    study_file_from_dict,
)
from activemirror.studies.setup.study import load_model, run_study_metrics
from activemirror.yaml_input import load_yaml, short_repr

__all__ = ["Sweep", "SweepPoint", "SweepSummary", "load_sweep", "sweep_from_dict", "run_sweep", "run_point",
           "dask_map", "DEFAULT_METRICS", "DEFAULT_MAX_POINTS", "design_size"]

logger = logging.getLogger(__name__)

DEFAULT_METRICS = ("max_error_end_nm", "settle_fraction_max", "max_force_n", "los_all_nm")
#: Most points a sweep may have unless told otherwise (``--max-points``); checked before the design is expanded.
DEFAULT_MAX_POINTS = 10_000
_KEYS = ("name", "study", "variant", "overrides", "design", "metrics", "plant")
_DESIGN_KEYS = ("kind", "parameters", "samples", "seed")
_DISTRIBUTIONS = ("uniform", "loguniform", "integers", "choice")


@dataclass(frozen=True)
class SweepPoint:
    """One point: its id, its parameter values ``((path, value), ...)`` and its full study configuration."""

    id: str
    params: tuple
    config: StudyConfig


@dataclass(frozen=True)
class Sweep:
    """An expanded, validated sweep."""

    name: str
    base: StudyConfig
    parameters: tuple
    points: tuple
    metrics: tuple
    plant: str | None = None
    source: str = ""


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep run did: counts, the rows of every point of the design, and the markdown table."""

    done: int
    skipped: int
    failed: int
    retried: int
    rows: tuple
    table: str


# ------------------------------------------------------------------------------------------------ the design
def _base_study(data, variant, source: str, base_dir: Path, plant: str | None = None) -> StudyConfig:
    if isinstance(data, dict):
        study = study_file_from_dict(data, source=f"{source}: study", base_dir=base_dir, plant=plant)
    elif isinstance(data, str):
        if data.startswith("reference:"):
            files = {p.stem: p for p in reference_study_files()}
            stem = data.split(":", 1)[1]
            if stem not in files:
                raise ConfigError(f"{source}: study = {data!r}: shipped studies are {sorted(files)}")
            path = files[stem]
        else:
            path = (base_dir / data) if not Path(data).is_absolute() else Path(data)
        study = load_study_file(path, plant=plant)
    else:
        raise ConfigError(f"{source}: study: expected a study file path, reference:<name> or a mapping")
    if variant is not None:
        return study.variant(str(variant))
    if len(study.variants) > 1:
        raise ConfigError(f"{source}: the study has variants {[v for v, _ in study.variants]}; choose one with "
                          "variant: NAME")
    return study.variants[0][1]


def _grid(parameters: dict, source: str) -> list[dict]:
    keys = list(parameters)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(parameters[k] for k in keys))]


def _sample(spec, rng: np.random.Generator, where: str):
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in _DISTRIBUTIONS:
        raise ConfigError(f"{where}: a random design needs one of {{uniform: [lo, hi]}}, {{loguniform: [lo, hi]}}, "
                          f"{{integers: [lo, hi]}}, {{choice: [values]}}; got {spec!r}")
    kind, arg = next(iter(spec.items()))
    if not isinstance(arg, list) or not arg or (kind != "choice" and len(arg) != 2):
        raise ConfigError(f"{where}.{kind} = {arg!r}: expected " + ("a list of values" if kind == "choice"
                                                                     else "[low, high]"))
    if kind == "choice":
        return arg[int(rng.integers(len(arg)))]
    lo, hi = arg
    if kind == "uniform":
        return float(rng.uniform(lo, hi))
    if kind == "loguniform":
        if lo <= 0 or hi <= 0:
            raise ConfigError(f"{where}.loguniform = {arg!r}: bounds must be > 0")
        return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
    return int(rng.integers(int(lo), int(hi) + 1))


def _random(design: dict, parameters: dict, source: str) -> list[dict]:
    samples, seed = design.get("samples"), design.get("seed")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ConfigError(f"{source}: design.samples = {samples!r}: a random design needs a number of samples >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"{source}: design.seed = {seed!r}: a random design needs an integer seed >= 0")
    rng = np.random.default_rng(seed)
    return [{p: _sample(s, rng, f"{source}: design.parameters.{p}") for p, s in parameters.items()}
            for _ in range(samples)]


def _point_id(params: dict, base: StudyConfig, plant) -> str:
    text = json.dumps({"params": sorted(params.items()), "base": dataclasses.asdict(base), "plant": plant},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def design_size(design: dict, source: str = "<dict>") -> int:
    """Number of points of a parsed ``design`` mapping, without expanding it (a grid: the product of the
    parameters' list lengths; a random design: ``samples``).

    Raises
    ------
    ConfigError
        If a grid parameter is not a non-empty list, or a random design has no valid ``samples``.
    """
    parameters = design["parameters"]
    if design.get("kind", "grid") == "random":
        samples = design.get("samples")
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise ConfigError(f"{source}: design.samples = {short_repr(samples)}: a random design needs a number of "
                              "samples >= 1")
        return samples
    for path, values in parameters.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{source}: design.parameters.{path} = {short_repr(values)}: a grid needs a non-empty "
                              "list of values")
    return math.prod(len(v) for v in parameters.values())


def sweep_from_dict(data, *, source: str = "<dict>", base_dir: Path = Path(),
                    max_points: int = DEFAULT_MAX_POINTS) -> Sweep:
    """Validate a parsed sweep file and expand its design (every point checked by :func:`~.config.replace_path`).

    A design of more than ``max_points`` points is refused before it is expanded (``--max-points``)."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping with keys {list(_KEYS)}")
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise ConfigError(f"{source}: unknown key {unknown[0]}; allowed keys: {list(_KEYS)}")
    name = data.get("name")
    if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
        raise ConfigError(f"{source}: name = {name!r}: required, letters, digits, - and _ only")
    if "study" not in data:
        raise ConfigError(f"{source}: study: required (a study file, reference:<name>, or a mapping)")
    plant = data.get("plant")
    base = _base_study(data["study"], data.get("variant"), source, base_dir, plant if isinstance(plant, str) else None)
    base = resolve_paths(apply_overrides(base, data.get("overrides") or {}, source=f"{source}: overrides"), base_dir)
    if plant is not None:
        base = replace_path(base, "plant", plant)
    design = data.get("design")
    if not isinstance(design, dict) or not isinstance(design.get("parameters"), dict) or not design["parameters"]:
        raise ConfigError(f"{source}: design: expected {{kind: grid|random, parameters: {{dotted.path: ...}}}}")
    bad = sorted(set(design) - set(_DESIGN_KEYS))
    if bad:
        raise ConfigError(f"{source}: unknown key design.{bad[0]}; allowed keys: {list(_DESIGN_KEYS)}")
    parameters = design["parameters"]
    for path in parameters:
        if path == "name":
            raise ConfigError(f"{source}: design.parameters.name: the point names are set by the sweep")
    kind = design.get("kind", "grid")
    if kind in ("grid", "random"):
        n = design_size(design, source)
        if n > max_points:
            sizes = (" × ".join(str(len(v)) for v in parameters.values()) + " values of " + ", ".join(parameters)
                     if kind == "grid" else "samples")
            raise ConfigError(f"{source}: the {kind} design has {n} points ({sizes}), more than the "
                              f"{max_points} allowed; give fewer values, or raise the limit with --max-points N")
    if kind == "grid":
        values = _grid(parameters, source)
    elif kind == "random":
        values = _random(design, parameters, source)
    else:
        raise ConfigError(f"{source}: design.kind = {kind!r}: allowed values are ['grid', 'random']")
    metrics = tuple(data.get("metrics") or DEFAULT_METRICS)
    for m in metrics:
        if m not in METRICS:
            raise ConfigError(f"{source}: metrics: {m!r} is not a metric; allowed: {sorted(METRICS)}")
    points, seen = [], set()
    for i, params in enumerate(values):
        cfg = check_study(resolve_paths(apply_overrides(base, params, source=f"{source}: design point {i}"), base_dir),
                          source=f"{source}: design point {i}")
        pid = _point_id(params, base, base.plant)
        if pid in seen:
            continue  # a random design may draw the same point twice
        seen.add(pid)
        points.append(SweepPoint(pid, tuple(params.items()), dataclasses.replace(cfg, name=f"{name}_{pid}")))
    return Sweep(name, base, tuple(parameters), tuple(points), metrics, plant, source)


def load_sweep(path: str | Path, *, max_points: int = DEFAULT_MAX_POINTS) -> Sweep:
    """Read, validate and expand a sweep file (study paths are relative to the file; at most ``max_points``
    points, :func:`sweep_from_dict`)."""
    path = Path(path)
    return sweep_from_dict(load_yaml(path, "sweep"), source=str(path), base_dir=path.parent, max_points=max_points)


# ---------------------------------------------------------------------------------------------- one point
_MODELS: dict = {}  # per worker process: FE models already loaded, keyed by ModelConfig


def _atomic_json(path: Path, data) -> None:
    atomic_write_text(path, json.dumps(data, indent=1, default=str))


def _read_point(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if data.get("status") == "ok" else None


def _attempts(path: Path) -> int:
    try:
        return len(path.read_text().splitlines())
    except OSError:
        return 0


def run_point(point: SweepPoint, out_dir: str, model_dir: str) -> dict:
    """Run one sweep point (in a worker) and write ``OUT/points/<id>.json`` atomically; return its record.

    A point already finished (by an earlier attempt whose result did not reach the client) is not rerun.
    """
    points = Path(out_dir) / "points"
    done = points / f"{point.id}.json"
    with open(points / f"{point.id}.attempts", "a") as fh:
        fh.write(f"{os.getpid()} {socket.gethostname()} {time.time():.3f}\n")
    previous = _read_point(done)
    if previous is not None:
        return previous
    record = {"id": point.id, "params": dict(point.params), "pid": os.getpid()}
    start = time.perf_counter()
    try:
        cfg = point.config
        if cfg.model not in _MODELS:
            _MODELS[cfg.model] = load_model(cfg.model, Path(model_dir), figures=False, reuse=True)
        _, metrics = run_study_metrics(cfg, points / point.id, fe=_MODELS[cfg.model], progress=False,
                                       model_dir=Path(model_dir))
        record.update(status="ok", metrics=metrics)
    except Exception as err:  # noqa: BLE001 - reported in the summary; the sweep goes on
        logger.error("sweep point %s failed: %s: %s", point.id, type(err).__name__, err)
        record.update(status="failed", error=f"{type(err).__name__}: {err}")
    record["wall_s"] = time.perf_counter() - start
    record["attempts"] = _attempts(points / f"{point.id}.attempts")
    _atomic_json(done, record)
    return record


# -------------------------------------------------------------------------------------------- the whole run
def _prepare_models(points, model_dir: Path) -> None:
    """Build every missing reference model once, here, so that workers only read them (models already in
    ``model_dir`` are used as they are, as by the campaign)."""
    for model in {p.config.model for p in points}:
        if model.path is None:
            load_model(model, model_dir, figures=False, reuse=True)


def dask_map(items, fn, workers: int = 1, *, client=None, scheduler: str | None = None, key=None,
             on_error=None, on_done=None) -> list:
    """``fn(item)`` for every item on Dask distributed; the results in the order of ``items``.

    The tasks run on ``client``, else on a client of the scheduler at ``scheduler``, else on a ``LocalCluster``
    of ``workers`` single-threaded processes here (client and cluster made here are closed at the end).
    ``key(item)`` names an item's task; ``on_error(item, err)`` gives the result of a task that raised (default:
    the error is raised); ``on_done()`` is called as each task completes.
    """
    items = list(items)
    own = client is None
    cluster = None
    if own:
        if scheduler:
            client = Client(scheduler)
        else:
            if workers < 1:
                raise ConfigError(f"--workers {workers}: at least one worker process is needed")
            cpus = os.cpu_count() or 1
            if workers > 4 * cpus:
                raise ConfigError(f"--workers {workers}: more worker processes than 4 per CPU ({cpus} CPUs here); "
                                  "give at most the number of CPUs, or a scheduler of a larger cluster")
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
    try:
        futures = {client.submit(fn, item, pure=False, **({"key": key(item)} if key else {})): i
                   for i, item in enumerate(items)}
        out = [None] * len(items)
        for future in as_completed(futures):
            i = futures[future]
            try:
                out[i] = future.result()
            except Exception as err:
                if on_error is None:
                    raise
                out[i] = on_error(items[i], err)
            if on_done is not None:
                on_done()
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    return out


def _failed(point: SweepPoint, err: Exception, out_dir: Path) -> dict:
    """The record of a point whose task failed (e.g. KilledWorker after repeated worker deaths), written."""
    record = {"id": point.id, "params": dict(point.params), "status": "failed",
              "error": f"{type(err).__name__}: {err}",
              "attempts": _attempts(out_dir / "points" / f"{point.id}.attempts")}
    _atomic_json(out_dir / "points" / f"{point.id}.json", record)
    return record


def run_sweep(sweep: Sweep, out_dir: Path, *, scheduler: str | None = None, workers: int = 2,
              model_dir: Path | None = None, serial: bool = False, client=None, progress: bool = True) -> SweepSummary:
    """Run the points of ``sweep`` not finished yet under ``out_dir``; write the summary; return it.

    Parameters
    ----------
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://HOST:PORT``); default: a ``LocalCluster`` here.
    workers : int
        Worker processes of the ``LocalCluster``.
    model_dir : Path, optional
        Where reference models are built or reused (default ``out_dir/models``).
    serial : bool
        Run the points one after the other in this process (no Dask).
    client : dask.distributed.Client, optional
        Use this client instead of making one.
    """
    out_dir = Path(out_dir)
    model_dir = Path(model_dir) if model_dir is not None else out_dir / "models"
    (out_dir / "points").mkdir(parents=True, exist_ok=True)
    _atomic_json(out_dir / "sweep.json", {"name": sweep.name, "source": sweep.source, "parameters": sweep.parameters,
                                          "metrics": sweep.metrics, "base": dataclasses.asdict(sweep.base),
                                          "points": [{"id": p.id, "params": dict(p.params)} for p in sweep.points]})
    finished = {p.id for p in sweep.points if _read_point(out_dir / "points" / f"{p.id}.json") is not None}
    pending = [p for p in sweep.points if p.id not in finished]
    logger.info("sweep %s: %d points, %d finished, %d to run", sweep.name, len(sweep.points), len(finished),
                len(pending))
    for p in pending:  # attempts count the starts of this run: more than one means a lost worker
        (out_dir / "points" / f"{p.id}.attempts").unlink(missing_ok=True)
    bar = tqdm(total=len(pending), desc=f"sweep {sweep.name}", unit="point", disable=not progress)
    records = {}
    try:
        if pending:
            _prepare_models(pending, model_dir)
        if serial:
            for p in pending:
                records[p.id] = run_point(p, str(out_dir), str(model_dir))
                bar.update()
        elif pending:
            done = dask_map(pending, functools.partial(run_point, out_dir=str(out_dir), model_dir=str(model_dir)),
                            workers, client=client, scheduler=scheduler, key=lambda p: f"sweep-point-{p.id}",
                            on_error=lambda p, err: _failed(p, err, out_dir), on_done=bar.update)
            records = {p.id: rec for p, rec in zip(pending, done, strict=True)}
    finally:
        bar.close()
    return _summarize(sweep, out_dir, records, skipped=len(finished))


def _summarize(sweep: Sweep, out_dir: Path, records: dict, skipped: int) -> SweepSummary:
    rows = []
    for p in sweep.points:
        rec = records.get(p.id) or _read_json(out_dir / "points" / f"{p.id}.json") or {"status": "not run"}
        rows.append({"id": p.id, **dict(p.params), "status": rec.get("status"),
                     "attempts": rec.get("attempts", _attempts(out_dir / "points" / f"{p.id}.attempts")),
                     **{m: rec.get("metrics", {}).get(m) for m in sweep.metrics}, "error": rec.get("error", "")})
    retried = [r["id"] for r in rows if r["id"] in records and (r["attempts"] or 0) > 1]
    if retried:
        logger.warning("sweep %s: points %s were retried after their worker was lost", sweep.name, retried)
    table = _table(rows, sweep)
    atomic_write_text(out_dir / "summary.md", f"# sweep {sweep.name}\n\n{len(rows)} points; retried after a lost "
                f"worker: {retried or 'none'}\n\n{table}\n")
    atomic_write_text(out_dir / "summary.csv", _csv(rows))
    _plots(sweep, rows, out_dir / "figures")
    failed = sum(r["id"] in records and r["status"] != "ok" for r in rows)
    return SweepSummary(done=sum(r["status"] == "ok" for r in records.values()), skipped=skipped, failed=failed,
                        retried=len(retried), rows=tuple(rows), table=table)


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "" if v is None else str(v)


def _table(rows: list[dict], sweep: Sweep) -> str:
    keys = ["id", *sweep.parameters, "status", "attempts", *sweep.metrics]
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(_cell(r.get(k)) for k in keys) + " |" for r in rows]
    return "\n".join(lines)


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    keys = list(rows[0]) if rows else []
    writer = csv.DictWriter(buf, fieldnames=keys)
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _plots(sweep: Sweep, rows: list[dict], folder: Path) -> None:
    ok = [r for r in rows if r["status"] == "ok"]
    for param in sweep.parameters:
        xs = [r[param] for r in ok]
        if not xs or not all(isinstance(x, int | float) for x in xs):
            continue  # non-numeric parameters are in the table only
        for metric in sweep.metrics:
            ys = [r[metric] for r in ok]
            if not all(isinstance(y, int | float) for y in ys):
                continue
            unit = METRICS[metric][0]
            fig = figures.metric_figure(xs, ys, xlabel=param, ylabel=f"{metric} [{unit}]", title=sweep.name,
                                        requirement=200.0 if metric == "max_error_end_nm" else None)
            figures.save(fig, folder / f"{metric}_vs_{param.replace('.', '_')}.png")
