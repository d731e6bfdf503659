"""The fused closed loop (studies.fast_loop) reproduces the generic per-sample loop.

Reference: the generic loop of ``run_closed_loop(..., fused=False)`` — MirrorController.step, ModalEngine.step_split
and Recorder.sample per sample, itself tested against closed forms and scipy (test_modal_engine, tests/control).
The two paths run the same objects and draw the same noise streams, so they agree to rounding: the matrix products
sum in a different order (BLAS there, the kernel's blocked loops here), nothing else differs.  A quantizer code
or a saturation flag flipped by such a rounding difference would show as an lsb-sized jump; it does not happen in
these runs (each quantizer input would have to lie within ~1e-16 relative of a code boundary).
"""

import dataclasses

import numpy as np
import pytest

from activemirror.control.attitude import AttitudeController
from activemirror.control.config import (
    ActuatorConfig,
    DelayConfig,
    DynamicFeedforwardConfig,
    SensorConfig,
    ShapingConfig,
    StaticFeedforwardConfig,
)
from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table1, table2
from activemirror.control.quantize import NoiseSource
from activemirror.control.shaping import Shaper
from activemirror.errors import ConfigError, UnstableLoopError
from activemirror.fem_import.reduction.modal import ModalModel
from activemirror.fem_import.reduction.signals import Signals
from activemirror.studies.engine import fast_loop
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import HISTORY_FIELDS, STEP_FIELDS, Recorder, read_results
from activemirror.studies.engine.runner import CommandHistory, run_closed_loop

N_ACT = 6  # not a multiple of the kernel's blocks of four actuators
GROUPS = np.array([0, 0, 1, 1, 2, 2])
RTOL = 1e-12


def small_model(seed=0, n_modes=24, rigid=3, collocated=True):
    """Mass-normalised modal model: three rigid rotations driven by the torques (J ≈ 1100 kg m²), elastic modes
    5–900 Hz seen by the actuators (flexibility ~1e-4 m/N like the reference mirrors), LOS rows, residual D."""
    rng = np.random.default_rng(seed)
    omega = np.r_[np.zeros(rigid), np.sort(rng.uniform(2 * np.pi * 5, 2 * np.pi * 900, n_modes - rigid))]
    x = rng.normal(scale=0.3, size=(N_ACT, n_modes))
    x[:, :rigid] = 0.0
    torque = np.zeros((n_modes, 3))
    torque[:rigid] = np.eye(rigid, 3) * 0.03
    x_in = x if collocated else x + rng.normal(scale=0.03, size=x.shape) * (omega > 0)
    b = np.hstack([x_in.T, torque])
    c = np.vstack([x, np.eye(3, n_modes) * 0.03, rng.normal(scale=1e-3, size=(24, n_modes))])
    d = np.zeros((c.shape[0], b.shape[1]))
    r = rng.normal(scale=3e-4, size=(N_ACT, N_ACT))
    d[:N_ACT, :N_ACT] = r @ r.T
    model = ModalModel(omega=omega, zeta=np.full(n_modes, 0.005), B=b, C_q=c, D=d,
                       inputs=Signals(("actuator_force", "attitude_torque"), (N_ACT, 3)),
                       outputs=Signals(("actuator_displacement", "attitude", "los_points"), (N_ACT, 3, 24)),
                       mode_numbers=np.arange(n_modes), rigid=omega == 0, cutoff_hz=1000.0, residualized=True)
    el = omega > 0
    flexibility = (x[:, el] / omega[el] ** 2) @ x_in[:, el].T + d[:N_ACT, :N_ACT]
    return model, np.linalg.inv(0.5 * (flexibility + flexibility.T))


def ideal(config):
    """No noise, no quantization (sensors and actuators)."""
    return dataclasses.replace(config, sensor=dataclasses.replace(config.sensor, noise_std_m=0.0, bits=None),
                               actuator=dataclasses.replace(config.actuator, noise_std_n=0.0, bits=None))


def history(step_s, n_steps=2, amplitude_m=2e-6, seed=3, attitude_rad=0.0):
    rng = np.random.default_rng(seed)
    att = np.zeros((n_steps, 3))
    att[:, 0] = attitude_rad
    return CommandHistory(step_s, rng.uniform(-amplitude_m, amplitude_m, (n_steps, N_ACT)), att, "test")


