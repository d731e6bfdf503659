"""The reference campaign (study §11): every shipped study file run, compared with the study's statements.

``activemirror campaign`` runs the files of ``studies/reference/`` (one per simulation of §11, variants as
separate runs) on the modal engine by default, evaluates each file's ``checks`` (the study's statements with
their § and figure) on the runs' :data:`~.metrics.METRICS`, and writes one report (:mod:`.report`).

Output folder::

    OUT/report.md, OUT/campaign.json, OUT/figures/      the report, rewritten after every study
    OUT/<study>/outcome.json                            one study's metrics and checks (atomic, as it completes)
    OUT/<study>/results/*.h5, OUT/<study>/figures/      its runs (HDF5) and figures
    OUT/models/model-<preset>[-<hinge>]/femodel.h5      reference models (or --model-dir)

A study that fails (bad model, unstable loop, ...) is recorded with its error and the campaign goes on.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

import activemirror.studies.campaign.noise_substeps as noise_substeps
from activemirror.atomic import atomic_write_text
from activemirror.control.presets import mirror_preset, table2
from activemirror.errors import ConfigError
from activemirror.fem_import.model import FEMODEL_FILE
from activemirror.studies.campaign.report import NOISE_METRICS, write_report
from activemirror.studies.engine.metrics import METRICS
from activemirror.studies.identify.noise_study import NoiseStudyOptions, noise_study
from activemirror.studies.identify.workflow import IdentifyOptions
from activemirror.studies.setup.catalogue import reference_special_files, reference_study_files, special_kind
from activemirror.studies.setup.config import (
    Check,
    ModelConfig,
    StudyConfig,
    StudyFile,
    apply_overrides,
    check_from_dict,
    load_study_file,
    model_folder,
)
from activemirror.studies.setup.study import load_model, run_study_metrics

__all__ = ["NOT_YET", "run_noise_file", "CaseOutcome", "StudyOutcome", "campaign_cases", "evaluate_check",
           "run_campaign", "QUICK_OVERRIDES"]

logger = logging.getLogger(__name__)

#: Simulations of §11 that the shipped files cannot express yet, with the reason (none left: the 10 kHz /
#: 3-sub-step variant of simulation 9 runs as sim09_identification_noise_10khz).
NOT_YET: dict[str, str] = {}

#: What ``--quick`` changes in every case (before each file's own ``quick`` overrides).
QUICK_OVERRIDES = {"model.preset": "coarse", "output.decimate": 20}


@dataclass(frozen=True)
class CaseOutcome:
    """One run of a campaign study (one variant)."""

    variant: str
    name: str
    status: str  # "ok", "failed", or "unstable" (a loop found unstable before its run, not simulated)
    metrics: dict = field(default_factory=dict)
    row: dict = field(default_factory=dict)
    error: str = ""
    wall_s: float = 0.0
    notes: str = ""  # what a reader must know besides the metrics (gains run, sensor range left, ...)


@dataclass(frozen=True)
class StudyOutcome:
    """One campaign study: its runs and its checks ``(check, value, other value, agree)``."""

    name: str
    title: str
    reference: str
    cases: tuple
    checks: tuple

    def to_json(self) -> dict:
        """Plain data for ``outcome.json``."""
        return {"name": self.name, "title": self.title, "reference": self.reference,
                "cases": [dataclasses.asdict(c) for c in self.cases],
                "checks": [{**dataclasses.asdict(c), "value": v, "other_value": o, "agree": a}
                           for c, v, o, a in self.checks]}

    @classmethod
    def from_json(cls, data: dict) -> StudyOutcome:
        """The inverse of :meth:`to_json`."""
        names = {f.name for f in dataclasses.fields(Check)}
        checks = []
        for c in data["checks"]:
            fields = {k: v for k, v in c.items() if k in names}
            if fields.get("between") is not None:
                fields["between"] = tuple(fields["between"])
            checks.append((Check(**fields), c["value"], c["other_value"], c["agree"]))
        return cls(data["name"], data["title"], data["reference"],
                   tuple(CaseOutcome(**c) for c in data["cases"]), tuple(checks))


def _validate_checks(study: StudyFile, source: str) -> None:
    for i, c in enumerate(study.checks):
        for m in (c.metric, c.other_metric):
            if m is not None and m not in METRICS:
                raise ConfigError(f"{source}: checks[{i}].metric = {m!r}: allowed metrics are {sorted(METRICS)}")


def campaign_cases(study: StudyFile, *, preset: str | None = None, quick: bool = False,
                   model_path: str | None = None) -> list[tuple[str, StudyConfig]]:
    """The runs of one study file: ``(variant, config)`` with the campaign's overrides applied.

    ``preset`` replaces ``model.preset``; ``model_path`` (a ``femodel.h5``) replaces the reference model for the
    baseline-hinge cases; ``quick`` applies :data:`QUICK_OVERRIDES`, the file's ``quick`` overrides, and one step
    only where a command step is longer than 1 s. A case that cannot run on ``model_path`` (other hinges) is
    given as the :class:`ConfigError` saying so instead of a configuration.
    """
    cases = []
    for variant, cfg in study.variants:
        if preset is not None:
            cfg = apply_overrides(cfg, {"model.preset": preset})
        if quick:
            cfg = apply_overrides(cfg, {**QUICK_OVERRIDES, **dict(study.quick)}, source=f"{study.base.name} quick")
            if cfg.history.step_s > 1.0:
                cfg = apply_overrides(cfg, {"history.steps": 1})
        if model_path is not None:
            if cfg.model.hinge != "baseline" or cfg.model.petal_hinge_hz is not None:
                cfg = ConfigError(f"{cfg.name}: needs the {cfg.model.hinge} petal hinges, but --model-dir holds one "
                                  f"model ({model_path}); give a folder of model-<preset>[-<hinge>] models instead")
            else:
                cfg = apply_overrides(cfg, {"model.path": model_path})
        cases.append((variant, cfg))
    return cases


def evaluate_check(check: Check, metrics: dict[str, dict], default_variant: str) -> tuple:
    """``(value, other value, agree)`` of ``check`` on the metrics of each variant; ``agree`` is None when a
    value is missing (failed run, or NaN)."""
    def get(variant, metric):
        value = metrics.get(variant or default_variant, {}).get(metric)
        return None if value is None or (isinstance(value, float) and math.isnan(value)) else value

    value = get(check.variant, check.metric)
    other = get(check.other_variant, check.other_metric) if check.relation else None
    if value is None or (check.relation and other is None):
        return value, other, None
    if check.max is not None:
        agree = value <= check.max
    elif check.min is not None:
        agree = value >= check.min
    elif check.between is not None:
        agree = check.between[0] <= value <= check.between[1]
    elif check.is_ is not None:
        agree = bool(value) == check.is_
    elif check.relation == "<":
        agree = value < other
    elif check.relation == ">":
        agree = value > other
    else:
        agree = abs(value - other) <= check.tolerance
    return value, other, bool(agree)


def _write_json(path: Path, data) -> None:
    atomic_write_text(path, json.dumps(data, indent=1, default=str))


def _model_source(model_dir: Path | None, out_dir: Path) -> tuple[Path, str | None]:
    """Where reference models live, and the single ``femodel.h5`` to use when ``model_dir`` holds one."""
    if model_dir is None:
        return out_dir / "models", None
    model_dir = Path(model_dir)
    if (model_dir / FEMODEL_FILE).is_file():
        return model_dir, str(model_dir / FEMODEL_FILE)
    if not model_dir.is_dir():
        raise ConfigError(f"--model-dir {model_dir}: not a folder (expected a femodel.h5, or model-<preset> folders "
                          "as activemirror demo leaves them)")
    return model_dir, None


def _run_case(cfg: StudyConfig, study_dir: Path, models: dict, model_dir: Path, plant: str | None,
              progress: bool) -> tuple[dict, dict]:
    if cfg.model not in models:
        try:
            models[cfg.model] = load_model(cfg.model, model_dir, figures=False, reuse=True)
        except Exception as err:  # noqa: BLE001 - recorded for every case on this model
            models[cfg.model] = err
    fe = models[cfg.model]
    if isinstance(fe, Exception):
        raise fe
    return run_study_metrics(cfg, study_dir, plant=plant, fe=fe, progress=progress, model_dir=model_dir)


def run_study_file(path: Path, out_dir: Path, *, models: dict, model_dir: Path, model_path: str | None = None,
                   preset: str | None = None, quick: bool = False, plant: str | None = None,
                   progress: bool = True, settings: dict | None = None) -> StudyOutcome:
    """Run every variant of one study file and evaluate its checks; write ``OUT/<study>/outcome.json``."""
    study = load_study_file(path, plant=plant)
    _validate_checks(study, str(path))
    study_dir = Path(out_dir) / study.base.name
    outcomes = []
    for (variant, cfg), (_, named) in zip(campaign_cases(study, preset=preset, quick=quick, model_path=model_path),
                                          study.variants, strict=True):
        if isinstance(cfg, ConfigError):
            outcomes.append(CaseOutcome(variant, named.name, "failed", error=f"ConfigError: {cfg}"))
            continue
        start = time.perf_counter()
        try:
            row, metrics = _run_case(cfg, study_dir, models, model_dir, plant, progress)
            outcomes.append(CaseOutcome(variant, cfg.name, "ok", metrics, row, wall_s=time.perf_counter() - start,
                                        notes=_range_note(metrics)))
        except Exception as err:  # noqa: BLE001 - one failed case must not lose the campaign
            logger.error("%s failed: %s: %s", cfg.name, type(err).__name__, err)
            outcomes.append(CaseOutcome(variant, cfg.name, "failed", error=f"{type(err).__name__}: {err}",
                                        wall_s=time.perf_counter() - start))
    by_variant = {c.variant: c.metrics for c in outcomes if c.status == "ok"}
    default = study.variants[0][0]
    checks = tuple((c, *evaluate_check(c, by_variant, default)) for c in study.checks)
    outcome = StudyOutcome(study.base.name, study.title, study.reference, tuple(outcomes), checks)
    _write_json(study_dir / "outcome.json", {**outcome.to_json(), "settings": settings or {},
                                             "file_sha256": _sha256(path)})
    return outcome


def _range_note(metrics: dict, what: str = "of the control samples") -> str:
    """A note when the actuator displacement left the position-sensor range (metric ``sensor_range_exceeded``)."""
    fraction = metrics.get("sensor_range_exceeded")
    if fraction is None or not fraction > 0:
        return ""
    first = metrics.get("sensor_range_first_s")
    when = f", first at t = {first:.3f} s" if isinstance(first, float) and math.isfinite(first) else ""
    return (f"actuator displacement beyond the position-sensor range in {100 * fraction:.3g} % {what}{when}: the "
            "measurement clips there, so the precision beyond it is not what the sensor saw")


_NOISE_KEYS = ("kind", "name", "title", "reference", "model", "options", "quick", "checks")
#: options of the operating loop of Fig. 40 (studies.noise_substeps.OperatingLoop): any of them selects it
_LOOP_OPTIONS = ("control_hz", "substeps", "shaping_hz", "gains", "stability_cutoff_hz", "gain_margin")
_NOISE_OPTIONS = ("levels", "commands", "reference_steps", "precision_steps", "precision_amplitude_m", "seed",
                  *_LOOP_OPTIONS)


def _noise_file(path: Path, quick: bool) -> tuple[dict, dict, tuple]:
    """(header, options, checks) of an ``identification_noise`` file, ``quick`` overrides applied."""
    data = yaml.safe_load(Path(path).read_text())
    unknown = sorted(set(data) - set(_NOISE_KEYS))
    if unknown:
        raise ConfigError(f"{path}: unknown key {unknown[0]!r}; allowed keys: {list(_NOISE_KEYS)}")
    opts = dict(data.get("options") or {})
    if quick:
        opts.update(data.get("quick") or {})
    bad = sorted(set(opts) - set(_NOISE_OPTIONS))
    if bad:
        raise ConfigError(f"{path}: options.{bad[0]}: allowed options are {list(_NOISE_OPTIONS)}")
    checks = tuple(check_from_dict(c, f"{path}: checks[{i}]") for i, c in enumerate(data.get("checks") or []))
    for i, c in enumerate(checks):
        for m in (c.metric, c.other_metric):
            if m is not None and m not in METRICS and m not in NOISE_METRICS:
                raise ConfigError(f"{path}: checks[{i}].metric = {m!r}: allowed metrics are "
                                  f"{sorted(METRICS) + sorted(NOISE_METRICS)}")
    return data, opts, checks


def _noise_options(opts: dict, progress: bool):
    ident = IdentifyOptions(progress=False, commands=int(opts.get("commands", 3000)),
                            seed=int(opts.get("seed", 2007)))
    return NoiseStudyOptions(levels=tuple(int(x) for x in opts.get("levels", (0, 1, 2, 3))), identify=ident,
                             reference_steps=int(opts.get("reference_steps", 4)),
                             precision_steps=int(opts.get("precision_steps", 10)),
                             precision_amplitude_m=float(opts.get("precision_amplitude_m", 1e-4)), progress=progress)


def _operating_loop(opts: dict):
    """The Fig. 40 :class:`~.noise_substeps.OperatingLoop` of a noise file's options (ConfigError names the key)."""
    shaping, cutoff = opts.get("shaping_hz"), opts.get("stability_cutoff_hz", 400.0)
    try:
        return noise_substeps.OperatingLoop(
            float(opts.get("control_hz", 4000)), int(opts.get("substeps", 1)),
            None if shaping is None else float(shaping), str(opts.get("gains", "stability")),
            None if cutoff is None else float(cutoff), float(opts.get("gain_margin", 1.25)))
    except (TypeError, ValueError) as err:
        if isinstance(err, ConfigError):
            raise ConfigError(f"options: {err}") from err
        raise ConfigError(f"options: {err}; control_hz, shaping_hz, stability_cutoff_hz and gain_margin are numbers, "
                          "substeps an integer") from err


