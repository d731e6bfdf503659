"""The control-frequency limit what-if (study §7: 2800 Hz at 2 Hz command steps, 1600 Hz at 1 Hz) on the
coarse reference model: the bisection's lower bracket agrees with the eigenvalue stability analysis and with a
simulation there, and the frequency found meets ±200 nm while one grid step below fails, both re-run through the
ordinary study runner (``run_study``: its own results file and summary row)."""

import json

import numpy as np
import pytest

from activemirror.control.analysis import closed_loop_eigenvalues, stability_margin
from activemirror.errors import ConfigError
from activemirror.studies.design.control_limit import (
    LimitSettings,
    actuator_modal_plant,
    control_limit,
    evaluate,
    mirror_config_at,
    trial_steps,
    write_control_limit,
)
from activemirror.studies.setup.config import apply_overrides, study_from_dict

STUDY = {"name": "limit", "model": {"preset": "coarse"}, "output": {"decimate": 40},
         "history": {"kind": "step", "amplitude_m": 1.0e-6, "steps": 2}}
#: 40 Hz grid from 200 to 1000 Hz; three stability-scan frequencies (each a 1748-state eigenvalue problem)
SETTINGS = LimitSettings(command_hz=(2.0,), f_max_hz=1000.0, f_min_hz=200.0, resolution_hz=40.0, stability_grid=3)


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    from activemirror.fem_import.model import load_femodel
    from activemirror.fem_import.reduction.modal import modal_model
    from activemirror.fem_import.reference import build_reference_model

    path = build_reference_model("coarse", out_dir=tmp_path_factory.mktemp("coarse"), figures=False)
    fe = load_femodel(path)
    return fe, modal_model(fe)


@pytest.fixture(scope="module")
def limit(coarse):
    fe, model = coarse
    return control_limit(study_from_dict(STUDY), fe, model, 2.0, SETTINGS)


@pytest.mark.mystran
@pytest.mark.slow
def test_lower_bracket_agrees_with_the_stability_analysis(coarse, limit):
    fe, model = coarse
    study = study_from_dict(STUDY)
    plant = actuator_modal_plant(model)
    assert plant.n_modes == model.n_modes - 3  # the three attitude rotations move no actuator
    assert limit.unstable_hz is not None and limit.unstable_hz < limit.stable_from_hz <= limit.unstable_hz + 80.0

    def margin(f):
        return stability_margin(closed_loop_eigenvalues(plant, mirror_config_at(study, fe, f, 0.5), 1.0 / f))

    # the guide's answer, re-checked on the eigenvalues: stable at its limit, unstable at the bracket's lower end
    assert margin(limit.stable_from_hz) > 0.0 > margin(limit.unstable_hz)
    # and in the time domain: at the unstable end the simulated loop misses ±200 nm (or diverges)
    trial = evaluate(study, fe, model, limit.unstable_hz, 2.0)
    assert not trial.meets and trial.error_m > 200e-9
    assert [t.source for t in limit.trials].count("stability analysis") == 1


@pytest.mark.mystran
@pytest.mark.slow
def test_found_frequency_meets_and_one_step_below_fails(coarse, limit, tmp_path):
    from activemirror.studies.setup.study import run_study

    fe, _ = coarse
    assert limit.limit_hz is not None and limit.below_hz == limit.limit_hz - SETTINGS.resolution_hz
    assert limit.unstable_hz <= limit.below_hz < limit.limit_hz <= SETTINGS.f_max_hz
    rows = {}
    steps = trial_steps(study_from_dict(STUDY), 2.0, SETTINGS)  # 8 s by default: 16 steps at 2 Hz
    assert steps == 16 and all(t.steps == steps for t in limit.trials if t.source == "simulation")
    for f in (limit.limit_hz, limit.below_hz):
        cfg = apply_overrides(study_from_dict(STUDY), {"controller.control_hz": int(f), "name": f"limit_{f:g}",
                                                       "history.steps": steps})
        rows[f] = run_study(cfg, tmp_path, fe=fe, progress=False)
    assert rows[limit.limit_hz]["meets ±200 nm"] is True
    assert rows[limit.below_hz]["meets ±200 nm"] is False
    by_f = {t.control_hz: t for t in limit.trials}
    for f, row in rows.items():  # the bisection's own numbers are those of the study runner
        assert row["max end-of-step error [nm]"] == pytest.approx(by_f[f].error_m * 1e9, rel=1e-9)
    # the trials bracket the answer monotonically: every trial above the limit meets, every one below fails
    assert all(t.meets == (t.control_hz >= limit.limit_hz) for t in limit.trials)
    paths = write_control_limit((limit,), study_from_dict(STUDY), SETTINGS, tmp_path / "out")
    data = json.loads(paths["json"].read_text())
    assert data["results"][0]["limit_hz"] == limit.limit_hz and paths["png"].stat().st_size > 0
    assert "| 2 | " in paths["md"].read_text()
    assert any(t["error_m"] is None for t in data["results"][0]["trials"])  # the unstable end: strict JSON


