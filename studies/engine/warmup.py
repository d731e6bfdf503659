"""Compile the fused loop's numba kernel (:mod:`.fast_loop`) ahead of a timed run.

The kernel is compiled at its first call and then cached on disk by numba; :func:`compile_kernel` makes that
first call with a tiny closed loop (four modes, four actuators, eight samples of the Table 2 controller), so
that benchmarks and long runs do not count the compilation.
"""

from __future__ import annotations

import time

import numpy as np

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.fem_import.reduction.modal import ModalModel
from activemirror.fem_import.reduction.signals import Signals
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.runner import CommandHistory, run_closed_loop

__all__ = ["compile_kernel"]


def compile_kernel() -> float:
    """Compile the kernel (or load it from numba's disk cache) with a tiny closed loop; returns the seconds taken."""
    start = time.perf_counter()
    n = 4
    model = ModalModel(omega=np.full(n, 100.0), zeta=np.full(n, 0.01), B=np.hstack([np.eye(n), np.zeros((n, 3))]),
                       C_q=np.vstack([np.eye(n), np.zeros((27, n))]), D=np.zeros((n + 27, n + 3)),
                       inputs=Signals(("actuator_force", "attitude_torque"), (n, 3)),
                       outputs=Signals(("actuator_displacement", "attitude", "los_points"), (n, 3, 24)),
                       mode_numbers=np.arange(n), rigid=np.zeros(n, bool), cutoff_hz=1e3, residualized=True)
    preset = table2(4000)
    mirror = MirrorController(preset.config, preset.dt_s, np.random.default_rng(0), np.zeros(n, int),
                              stiffness_n_per_m=np.eye(n))
    history = CommandHistory(8 * preset.dt_s, np.zeros((1, n)), np.zeros((1, 3)), "compile")
    run_closed_loop(ModalEngine(model), mirror, history, progress=False, fused=True)
    return time.perf_counter() - start
