"""The experiments behind the campaign's verdicts on the stiffened hinges, the LOS, simulation 2's steps, Fig. 40
and the control limit (``studies.campaign.experiments``), on the coarse reference model and small arrays.

References: the moved modes keep the static flexibility X ω⁻² Xᵀ + D of the unchanged model (eq. (26)) and move
exactly the modes of the band; the per-step static force of a run equals the pre-run check's peak
(``engine.feasibility.feasibility`` on the same commands and K̄) in the same step; the LOS extent of points on a
circle of radius r is r (radius), 2r (largest distance) and 2r (span per axis); merged campaigns keep the later
campaign's studies; the poles fitted to a history are those it is made of; one mass on the PD² loop has the
continuous roots of (m + K_D2a) s² + K_Da s + K_P; with no feedback the loop's poles are the plant's; a simulated
shaped step rings with the nearest pole of the loop's matrix; settle readings of a hand-made history; the tail
experiment reads a run as the recorder's per-sample settle fraction does."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.modal import ModalModel, modal_model
from activemirror.fem_import.reduction.signals import Signals
from activemirror.studies.campaign import experiments
from activemirror.studies.engine.feasibility import feasibility
from activemirror.studies.engine.los import LineOfSight
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import read_results
from activemirror.studies.engine.runner import CommandHistory, run_closed_loop
from activemirror.studies.setup.config import apply_overrides, load_study_file
from activemirror.studies.setup.study import make_controllers, simulate_study

STUDIES = Path(__file__).resolve().parents[2] / "studies" / "reference"


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    from activemirror.fem_import.reference import build_reference_model

    path = build_reference_model("coarse", out_dir=tmp_path_factory.mktemp("models") / "model-coarse", figures=False)
    return path, load_femodel(path)


def _static_flexibility(m):
    rows, cols = m.outputs.slice("actuator_displacement"), m.inputs.slice("actuator_force")
    x, el = np.asarray(m.C_q[rows]), ~np.asarray(m.rigid, bool)
    return (x[:, el] / m.omega[el] ** 2) @ x[:, el].T + np.asarray(m.D[rows, cols])


def test_moved_modes_keep_the_static_flexibility_and_move_the_band_only(coarse):
    _, fe = coarse
    model = modal_model(fe)
    f = model.omega / (2 * np.pi)
    band = (5.0, 7.0)  # the coarse model's six petal-hinge modes (baseline, about 5.7-5.9 Hz)
    moved, idx = experiments.moved_modes(model, band, 18.0)
    inside = np.flatnonzero((f >= band[0]) & (f <= band[1]) & ~np.asarray(model.rigid, bool))
    assert idx.tolist() == inside.tolist() and idx.size == 6
    np.testing.assert_allclose(moved.omega[idx], 2 * np.pi * 18.0)
    others = np.setdiff1d(np.arange(model.omega.size), idx)
    assert np.array_equal(moved.omega[others], model.omega[others])
    flex = _static_flexibility(model)
    np.testing.assert_allclose(_static_flexibility(moved), flex, rtol=0, atol=1e-12 * np.abs(flex).max())
    assert np.array_equal(moved.C_q, model.C_q) and np.array_equal(moved.zeta, model.zeta)


@pytest.mark.slow
def test_step_static_forces_equal_the_pre_run_check(coarse, tmp_path):
    path, fe = coarse
    cfg = apply_overrides(load_study_file(STUDIES / "sim02_random_2um.yaml").variants[0][1],
                          {"model.path": str(path), "history.steps": 3, "output.decimate": 20})
    run = simulate_study(cfg, tmp_path, fe=fe, progress=False)
    mirror, _ = make_controllers(cfg.controller, fe, cfg.history.step_s)
    r = experiments.step_static_forces(read_results(tmp_path / "results" / f"{run.name}.h5"), mirror.stiffness)
    check = feasibility(run.history.positions_m, mirror.stiffness, force_limit_n=0.2, sensor_range_m=None)
    assert r["force_n"].max() == pytest.approx(check.peak_force_n, rel=1e-12)
    assert int(np.argmax(r["force_n"])) == check.force_step
    np.testing.assert_array_equal(r["error_m"], run.results["steps"]["max_error_settled_m"])
    assert np.all((r["last_saturated"] >= 0) & (r["last_saturated"] <= 1))
    assert np.array_equal(r["saturated_settled"], r["last_saturated"] > 0.8)


def test_los_extent_of_points_on_a_circle():
    class Flat(LineOfSight):  # the LOS error is the points themselves
        def error(self, los_points):
            return np.asarray(los_points)

    r = 3e-8
    a = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    pts = r * np.c_[np.cos(a), np.sin(a)]
    results = {"history": {"los_points": pts, "time_s": np.arange(400) * 1e-3},
               "steps": {"max_error_settled_m": np.zeros(2)}, "attrs": {"command_step_s": 0.2}}
    los = Flat(np.eye(3), np.array([0.0, 0.0, 1.0]))
    x = experiments.los_extent(results, los)
    assert x["radius_m"] == pytest.approx(r, rel=1e-12)
    assert x["diameter_m"] == pytest.approx(2 * r, rel=1e-12)
    np.testing.assert_allclose(x["span_m"], 2 * r, rtol=1e-4)
    assert x["step_radius_m"].shape == (2,) and np.all(x["step_radius_m"] <= r * (1 + 1e-12))
    assert x["peak_hz"] == pytest.approx(2.5)  # one turn in 0.4 s


def test_merged_campaigns_keep_the_later_studies():
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from validate_campaign import merge_campaigns

    first = {"settings": {"model_dir": "a"}, "studies": [{"name": "s1", "v": 1}, {"name": "s2", "v": 1}]}
    second = {"settings": {"model_dir": "b"}, "studies": [{"name": "s2", "v": 2}]}
    merged, dirs = merge_campaigns([(Path("A"), first), (Path("B"), second)])
    assert [(s["name"], s["v"]) for s in merged["studies"]] == [("s1", 1), ("s2", 2)]
    assert dirs == {"s1": Path("A"), "s2": Path("B")} and merged["settings"] == {"model_dir": "a"}
    assert merged["merged_from"][1] == {"studies": ["s2"], "model_dir": "b"}


def _damped(t, f_hz, decay, amp, phase=0.3):
    return amp * np.exp(-decay * t) * np.cos(2 * np.pi * f_hz * t + phase)


def test_error_poles_find_the_damped_oscillations_of_a_history():
    # reference: the two damped cosines the history is made of (frequency, decay, amplitude per actuator)
    t = np.arange(400) * 1e-3
    a = np.array([1.0, 0.5, -0.2])
    e = _damped(t, 10.9, 26.0, 1.7e-6)[:, None] * a + _damped(t, 22.2, 11.0, 1e-7, 1.1)[:, None] * a[::-1]
    poles = experiments.error_poles(e, 1e-3, order=4, components=3)
    assert len(poles) == 2
    big, small = poles
    assert big.frequency_hz == pytest.approx(10.9, rel=1e-8) and big.decay_per_s == pytest.approx(26.0, rel=1e-8)
    assert big.amplitude_m == pytest.approx(1.7e-6, rel=1e-8) and big.actuator == 0
    assert small.frequency_hz == pytest.approx(22.2, rel=1e-8) and small.decay_per_s == pytest.approx(11.0, rel=1e-7)
    assert small.amplitude_m == pytest.approx(1e-7, rel=1e-7) and small.actuator == 2
    assert big.damping_ratio == pytest.approx(26.0 / np.hypot(26.0, 2 * np.pi * 10.9), rel=1e-8)
    assert big.time_to(200e-9) == pytest.approx(np.log(1.7e-6 / 200e-9) / 26.0, rel=1e-8)


def test_lumped_mass_pole_is_the_mass_on_the_pd2_loop():
    # reference: the continuous roots of (m + K_D2a) s² + K_Da s + K_P = 0; with no delay, no sensor or actuator
    # filter and a derivative filter far above the pole its discrete loop differs by about |s| / ω_V (2.4e-4)
    c = table2(4000).config
    fast = replace(c, sensor=replace(c.sensor, filter_hz=None), actuator=replace(c.actuator, filter_hz=None),
                   pd2=replace(c.pd2, derivative_filter_hz=5e4), delay=replace(c.delay, fraction=0.0,
                                                                              extrapolation=False))
    m = 0.18
    s = experiments.lumped_mass_pole(m, fast, 1e-6)
    roots = np.roots([m + c.pd2.kd2a_n_s2_per_m, c.pd2.kda_n_s_per_m, c.pd2.kp_n_per_m])
    r = roots[roots.imag > 0][0]
    assert abs(s - r) / abs(r) < abs(r) / (2 * np.pi * 5e4)


def _toy_modal(freqs_hz, rows, zeta=0.005):
    """A collocated ModalModel of elastic modes ``freqs_hz`` with actuator rows ``rows`` (n_a, n_m), no attitude."""
    w = 2 * np.pi * np.asarray(freqs_hz, float)
    x = np.atleast_2d(np.asarray(rows, float))
    n_a, n_m = x.shape
    return ModalModel(omega=w, zeta=np.full(n_m, zeta), B=x.T.copy(), C_q=x.copy(), D=np.zeros((n_a, n_a)),
                      inputs=Signals(("actuator_force", "attitude_torque"), (n_a, 0)),
                      outputs=Signals(("actuator_displacement", "attitude", "los_points"), (n_a, 0, 0)),
                      mode_numbers=np.arange(n_m), rigid=np.zeros(n_m, bool), cutoff_hz=1000.0, residualized=True)


def _quiet_mirror(n_a, stiffness, config=None, dt=2.5e-4):
    c = config or table2(4000).config
    c = replace(c, sensor=replace(c.sensor, noise_std_m=0.0, bits=None),
                actuator=replace(c.actuator, noise_std_n=0.0, bits=None, saturation_n=None))
    return MirrorController(c, dt, np.random.default_rng(0), np.zeros(n_a, int), stiffness_n_per_m=stiffness)


def test_loop_poles_without_feedback_are_the_plant_modes():
    # reference: with zero gains the loop's poles include each mode's s = -ζω ± iω√(1-ζ²), its actuator pattern
    # that of the mode's shape
    x = np.array([[1.0, 0.3], [0.5, -1.0]])
    model = _toy_modal([5.0, 40.0], x)
    off = replace(table2(4000).config, pd2=replace(table2(4000).config.pd2, kp_n_per_m=0.0, kda_n_s_per_m=0.0,
                                                   kd2a_n_s2_per_m=0.0))
    s, shapes = experiments.loop_poles(model, _quiet_mirror(2, np.eye(2), off))
    for i, f in enumerate((5.0, 40.0)):
        w = 2 * np.pi * f
        want = complex(-0.005 * w, w * np.sqrt(1 - 0.005 ** 2))
        k = int(np.argmin(np.abs(s - want)))
        assert abs(s[k] - want) < 1e-9 * w
        np.testing.assert_allclose(shapes[:, k], np.abs(x[:, i]) / np.abs(x[:, i]).max(), rtol=1e-9)


def test_the_tail_of_a_shaped_step_rings_with_the_loops_pole():
    # reference: the closed-loop poles of the loop's matrix (experiments.loop_poles); the error after the shaped
    # move of a time simulation of the same loop (engine and controller, no noise) is fitted independently
    model = _toy_modal([3.0], [[1.0 / np.sqrt(0.18)]])
    k_bar = np.array([[0.18 * (2 * np.pi * 3.0) ** 2]])
    mirror = _quiet_mirror(1, k_bar)
    history = CommandHistory(0.5, np.array([[1e-5]]), np.zeros((1, 3)))
    rec = run_closed_loop(ModalEngine(model), mirror, history, progress=False)
    t, e = rec.history("time_s"), rec.history("displacement_m") - 1e-5
    tail = t >= 1.0 / mirror.config.command_shaping.frequency_hz
    pole = experiments.error_poles(e[tail], t[1] - t[0], order=6)[0]
    s, _ = experiments.loop_poles(model, mirror)
    near = s[np.argmin(np.abs(s - complex(-pole.decay_per_s, 2 * np.pi * pole.frequency_hz)))]
    assert pole.frequency_hz == pytest.approx(near.imag / (2 * np.pi), rel=1e-3)
    assert pole.decay_per_s == pytest.approx(-near.real, rel=1e-3)


def test_settle_readings_of_a_toy_history():
    # reference: the hand-made history below; steps of 1 s, 10 samples each, tolerance 1
    t = np.tile(np.arange(1, 11) / 10.0, 2) + np.repeat([0.0, 1.0], 10)
    e = np.zeros((20, 4))
    groups = np.array([0, 0, 1, 1])
    e[3, 0] = 3.0  # one central actuator out at 0.4 of step 1: 1.5 off its mirror's mean
    e[6, 2] = e[6, 3] = 3.0  # a petal piston at 0.7 of step 1: gone with the piston removed
    e[12, 2] = 1.5  # one petal actuator at 0.3 of step 2: 0.75 off its mirror's mean
    r = experiments.settle_readings(t, e, groups, 1.0, tolerance_m=1.0)
    assert r["actuator"] == pytest.approx(0.7) and r["central"] == pytest.approx(0.4)
    assert r["petals"] == pytest.approx(0.7) and r["rms"] == pytest.approx(0.7)  # sqrt(18/4) > 1
    assert r["piston_removed"] == pytest.approx(0.4)


def test_damped_modes_change_the_band_damping_only(coarse):
    _, fe = coarse
    model = modal_model(fe)
    damped, idx = experiments.damped_modes(model, (5.0, 7.0), 0.05)
    f = model.omega / (2 * np.pi)
    inside = np.flatnonzero((f >= 5.0) & (f <= 7.0) & ~np.asarray(model.rigid, bool))
    assert idx.tolist() == inside.tolist() and idx.size == 6  # the coarse model's petal-hinge modes
    np.testing.assert_array_equal(damped.zeta[idx], 0.05)
    others = np.setdiff1d(np.arange(model.omega.size), idx)
    assert np.array_equal(damped.zeta[others], model.zeta[others]) and np.array_equal(damped.omega, model.omega)


@pytest.mark.slow
def test_shaped_move_tail_reads_the_run_as_the_recorder_does(coarse):
    # reference: the recorder's per-sample settle fraction of the same run; the tail's per-actuator reading of the
    # decimated history lies within one kept sample (4 of 2000 per step) below it, and passing Table 2's own
    # dynamic feedforward gains changes nothing
    _, fe = coarse
    study = STUDIES / "sim05_rigid_deformation.yaml"
    cfg = dict(load_study_file(study).variants)["unclipped"]
    model = modal_model(fe, cutoff_hz=cfg.reduction.cutoff_hz)
    over = {"history.steps": 2, "controller.noise": False, "controller.quantization": False}
    r = experiments.shaped_move_tail(study, "unclipped", fe, model, overrides=over)
    settle = r["settle_fraction"].max()
    assert 0.5 < settle and settle - 4 / 2000 - 1e-12 <= r["readings"]["actuator"] <= settle
    assert r["shaping_end"] == pytest.approx(0.5) and r["error_end_m"] > 0 and r["poles"]
    table = table2(4000).config.dynamic_feedforward
    same = experiments.shaped_move_tail(study, "unclipped", fe, model, overrides=over,
                                        dynamic=(table.kdb_n_s_per_m, table.kd2b_n_s2_per_m))
    np.testing.assert_array_equal(same["settle_fraction"], r["settle_fraction"])