@pytest.mark.mystran
@pytest.mark.slow
def test_cli_writes_the_result_and_settings_are_checked(tmp_path, capsys):
    """``activemirror control-limit``: with the stability scan stable on its whole (two-point) grid the lower
    bracket is f_min, simulated. Coarse model, 1 Hz command steps, 8 steps (8 s, ``min_duration_s``): 280 Hz is
    stable (discrete-pole margin +1.9e-4) but misses ±200 nm (280 nm; 266 nm over 4 s), 320 Hz meets (190 nm,
    the same over 4 s); 240 Hz is already
    unstable (margin -1.9e-5), so 280 Hz is the lowest stable grid point of a 40 Hz grid."""
    import yaml

    from activemirror.cli import main

    study = tmp_path / "s.yaml"
    study.write_text(yaml.safe_dump(STUDY))
    out = tmp_path / "out"
    assert main(["control-limit", str(study), "--command-hz", "1", "--f-min", "280", "--f-max", "1000",
                 "--resolution", "40", "--stability-grid", "2", "--model-dir", str(tmp_path / "models"),
                 "--out", str(out)]) == 0
    assert "| 1 | 320 | 280 |" in capsys.readouterr().out
    data = json.loads((out / "control_limit.json").read_text())
    (r,) = data["results"]
    assert (r["limit_hz"], r["below_hz"], r["unstable_hz"], r["stable_from_hz"]) == (320.0, 280.0, None, 280.0)
    assert all(t["steps"] == 8 and t["source"] == "simulation" for t in r["trials"])  # 8 s at 1 Hz, none skipped
    errors = {t["control_hz"]: t["error_m"] for t in r["trials"]}
    assert errors[280.0] > 200e-9 >= errors[320.0]
    assert (out / "control_limit.png").is_file() and (out / "control_limit.md").is_file()
    assert main(["control-limit", str(tmp_path / "x.yaml"), "--out", str(tmp_path)]) != 0  # one clear error
    with pytest.raises(ConfigError, match="resolution_hz"):
        LimitSettings(resolution_hz=0.0)
    with pytest.raises(ConfigError, match="f_min_hz < f_max_hz"):
        LimitSettings(f_min_hz=500.0, f_max_hz=400.0)
    with pytest.raises(ConfigError, match="command"):
        LimitSettings(command_hz=())