def run_both(model, stiffness, config, dt, hist, *, attitude=False, decimate=1, recorder_factory=None,
             masses=(1.8, 1.25, 1.25), tmp_path=None):
    """Generic and fused runs of the same set-up; returns their recorders (and the engines)."""
    out = []
    for fused in (False, True):
        mirror = MirrorController(config, dt, np.random.default_rng(11), GROUPS, stiffness_n_per_m=stiffness,
                                  group_masses_kg=masses)
        att = AttitudeController(table1().config, table1().dt_s, np.random.default_rng(12)) if attitude else None
        if recorder_factory is not None:
            rec = recorder_factory()
        else:
            path = None if tmp_path is None else tmp_path / f"{'fused' if fused else 'generic'}.h5"
            rec = Recorder(N_ACT, dt, hist.step_s, decimate=decimate, path=path, n_los=4)
        engine = ModalEngine(model)
        run_closed_loop(engine, mirror, hist, attitude=att, recorder=rec, progress=False, fused=fused)
        out.append((rec, engine))
    return out


def assert_same(generic, fused, rtol=RTOL):
    for name in HISTORY_FIELDS:
        a, b = generic.history(name), fused.history(name)
        assert a.shape == b.shape, name
        if a.dtype == bool:
            np.testing.assert_array_equal(b, a, err_msg=name)
        else:
            scale = np.abs(a).max()
            np.testing.assert_allclose(b, a, rtol=0, atol=rtol * scale, err_msg=name)
    for name in STEP_FIELDS:
        a, b = generic.step_metric(name), fused.step_metric(name)
        if name in ("settle_fraction", "any_saturated", "step_start_s", "target_m"):
            np.testing.assert_array_equal(b, a, err_msg=name)
        else:
            np.testing.assert_allclose(b, a, rtol=0, atol=rtol * max(np.abs(a).max(), 1e-300), err_msg=name)


def with_(config, **parts):
    return dataclasses.replace(config, **parts)


