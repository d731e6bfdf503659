"""PD² gain tuning (study §7: Ziegler–Nichols start, then Monte Carlo) on the modal engine.

References: the ultimate point of a sampled single mode in closed form (unit modal mass, zero-order hold), and the
modal engine's own time response around it (the oscillation decays below K_u and grows above it, at the period
T_u); the Monte Carlo result against its start and against a fresh evaluation of its gains."""

import dataclasses
import json
import math

import numpy as np
import pytest

from activemirror.control.config import (
    ActuatorConfig,
    DelayConfig,
    DynamicFeedforwardConfig,
    SensorConfig,
    ShapingConfig,
    StaticFeedforwardConfig,
)
from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.errors import ConfigError
from activemirror.fem_import.reduction.modal import ModalModel
from activemirror.fem_import.reduction.signals import Signals
from activemirror.studies.design.gain_tuning import (
    TuneSettings,
    TuningProblem,
    objective,
    tune_gains,
    write_tune_gains,
    zn_pd_gains,
)
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import Recorder
from activemirror.studies.engine.runner import CommandHistory, run_closed_loop

DT = 1.0 / 4000.0


def single_mode(f_hz=50.0, xi=0.002, mass_kg=0.12, rigid=True):
    """One actuator on one elastic mode (modal mass 1, actuator row 1/sqrt(mass)); with ``rigid`` three attitude
    rotations driven by the torques that no actuator sees (the tuning must leave them out of the mirror loop)."""
    n_r = 3 if rigid else 0
    omega = np.r_[np.zeros(n_r), 2 * np.pi * f_hz]
    x = np.r_[np.zeros(n_r), 1.0 / math.sqrt(mass_kg)]
    b = np.zeros((n_r + 1, 4))
    b[:, 0] = x
    b[:n_r, 1:] = 0.03 * np.eye(n_r, 3)
    c = np.zeros((28, n_r + 1))
    c[0] = x
    c[1:1 + n_r, :n_r] = 0.03 * np.eye(n_r)
    return ModalModel(omega=omega, zeta=np.full(n_r + 1, xi), B=b, C_q=c, D=np.zeros((28, 4)),
                      inputs=Signals(("actuator_force", "attitude_torque"), (1, 3)),
                      outputs=Signals(("actuator_displacement", "attitude", "los_points"), (1, 3, 24)),
                      mode_numbers=np.arange(n_r + 1), rigid=omega == 0, cutoff_hz=1000.0, residualized=False)


def quiet(config, *, feedforward=True):
    """No noise or quantization; without ``feedforward`` also no static/dynamic feedforward and unshaped steps."""
    config = dataclasses.replace(config, sensor=dataclasses.replace(config.sensor, noise_std_m=0.0, bits=None),
                                 actuator=dataclasses.replace(config.actuator, noise_std_n=0.0, bits=None))
    if feedforward:
        return config
    return dataclasses.replace(config, command_shaping=ShapingConfig("step"), force_shaping=ShapingConfig("step"),
                               static_feedforward=StaticFeedforwardConfig("off"),
                               dynamic_feedforward=DynamicFeedforwardConfig("constant", (0.0,), (0.0,)))


def problem(model, config, steps=1, step_s=0.5, amplitude_m=1e-6):
    k = float(model.omega[-1] ** 2 / model.C_q[0, -1] ** 2)  # K̄ = ω² m of the one actuator [N/m]
    history = CommandHistory(step_s, np.full((steps, 1), amplitude_m), np.zeros((steps, 3)))
    return TuningProblem(model, config, DT, np.array([0]), np.array([[k]]), history, seed=1)


@pytest.mark.parametrize(("f_hz", "xi", "x"), [(20.0, 0.01, 1.0), (120.0, 0.005, 2.5)])
def test_zn_ultimate_gain_equals_the_closed_form_of_a_sampled_single_mode(f_hz, xi, x):
    """Ideal sensor and actuator, no delay: F_k = -K S_k held over h. Closed form of the ultimate gain (see
    tests/control/test_analysis.py): K_u = (e^{-2σh} - 1) / (x² (Φ22 Γ1 - Φ12 Γ2)); the ZN PD rule on top."""
    w = 2 * np.pi * f_hz
    s, wd = xi * w, w * math.sqrt(1 - xi**2)
    e = math.exp(-s * DT)
    p11 = e * (math.cos(wd * DT) + s / wd * math.sin(wd * DT))
    p12 = e * math.sin(wd * DT) / wd
    p22 = e * (math.cos(wd * DT) - s / wd * math.sin(wd * DT))
    k_closed = (e * e - 1.0) / (x * x * (p22 * (1 - p11) / w**2 - p12 * p12))
    theta = math.acos((p11 + p22 - k_closed * x * x * (1 - p11) / w**2) / 2.0)
    model = single_mode(f_hz, xi, 1.0 / x**2)
    ideal = dataclasses.replace(quiet(table2(4000).config), sensor=SensorConfig(filter_hz=None, noise_std_m=0.0),
                                actuator=ActuatorConfig(filter_hz=None, noise_std_n=0.0),
                                delay=DelayConfig(0.0, extrapolation=False))
    result = tune_gains(problem(model, ideal), TuneSettings(samples=0, rel_tol=1e-7, kp_max_n_per_m=1e9))
    assert result.ultimate_kp_n_per_m == pytest.approx(k_closed, rel=1e-6)
    assert result.ultimate_period_s == pytest.approx(2 * np.pi * DT / theta, rel=1e-4)
    kp, kda, kd2a = zn_pd_gains(k_closed, 2 * np.pi * DT / theta)
    assert (result.start.kp, result.start.kda, result.start.kd2a) == pytest.approx((kp, kda, kd2a), rel=1e-5)
    assert kp == pytest.approx(0.8 * k_closed) and kda == pytest.approx(kp * 2 * np.pi * DT / theta / 8)