def _loop_metrics(stability) -> dict:
    return {"gain_scale": stability.scale, "loop_spectral_radius": stability.spectral_radius,
            "loop_pole_hz": stability.pole_hz, "gain_margin_met": stability.margin_met,
            "stability_cutoff_hz": float("nan") if stability.cutoff_hz is None else stability.cutoff_hz}


def _precision_range(result, range_m: float) -> dict[int, dict]:
    """``sensor_range_exceeded`` per level of a noise study, over the runs' stored (decimated) samples."""
    return {r.level: {"sensor_range_exceeded": noise_substeps.sensor_range_fraction(
        r.precision, result.positions_m, result.step_s, range_m)} for r in result.levels}


def _level_metrics(summary: dict, wall_s: float) -> dict:
    return {"max_error_end_nm": summary["max_settled_error_m"] * 1e9, "max_force_n": summary["max_force_n"],
            "command_steps": len(summary["max_settled_error_per_step_m"]),
            "stiffness_frobenius_pct": summary["frobenius_pct"],
            "stiffness_diagonal_max_pct": summary["diagonal_max_abs_pct"], "eq68_floor_nm": summary["eq68_floor_m"] * 1e9,
            "sigma_p_nm": summary["sigma_p_m"] * 1e9, "sigma_f_n": summary["sigma_f_n"], "wall_s": wall_s}