P4 = table2(4000)
C4 = P4.config
CASES = {
    "table2-4000": C4,
    "table2-4000-ideal": ideal(C4),
    "no-delay-compensation": with_(C4, delay=DelayConfig(0.5, extrapolation=False)),
    "no-delay": with_(C4, delay=DelayConfig(0.0, extrapolation=True)),
    "nonlinear-pd2": with_(C4, pd2=dataclasses.replace(C4.pd2, alpha=0.8, beta=1.2)),
    "scaled-gains-full-dynamic-ff": with_(
        C4, pd2=dataclasses.replace(C4.pd2, gamma=0.5),
        dynamic_feedforward=DynamicFeedforwardConfig("full", kdb_mass_1_per_s=5.0, kdb_stiffness_s=1e-4)),
    "substeps-absolute-one-minus-cos": with_(
        C4, static_feedforward=StaticFeedforwardConfig("incremental", 0.5, substeps=4, averaging_fraction=0.3),
        command_shaping=ShapingConfig("one_minus_cos", 8.0), force_shaping=ShapingConfig("second_order", 6.0, 0.7)),
    "ideal-filters-friction": with_(
        C4, sensor=SensorConfig(filter_hz=None), actuator=ActuatorConfig(filter_hz=None, coulomb_friction_n=1e-4),
        static_feedforward=StaticFeedforwardConfig("absolute", 0.5)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_fused_equals_generic_small_model(case):
    model, k = small_model()
    generic, fused = run_both(model, k, CASES[case], P4.dt_s, history(0.5), attitude=True)
    assert_same(generic[0], fused[0])
    np.testing.assert_allclose(fused[1].q, generic[1].q, rtol=0, atol=RTOL * np.abs(generic[1].q).max())


@pytest.mark.parametrize("column", [2800, 1600])
def test_fused_equals_generic_other_table2_columns(column):
    preset = table2(column)
    step = preset.config.static_feedforward.command_period_s
    model, k = small_model(seed=1)
    generic, fused = run_both(model, k, preset.config, preset.dt_s, history(step, n_steps=2), attitude=True)
    assert_same(generic[0], fused[0])


def test_saturation_active_and_non_collocated_model_decimated_to_file(tmp_path):
    """±60 µm commands need K̄ p ≈ 0.6 N > 0.2 N: the saturation acts; B is not Cᵀ (the kernel's second branch)."""
    model, k = small_model(seed=2, collocated=False)
    generic, fused = run_both(model, k, C4, P4.dt_s, history(0.5, amplitude_m=6e-5, attitude_rad=2e-4),
                              attitude=True, decimate=7, tmp_path=tmp_path)
    assert generic[0].step_metric("any_saturated").all()
    assert generic[0].history("saturated").any() and not generic[0].history("saturated").all()
    assert_same(generic[0], fused[0])
    a, b = read_results(tmp_path / "generic.h5"), read_results(tmp_path / "fused.h5")
    assert b["attrs"]["complete"] and b["attrs"]["completed_steps"] == 2
    for name in HISTORY_FIELDS:
        np.testing.assert_allclose(b["history"][name], a["history"][name], rtol=0,
                                   atol=RTOL * np.abs(a["history"][name]).max())


class RowRecorder:
    """A recorder with the per-sample protocol only (as identification.simulated.SettledAverages)."""

    def __init__(self):
        self.rows = []

    def begin_step(self, index, t0, target_m):
        pass

    def sample(self, t, cmd, torque, meas):
        self.rows.append(np.r_[t, cmd.force_held_n, cmd.force_n, cmd.measured_m, torque, meas.attitude_rate,
                               meas.los_points.ravel()])

    def end_step(self):
        pass

    def close(self, complete=True):
        self.complete = complete


def test_recorder_without_sample_block_gets_every_sample():
    model, k = small_model(seed=4)
    (generic, _), (fused, _) = run_both(model, k, C4, P4.dt_s, history(0.5, n_steps=1), attitude=True,
                                        recorder_factory=RowRecorder)
    a, b = np.array(generic.rows), np.array(fused.rows)
    assert a.shape == b.shape == (2000, 1 + 3 * N_ACT + 3 + 3 + 24)
    assert np.all(np.abs(b - a) <= RTOL * np.abs(a).max(axis=0))  # column by column: t, forces, p_mes, ...


def test_unstable_gains_raise_at_the_same_sample_and_write_no_unfinished_step(tmp_path):
    model, k = small_model(seed=5)
    cfg = ideal(C4)
    cfg = with_(cfg, pd2=dataclasses.replace(cfg.pd2, kp_n_per_m=2e6),
                actuator=dataclasses.replace(cfg.actuator, saturation_n=None))
    messages = []
    for fused in (False, True):
        mirror = MirrorController(cfg, P4.dt_s, np.random.default_rng(1), GROUPS, stiffness_n_per_m=k)
        rec = Recorder(N_ACT, P4.dt_s, 0.5, path=tmp_path / f"{fused}.h5")
        with pytest.raises(UnstableLoopError, match="diverged.*K_P = 2000000") as err:
            run_closed_loop(ModalEngine(model), mirror, history(0.5, n_steps=3), recorder=rec, progress=False,
                            fused=fused)
        messages.append(str(err.value))
        assert rec._i > 0  # the diverging sample was recorded before the error
    assert messages[0] == messages[1]  # same time and value: the same sample diverged
    # the first step diverged, so no step finished: no result and no empty partial file on either path
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_fused_true_on_another_controller_says_why():
    model, k = small_model()

    class Custom(MirrorController):
        pass

    mirror = Custom(C4, P4.dt_s, np.random.default_rng(0), GROUPS, stiffness_n_per_m=k)
    with pytest.raises(ConfigError, match="Custom"):
        run_closed_loop(ModalEngine(model), mirror, history(0.5, n_steps=1), progress=False, fused=True)


@pytest.mark.parametrize("kind", ["polynomial", "one_minus_cos", "second_order", "step"])
def test_shaped_block_equals_evaluate_per_sample(kind):
    """Overlapping steps (a new step before the previous profile ended) and folding at the end of a profile."""
    cfg = ShapingConfig(kind, 6.0, 0.6)
    rng = np.random.default_rng(0)
    a, b = Shaper(cfg, np.zeros(3)), Shaper(cfg, np.zeros(3))
    dt = 1 / 4000
    for t0 in (0.0, 0.1):
        target = rng.normal(size=3)
        a.restart(t0, target)
        b.restart(t0, target)
    times = np.arange(401, 1601) * dt
    expected = np.array([a.evaluate(t) for t in times]).transpose(1, 0, 2)
    got = fast_loop.shaped_block(b, times)
    for row in range(3):  # value, rate, second derivative
        np.testing.assert_allclose(got[row], expected[row], rtol=0, atol=1e-15 * np.abs(expected[row]).max())
    np.testing.assert_allclose(b.base, a.base, rtol=1e-15)
    assert len(b.steps_in_progress[0]) == len(a.steps_in_progress[0])


def test_noise_rows_read_the_generator_in_the_generic_order():
    """Two sources sharing one generator, refilled at the same samples (blocks of 256): slices in between."""
    def sources():
        rng = np.random.default_rng(7)
        return [NoiseSource(rng, 2.0, 3), NoiseSource(rng, 0.0, 3), NoiseSource(rng, 5.0, 3, block=100)]

    ref, fast = sources(), sources()
    for chunk in (1, 300, 17, 700):
        rows = [[], [], []]
        for _ in range(chunk):
            for r, s in zip(rows, ref, strict=True):
                r.append(s.sample())
        expected = [np.array(r) for r in rows]
        got = fast_loop.noise_rows(fast, chunk)
        for e, g in zip(expected, got, strict=True):
            np.testing.assert_array_equal(g, e)


def test_boundaries_cover_steps_substeps_and_attitude_samples():
    model, k = small_model()
    cfg = with_(C4, static_feedforward=StaticFeedforwardConfig("incremental", 0.5, substeps=3))
    mirror = MirrorController(cfg, P4.dt_s, np.random.default_rng(0), GROUPS, stiffness_n_per_m=k)
    loop = fast_loop.FusedLoop(ModalEngine(model), mirror, 1000, None, 1e-2)
    # sub-steps of round(2000/3) = 667 samples: updates at 667 and 1334 (not 2001); attitude every 1000 samples
    assert loop.boundaries(0, 2000) == [0, 667, 1000, 1334]
    assert loop.boundaries(2500, 2000) == [0, 500, 667, 1334, 1500]


@pytest.mark.mystran
def test_fused_equals_generic_on_the_coarse_reference_model(tmp_path_factory, coarse_model):
    """Table 2 (4 kHz) with noise and quantization, attitude loop on, the coarse MYSTRAN-built satellite."""
    from activemirror.fem_import.model import load_femodel
    from activemirror.fem_import.reduction.modal import modal_model
    from activemirror.studies.engine import histories

    fe = load_femodel(coarse_model(tmp_path_factory.mktemp("coarse")))
    model = modal_model(fe)
    flex = fe.actuator_flexibility()
    stiffness = np.linalg.inv(0.5 * (flex + flex.T))
    hist = histories.random_shapes(np.random.default_rng(3), fe.actuators.count, 1e-6, 1)
    recs = []
    for fused in (False, True):
        mirror = MirrorController(C4, P4.dt_s, np.random.default_rng(0), fe.actuators.group,
                                  stiffness_n_per_m=stiffness)
        att = AttitudeController(table1().config, table1().dt_s, np.random.default_rng(2))
        engine = ModalEngine(model)
        rec = Recorder(engine.n_actuators, P4.dt_s, hist.step_s, decimate=5, n_los=engine.n_los)
        run_closed_loop(engine, mirror, hist, attitude=att, recorder=rec, progress=False, fused=fused)
        recs.append(rec)
    assert_same(*recs)


def test_sensor_range_count_is_the_same_on_both_paths():
    """Commands of ±6 µm (responses up to ~1.8 µm in these 0.5 s steps) on a sensor ranging ±1 µm: both paths count the same samples beyond the range, from the
    same first time, as the generic path's full-rate history says (runner._RangeMonitor)."""
    model, k = small_model(seed=6)
    cfg = with_(ideal(C4), sensor=dataclasses.replace(C4.sensor, noise_std_m=0.0, bits=None, range_m=1e-6))
    (generic, _), (fused, _) = run_both(model, k, cfg, P4.dt_s, history(0.5, amplitude_m=6e-6), attitude=True)
    beyond = np.abs(generic.history("displacement_m")).max(axis=1) > 1e-6
    assert 0.0 < beyond.mean() < 1.0
    for rec in (generic, fused):
        assert rec.attrs["sensor_range_exceeded"] == pytest.approx(beyond.mean(), abs=1e-15)
        assert rec.attrs["sensor_range_first_s"] == generic.history("time_s")[np.argmax(beyond)]
