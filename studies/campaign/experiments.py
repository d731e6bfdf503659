"""Experiments behind the campaign's verdicts (``docs/validation/campaign.md``), each a small closed-loop run.

* :func:`feedforward_drift`: short steps, static feedforward incremental (eq. (57)) or absolute (eq. (56));
  :func:`dynamic_feedforward_settling`: a study file with and without the dynamic feedforward (eq. (59));
* :func:`mode_shape_hold`: a ±50 µm mode shape of simulation 7 held; :func:`static_consistency`: the modal
  static flexibility against K̄; :func:`variant_errors`, :func:`variant_metrics`: a variant with keys changed;
* :func:`attitude_noise`: the null-reference attitude excursion with and without the assumed attitude noise
  (:func:`rigid_attitude_channel`, :func:`attitude_noise_std`, :func:`attitude_noise_maxima`);
* :func:`step_static_forces`: per step the static force K̄ p (eq. (56)); :func:`los_extent`: the LOS extent;
* :func:`moved_modes`, :func:`damped_modes`: modes of a band moved (static flexibility kept, eq. (26)) or given
  another damping; :func:`modal_variant_los`: a study variant on such a modal model;
* :func:`substep_precision`, :func:`substep_residual`: the Fig. 40 operating loop (10 kHz, 3 sub-steps) with the
  model's own K̄; :func:`limit_trial`: a control-limit trial with some controller keys changed;
* :func:`error_poles`: the damped oscillations of an error history (matrix pencil); :func:`loop_poles`,
  :func:`lumped_mass_pole`: closed-loop poles of the mirror loop, and of one lumped mass on it;
  :func:`settle_readings`: readings of "within ±200 nm"; :func:`shaped_move_tail`: the error after the shaped
  move of a study variant, its poles and settle fraction.

Their verdicts are in ``verdicts.yaml`` beside this module (:func:`.report.load_verdicts`).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import scipy.linalg
import scipy.spatial

from activemirror.control.analysis import ModalPlant, closed_loop, closed_loop_eigenvalues
from activemirror.control.attitude import AttitudeController
from activemirror.control.mirror import MirrorController
from activemirror.errors import ConfigError
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.studies.campaign.noise_substeps import operating_at_scale, precision_at
from activemirror.studies.design.control_limit import LimitSettings, evaluate, trial_steps
from activemirror.studies.engine import histories
from activemirror.studies.engine.feasibility import MAX_LOOP_STATES, loop_plant
from activemirror.studies.engine.los import enclosing_radius
from activemirror.studies.engine.metrics import ActuatorGeometry, run_metrics
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import Recorder
from activemirror.studies.engine.runner import error_growth, run_closed_loop
from activemirror.studies.identify.workflow import load_setup
from activemirror.studies.setup.config import apply_overrides, load_study_file, study_from_dict
from activemirror.studies.setup.study import (
    TOLERANCE_M,
    los_geometry,
    make_controllers,
    make_history,
    simulate_study,
)

__all__ = ["feedforward_drift", "dynamic_feedforward_settling", "attitude_noise", "attitude_noise_std",
           "attitude_noise_maxima", "rigid_attitude_channel", "mode_shape_hold", "static_consistency", "variant_errors",
           "variant_metrics", "step_static_forces", "los_extent", "moved_modes", "modal_variant_los",
           "substep_precision", "substep_residual", "limit_trial", "ErrorPole", "error_poles", "loop_poles",
           "lumped_mass_pole", "settle_readings", "shaped_move_tail", "damped_modes"]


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


def mode_shape_hold(fe, *, index: int = 1, steps: int = 20, amplitude_m: float = 5e-5, step_s: float = 0.5) -> dict:
    """The ``index``-th mode shape of simulation 7 (:func:`~.study.make_history` ``mode_shapes``, 0-based) at
    ±``amplitude_m`` commanded and held for ``steps`` steps (Table 2 at 4 kHz; no noise, quantization, saturation
    or attitude loop): ``errors_m`` per step, ``decay_s`` the time constant of ln(error) fitted from the peak
    step on, ``ringing_hz`` the frequency carrying most of the error after the first half of the run."""
    cfg = study_from_dict({"controller": {"attitude": False, "noise": False, "quantization": False,
                                          "saturation": False},
                           "history": {"kind": "mode_shapes", "amplitude_m": amplitude_m, "steps": index + 1,
                                       "step_s": step_s}})
    h = make_history(cfg.history, fe)
    held = dataclasses.replace(h, positions_m=np.repeat(h.positions_m[index:index + 1], steps, axis=0),
                               attitude_rad=np.zeros((steps, 3)))
    mirror, _ = make_controllers(cfg.controller, fe, step_s)
    rec = Recorder(fe.actuators.count, mirror.dt, step_s, decimate=20)
    run_closed_loop(ModalEngine(modal_model(fe, cutoff_hz=cfg.reduction.cutoff_hz)), mirror, held, recorder=rec,
                    progress=False)
    e = rec.step_metric("max_error_settled_m")
    peak = int(np.argmax(e))
    slope = np.polyfit(np.arange(e.size - peak) * step_s, np.log(e[peak:]), 1)[0]
    t = rec.history("time_s")
    d = (rec.history("displacement_m") - rec.history("requested_m"))[t > 0.5 * steps * step_s]
    freq = np.fft.rfftfreq(d.shape[0], t[1] - t[0])
    spectrum = np.abs(np.fft.rfft(d - d.mean(axis=0), axis=0)).sum(axis=1)
    return {"errors_m": e, "decay_s": float(-1.0 / slope), "ringing_hz": float(freq[1:][np.argmax(spectrum[1:])])}


def variant_errors(study_file: Path, variant: str, model_path: str, out_dir: Path, overrides: dict) -> np.ndarray:
    """End-of-step errors [m] of ``variant`` of ``study_file`` run on ``model_path`` with ``overrides`` (dotted
    study keys, e.g. ``{"history.step_s": 2.0}``)."""
    cfg = dict(load_study_file(Path(study_file)).variants)[variant]
    cfg = apply_overrides(cfg, {"model.path": model_path, "output.decimate": 50, **overrides})
    return np.asarray(simulate_study(cfg, out_dir, progress=False).results["steps"]["max_error_settled_m"], float)


def variant_metrics(study_file: Path, variant: str, model_path: str, out_dir: Path, overrides: dict | None = None,
                    fe=None) -> dict:
    """The :data:`~activemirror.studies.engine.metrics.METRICS` of ``variant`` of ``study_file`` run on
    ``model_path`` (a ``femodel.h5``, which replaces the file's reference model and its hinge keys; ``fe`` its
    loaded model, to load it once) with ``overrides`` (dotted study keys), the results in ``out_dir``."""
    cfg = dict(load_study_file(Path(study_file)).variants)[variant]
    cfg = apply_overrides(cfg, {"model.path": model_path, "model.hinge": "baseline", "model.petal_hinge_hz": None,
                                **(overrides or {})})
    run = simulate_study(cfg, out_dir, fe=fe, progress=False)
    return run_metrics(run.results, ActuatorGeometry.of(run.fe), run.los,
                       run.history.attitude_rad[-1] if run.attitude else None)


def step_static_forces(results: dict, stiffness_n_per_m: np.ndarray) -> dict:
    """Per command step of a run's ``results`` (:func:`~.recorder.read_results`): ``force_n`` the largest static
    force |K̄ p| of its target (eq. (56), K̄ = ``stiffness_n_per_m``, the feedforward's), ``error_m`` its
    end-of-step error, ``saturated_settled`` whether a force saturated in its settled window (the final
    ``settled_fraction`` of the step), ``last_saturated`` the fraction of the step at which a force last
    saturated (0: none)."""
    steps, h, attrs = results["steps"], results["history"], results["attrs"]
    target = np.asarray(steps["target_m"], float)
    force = np.abs(target @ np.asarray(stiffness_n_per_m, float).T).max(axis=1)
    step_s, settled = float(attrs["command_step_s"]), float(attrs.get("settled_fraction", 0.2))
    t = np.asarray(h["time_s"], float)
    j = histories.step_of(t, step_s, target.shape[0])
    frac = (t - j * step_s) / step_s
    sat = np.asarray(h["saturated"], bool).any(axis=1)
    last = np.array([frac[sat & (j == k)].max(initial=0.0) for k in range(target.shape[0])])
    return {"force_n": force, "error_m": np.asarray(steps["max_error_settled_m"], float),
            "saturated_settled": last > 1.0 - settled, "last_saturated": last}


def los_extent(results: dict, los) -> dict:
    """The LOS projections on the sensor plane of a run's ``results`` (``los``: its
    :class:`~activemirror.studies.engine.los.LineOfSight`): ``radius_m`` the circle about the ideal point
    enclosing them (Fig. 17, the metric ``los_all_nm``), ``span_m`` their peak-to-peak range along each sensor
    axis, ``diameter_m`` the largest distance between two of them, ``step_radius_m`` the enclosing radius per
    command step, ``peak_hz`` the frequency carrying most of the LOS error (samples as recorded)."""
    e = los.error(results["history"]["los_points"])
    t, step_s = np.asarray(results["history"]["time_s"], float), float(results["attrs"]["command_step_s"])
    n = len(results["steps"]["max_error_settled_m"])
    j = histories.step_of(t, step_s, n)
    hull = e[scipy.spatial.ConvexHull(e).vertices] if len(e) > 2 else e
    diameter = float(np.sqrt(((hull[:, None, :] - hull[None, :, :]) ** 2).sum(axis=-1)).max())
    freq = np.fft.rfftfreq(len(t), t[1] - t[0]) if len(t) > 1 else np.zeros(1)
    spectrum = np.abs(np.fft.rfft(e - e.mean(axis=0), axis=0)).sum(axis=1)
    return {"radius_m": enclosing_radius(e), "span_m": np.ptp(e, axis=0), "diameter_m": diameter,
            "step_radius_m": np.array([enclosing_radius(e[j == k]) for k in range(n)]),
            "peak_hz": float(freq[1:][np.argmax(spectrum[1:])]) if len(freq) > 1 else float("nan")}


def moved_modes(model, band_hz: tuple[float, float], to_hz: float):
    """``model`` (ModalModel) with its elastic modes of frequency in ``band_hz`` [Hz] moved to ``to_hz`` [Hz], their
    shapes and damping ratios unchanged; the static flexibility at the actuators is kept: what the moved modes
    lose or gain in ``X ω⁻² Xᵀ`` goes to the residual flexibility ``D`` (eq. (26)), so K̄ still matches the
    model. Returns ``(model, indices of the moved modes)``."""
    f = np.asarray(model.omega, float) / (2.0 * np.pi)
    moved = np.flatnonzero((f >= band_hz[0]) & (f <= band_hz[1]) & ~np.asarray(model.rigid, bool))
    omega = np.array(model.omega, float)
    new = 2.0 * np.pi * to_hz
    rows, cols = model.outputs.slice("actuator_displacement"), model.inputs.slice("actuator_force")
    x = np.asarray(model.C_q[rows])[:, moved]
    d = np.array(model.D, float)
    d[rows, cols] += (x / omega[moved] ** 2) @ x.T - (x / new ** 2) @ x.T
    omega[moved] = new
    return dataclasses.replace(model, omega=omega, D=d), moved


def damped_modes(model, band_hz: tuple[float, float], damping_ratio: float):
    """``model`` (ModalModel) with the damping ratio of its elastic modes of frequency in ``band_hz`` [Hz] set to
    ``damping_ratio``, everything else unchanged (the static flexibility too). Returns ``(model, indices)``."""
    f = np.asarray(model.omega, float) / (2.0 * np.pi)
    idx = np.flatnonzero((f >= band_hz[0]) & (f <= band_hz[1]) & ~np.asarray(model.rigid, bool))
    zeta = np.array(model.zeta, float)
    zeta[idx] = damping_ratio
    return dataclasses.replace(model, zeta=zeta), idx


def modal_variant_los(study_file: Path, variant: str, fe, model) -> dict:
    """``variant`` of ``study_file`` on the modal engine of ``model`` (a ModalModel of ``fe``, e.g. from
    :func:`moved_modes`), the file's controllers and history: ``errors_m`` the end-of-step errors, ``los`` the
    :func:`los_extent` of its LOS projections, ``settle_fraction`` per step."""
    cfg = dict(load_study_file(Path(study_file)).variants)[variant]
    history = make_history(cfg.history, fe)
    mirror, attitude = make_controllers(cfg.controller, fe, history.step_s)
    engine = ModalEngine(model)
    rec = Recorder(engine.n_actuators, mirror.dt, history.step_s, decimate=cfg.output.decimate,
                   tolerance_m=TOLERANCE_M, n_los=engine.n_los)
    run_closed_loop(engine, mirror, history, attitude=attitude, recorder=rec, progress=False)
    results = {"history": {"los_points": rec.history("los_points"), "time_s": rec.history("time_s")},
               "steps": {"max_error_settled_m": rec.step_metric("max_error_settled_m")},
               "attrs": {"command_step_s": history.step_s}}
    return {"errors_m": rec.step_metric("max_error_settled_m"), "settle_fraction": rec.step_metric("settle_fraction"),
            "los": los_extent(results, los_geometry(fe))}


def substep_precision(model_path: str, loop, *, scale: float = 1.0, amplitude_m: float = 1e-4, steps: int = 10,
                      seed: int = 2007, quiet: bool = False, step_s: float = 0.5) -> np.ndarray:
    """Largest settled error [m] per step of the Fig. 40 operating loop ``loop``
    (:class:`~.noise_substeps.OperatingLoop`; Table 2 4 kHz gains × ``scale``, :func:`~.noise_substeps.operating_at_scale`)
    with the model's own K̄ in the feedforward (noise level 0 without identification error) over the random
    ±``amplitude_m`` history of simulation 9 (the noise study's seeding), the saturation lifted as in Fig. 39;
    ``quiet``: no sensor or actuator noise and no quantization."""
    run = substep_residual(model_path, loop, scale=scale, amplitude_m=amplitude_m, steps=steps, seed=seed,
                           quiet=quiet, step_s=step_s)
    return np.asarray(run.max_error_m, float)


def substep_residual(model_path: str, loop, *, scale: float = 1.0, amplitude_m: float = 1e-4, steps: int = 10,
                     seed: int = 2007, quiet: bool = False, step_s: float = 0.5, decimate: int = 50,
                     modal_change=None):
    """The run of :func:`substep_precision` (same arguments) as a
    :class:`~activemirror.studies.identify.closed_loop.PrecisionRun`: its error history ``S − p_req`` against
    each step's target kept every ``decimate``-th sample, beside the largest settled error per step;
    ``modal_change``: a function of the setup's modal model returning the one to run (e.g. :func:`damped_modes`),
    the feedforward's K̄ unchanged."""
    setup = load_setup(model_path)
    modal = setup.modal if modal_change is None else modal_change(setup.modal)
    history = histories.random_shapes(np.random.default_rng([seed, 4]), setup.fe.actuators.count, amplitude_m, steps,
                                      step_s=step_s)
    dt, config = operating_at_scale(loop, history.step_s, scale)
    if quiet:
        config = dataclasses.replace(config, sensor=dataclasses.replace(config.sensor, noise_std_m=0.0, bits=None),
                                     actuator=dataclasses.replace(config.actuator, noise_std_n=0.0, bits=None))
    return precision_at(setup.fe, modal, setup.k_true_n_per_m, history, (dt, config),
                        rng=np.random.default_rng([seed, 3]), reference_n_per_m=setup.k_true_n_per_m,
                        decimate=decimate)


def limit_trial(study_file: Path, fe, model, control_hz: float, command_hz: float, overrides: dict | None = None,
                *, min_duration_s: float = 8.0):
    """One control-limit trial (:func:`~activemirror.studies.design.control_limit.evaluate`) of the study in
    ``study_file`` (its first variant) with ``overrides`` (dotted study keys, e.g. ``controller.delay_fraction``),
    over at least ``min_duration_s`` as the search runs it: the :class:`~.control_limit.Trial`."""
    cfg = apply_overrides(load_study_file(Path(study_file)).variants[0][1], overrides or {})
    steps = trial_steps(cfg, command_hz, LimitSettings(min_duration_s=min_duration_s))
    return evaluate(cfg, fe, model, control_hz, command_hz, steps=steps)


def static_consistency(fe, cutoff_hz: float = 1000.0) -> float:
    """max |X ω⁻² Xᵀ + D − K̄⁻¹| / max |K̄⁻¹|: the modal model's static flexibility at the actuators (elastic modes
    and residual flexibility, eq. (26)) against the FE model's symmetrized actuator flexibility, whose inverse
    the static feedforward uses."""
    m = modal_model(fe, cutoff_hz=cutoff_hz)
    rows, cols = m.outputs.slice("actuator_displacement"), m.inputs.slice("actuator_force")
    x, el = np.asarray(m.C_q[rows]), ~np.asarray(m.rigid, bool)
    modal = (x[:, el] / m.omega[el] ** 2) @ x[:, el].T + np.asarray(m.D[rows, cols])
    flex = fe.actuator_flexibility()
    flex = 0.5 * (flex + flex.T)
    return float(np.abs(modal - flex).max() / np.abs(flex).max())


def _request_settle(run) -> np.ndarray:
    """Per step: the fraction of the step after which the shaped request stays within ±200 nm of the target."""
    h = run.results["history"]
    t, step_s, n = h["time_s"], run.history.step_s, run.history.n_steps
    j = histories.step_of(t, step_s, n)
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


def attitude_noise(study_file: Path, fe, variant: str = "null_angles", seeds: int = 8) -> dict:
    """The largest |attitude| [rad] of ``variant`` of ``study_file`` on the modal engine of ``fe`` with the
    attitude sensor's assumed angle and torque noise (Table 1 gives none;
    :class:`~activemirror.control.config.AttitudeConfig`) and with both off, the rest of the controllers as the
    file's; ``seed_maxima_rad``: the same run with the next ``seeds - 1`` noise seeds."""
    cfg = dict(load_study_file(Path(study_file)).variants)[variant]
    history = make_history(cfg.history, fe)
    model = modal_model(fe, cutoff_hz=cfg.reduction.cutoff_hz, damping=cfg.reduction.damping)
    out = {}
    for label, quiet, plant in (("with_noise_rad", False, model), ("without_noise_rad", True, model),
                                ("rigid_channel_rad", False, rigid_attitude_channel(model))):
        mirror, attitude = make_controllers(cfg.controller, fe, history.step_s)
        if quiet:
            c = dataclasses.replace(attitude.config, angle_noise_std_rad=0.0, torque_noise_std_nm=0.0)
            attitude = AttitudeController(c, attitude.dt, np.random.default_rng(cfg.controller.seed))
        rec = run_closed_loop(ModalEngine(plant), mirror, history, attitude=attitude, progress=False)
        out[label] = float(np.abs(rec.history("attitude_rad")).max())
    out["seed_maxima_rad"] = []
    for seed in range(1, seeds):  # the file's seed is the first run above
        mirror, attitude = make_controllers(dataclasses.replace(cfg.controller, seed=cfg.controller.seed + seed), fe,
                                            history.step_s)
        rec = run_closed_loop(ModalEngine(model), mirror, history, attitude=attitude, progress=False)
        out["seed_maxima_rad"].append(float(np.abs(rec.history("attitude_rad")).max()))
    engine = ModalEngine(model)
    att = make_controllers(cfg.controller, fe, history.step_s)[1]
    out["angle_noise_std_rad"] = float(att.config.angle_noise_std_rad)
    out["predicted_std_rad"] = attitude_noise_std(engine.model, att)
    out["attitude_samples"] = int(round(history.duration_s / att.dt))
    maxima = attitude_noise_maxima(engine.model, att, out["attitude_samples"])
    out["monte_carlo_median_rad"], out["monte_carlo_p95_rad"], out["monte_carlo_p99_rad"] = (
        float(np.percentile(maxima, q)) for q in (50, 95, 99))
    return out


def attitude_noise_maxima(model, attitude, samples: int, *, trials: int = 4000, seed: int = 0) -> np.ndarray:
    """Largest |θ| [rad] over ``samples`` attitude samples from rest (the torque held over each, |θ| checked at
    ten points of it) of the PD of eq. (48) on the rigid rotations of ``model`` with its angle and torque noise,
    the rate by backward difference (0 at the first sample), for ``trials`` seeded noise draws: the linear loop of
    :func:`attitude_noise_std`, from rest instead of stationary."""
    rigid = np.asarray(model.rigid, bool)
    rows, cols = model.outputs.slice("attitude"), model.inputs.slice("attitude_torque")
    g = np.asarray(model.C_q[rows][:, rigid]) @ np.asarray(model.B[rigid][:, cols])
    h, c = attitude.dt, attitude.config
    rng = np.random.default_rng(seed)
    theta, rate, prev = np.zeros((trials, 3)), np.zeros((trials, 3)), None
    best = np.zeros(trials)
    s = np.linspace(0.0, h, 11)[1:, None, None]
    for _ in range(samples):
        m = theta + rng.normal(0.0, c.angle_noise_std_rad, theta.shape)
        d = np.zeros_like(m) if prev is None else (m - prev) / h
        prev = m
        acc = (-c.kp_nm_per_rad * m - c.kd_nm_s_per_rad * d + rng.normal(0.0, c.torque_noise_std_nm, m.shape)) @ g.T
        best = np.maximum(best, np.abs(theta + rate * s + 0.5 * acc * s * s).max(axis=(0, 2)))
        theta, rate = theta + h * rate + 0.5 * h * h * acc, rate + h * acc
    return best


def rigid_attitude_channel(model):
    """``model`` (ModalModel) whose attitude torque drives, and whose attitude output sees, the rigid rotations
    only: the elastic modes' columns of the attitude rows of ``C_q`` and their rows of the torque columns of ``B``
    set to zero (the mirror channels unchanged)."""
    rows, cols = model.outputs.slice("attitude"), model.inputs.slice("attitude_torque")
    elastic = ~np.asarray(model.rigid, bool)
    c, b = np.array(model.C_q, float), np.array(model.B, float)
    c[rows, :] = np.where(elastic[None, :], 0.0, c[rows, :])
    b[:, cols] = np.where(elastic[:, None], 0.0, b[:, cols])
    return dataclasses.replace(model, C_q=c, B=b)


def attitude_noise_std(model, attitude) -> np.ndarray:
    r"""Stationary standard deviation [rad] per axis of the attitude under the PD of eq. (48) (``attitude``:
    AttitudeController) on the rigid rotations :math:`\ddot\theta = G T` of the modal ``model``, driven by its
    angle noise :math:`w_\theta` and torque noise :math:`w_T` (white, per attitude sample ``h``): with
    :math:`T_k = -(K_P + K_D/h)(\theta_k + w_k) + (K_D/h)(\theta_{k-1} + w_{k-1}) + w_{T,k}`, the state
    :math:`(\theta_k, \dot\theta_k, \theta_{k-1}, w_{k-1})` and the discrete Lyapunov equation
    :math:`P = A P A^T + B Q B^T` (the loop of :func:`~activemirror.studies.engine.feasibility.attitude_spectral_radius`
    with its noise inputs)."""
    rigid = np.asarray(model.rigid, bool)
    rows, cols = model.outputs.slice("attitude"), model.inputs.slice("attitude_torque")
    g = np.asarray(model.C_q[rows][:, rigid]) @ np.asarray(model.B[rigid][:, cols])
    h, c = attitude.dt, attitude.config
    d = c.kd_nm_s_per_rad / h
    p = c.kp_nm_per_rad + d
    eye, zero = np.eye(3), np.zeros((3, 3))
    a = np.block([[eye - 0.5 * h * h * p * g, h * eye, 0.5 * h * h * d * g, 0.5 * h * h * d * g],
                  [-h * p * g, eye, h * d * g, h * d * g],
                  [eye, zero, zero, zero],
                  [zero, zero, zero, zero]])
    b = np.block([[-0.5 * h * h * p * g, 0.5 * h * h * g],
                  [-h * p * g, h * g],
                  [zero, zero],
                  [eye, zero]])
    q = np.diag(np.r_[np.full(3, c.angle_noise_std_rad ** 2), np.full(3, c.torque_noise_std_nm ** 2)])
    cov = scipy.linalg.solve_discrete_lyapunov(a, b @ q @ b.T)
    return np.sqrt(np.diag(cov)[:3])


@dataclasses.dataclass(frozen=True)
class ErrorPole:
    """One damped oscillation ``A e^{-σt} cos(2πft + φ)`` of an error history (:func:`error_poles`):
    ``frequency_hz`` f (0: a real pole), ``decay_per_s`` σ (time constant 1/σ), ``amplitude_m`` A at the
    actuator where it is largest, ``actuator`` that actuator's index."""

    frequency_hz: float
    decay_per_s: float
    amplitude_m: float
    actuator: int

    @property
    def damping_ratio(self) -> float:
        return self.decay_per_s / math.hypot(self.decay_per_s, 2.0 * math.pi * self.frequency_hz)

    def time_to(self, level_m: float) -> float:
        """Time [s] after the start of the history at which its envelope falls to ``level_m``: ln(A/level)/σ."""
        return max(0.0, math.log(self.amplitude_m / level_m)) / self.decay_per_s


def error_poles(error_m: np.ndarray, dt_s: float, *, order: int = 10, components: int = 1) -> list[ErrorPole]:
    """Damped oscillations of an error history ``error_m`` (n_t, n_a) [m] sampled every ``dt_s`` [s], largest
    first: the matrix pencil method (``order`` poles) on the Hankel matrices of its ``components`` leading
    spatial components (SVD), stacked, gives the poles z = e^{s dt}; every actuator's history is then fitted by
    least squares on those poles together, ``Σ_i c_ai z_i^k``, and a pole's amplitude at an actuator is |c_ai|
    (twice for a complex pair)."""
    e = np.asarray(error_m, float)
    e = e[:, None] if e.ndim == 1 else e
    n = e.shape[0]
    u, sv, _ = np.linalg.svd(e, full_matrices=False)
    rows = n // 2
    hankel = np.vstack([np.lib.stride_tricks.sliding_window_view(u[:, c] * sv[c], n - rows).T
                        for c in range(min(components, sv.size))])  # shared shift structure along the columns
    v = np.linalg.svd(hankel, full_matrices=False)[2][:order].T
    z = np.linalg.eigvals(np.linalg.pinv(v[:-1]) @ v[1:])
    z = z[np.abs(z) > 1e-12]
    basis = z[None, :] ** np.arange(n)[:, None]
    coef = np.abs(np.linalg.lstsq(basis, e.astype(complex), rcond=None)[0])  # (poles, n_a)
    s = np.log(z) / dt_s
    out = []
    for i in np.flatnonzero(s.imag >= 0):  # a complex pair once (its upper pole), real poles once
        pair = 2.0 if s[i].imag > 1e-9 else 1.0
        a = int(np.argmax(coef[i]))
        out.append(ErrorPole(float(s[i].imag / (2 * math.pi)), float(-s[i].real), float(pair * coef[i, a]), a))
    return sorted(out, key=lambda p: -p.amplitude_m)


def loop_poles(model, mirror, *, max_states: int = MAX_LOOP_STATES) -> tuple[np.ndarray, np.ndarray]:
    """The closed-loop poles s [1/s] (upper half plane and real axis; z = e^{s dt}) of the mirror loop of
    ``mirror`` (MirrorController) on the modal ``model`` (the plant of :func:`~.feasibility.loop_plant`: its
    actuator rows and residual flexibility, the highest modes residualized to fit ``max_states``) and each
    pole's actuator pattern |C_s v| (n_a, poles), normalized to a largest entry of 1.

    Raises
    ------
    ConfigError
        If the loop does not fit ``max_states`` states with its rigid modes kept.
    """
    built = loop_plant(model, max_states=max_states)
    if built is None:
        raise ConfigError(f"loop poles: the mirror loop does not fit max_states = {max_states} states with its "
                          "rigid modes kept (raise max_states)")
    cl = closed_loop(built[0], mirror.config, mirror.dt, stiffness_n_per_m=mirror.stiffness)
    z, v = scipy.linalg.eig(cl.a)
    ok = (np.abs(z) > 1e-12) & (z.imag >= 0)
    shapes = np.abs(cl.c_s @ v[:, ok])
    return np.log(z[ok]) / mirror.dt, shapes / np.maximum(shapes.max(axis=0), np.finfo(float).tiny)


def lumped_mass_pole(mass_kg: float, config, dt_s: float) -> complex:
    """The least-damped oscillating closed-loop pole s [1/s] of one free mass ``mass_kg`` on one actuator under
    the mirror loop ``config`` (MirrorConfig) sampled every ``dt_s``: a mirror's rigid piston with its lumped
    mass per actuator (control.analysis.closed_loop_eigenvalues of a rigid mode of shape 1/√m)."""
    plant = ModalPlant(np.zeros(1), np.zeros(1), np.array([[1.0 / math.sqrt(mass_kg)]]))
    z = closed_loop_eigenvalues(plant, config, dt_s)
    s = np.log(z[(np.abs(z) > 1e-12) & (z.imag > 1e-12)]) / dt_s
    return complex(s[np.argmax(s.real)])


def settle_readings(time_s: np.ndarray, error_m: np.ndarray, groups: np.ndarray, step_s: float, *,
                    tolerance_m: float = TOLERANCE_M) -> dict:
    """The largest fraction of a step after which the error ``error_m`` (n_t, n_a) [m] against the step's target
    stays within ±``tolerance_m`` by several readings: ``actuator`` every actuator (the campaign's metric),
    ``central`` and ``petals`` the actuators of group 0 or of the others, ``rms`` the RMS over the actuators,
    ``piston_removed`` every actuator after each mirror's (group's) mean error is taken away."""
    t, e, g = np.asarray(time_s, float), np.asarray(error_m, float), np.asarray(groups)
    n = int(np.ceil(t[-1] / step_s - 1e-9))
    j = histories.step_of(t, step_s, n)
    frac = (t - j * step_s) / step_s
    piston = e.copy()
    for k in np.unique(g):
        piston[:, g == k] -= e[:, g == k].mean(axis=1, keepdims=True)
    readings = {"actuator": np.abs(e).max(axis=1), "central": np.abs(e[:, g == 0]).max(axis=1, initial=0.0),
                "petals": np.abs(e[:, g > 0]).max(axis=1, initial=0.0), "rms": np.sqrt(np.mean(e * e, axis=1)),
                "piston_removed": np.abs(piston).max(axis=1)}
    out = {}
    for key, r in readings.items():
        last = [frac[(j == k) & (r > tolerance_m)].max(initial=0.0) for k in range(n)]
        out[key] = float(max(last))
    return out


def shaped_move_tail(study_file: Path, variant: str, fe, model, *, overrides: dict | None = None,
                     dynamic: tuple | None = None, decimate: int = 4, order: int = 10) -> dict:
    """``variant`` of ``study_file`` on the modal engine of ``model`` (a ModalModel of ``fe``) with ``overrides``
    (dotted study keys) and, with ``dynamic = (K_Db per group [N·s/m], K_D2b per group [N·s²/m])``, that dynamic
    feedforward (eq. (59)) instead of Table 2's. Returns ``settle_fraction`` per step, ``worst_step``, the
    fraction ``shaping_end`` of the step at which the shaped move ends (1/(f T)), ``error_end_m`` the largest
    error then, ``poles`` (:func:`error_poles`) of the worst step's error from then on, and ``readings``
    (:func:`settle_readings`)."""
    cfg = apply_overrides(dict(load_study_file(Path(study_file)).variants)[variant], overrides or {})
    history = make_history(cfg.history, fe)
    mirror, attitude = make_controllers(cfg.controller, fe, history.step_s)
    if dynamic is not None:
        c = mirror.config
        dff = dataclasses.replace(c.dynamic_feedforward, kdb_n_s_per_m=tuple(dynamic[0]),
                                  kd2b_n_s2_per_m=tuple(dynamic[1]))
        mirror = MirrorController(dataclasses.replace(c, dynamic_feedforward=dff), mirror.dt,
                                  np.random.default_rng(cfg.controller.seed), mirror.groups,
                                  stiffness_n_per_m=mirror.stiffness)
    engine = ModalEngine(model)
    rec = Recorder(engine.n_actuators, mirror.dt, history.step_s, decimate=decimate, tolerance_m=TOLERANCE_M,
                   n_los=engine.n_los)
    run_closed_loop(engine, mirror, history, attitude=attitude, recorder=rec, progress=False)
    t, step_s = rec.history("time_s"), history.step_s
    j = histories.step_of(t, step_s, history.n_steps)
    e = rec.history("displacement_m") - history.positions_m[j]
    settle = rec.step_metric("settle_fraction")
    k = int(np.argmax(settle))
    end = 1.0 / (mirror.config.command_shaping.frequency_hz * step_s)
    tail = (j == k) & (t - k * step_s >= end * step_s - 1e-9)
    return {"settle_fraction": settle, "worst_step": k, "shaping_end": end,
            "error_end_m": float(np.abs(e[tail][0]).max()), "poles": error_poles(e[tail], t[1] - t[0], order=order),
            "readings": settle_readings(t, e, fe.actuators.group, step_s)}
