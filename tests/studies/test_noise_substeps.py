"""The Fig. 40 operating loop's gains (studies.noise_substeps): the stability search on a one-mode model whose
preset gains are unstable at 10 kHz, its cache, the options' validation, and how the campaign reports a loop found
unstable before its run.

Reference values: the grid and the pass rule of control.analysis.stable_gain_scale (tested there against a closed
form and Jury's test); here the spectral radii come from control.analysis.spectral_radius on the same one-mode
plant, built directly as a ModalPlant (not through studies.control_limit.actuator_modal_plant)."""

import importlib
import json
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from activemirror.control.analysis import ModalPlant, closed_loop_eigenvalues, scale_pd2, spectral_radius
from activemirror.control.presets import mirror_preset, table2
from activemirror.errors import ConfigError
from activemirror.fem_import.reduction.modal import ModalModel
from activemirror.fem_import.reduction.signals import Signals
from activemirror.studies.campaign import noise_substeps
from activemirror.studies.campaign.noise_substeps import OperatingLoop, loop_stability

FEASIBILITY = importlib.import_module("activemirror.studies.engine.feasibility")  # the package exports a function
F_HZ, XI, X = 300.0, 0.005, 3.0  # one 300 Hz mode seen by one actuator: 10 kHz × 2.5 gains unstable, × 1.28 not


def one_mode_model():
    w = np.array([2 * np.pi * F_HZ])
    b = np.array([[X, 0.0, 0.0, 0.0]])
    c = np.zeros((1 + 3 + 24, 1))
    c[0, 0] = X
    return ModalModel(omega=w, zeta=np.array([XI]), B=b, C_q=c, D=np.zeros((28, 4)),
                      inputs=Signals(("actuator_force", "attitude_torque"), (1, 3)),
                      outputs=Signals(("actuator_displacement", "attitude", "los_points"), (1, 3, 24)),
                      mode_numbers=np.arange(1), rigid=np.zeros(1, bool), cutoff_hz=1000.0, residualized=True)


def _radius(scale):
    """max |z| of the 10 kHz preset's loop with the 4 kHz Table 2 gains × scale, on the one-mode plant."""
    cfg = mirror_preset(10000).config
    base = table2(4000).config.pd2
    cfg = scale_pd2(replace(cfg, pd2=replace(cfg.pd2, kp_n_per_m=base.kp_n_per_m, kda_n_s_per_m=base.kda_n_s_per_m,
                                             kd2a_n_s2_per_m=base.kd2a_n_s2_per_m)), scale)
    plant = ModalPlant(np.array([2 * np.pi * F_HZ]), np.array([XI]), np.array([[X]]), np.zeros((1, 1)))
    return spectral_radius(plant, cfg, 1e-4)[0]


def test_stability_gains_are_the_largest_grid_scale_stable_with_the_margin(tmp_path):
    radii = {s: _radius(s) for s in (2.5, 2.0, 1.6, 1.28)}
    assert radii[2.5] > 1 and radii[2.0] > 1 and radii[1.6] < 1 and radii[1.28] < 1  # the case the search is for
    cache = tmp_path / "stability_cache.json"
    st, (dt, cfg) = loop_stability(one_mode_model(), OperatingLoop(), 0.5, cache=cache)
    # 2.5 fails; 2.0 fails (its ×1.25 point is 2.5); 1.6 fails the margin (2.0); 1.28 passes with 1.6
    assert st.scale == pytest.approx(1.28) and st.stable and st.margin_met and dt == 1e-4
    assert [round(t[0], 6) for t in st.tried] == [2.5, 1.6, 2.0, 1.28]
    assert st.spectral_radius == pytest.approx(radii[1.28], rel=1e-12)
    assert st.margin_radius == pytest.approx(radii[1.6], rel=1e-12)
    # what runs: the 4 kHz gains × s, the 10 kHz preset's filters and feedforward, the loop's sub-steps
    assert (cfg.pd2.kp_n_per_m, cfg.pd2.kda_n_s_per_m, cfg.pd2.kd2a_n_s2_per_m) == pytest.approx(
        (1280.0, 15.36, 0.001024))
    assert cfg.sensor.filter_hz == 500.0 and cfg.dynamic_feedforward == mirror_preset(10000).config.dynamic_feedforward
    assert cfg.static_feedforward.substeps == 3
    assert st.describe().startswith("stable: max|z| = ") and "1.28 × Table 2 at 4 kHz" in st.describe()
    assert len(json.loads(cache.read_text())) == 4


def test_the_eigenvalue_cache_is_read_back(tmp_path, monkeypatch):
    cache = tmp_path / "c.json"
    first, _ = loop_stability(one_mode_model(), OperatingLoop(), 0.5, cache=cache)

    def fail(*args, **kwargs):
        raise AssertionError("recomputed despite the cache")

    monkeypatch.setattr(FEASIBILITY, "closed_loop_eigenvalues", fail)
    again, _ = loop_stability(one_mode_model(), OperatingLoop(substeps=1), 0.5, cache=cache)  # sub-steps: same poles
    assert again.scale == first.scale and again.spectral_radius == first.spectral_radius
    monkeypatch.undo()
    calls = []

    def counted(*args, **kwargs):
        calls.append(1)
        return closed_loop_eigenvalues(*args, **kwargs)

    monkeypatch.setattr(FEASIBILITY, "closed_loop_eigenvalues", counted)
    other = one_mode_model()
    other = replace(other, omega=other.omega * 1.01)  # another model: its loops are solved afresh
    loop_stability(other, OperatingLoop(), 0.5, cache=cache)
    assert calls and len(json.loads(cache.read_text())) == 4 + len(calls)