def run_noise_file(path: Path, out_dir: Path, *, models: dict, model_dir: Path, model_path: str | None = None,
                   preset: str | None = None, quick: bool = False, progress: bool = True,
                   settings: dict | None = None) -> StudyOutcome:
    """Run an ``identification_noise`` entry (§11 simulation 9, Fig. 39) with
    :func:`activemirror.studies.identify.noise_study.noise_study` on the campaign's model; one case per noise
    level (``level_<n>``); write ``OUT/<name>/outcome.json`` and the noise study's own files there.

    A failure (model, identification) is recorded in every level's case, as :func:`run_study_file` does.
    """
    data, opts, checks = _noise_file(path, quick)
    if set(_LOOP_OPTIONS) & set(opts):
        _operating_loop(opts)  # a bad loop option is the file's error, raised before any run
    name = str(data.get("name") or Path(path).stem)
    study_dir = Path(out_dir) / name
    levels = [int(x) for x in opts.get("levels", (0, 1, 2, 3))]
    start = time.perf_counter()
    try:
        if model_path is not None:
            folder = Path(model_path).parent
        else:
            cfg = ModelConfig(preset="coarse" if quick else (preset or (data.get("model") or {}).get("preset",
                                                                                                   "standard")))
            if cfg not in models:
                models[cfg] = load_model(cfg, model_dir, figures=False, reuse=True)
            folder = model_folder(cfg, model_dir)

        if set(_LOOP_OPTIONS) & set(opts):  # Fig. 40: operating loop at another rate (studies.noise_substeps)
            loop = _operating_loop(opts)
            result, fig39, stability = noise_substeps.noise_study_at(folder, study_dir,
                                                                     _noise_options(opts, progress), loop)
            loop_note = f"Fig. 40 loop at {loop.control_hz:g} Hz, {loop.substeps} sub-steps: {stability.describe()}"
            extra = {r.level: {"fig39_error_end_nm": r.max_error_m * 1e9, **_loop_metrics(stability)}
                     for r in fig39.levels}
            range_m = mirror_preset(loop.control_hz).config.sensor.range_m
        else:
            result, extra = noise_study(folder, study_dir, _noise_options(opts, progress)), {}
            fig39, loop_note, range_m = result, "", table2(4000).config.sensor.range_m
        wall = time.perf_counter() - start
        if result is None:  # unstable before the run: not simulated (studies.noise_substeps)
            cases = tuple(CaseOutcome(
                f"level_{r.level}", f"{name}_level_{r.level}", "unstable",
                {**{k: v for k, v in _level_metrics(r.summary(), 0.0).items() if k.startswith(("stiffness", "sigma"))},
                 **extra.get(r.level, {})},
                error=f"{loop_note}; the Fig. 40 run was skipped", wall_s=wall / len(levels), notes=loop_note)
                for r in fig39.levels)
        else:
            ranges = _precision_range(result, range_m)
            cases = tuple(CaseOutcome(
                f"level_{r.level}", f"{name}_level_{r.level}", "ok",
                {**_level_metrics(r.summary(), wall / len(levels)), **extra.get(r.level, {}), **ranges[r.level]},
                wall_s=wall / len(levels),
                notes="; ".join(n for n in (loop_note, _range_note(ranges[r.level], "of the stored samples")) if n))
                for r in result.levels)
    except Exception as err:  # noqa: BLE001 - one failed study must not lose the campaign
        logger.error("%s failed: %s: %s", name, type(err).__name__, err)
        cases = tuple(CaseOutcome(f"level_{n}", f"{name}_level_{n}", "failed", error=f"{type(err).__name__}: {err}",
                                  wall_s=time.perf_counter() - start) for n in levels)
    by_variant = {c.variant: c.metrics for c in cases if c.status == "ok"}
    checks = tuple((c, *evaluate_check(c, by_variant, cases[0].variant)) for c in checks)
    outcome = StudyOutcome(name, str(data.get("title", name)), str(data.get("reference", "")), cases, checks)
    _write_json(study_dir / "outcome.json", {**outcome.to_json(), "settings": settings or {},
                                             "file_sha256": _sha256(path)})
    return outcome


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _file_name(path: Path) -> str:
    """The campaign name of a shipped file (a study's ``name``, or a special entry's ``name``)."""
    if special_kind(path) is None:
        return load_study_file(path).base.name
    data, _, _ = _noise_file(path, False)
    return str(data.get("name") or Path(path).stem)


