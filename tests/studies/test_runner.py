"""Closed loop on a small physical plant whose stiffness is known exactly (K̄_I = K̄)."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table2
from activemirror.errors import UnstableLoopError
from activemirror.fem_import.reduction.modal import ModalModel
from activemirror.fem_import.reduction.signals import Signals
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import Recorder, read_results
from activemirror.studies.engine.runner import CommandHistory, run_closed_loop

N_ACT = 4


def physical_plant(seed=0):
    """Four actuated masses (0.05 kg, a mirror's lumped mass per actuator) on a random SPD spring network
    K ≈ 1e4 N/m (the reference flexibility is ~1e-4 m/N): all modes kept, so the residual D is zero and the
    static flexibility is exactly K⁻¹."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(N_ACT, N_ACT))
    k = 1e4 * (np.eye(N_ACT) + 0.2 * (a @ a.T) / N_ACT)
    m = 0.05 * np.eye(N_ACT)
    w2, x = scipy.linalg.eigh(k, m)  # mass-normalised: xᵀ m x = I
    n_los = 4
    b = np.hstack([x.T, np.zeros((N_ACT, 3))])
    c = np.vstack([x, np.zeros((3 + 6 * n_los, N_ACT))])
    model = ModalModel(omega=np.sqrt(w2), zeta=np.full(N_ACT, 0.005), B=b, C_q=c, D=np.zeros((c.shape[0], b.shape[1])),
                       inputs=Signals(("actuator_force", "attitude_torque"), (N_ACT, 3)),
                       outputs=Signals(("actuator_displacement", "attitude", "los_points"), (N_ACT, 3, 6 * n_los)),
                       mode_numbers=np.arange(1, N_ACT + 1), rigid=np.zeros(N_ACT, bool), cutoff_hz=1e4,
                       residualized=True)
    return model, k


def ideal_config(config):
    """Table 2 (4 kHz) with noise-free, unquantized sensors and actuators."""
    return dataclasses.replace(
        config, sensor=dataclasses.replace(config.sensor, noise_std_m=0.0, bits=None),
        actuator=dataclasses.replace(config.actuator, noise_std_n=0.0, bits=None))


def step_history(amplitude_m=2e-6, n_steps=2):
    pos = np.zeros((n_steps, N_ACT))
    pos[0] = amplitude_m * np.array([1.0, -0.5, 0.8, 0.2])
    pos[1] = -pos[0]
    return CommandHistory(step_s=0.5, positions_m=pos, attitude_rad=np.zeros((n_steps, 3)), name="step")


def test_ideal_loop_with_true_stiffness_settles_within_200_nm(tmp_path):
    model, k = physical_plant()
    preset = table2(4000)
    mirror = MirrorController(ideal_config(preset.config), preset.dt_s, np.random.default_rng(1),
                              groups=np.ones(N_ACT, int), stiffness_n_per_m=k, group_masses_kg=(1.8, 1.25))
    rec = Recorder(N_ACT, preset.dt_s, 0.5, decimate=8, path=tmp_path / "run.h5", attrs={"seed": 1})
    run_closed_loop(ModalEngine(model), mirror, step_history(), recorder=rec, progress=False)
    # study §11: ±200 nm at the end of every command step
    assert np.all(rec.step_metric("max_error_settled_m") < 200e-9)
    assert np.all(rec.step_metric("settle_fraction") < 0.8)
    data = read_results(tmp_path / "run.h5")
    assert data["attrs"]["complete"] and data["attrs"]["completed_steps"] == 2
    np.testing.assert_allclose(data["steps"]["max_error_settled_m"], rec.step_metric("max_error_settled_m"))
    # the steady force is the static feedforward K̄ p (eq. (56)): check at the end of step 1
    final_force = data["history"]["force_n"][999 // 8]
    np.testing.assert_allclose(final_force, k @ step_history().positions_m[0], rtol=2e-2)


def test_unstable_gains_stop_early_and_keep_the_finished_steps(tmp_path):
    model, k = physical_plant()
    preset = table2(4000)
    cfg = ideal_config(preset.config)
    cfg = dataclasses.replace(cfg, pd2=dataclasses.replace(cfg.pd2, kp_n_per_m=2e6),
                              actuator=dataclasses.replace(cfg.actuator, saturation_n=None))
    mirror = MirrorController(cfg, preset.dt_s, np.random.default_rng(1), groups=np.ones(N_ACT, int),
                              stiffness_n_per_m=k, group_masses_kg=(1.8, 1.25))
    rec = Recorder(N_ACT, preset.dt_s, 0.5, path=tmp_path / "bad.h5")
    with pytest.raises(UnstableLoopError, match="diverged.*K_P = 2000000"):
        run_closed_loop(ModalEngine(model), mirror, step_history(n_steps=3), recorder=rec, progress=False)
    # it diverges within the first step: no step finished, so neither a result nor an empty partial file is left
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_samples_beyond_the_sensor_range_are_counted_and_stored(tmp_path):
    """A ±0.6 mm step on a ±0.5 mm sensor (Table 2 range, read from SensorConfig.range_m, no new constant): the loop
    does not diverge (< DIVERGENCE_M) and is no error, but the runner counts the samples beyond the range. The count
    is checked against the full-rate stored history (decimate 1), a second computation from the recorded data; a
    run inside the range counts none."""
    from activemirror.studies.engine.metrics import run_metrics

    model, k = physical_plant()
    preset = table2(4000)
    cfg = ideal_config(preset.config)
    cfg = dataclasses.replace(cfg, actuator=dataclasses.replace(cfg.actuator, saturation_n=None))
    assert cfg.sensor.range_m == 5e-4
    for amplitude, name in ((6e-4, "far"), (2e-6, "near")):
        mirror = MirrorController(cfg, preset.dt_s, np.random.default_rng(1), groups=np.ones(N_ACT, int),
                                  stiffness_n_per_m=k, group_masses_kg=(1.8, 1.25))
        rec = Recorder(N_ACT, preset.dt_s, 0.5, path=tmp_path / f"{name}.h5")
        run_closed_loop(ModalEngine(model), mirror, step_history(amplitude_m=amplitude), recorder=rec, progress=False)
        data = read_results(tmp_path / f"{name}.h5")
        disp, t = data["history"]["displacement_m"], data["history"]["time_s"]
        beyond = np.abs(disp).max(axis=1) > 5e-4
        metrics = run_metrics(data)
        assert data["attrs"]["sensor_range_m"] == 5e-4
        assert metrics["sensor_range_exceeded"] == pytest.approx(beyond.mean(), abs=1e-15)
        assert data["attrs"]["max_abs_displacement_m"] == pytest.approx(np.abs(disp).max(), rel=1e-15)
        if name == "far":
            assert 0.3 < beyond.mean() < 1.0 and metrics["sensor_range_first_s"] == t[np.argmax(beyond)]
        else:
            assert metrics["sensor_range_exceeded"] == 0.0 and np.isnan(metrics["sensor_range_first_s"])
