"""The main job (``activemirror demo`` / ``make demo``).

Builds (or reuses) the reference LIDAR model and runs, with the Table 2 (4000 Hz) mirror controller and the
Table 1 attitude loop on, the step response and a random small-deformation history (±2 µm, §11 simulation 2)
on the modal engine, plus a step response on the Exudyn FFRF system; writes results (HDF5), figures (PNG)
and a summary table (markdown) under the output folder.

The Exudyn FFRF step: the FFRF system of the standard model (17 Craig–Bampton bodies, interface-reduced by
:func:`~activemirror.exudyn_model.interface.reduce_interfaces`) runs far slower than the modal engine
(``benchmarks/bench_exudyn.py`` measures it), so the demo runs on it one command step of the study's length,
:data:`FFRF_STEP_S` = 0.5 s, 1 µm on all actuators with the command/force shaping at 4 Hz (Table 2: the shaped
rise lasts half the step), and the same step on the modal engine beside it, so that the two rows compare like
with like; the FFRF row also gives the largest |FFRF − modal| actuator displacement difference. The FFRF bodies
are cached per model (deck hash), see :mod:`.plants`. ``--ffrf-step-s`` chooses another step length (the shaping
follows at 2/step Hz).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from pathlib import Path

import numpy as np

from activemirror.errors import ConfigError
from activemirror.studies.setup.config import ControllerConfig, HistoryConfig, ModelConfig, StudyConfig
from activemirror.studies.setup.plants import study_model_dir
from activemirror.studies.setup.study import (
    load_model,
    run_study,
    save_figures,
    simulate_study,
    summary_table,
    write_json,
)

__all__ = ["FFRF_STEP_S", "demo_studies", "run_demo", "run_shaped_study"]

logger = logging.getLogger(__name__)

#: Command step of the FFRF run of the main job [s] (module docstring).
FFRF_STEP_S = 0.5


def demo_studies(preset: str, seed: int, random_steps: int = 6) -> tuple[StudyConfig, StudyConfig]:
    """The two modal-engine studies of the main job."""
    model = ModelConfig(preset=preset)
    controller = ControllerConfig(control_hz=4000, attitude=True, seed=seed)
    step = StudyConfig(name="step", model=model, controller=controller,
                       history=HistoryConfig(kind="step", amplitude_m=1e-6, steps=2))
    random = StudyConfig(name="random_2um", model=model, controller=controller,
                         history=HistoryConfig(kind="random", amplitude_m=2e-6, steps=random_steps, seed=seed))
    return step, random


def run_shaped_study(config: StudyConfig, out_dir: Path, *, plant: str, fe, model_dir: Path, shaping_hz: float,
                     progress: bool = True) -> tuple[dict, dict]:
    """Run ``config`` like :func:`.study.run_study` with the shaping at ``shaping_hz``; return the summary row
    and the results (:func:`.recorder.read_results`)."""
    cpu = time.process_time()
    run = simulate_study(config, out_dir, plant=plant, fe=fe, model_dir=model_dir, shaping_hz=shaping_hz,
                         progress=progress)
    row = {**run.row, "cpu/simulated": run.cpu_s / run.history.duration_s, "plant build [s]": run.plant_build_s}
    row["total CPU [s]"] = time.process_time() - cpu
    save_figures(run.results, run.name, Path(out_dir) / "figures", run.los, None)
    write_json(Path(out_dir) / f"{run.name}.json", row)
    return row, run.results


def _ffrf_rows(step: StudyConfig, out_dir: Path, fe, model_dir: Path, step_s: float, progress: bool) -> list[dict]:
    """The short step on the modal engine and on the Exudyn FFRF system (module docstring)."""
    short = dataclasses.replace(step, name=f"step_{step_s:g}s",
                                history=dataclasses.replace(step.history, steps=1, step_s=step_s),
                                output=dataclasses.replace(step.output, decimate=1))
    shaping_hz = 2.0 / step_s   # the profile lasts 1/f: half the step, as 4 Hz for the study's 0.5 s
    modal_row, modal = run_shaped_study(short, out_dir, plant="modal", fe=fe, model_dir=model_dir,
                                        shaping_hz=shaping_hz, progress=progress)
    ffrf_row, ffrf = run_shaped_study(short, out_dir, plant="exudyn", fe=fe, model_dir=model_dir,
                                      shaping_hz=shaping_hz, progress=progress)
    diff = np.abs(ffrf["history"]["displacement_m"] - modal["history"]["displacement_m"]).max()
    ffrf_row["max |FFRF - modal| [nm]"] = float(diff * 1e9)
    return [modal_row, ffrf_row]


def run_demo(out_dir: Path, *, preset: str = "standard", seed: int = 2007, random_steps: int = 6,
             exudyn: bool = True, progress: bool = True, model_dir: Path | None = None, reuse_model: bool = False,
             ffrf_step_s: float = FFRF_STEP_S) -> str:
    """The main job; returns the summary table (also written to ``out_dir/summary.md``).

    ``model_dir``: folder under which the reference model is built or reused (default ``out_dir``;
    ``model-<preset>/`` there); ``reuse_model``: take a ``femodel.h5`` there as it is (:func:`.study.load_model`).
    ``ffrf_step_s``: command step of the Exudyn FFRF run (module docstring).
    """
    out_dir = Path(out_dir)
    base = Path(model_dir) if model_dir is not None else out_dir
    step, random = demo_studies(preset, seed, random_steps)
    timings = {}
    t0 = time.perf_counter()
    fe = load_model(step.model, base, reuse=reuse_model)
    timings["model_s"] = time.perf_counter() - t0
    rows = []
    for cfg in (step, random):
        t0 = time.perf_counter()
        rows.append(run_study(cfg, out_dir, fe=fe, progress=progress, model_dir=base))
        timings[f"{cfg.name}_s"] = time.perf_counter() - t0
    if exudyn:
        t0 = time.perf_counter()
        try:
            rows += _ffrf_rows(step, out_dir, fe, study_model_dir(step.model, base), ffrf_step_s, progress)
        except ConfigError as err:
            logger.warning("Exudyn FFRF step response skipped: %s", err)
        timings["ffrf_step_s"] = time.perf_counter() - t0
    table = summary_table(rows)
    note = ""
    if exudyn:
        length = ("the study's step length" if abs(ffrf_step_s - 0.5) < 1e-12
                  else "instead of the study's 0.5 s (--ffrf-step-s)")
        note = (f"\n\nThe `step_{ffrf_step_s:g}s` rows: one 1 µm step of {ffrf_step_s:g} s ({length}) with the "
                f"shaping at {2.0 / ffrf_step_s:g} Hz (the shaped rise lasts half the step), on the modal engine and "
                "on the Exudyn FFRF system (interface-reduced Craig–Bampton bodies). With the sensor noise (30 nm) "
                "and the 16-bit quantization (15 nm steps) on, the two loops take different quantization decisions, "
                "so `max |FFRF - modal|` is not the plants' difference alone (tests/studies/test_modal_vs_exudyn.py "
                "compares them with ideal sensors).\n")
    (out_dir / "summary.md").write_text(f"# activemirror main job ({fe.name})\n\n{table}{note}\n")
    (out_dir / "summary.json").write_text(json.dumps(rows, indent=1))
    (out_dir / "timings.json").write_text(json.dumps(timings, indent=1))
    logger.info("main job timings [s]: %s", timings)
    return table
