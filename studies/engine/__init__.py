"""activemirror.studies.engine: the closed loop of study §7 on any plant, its results and their metrics.

Module map (one concept each):

``modal_engine``  the linear modal plant, exact ZOH transition of uncoupled modes (§3, eq. (14)–(16))
``runner``        one closed-loop runner for every plant (Fig. 4): :func:`run_closed_loop`, :class:`CommandHistory`
``fast_loop``     the same loop on a modal engine and a mirror controller in one compiled kernel
``warmup``        compiling that kernel ahead of a timed run
``recorder``      decimated histories, per-step metrics and their HDF5 file; :func:`read_results`
``feasibility``   before a run: the static force K̄ p of the commands vs the saturation, the command vs the sensor
``histories``     the commanded histories of §11 (steps, random shapes, rigid motions, mode shapes)
``los``           the secondary mirror's line of sight (§10, Fig. 10)
``metrics``       scalar metrics of one run, read from its results
``figures``       figures in the study's style (§11), drawn from stored results (imported on its own: matplotlib)
"""

from activemirror.studies.engine import histories
from activemirror.studies.engine.feasibility import Feasibility, feasibility, log_feasibility
from activemirror.studies.engine.los import LineOfSight, enclosing_radius
from activemirror.studies.engine.metrics import METRICS, ActuatorGeometry, run_metrics
from activemirror.studies.engine.modal_engine import ModalEngine, transition_coefficients
from activemirror.studies.engine.recorder import (
    HISTORY_FIELDS,
    STEP_FIELDS,
    Recorder,
    SampleBlock,
    read_results,
)
from activemirror.studies.engine.runner import DIVERGENCE_M, CommandHistory, run_closed_loop
from activemirror.studies.engine.warmup import compile_kernel

__all__ = [
    "ModalEngine",
    "transition_coefficients",
    "run_closed_loop",
    "CommandHistory",
    "DIVERGENCE_M",
    "compile_kernel",
    "Recorder",
    "SampleBlock",
    "read_results",
    "HISTORY_FIELDS",
    "STEP_FIELDS",
    "histories",
    "Feasibility",
    "feasibility",
    "log_feasibility",
    "LineOfSight",
    "enclosing_radius",
    "METRICS",
    "ActuatorGeometry",
    "run_metrics",
]