def test_the_campaign_keeps_the_stability_search_in_the_model_folder(tmp_path, monkeypatch):
    """noise_study_at's default cache is the model folder's stability_cache.json: a second campaign into another
    output folder reuses it."""
    model = tmp_path / "model"
    model.mkdir()
    setup = SimpleNamespace(modal=one_mode_model(), fe=SimpleNamespace(actuators=SimpleNamespace(count=1)))
    monkeypatch.setattr(noise_substeps, "load_setup", lambda *a: setup)
    monkeypatch.setattr(noise_substeps, "run_noise_study", lambda *a: (_ for _ in ()).throw(RuntimeError("stop")))
    opts = SimpleNamespace(identify=SimpleNamespace(residualized=True, cutoff_hz=None, seed=1),
                           precision_amplitude_m=1e-6, precision_steps=2)
    with pytest.raises(RuntimeError, match="stop"):
        noise_substeps.noise_study_at(model / "femodel.h5", tmp_path / "out1", opts, OperatingLoop())
    cached = json.loads((model / "stability_cache.json").read_text())
    assert len(cached) == 4 and not (tmp_path / "out1" / "stability_cache.json").exists()

    def fail(*args, **kwargs):
        raise AssertionError("recomputed despite the model folder's cache")

    monkeypatch.setattr(FEASIBILITY, "closed_loop_eigenvalues", fail)
    with pytest.raises(RuntimeError, match="stop"):
        noise_substeps.noise_study_at(model / "femodel.h5", tmp_path / "out2", opts, OperatingLoop())


def test_preset_gains_unstable_are_reported_as_unstable(tmp_path):
    st, (_, cfg) = loop_stability(one_mode_model(), OperatingLoop(gains="preset"), 0.5, cache=None)
    assert cfg.pd2.kp_n_per_m == 2500.0 and st.scale == 2.5 and not st.stable and not st.margin_met
    assert st.spectral_radius == pytest.approx(_radius(2.5), rel=1e-12)
    assert st.describe().startswith(f"unstable: max|z| = {st.spectral_radius:.6g} at ")
    data = st.to_json()
    assert data["stable"] is False and data["margin_radius"] is None and data["describe"] == st.describe()


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"gains": "fast"}, "gains = 'fast'; allowed: 'stability'"),
    ({"gain_margin": 0.5}, "gain_margin = 0.5 must be in"),
    ({"stability_cutoff_hz": -1.0}, "stability_cutoff_hz = -1.0 Hz must be > 0"),
    ({"control_hz": 2800.0}, "needs control_hz >= 4000 Hz"),
    ({"substeps": 0}, "substeps = 0"),
])
def test_operating_loop_options_are_validated_naming_the_key(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        OperatingLoop(**kwargs)


def test_campaign_reports_a_loop_unstable_before_its_run(tmp_path, monkeypatch):
    """noise_study_at found the loop unstable (returns no Fig. 40 result): every level is 'unstable', not a
    precision, its error line gives max|z| and the pole, and the checks have no value."""
    from activemirror.studies.campaign.cases import run_noise_file

    st, _ = loop_stability(one_mode_model(), OperatingLoop(gains="preset"), 0.5)
    summary = {"max_settled_error_m": 3e-7, "max_force_n": 1.0, "max_settled_error_per_step_m": [3e-7],
               "frobenius_pct": 0.1, "diagonal_max_abs_pct": 0.2, "eq68_floor_m": 1e-8, "sigma_p_m": 3e-8,
               "sigma_f_n": 1e-5}
    fig39 = SimpleNamespace(levels=[SimpleNamespace(level=n, max_error_m=3e-7, summary=lambda: summary)
                                    for n in (0, 3)])
    monkeypatch.setattr(noise_substeps, "noise_study_at", lambda *a, **k: (None, fig39, st))
    path = tmp_path / "fig40.yaml"
    path.write_text("kind: identification_noise\nname: f40\noptions: {levels: [0, 3], control_hz: 10000, substeps: 3, "
                    "gains: preset}\nchecks:\n  - {claim: c, source: s, variant: level_3, metric: max_error_end_nm, "
                    "max: 200}\n")
    (tmp_path / "m").mkdir()
    out = run_noise_file(path, tmp_path, models={}, model_dir=tmp_path, model_path=str(tmp_path / "m" / "femodel.h5"))
    assert [c.status for c in out.cases] == ["unstable", "unstable"]
    assert out.cases[1].error.startswith("Fig. 40 loop at 10000 Hz, 3 sub-steps: unstable: max|z| = 1.0005")
    assert out.cases[1].metrics["loop_spectral_radius"] == st.spectral_radius
    assert out.cases[1].metrics["fig39_error_end_nm"] == pytest.approx(300.0)
    assert "max_error_end_nm" not in out.cases[1].metrics and out.checks[0][1:] == (None, None, None)
    saved = json.loads((tmp_path / "f40" / "outcome.json").read_text())
    assert saved["cases"][0]["status"] == "unstable" and "unstable: max|z|" in saved["cases"][0]["notes"]


def test_campaign_rejects_a_bad_loop_option_naming_it(tmp_path):
    from activemirror.studies.campaign.cases import run_noise_file

    path = tmp_path / "bad.yaml"
    path.write_text("kind: identification_noise\nname: b\noptions: {levels: [0], control_hz: 10000, gains: fast}\n")
    with pytest.raises(ConfigError, match="options: noise study: gains = 'fast'"):
        run_noise_file(path, tmp_path, models={}, model_dir=tmp_path)
