"""The main job (``activemirror demo`` / ``make demo``).

Builds (or reuses) the reference LIDAR model and runs, with the Table 2 (4000 Hz) mirror controller and the
Table 1 attitude loop on, the step response and a random small-deformation history (±2 µm, §11 simulation 2)
on the modal engine, plus the step response on the Exudyn FFRF system when that plant is available; writes
results (HDF5), figures (PNG) and a summary table (markdown) under the output folder.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from activemirror.errors import ConfigError

from .config import ControllerConfig, HistoryConfig, ModelConfig, StudyConfig
from .study import load_model, run_study, summary_table

__all__ = ["demo_studies", "run_demo"]

logger = logging.getLogger(__name__)


def demo_studies(preset: str, seed: int, random_steps: int = 6) -> tuple[StudyConfig, StudyConfig]:
    """The two studies of the main job."""
    model = ModelConfig(preset=preset)
    controller = ControllerConfig(control_hz=4000, attitude=True, seed=seed)
    step = StudyConfig(name="step", model=model, controller=controller,
                       history=HistoryConfig(kind="step", amplitude_m=1e-6, steps=2))
    random = StudyConfig(name="random_2um", model=model, controller=controller,
                         history=HistoryConfig(kind="random", amplitude_m=2e-6, steps=random_steps, seed=seed))
    return step, random


def run_demo(out_dir: Path, *, preset: str = "standard", seed: int = 2007, random_steps: int = 6,
             exudyn: bool = True, progress: bool = True) -> str:
    """The main job; returns the summary table (also written to ``out_dir/summary.md``)."""
    out_dir = Path(out_dir)
    step, random = demo_studies(preset, seed, random_steps)
    fe = load_model(step.model, out_dir)
    rows = [run_study(step, out_dir, fe=fe, progress=progress), run_study(random, out_dir, fe=fe, progress=progress)]
    if exudyn:
        try:
            rows.append(run_study(step, out_dir, plant="exudyn", fe=fe, progress=progress))
        except ConfigError as err:
            logger.warning("Exudyn FFRF step response skipped: %s", err)
    table = summary_table(rows)
    (out_dir / "summary.md").write_text(f"# activemirror main job ({fe.name})\n\n{table}\n")
    (out_dir / "summary.json").write_text(json.dumps(rows, indent=1))
    return table
