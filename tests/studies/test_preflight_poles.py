"""The closed-loop pole check before a run (studies.setup.preflight.loop_stability): it warns on an unstable
and on a nearly unstable loop, is quiet on a stable one, residualizes the highest modes of a loop too large to
solve at once, and keeps its poles in the model folder's cache.

Plant: one 300 Hz mode (ζ = 0.005) seen by one actuator, the 10 kHz preset's filters with the Table 2 4 kHz gains
× s. Reference poles: control.analysis.closed_loop_eigenvalues on the same ModalPlant built directly (not through
the modal model's actuator rows), and the eigenvalues of the one-mode loop at s = 2.5 above 1 as found by the
campaign's stability search (tests/studies/test_noise_substeps)."""

import importlib
import math
from dataclasses import replace

import numpy as np
import pytest

from activemirror.control.analysis import ModalPlant, closed_loop_eigenvalues, scale_pd2
from activemirror.control.mirror import MirrorController
from activemirror.control.presets import mirror_preset, table2
from activemirror.fem_import.reduction.modal import ModalModel
from activemirror.fem_import.reduction.signals import Signals
from activemirror.studies.engine.feasibility import STABILITY_CACHE, loop_spectral_radius
from activemirror.studies.setup.preflight import loop_stability

FEASIBILITY = importlib.import_module("activemirror.studies.engine.feasibility")  # the package exports a function
XI, X = 0.005, 3.0


def modal(freqs_hz, rows):
    """A collocated ModalModel of elastic modes ``freqs_hz`` with actuator rows ``rows`` (n_a, n_m)."""
    w = 2 * np.pi * np.asarray(freqs_hz, float)
    x = np.atleast_2d(np.asarray(rows, float))
    n_a, n_m = x.shape
    c = np.zeros((n_a + 3, n_m))
    c[:n_a] = x
    b = np.zeros((n_m, n_a + 3))
    b[:, :n_a] = x.T
    return ModalModel(omega=w, zeta=np.full(n_m, XI), B=b, C_q=c, D=np.zeros((n_a + 3, n_a + 3)),
                      inputs=Signals(("actuator_force", "attitude_torque"), (n_a, 3)),
                      outputs=Signals(("actuator_displacement", "attitude"), (n_a, 3)),
                      mode_numbers=np.arange(n_m), rigid=np.zeros(n_m, bool), cutoff_hz=1000.0, residualized=True)


def mirror(scale, n_a=1):
    cfg = mirror_preset(10000).config
    base = table2(4000).config.pd2
    cfg = scale_pd2(replace(cfg, pd2=replace(cfg.pd2, kp_n_per_m=base.kp_n_per_m, kda_n_s_per_m=base.kda_n_s_per_m,
                                             kd2a_n_s2_per_m=base.kd2a_n_s2_per_m)), scale)
    return MirrorController(cfg, 1e-4, np.random.default_rng(0), np.zeros(n_a, int),
                            stiffness_n_per_m=np.eye(n_a) * (2 * np.pi * 300.0 / X) ** 2)


def reference(scale):
    plant = ModalPlant(np.array([2 * np.pi * 300.0]), np.array([XI]), np.array([[X]]), np.zeros((1, 1)))
    return closed_loop_eigenvalues(plant, mirror(scale).config, 1e-4)


def warnings(caplog):
    return [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]


def test_an_unstable_loop_is_warned_naming_its_pole_and_what_to_try(caplog, tmp_path):
    z = reference(2.5)
    with caplog.at_level("INFO"):
        radius = loop_stability(None, None, mirror(2.5), "toy", modal([300.0], [[X]]), cache=tmp_path / STABILITY_CACHE)
    assert radius == pytest.approx(np.abs(z).max(), rel=1e-12) and radius > 1.0
    (w,) = warnings(caplog)
    worst = z[np.argmax(np.abs(z))]
    assert "unstable on this model" in w and f"|z| = {radius:.6f}" in w
    assert f"at {abs(np.angle(worst)) / (2 * np.pi * 1e-4):.1f} Hz" in w
    assert "activemirror tune-gains" in w and "controller.control_hz, now 10000 Hz" in w


def test_a_loop_that_takes_the_damping_out_is_warned_as_nearly_unstable(caplog):
    z = reference(1.6)  # stable, but its 309 Hz pole keeps ζ ≈ 0.0006 of the mode's 0.005
    s = np.log(z[np.abs(z.imag) > 0]) / 1e-4
    zeta = float((-s.real / np.abs(s)).min())
    assert np.abs(z).max() < 1.0 and zeta < 0.5 * XI
    with caplog.at_level("INFO"):
        radius = loop_stability(None, None, mirror(1.6), "toy", modal([300.0], [[X]]))
    (w,) = warnings(caplog)
    assert radius < 1.0 and "nearly unstable" in w and f"damping ratio of {zeta:.3g}" in w


def test_a_well_damped_loop_is_quiet(caplog):
    with caplog.at_level("INFO"):
        radius = loop_stability(None, None, mirror(1.0), "toy", modal([20.0], [[X]]))
    assert radius < 1.0 and not warnings(caplog)
    assert any("mirror loop stable" in r.getMessage() for r in caplog.records)


def test_a_loop_too_large_is_solved_with_its_highest_modes_residualized(tmp_path, monkeypatch):
    freqs = [20.0, 40.0, 300.0, 600.0]
    rows = [[X, 0.5, 0.2, 0.1], [0.3, X, 0.1, 0.2]]
    m = mirror(1.0, n_a=2)
    poles = loop_spectral_radius(modal(freqs, rows), m, max_states=8 * 2 + 2 * 2)
    assert poles.n_modes == 2 and poles.residualized == 2 and poles.cutoff_hz == pytest.approx(40.0)
    # reference: the two low modes with the two high ones as static flexibility D = Σ x xᵀ/ω² (eq. (26))
    x = np.array(rows)
    w = 2 * np.pi * np.array(freqs)
    d = (x[:, 2:] / w[2:] ** 2) @ x[:, 2:].T
    z = closed_loop_eigenvalues(ModalPlant(w[:2], np.full(2, XI), x[:, :2], d), m.config, 1e-4)
    assert poles.radius == pytest.approx(np.abs(z).max(), rel=1e-12)
    assert loop_spectral_radius(modal(freqs, rows), m, max_states=8 * 2 - 1) is None
    assert math.isfinite(loop_spectral_radius(modal(freqs, rows), m).radius)  # every mode fits by default


def test_the_poles_are_cached_in_the_model_folder_and_a_changed_input_is_solved_again(tmp_path, monkeypatch):
    cache = tmp_path / STABILITY_CACHE
    first = loop_spectral_radius(modal([300.0], [[X]]), mirror(1.0), cache=cache)
    calls = []

    def counted(*args, **kwargs):
        calls.append(1)
        return closed_loop_eigenvalues(*args, **kwargs)

    monkeypatch.setattr(FEASIBILITY, "closed_loop_eigenvalues", counted)
    assert loop_spectral_radius(modal([300.0], [[X]]), mirror(1.0), cache=cache) == first and not calls
    loop_spectral_radius(modal([301.0], [[X]]), mirror(1.0), cache=cache)  # another model
    loop_spectral_radius(modal([300.0], [[X]]), mirror(1.1), cache=cache)  # other gains
    assert len(calls) == 2
