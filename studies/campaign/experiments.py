"""Experiments behind the campaign's verdicts (``docs/validation/campaign.md``), each a small closed-loop run.

* :func:`feedforward_drift`: one random shape (or a random history) with short command steps, the static
  feedforward incremental (eq. (57)) or absolute (eq. (56)): the end-of-step error per step;
* :func:`dynamic_feedforward_settling`: the two variants of a study file with and without the dynamic
  feedforward (eq. (59)): the largest F3 applied, the settle fraction per step, when the shaped request itself
  comes within ±200 nm of the target, and the tracking error;
* :func:`attitude_noise`: the null-reference attitude excursion of a study variant with the attitude sensor's
  assumed noise and without it.

Their verdicts are in ``verdicts.yaml`` beside this module (:func:`.report.load_verdicts`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from activemirror.control.attitude import AttitudeController
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.studies.engine import histories
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.runner import error_growth, run_closed_loop
from activemirror.studies.setup.config import apply_overrides, load_study_file, study_from_dict
from activemirror.studies.setup.study import TOLERANCE_M, make_controllers, make_history, simulate_study

__all__ = ["feedforward_drift", "dynamic_feedforward_settling",
           "attitude_noise"]

def feedforward_drift(fe, *, modes=("incremental", "absolute"), step_s: float = 0.1, steps: int = 100,
                      amplitude_m: float = 1e-6, hold: bool = True, noise: bool = False, seed: int = 2) -> dict:
    """End-of-step errors [m] per static-feedforward mode on the modal engine of ``fe`` (Table 2 at 4 kHz, attitude
    loop off): one random ±``amplitude_m`` shape held for ``steps`` steps of ``step_s`` (``hold``), else a new
    random shape every step; ``noise`` False: no noise or quantization. Returns ``{mode: {"errors_m": ..., "growth":
    ErrorGrowth or None}}``."""
    cfg = study_from_dict({"controller": {"attitude": False, "noise": noise, "quantization": noise}})
    model = modal_model(fe, cutoff_hz=cfg.reduction.cutoff_hz)
    h = histories.random_shapes(np.random.default_rng(seed), fe.actuators.count, amplitude_m, 1 if hold else steps,
                                step_s=step_s)
    if hold:
        h = dataclasses.replace(h, positions_m=np.repeat(h.positions_m, steps, axis=0), attitude_rad=np.zeros((steps, 3)))
    out = {}
    for mode in modes:
        controller = dataclasses.replace(cfg.controller, static_feedforward=mode)
        mirror, _ = make_controllers(controller, fe, step_s)
        errors = run_closed_loop(ModalEngine(model), mirror, h, progress=False).step_metric("max_error_settled_m")
        out[mode] = {"errors_m": errors, "growth": error_growth(errors, step_s)}
    return out


def _request_settle(run) -> np.ndarray:
    """Per step: the fraction of the step after which the shaped request stays within ±200 nm of the target."""
    h = run.results["history"]
    t, step_s, n = h["time_s"], run.history.step_s, run.history.n_steps
    j = np.minimum(((t - 1e-9) // step_s).astype(int), n - 1)
    out = np.abs(h["requested_m"] - run.history.positions_m[j]).max(axis=1) > TOLERANCE_M
    frac = np.zeros(n)
    for k in range(n):
        idx = np.flatnonzero(out & (j == k))
        frac[k] = 0.0 if idx.size == 0 else (t[idx[-1]] - k * step_s) / step_s
    return frac


def dynamic_feedforward_settling(study_file: Path, model_path: str, out_dir: Path) -> dict:
    """Both variants of ``study_file`` (sim08) on ``model_path``, every sample kept: per variant the largest
    |F3| [N], the settle fraction per step, the shaped request's own settle fraction per step, and the RMS
    tracking error [m] of the displacement against the shaped request."""
    study = load_study_file(Path(study_file))
    result = {}
    for variant, cfg in study.variants:
        run = simulate_study(apply_overrides(cfg, {"model.path": model_path, "output.decimate": 1}), out_dir,
                             progress=False)
        h = run.results["history"]
        result[variant] = {"max_f3_n": float(np.abs(h["dynamic_n"]).max()),
                           "settle_fraction": np.asarray(run.results["steps"]["settle_fraction"], float),
                           "request_settle_fraction": _request_settle(run),
                           "tracking_rms_m": float(np.sqrt(np.mean((h["displacement_m"] - h["requested_m"]) ** 2)))}
    return result


def attitude_noise(study_file: Path, fe, variant: str = "null_angles") -> dict:
    """The largest |attitude| [rad] of ``variant`` of ``study_file`` on the modal engine of ``fe`` with the
    attitude sensor's assumed angle and torque noise (Table 1 gives none;
    :class:`~activemirror.control.config.AttitudeConfig`) and with both off, the rest of the controllers as the
    file's."""
    cfg = dict(load_study_file(Path(study_file)).variants)[variant]
    history = make_history(cfg.history, fe)
    engine = ModalEngine(modal_model(fe, cutoff_hz=cfg.reduction.cutoff_hz, damping=cfg.reduction.damping))
    out = {}
    for label, quiet in (("with_noise_rad", False), ("without_noise_rad", True)):
        mirror, attitude = make_controllers(cfg.controller, fe, history.step_s)
        if quiet:
            c = dataclasses.replace(attitude.config, angle_noise_std_rad=0.0, torque_noise_std_nm=0.0)
            attitude = AttitudeController(c, attitude.dt, np.random.default_rng(cfg.controller.seed))
        rec = run_closed_loop(engine, mirror, history, attitude=attitude, progress=False)
        out[label] = float(np.abs(rec.history("attitude_rad")).max())
    out["angle_noise_std_rad"] = float(make_controllers(cfg.controller, fe, history.step_s)[1].config.angle_noise_std_rad)
    return out
