"""Robustness sweep of the mirror loop against closed forms on small plants.

* The needed damping of sampled P control of one mode is the damping at which the closed-form critical gain
  (tests/control/conftest.py) equals the gain, within the bisection's tolerance.
* A band that holds every mode gives the same loop as the damping of every mode; the nominal point is the
  loop's own spectral radius.
* A uniform identification error ``ε`` gives the sub-step radius ``|ε| max λ/(λ + K_P)`` of eq. (68).
* The points evaluated on a Dask ``LocalCluster`` of two processes are the serial ones, in the same order.
"""


import numpy as np
import pytest
import scipy.optimize

from activemirror.control.analysis import ModalPlant, closed_loop_eigenvalues
from activemirror.control.presets import table2
from activemirror.studies.design.robustness import (
    RobustnessSettings,
    evaluate,
    needed_damping,
    run_robustness,
    write_robustness,
)


def test_needed_damping_of_sampled_p_control_is_the_closed_form(sampled_single_mode, ideal_p_config):
    f_hz, x, rate, kp = 20.0, 1.0, 1000.0, 5000.0
    xi_star = scipy.optimize.brentq(lambda xi: sampled_single_mode(f_hz, xi, x, rate).k_crit - kp, 1e-6, 0.2)
    ref = sampled_single_mode(f_hz, 0.01, x, rate)
    cfg = ideal_p_config(kp)

    def stable(xi):
        plant = ModalPlant(np.array([ref.omega]), np.array([xi]), np.array([[x]]))
        return np.abs(closed_loop_eigenvalues(plant, cfg, ref.h)).max() < 1.0

    got = needed_damping(stable, 1e-6, 0.2, rel_tol=0.01)
    assert xi_star <= got <= xi_star * 1.01


def _plant():
    rng = np.random.default_rng(4)
    w = 2 * np.pi * np.array([6.0, 6.2, 40.0, 300.0])
    return ModalPlant(w, np.full(4, 0.005), rng.normal(size=(3, 4)), 1e-5 * np.eye(3))


def test_families_are_consistent_and_the_substep_radius_is_the_closed_form(tmp_path):
    plant, cfg, dt = _plant(), table2(4000).config, 1 / 4000
    k = np.array([[3.0, -1.0, 0.0], [-1.0, 3.0, -1.0], [0.0, -1.0, 3.0]]) * 100.0
    s = RobustnessSettings(damping=(1e-3,), bands=(("all", 0.0, 1e4), ("hinge", 5.0, 7.0)), band_damping=(1e-3,),
                           band_scale=(1.0,), delay_fraction=(0.5,), identification_error=(-0.3, 0.2))
    pts = {(p.family, p.value): p for p in evaluate(plant, cfg, dt, k, s)}
    z = closed_loop_eigenvalues(plant, cfg, dt)
    nominal = next(p for p in pts.values() if p.family == "nominal")
    assert nominal.spectral_radius == pytest.approx(np.abs(z).max(), rel=1e-14)
    assert pts[("damping, all band", 1e-3)].spectral_radius == pts[("damping, every mode", 1e-3)].spectral_radius
    assert pts[("frequency scale, hinge band", 1.0)].spectral_radius == nominal.spectral_radius
    assert pts[("delay fraction", 0.5)].spectral_radius == nominal.spectral_radius  # Table 2's delay is 0.5
    lam = np.linalg.eigvalsh(k)
    for e in (-0.3, 0.2):
        expected = abs(e) * np.max(lam / (lam + cfg.pd2.kp_n_per_m))
        assert pts[("identification error, uniform", e)].substep_radius == pytest.approx(expected, rel=1e-12)
    result = run_robustness(plant, cfg, dt, k, s)
    assert set(result["needed"]) == {"every mode", "all band", "hinge band"}
    paths = write_robustness(result, "toy", tmp_path)
    assert "How much damping" in paths["md"].read_text() and paths["png"].stat().st_size > 1000


def test_points_on_dask_are_the_serial_points():
    plant, cfg, dt = _plant(), table2(4000).config, 1 / 4000
    k = np.array([[3.0, -1.0, 0.0], [-1.0, 3.0, -1.0], [0.0, -1.0, 3.0]]) * 100.0
    s = RobustnessSettings(damping=(1e-4, 1e-2), bands=(("hinge", 5.0, 7.0),), band_damping=(1e-3, 2e-2),
                           band_scale=(0.5, 2.0), delay_fraction=(0.0, 0.75), identification_error=(-0.3, 0.1))
    serial = evaluate(plant, cfg, dt, k, s)
    parallel = evaluate(plant, cfg, dt, k, s, workers=2)
    assert [(p.family, repr(p.value)) for p in parallel] == [(p.family, repr(p.value)) for p in serial]
    assert len(serial) == 1 + 2 + 2 + 2 + 2 + 4  # nominal, damping, band damping and scale, delay, two errors
    for a, b in zip(serial, parallel, strict=True):
        for name in ("spectral_radius", "least_damping", "least_damped_hz", "substep_radius"):
            x, y = getattr(a, name), getattr(b, name)
            assert (np.isnan(x) and np.isnan(y)) or x == pytest.approx(y, rel=1e-12, abs=1e-15), (a, name)