def _finished(path: Path, out_dir: Path, settings: dict) -> StudyOutcome | None:
    """The outcome of a study already run from the same file with the same settings, every case ok (``resume``)."""
    name = _file_name(path)
    try:
        data = json.loads((out_dir / name / "outcome.json").read_text())
    except (OSError, ValueError):
        return None
    if (data.get("settings") != settings or data.get("file_sha256") != _sha256(path)
            or any(c["status"] != "ok" for c in data["cases"])):
        return None
    return StudyOutcome.from_json(data)


def run_campaign(out_dir: Path, *, model_dir: Path | None = None, preset: str | None = None, quick: bool = False,
                 only: list[str] | None = None, plant: str | None = None, files: list[Path] | None = None,
                 resume: bool = False, progress: bool = True) -> Path:
    """Run the reference campaign; return the path of ``report.md``.

    Parameters
    ----------
    out_dir : Path
    model_dir : Path, optional
        Folder of reference models ``model-<preset>[-<hinge>]`` (one already there is used as it is; a missing
        one is built there), or a folder holding one ``femodel.h5``; default ``out_dir/models``.
    preset : {"coarse", "standard", "fine"}, optional
        Mesh preset for every study (default: the files', standard).
    quick : bool
        Few command steps on the coarse model (tests).
    only : list of str, optional
        Study names (file stems) to run; unknown names are rejected.
    plant : str, optional
        Override every study's plant (default: the files', the modal engine).
    files : list of Path, optional
        Study files instead of the shipped ones.
    resume : bool
        Keep the studies already in ``out_dir`` that ran from the same file (hash) with the same settings and
        had no failed case.
    """
    out_dir = Path(out_dir)
    files = list(files) if files is not None else reference_study_files() + reference_special_files()
    if only:
        names = {p.stem: p for p in files}
        unknown = [n for n in only if n not in names]
        if unknown:
            raise ConfigError(f"--only {unknown[0]}: not a campaign study; studies are {sorted(names)}")
        files = [names[n] for n in only]
    model_root, model_path = _model_source(model_dir, out_dir)
    models: dict = {}
    outcomes: list[StudyOutcome] = []
    settings = {"preset": "coarse" if quick else (preset or "from the study files (standard)"),
                "plant": plant or "from the study files (modal)", "quick": quick,
                "model_dir": str(model_dir or model_root)}
    start = time.perf_counter()
    report = out_dir / "report.md"
    for path in files:
        done = _finished(path, out_dir, settings) if resume else None
        if done is not None:
            logger.info("campaign study %s: kept from an earlier run", path.stem)
            outcomes.append(done)
        else:
            logger.info("campaign study %s", path.stem)
            if special_kind(path) is not None:  # identification_noise (§11 simulation 9)
                outcomes.append(run_noise_file(path, out_dir, models=models, model_dir=model_root,
                                               model_path=model_path, preset=preset, quick=quick,
                                               progress=progress, settings=settings))
            else:
                outcomes.append(run_study_file(path, out_dir, models=models, model_dir=model_root,
                                               model_path=model_path, preset=preset, quick=quick, plant=plant,
                                               progress=progress, settings=settings))
        report = write_report(out_dir, outcomes, settings=settings, not_yet=NOT_YET,
                              wall_s=time.perf_counter() - start)
    return report