def test_actuator_plant_leaves_out_unseen_modes_and_residualizes_above_a_cutoff():
    """The mirror loop's view of a modal model: the attitude rotations (no actuator row) are left out; with a
    cutoff the modes above it enter D statically, so the static flexibility X ω⁻² Xᵀ + D (eq. (26)) is unchanged."""
    from activemirror.fem_import.reduction.modal import ModalModel
    from activemirror.fem_import.reduction.signals import Signals

    rng = np.random.default_rng(2)
    n_a, n_m = 5, 20
    omega = np.r_[np.zeros(3), np.sort(rng.uniform(2 * np.pi * 5, 2 * np.pi * 900, n_m - 3))]
    x = rng.normal(scale=0.3, size=(n_a, n_m))
    x[:, :3] = 0.0
    r = rng.normal(scale=3e-4, size=(n_a, n_a))
    d = np.zeros((n_a + 3 + 24, n_a + 3))
    d[:n_a, :n_a] = r @ r.T
    model = ModalModel(omega=omega, zeta=np.full(n_m, 0.005), B=np.hstack([x.T, np.eye(n_m, 3)]),
                       C_q=np.vstack([x, np.eye(3, n_m), np.zeros((24, n_m))]), D=d,
                       inputs=Signals(("actuator_force", "attitude_torque"), (n_a, 3)),
                       outputs=Signals(("actuator_displacement", "attitude", "los_points"), (n_a, 3, 24)),
                       mode_numbers=np.arange(n_m), rigid=omega == 0, cutoff_hz=1000.0, residualized=True)
    full = actuator_modal_plant(model)
    assert full.n_modes == model.n_modes - 3 and np.all(full.omega_rad_s > 0)
    cut = actuator_modal_plant(model, cutoff_hz=300.0)
    assert 0 < cut.n_modes < full.n_modes and np.all(cut.omega_rad_s <= 2 * np.pi * 300.0)

    def flexibility(p):
        return (p.mode_shapes / p.omega_rad_s**2) @ p.mode_shapes.T + p.residual_flexibility_m_per_n

    np.testing.assert_allclose(flexibility(cut), flexibility(full), rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(full.residual_flexibility_m_per_n, r @ r.T)  # the model's own D, unchanged
    with pytest.raises(ConfigError, match="stability_cutoff_hz"):
        LimitSettings(stability_cutoff_hz=0.0)


def test_trials_last_at_least_the_minimum_duration():
    """Each trial covers ``min_duration_s`` (default 8 s) of command steps, so that a slowly diverging loop shows
    it (standard model, 1600 Hz, 2 Hz steps: 58 / 100 / 116 / 148 / 215 / 362 nm over the first six steps; 1880 Hz:
    52-132 nm for ten steps, then 185 ... 1294 nm by the 16th)."""
    study = study_from_dict(STUDY)  # two 0.5 s steps
    assert trial_steps(study, 2.0, LimitSettings()) == 16 and trial_steps(study, 1.0, LimitSettings()) == 8
    assert trial_steps(study, 2.0, LimitSettings(min_duration_s=None)) == 2
    assert trial_steps(study, 2.0, LimitSettings(steps=20)) == 20  # more steps than the minimum are kept
    assert trial_steps(study, 2.0, LimitSettings(steps=12)) == 16  # fewer are raised to 8 s
    assert trial_steps(study, 0.3, LimitSettings(min_duration_s=1.0)) == 2  # ceil(0.3) = 1 < the study's 2
    assert trial_steps(study, 3.0, LimitSettings(min_duration_s=1.0)) == 3
    with pytest.raises(ConfigError, match="min_duration_s"):
        LimitSettings(min_duration_s=0.0)


def test_a_limit_below_the_stability_guide_is_flagged():
    """A limit below the guide's stability limit gets a caution line in the table (module docstring, step 4;
    standard model, 300 Hz cut-off: guide 2042 Hz, 8 s trials met at 2000 Hz, whose settled error passed 200 nm
    after 16 s); a limit at or above it gets none."""
    from activemirror.studies.design.control_limit import LimitResult, Trial, _table

    study, settings = study_from_dict(STUDY), LimitSettings()
    trials = (Trial(2000.0, 134.6e-9, True, "simulation", 0.0, 16), Trial(1960.0, 272.9e-9, False, "simulation", 0.0, 16))
    below = LimitResult(2.0, 2000.0, 1960.0, 2042.4, None, trials)
    assert "**Caution (2 Hz steps):** the limit 2000 Hz is below the stability guide's 2042 Hz: its 16-step" in \
        _table((below,), study, settings)
    above = LimitResult(2.0, 2080.0, 2040.0, 2042.4, 2040.0, trials)
    assert "Caution" not in _table((above,), study, settings)


def test_cli_min_duration_reaches_the_settings_and_is_checked(tmp_path, monkeypatch, capsys):
    """``--min-duration S`` sets ``LimitSettings.min_duration_s`` (0: None, the study's steps only); a negative
    value is refused with the setting's name; left out, the default (8 s) stays. The search itself is replaced
    here (its results are checked in test_cli_writes_the_result_and_settings_are_checked)."""
    import yaml

    import activemirror.studies.design.control_limit as cl
    import activemirror.studies.setup.study as st
    from activemirror.cli import main

    seen = []
    md = tmp_path / "control_limit.md"
    md.write_text("table\n")
    monkeypatch.setattr(st, "load_model", lambda *a, **k: None)
    monkeypatch.setattr(cl, "run_control_limit", lambda cfg, fe, settings: seen.append(settings) or [])
    monkeypatch.setattr(cl, "write_control_limit", lambda *a, **k: {"md": md})
    study = tmp_path / "s.yaml"
    study.write_text(yaml.safe_dump(STUDY))
    base = ["control-limit", str(study), "--out", str(tmp_path / "out")]
    for extra, expected in (([], LimitSettings().min_duration_s), (["--min-duration", "12"], 12.0),
                            (["--min-duration", "0"], None)):
        assert main(base + extra) == 0
        assert seen[-1].min_duration_s == expected
    assert LimitSettings().min_duration_s == 8.0
    capsys.readouterr()
    assert main(base + ["--min-duration", "-1"]) != 0
    assert "min_duration_s" in capsys.readouterr().err