def test_zn_ultimate_point_is_where_the_simulated_oscillation_stops_decaying():
    """The full Table 2 chain (filters, half-sample delay, eq. (63), actuator lag) on a 50 Hz mode: the modal
    engine's proportional-only loop rings down at 0.95 K_u and up at 1.05 K_u, at the ultimate period T_u."""
    model = single_mode()
    cfg = quiet(table2(4000).config, feedforward=False)
    result = tune_gains(problem(model, cfg), TuneSettings(samples=0, rel_tol=1e-6, kp_max_n_per_m=1e7))
    ku, tu = result.ultimate_kp_n_per_m, result.ultimate_period_s
    ratios = {}
    for r in (0.95, 1.05):
        c = dataclasses.replace(cfg, pd2=dataclasses.replace(cfg.pd2, kp_n_per_m=r * ku, kda_n_s_per_m=0.0,
                                                              kd2a_n_s2_per_m=0.0))
        mirror = MirrorController(c, DT, np.random.default_rng(0), np.array([0]))
        rec = Recorder(1, DT, 1.0)
        run_closed_loop(ModalEngine(model), mirror, CommandHistory(1.0, np.array([[1e-6]]), np.zeros((1, 3))),
                        recorder=rec, progress=False)
        s = rec.history("displacement_m")[:, 0]
        n = s.size
        ratios[r] = np.ptp(s[-n // 10:]) / np.ptp(s[n // 10:n // 5])
        tail = s[n // 2:] - s[n // 2:].mean()
        crossings = np.flatnonzero(np.diff(np.sign(tail)) != 0)
        period = 2 * (crossings[-1] - crossings[0]) * DT / (crossings.size - 1)
        assert period == pytest.approx(tu, rel=0.02)
    assert ratios[0.95] < 0.99 and ratios[1.05] > 1.01


def test_monte_carlo_is_never_worse_than_its_start_and_is_reproducible(tmp_path):
    """Noisy, quantized Table 2 chain with feedforward on a 50 Hz mode, two command steps: the best J is at most the
    Ziegler–Nichols start's, equals a fresh evaluation of the best gains, and the same seed repeats every sample."""
    prob = problem(single_mode(), table2(4000).config, steps=2)
    settings = TuneSettings(samples=8, seed=3, kp_max_n_per_m=1e7)
    a = tune_gains(prob, settings)
    assert a.best.objective <= a.start.objective and a.samples[0] == a.start
    assert all(s.objective >= a.best.objective for s in a.samples)
    j, e, s = objective(prob, a.best.kp, a.best.kda, a.best.kd2a)
    assert (j, e, s) == (a.best.objective, a.best.error_m, a.best.settle_fraction)
    assert j == pytest.approx(e / 200e-9 + s)
    b = tune_gains(prob, settings)
    assert b == a
    c = tune_gains(prob, dataclasses.replace(settings, seed=4))
    assert c.start == a.start and [s.kp for s in c.samples[1:]] != [s.kp for s in a.samples[1:]]
    paths = write_tune_gains(a, "single", settings, tmp_path)
    data = json.loads(paths["json"].read_text())
    assert data["best"]["kp"] == a.best.kp and len(data["samples"]) == 9 and paths["png"].stat().st_size > 0
    assert "Monte Carlo best" in paths["md"].read_text()


def test_start_better_goes_on_from_the_controllers_own_gains_when_they_are_better():
    """On a 10 Hz mode of 1 kg the Table 2 gains beat the Ziegler–Nichols start: with ``start = "better"`` the
    search begins from them (the first best is the study-gains row, a fresh evaluation of those gains), so its
    best is at most their J; the default start is the Ziegler–Nichols one whatever the controller's gains."""
    prob = problem(single_mode(10.0, 0.005, 1.0), table2(4000).config, steps=2)
    zn = tune_gains(prob, TuneSettings(samples=0, kp_max_n_per_m=1e7))
    assert zn.study_gains.objective < zn.start.objective and zn.best == zn.start
    better = tune_gains(prob, TuneSettings(samples=3, kp_max_n_per_m=1e7, start="better"))
    assert better.start == zn.start and better.study_gains == zn.study_gains
    assert better.best.objective <= zn.study_gains.objective
    g = prob.config.pd2
    first = tune_gains(prob, TuneSettings(samples=0, kp_max_n_per_m=1e7, start="better")).best
    assert (first.kp, first.kda, first.kd2a) == (g.kp_n_per_m, g.kda_n_s_per_m, g.kd2a_n_s2_per_m)


def test_settings_are_checked():
    for bad in (dict(samples=-1), dict(sigma=0.0), dict(kp_min_n_per_m=10.0, kp_max_n_per_m=1.0),
                dict(rel_tol=2.0), dict(stability_cutoff_hz=0.0), dict(start="table2")):
        with pytest.raises(ConfigError, match="tune-gains"):
            TuneSettings(**bad)


@pytest.mark.mystran
@pytest.mark.slow
def test_cli_on_the_coarse_model(tmp_path, capsys, coarse_model):
    """``activemirror tune-gains`` on the coarse reference model (1 step, 3 samples): files, best <= start."""
    import yaml

    from activemirror.cli import main

    coarse_model(tmp_path / "models" / "model-coarse")  # the folder --model-dir names for the coarse preset
    study = tmp_path / "s.yaml"
    study.write_text(yaml.safe_dump({"name": "tune", "model": {"preset": "coarse"},
                                     "history": {"kind": "step", "amplitude_m": 1.0e-6, "steps": 1}}))
    assert main(["tune-gains", str(study), "--samples", "3", "--model-dir", str(tmp_path / "models"),
                 "--out", str(tmp_path / "out")]) == 0
    assert "Ziegler–Nichols start" in capsys.readouterr().out
    data = json.loads((tmp_path / "out" / "tune_gains.json").read_text())
    assert data["best"]["objective"] <= data["start"]["objective"] and data["ultimate_kp_n_per_m"] > 0
    assert (tmp_path / "out" / "tune_gains.png").is_file()


def test_a_stopped_run_resumed_equals_one_uninterrupted_run(tmp_path):
    """Keep what finished: a run stopped after 4 of 8 samples, written by write_tune_gains (the checkpoint of
    run_tune_gains) and read back, then resumed, gives the uninterrupted 8-sample run sample for sample; its
    study-gains row is a fresh evaluation of the controller's own (Table 2) gains; a file of another seed is
    refused instead of being continued."""
    from activemirror.studies.design.gain_tuning import TuneResult, _previous

    prob = problem(single_mode(), table2(4000).config, steps=2)
    settings = TuneSettings(samples=8, seed=3, kp_max_n_per_m=1e7)
    whole = tune_gains(prob, settings)
    g = prob.config.pd2
    assert whole.study_gains.objective == objective(prob, g.kp_n_per_m, g.kda_n_s_per_m, g.kd2a_n_s2_per_m)[0]

    class Stop(Exception):
        pass

    def stop_after_four(partial):
        if len(partial.samples) == 5:
            write_tune_gains(partial, "single", settings, tmp_path, {"resume_key": "k"}, figure=False)
            raise Stop

    with pytest.raises(Stop):
        tune_gains(prob, settings, on_sample=stop_after_four)
    data = json.loads((tmp_path / "tune_gains.json").read_text())
    assert data["complete"] is False and len(data["samples"]) == 5
    partial = _previous(tmp_path / "tune_gains.json", "k")
    assert partial.samples == whole.samples[:5] and partial.study_gains == whole.study_gains
    assert tune_gains(prob, settings, previous=partial) == whole
    assert TuneResult.from_json(whole.to_json()) == whole
    with pytest.raises(ConfigError, match="seed 4 gives"):
        tune_gains(prob, dataclasses.replace(settings, seed=4), previous=partial)
    with pytest.raises(ConfigError, match="resume_key 'k'"):
        _previous(tmp_path / "tune_gains.json", "other")


def test_a_reused_engine_gives_the_runs_of_fresh_engines():
    """The problem's engine is reset before every run (its transition coefficients are computed once): after an
    unstable run on it (a limit cycle at the sensor's ±0.5 mm range), a run equals the same run on a new
    ModalEngine bit for bit (reference: a fresh engine)."""
    prob = problem(single_mode(), table2(4000).config, steps=2)
    shared = dataclasses.replace(prob, engine=ModalEngine(prob.model))
    assert objective(shared, 1e7, 0.0, 0.0)[0] > 100.0  # far above the ultimate gain
    for gains in ((162.0, 0.4, 0.0), (1000.0, 12.0, 0.0008)):
        assert objective(shared, *gains) == objective(prob, *gains)
