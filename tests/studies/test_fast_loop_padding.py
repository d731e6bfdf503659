"""The fused kernel reads only the actuators that exist when their count is not a multiple of its blocks of four.

The kernel pads the actuators to a multiple of four (zero rows and columns of C, B and D); numba does not check
indices, so a read of a padding actuator's command beyond the actuator chain's (3, n) state returns whatever
memory follows it, and a NaN or inf there times a zero column of B is NaN: a spurious divergence (seen as a
gain-tuning sample whose J was inf in one run and finite in another with the same gains and noise seed).  Here
the kernel's Python source runs under numpy, which checks every index, and must reproduce the generic
per-sample loop (reference: ``run_closed_loop(..., fused=False)``, tested against closed forms in
tests/studies/test_modal_engine.py and tests/control) to rounding.
"""

import math

import numpy as np
import pytest

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.fem_import.reduction.modal import ModalModel
from activemirror.fem_import.reduction.signals import Signals
from activemirror.studies.engine import fast_loop
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import Recorder
from activemirror.studies.engine.runner import CommandHistory, run_closed_loop


def modes(n_act: int, f_hz=(50.0, 130.0, 410.0, 700.0, 950.0, 990.0), mass_kg=0.12):
    """``n_act`` actuators on six elastic modes (unit modal mass), rows scaled like a 0.12 kg mirror point; the
    model and its static stiffness at the actuators (the inverse of the modal flexibility, for eq. (56))."""
    rng = np.random.default_rng(5)
    omega = 2 * np.pi * np.asarray(f_hz)
    x = rng.normal(scale=1.0 / math.sqrt(mass_kg), size=(n_act, omega.size))
    b = np.hstack([x.T, np.zeros((omega.size, 3))])
    c = np.vstack([x, np.zeros((27, omega.size))])
    stiffness = np.linalg.inv((x / omega**2) @ x.T)
    return stiffness, ModalModel(omega=omega, zeta=np.full(omega.size, 0.005), B=b, C_q=c,
                      D=np.zeros((n_act + 27, n_act + 3)),
                      inputs=Signals(("actuator_force", "attitude_torque"), (n_act, 3)),
                      outputs=Signals(("actuator_displacement", "attitude", "los_points"), (n_act, 3, 24)),
                      mode_numbers=np.arange(omega.size), rigid=np.zeros(omega.size, bool), cutoff_hz=1000.0,
                      residualized=False)


def run(stiffness, model, n_act, fused):
    preset = table2(4000)
    mirror = MirrorController(preset.config, preset.dt_s, np.random.default_rng(1), np.zeros(n_act, int),
                              stiffness_n_per_m=stiffness)
    rec = Recorder(n_act, preset.dt_s, 0.05)
    history = CommandHistory(0.05, np.full((1, n_act), 1e-6), np.zeros((1, 3)), "padding")
    run_closed_loop(ModalEngine(model), mirror, history, recorder=rec, progress=False, fused=fused)
    return rec.history("displacement_m"), rec.history("force_n")


@pytest.mark.parametrize("n_act", [1, 6])
def test_bounds_checked_kernel_equals_the_generic_loop(n_act, monkeypatch):
    model = modes(n_act)
    generic = run(*model, n_act, fused=False)
    monkeypatch.setattr(fast_loop, "_chunk_kernel", lambda: fast_loop._kernel_source)
    checked = run(*model, n_act, fused=True)
    for a, b in zip(generic, checked, strict=True):
        assert np.all(np.isfinite(b))
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * np.abs(a).max())
