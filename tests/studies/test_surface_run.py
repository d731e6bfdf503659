"""The mirror surface of a closed-loop run on the coarse reference model (MYSTRAN cached), end to end.

* The run's shape figure is the top view of the mirror surface (``<name>_shape.png``, beside the settled-error
  map ``<name>_surface.png``); the fields they draw are stored in the results file, and they are what an
  independent computation gives: the commanded shape is the SOL 101 grid influence functions loaded with
  ``K̄ p`` (``K̄`` the inverse of the actuator flexibility), and the stored metrics are those of the stored
  settled surfaces (the map draws the step with the largest RMS after piston, tip and tilt).
* The run's metrics carry the surface numbers (worst step): RMS and PV over the aperture, the wavefront RMS twice
  the surface RMS after piston, tip and tilt, and the Strehl ratio ``exp(-(2π σ_wf / λ)²)`` at the study file's
  default wavelength, 1064 nm; the campaign report shows them beside the ±200 nm actuator-point error.
* ``output.surface_vtu`` writes one VTU per command step and a PVD collection whose surface error is the stored
  settled surface of that step.
* The map figure draws the field in nm on the mirror triangles (an error on a scale symmetric about zero, a
  shape on its own range) and the segment outlines are the boundary edges.
"""

import math

import meshio
import numpy as np
import pytest
from matplotlib.collections import LineCollection

from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reference import build_reference_model
from activemirror.studies.campaign.cases import CaseOutcome, StudyOutcome
from activemirror.studies.campaign.report import format_value, write_report
from activemirror.studies.engine.figures import surface_map_figure
from activemirror.studies.engine.metrics import SURFACE_SUMMARY
from activemirror.studies.engine.recorder import read_results
from activemirror.studies.engine.surface import (
    mirror_surface,
    read_surface_maps,
    read_surface_metrics,
    segment_outlines,
    surface_metrics,
)
from activemirror.studies.setup.catalogue import reference_study_files
from activemirror.studies.setup.config import apply_overrides, load_study_file
from activemirror.studies.setup.study import results_name, run_study_metrics


def test_map_figure_draws_the_field_in_nm_and_the_outlines():
    # two unit squares of two triangles each, 0.5 m apart: each outline is its square's four edges
    xy = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [1.5, 0], [2.5, 0], [2.5, 1], [1.5, 1]], float)
    tri = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    w = np.array([1.0, -2.0, 0.5, 0.0, 3.0, 1.0, -1.0, 2.0]) * 1e-9
    outlines = [xy[np.array([[0, 1], [1, 2], [2, 3], [3, 0]]) + 4 * k] for k in range(2)]
    fig = surface_map_figure(xy, tri, w, outlines, title="t")
    ax = fig.axes[0]
    drawn = next(c for c in ax.collections if not isinstance(c, LineCollection))
    np.testing.assert_allclose(np.asarray(drawn.get_array()), w * 1e9, rtol=1e-15)
    assert drawn.get_clim() == pytest.approx((-3.0, 3.0), rel=1e-12)  # symmetric about zero
    lines = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert [len(c.get_segments()) for c in lines] == [4, 4]
    shape = surface_map_figure(xy, tri, w + 1e-6, outlines, symmetric=False)  # a shape: its own range
    drawn = next(c for c in shape.axes[0].collections if not isinstance(c, LineCollection))
    assert drawn.get_clim() == pytest.approx((998.0, 1003.0), rel=1e-12)
    flat = surface_map_figure(xy, tri, np.full(8, 1e-6), outlines, symmetric=False)  # a piston: a range about it
    lo, hi = next(c for c in flat.axes[0].collections if not isinstance(c, LineCollection)).get_clim()
    assert lo < 1000.0 < hi


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("surface_run")
    fe = load_femodel(build_reference_model("coarse", hinge="baseline", out_dir=out / "model", figures=False))
    step = next(p for p in reference_study_files() if p.stem == "sim01_step")
    cfg = apply_overrides(load_study_file(step).variants[0][1],
                          {"model.preset": "coarse", "output.surface_vtu": True, "output.decimate": 20})
    row, metrics = run_study_metrics(cfg, out / "run", fe=fe, progress=False)
    return fe, cfg, out / "run", results_name(cfg, None), row, metrics


@pytest.mark.slow
@pytest.mark.mystran
def test_the_shape_figure_is_the_surface_top_view_and_draws_the_stored_fields(run):
    fe, _, out, name, _, _ = run
    for stem in ("shape", "surface"):
        assert (out / "figures" / f"{name}_{stem}.png").stat().st_size > 1000
    h5 = out / "results" / f"{name}.h5"
    maps, stored = read_surface_maps(h5), read_surface_metrics(h5)
    s = mirror_surface(fe)
    assert np.array_equal(maps["grid_ids"], fe.grid_ids[s.grid_index])
    settled = maps["settled_m"]
    assert settled.shape == (2, s.grid_index.size)  # two command steps (study file), every mirror grid
    again = surface_metrics(s, settled, wavelength_m=stored.wavelength_m)
    np.testing.assert_allclose(stored.rms_m, again.rms_m, rtol=1e-12)
    np.testing.assert_allclose(stored.strehl, again.strehl, rtol=1e-12)
    assert maps["error_step"] == int(np.argmax(stored.rms_ptt_removed_m))
    # the commanded shape against the SOL 101 grid influence functions, loaded with K̄ p
    targets = np.asarray(read_results(h5)["steps"]["target_m"])
    k = maps["shape_step"]
    assert k == int(np.argmax(np.abs(targets).max(axis=1)))
    flex = fe.actuator_flexibility()
    forces = np.linalg.solve(0.5 * (flex + flex.T), targets[k])
    order = np.searchsorted(fe.influence.load_spoint_ids, fe.actuators.spoint_ids)
    g = np.einsum("a,agk->gk", forces, fe.influence.grid_displacements[order])[s.grid_index, :3]
    direct = np.einsum("gk,gk->g", g, s.normal)
    np.testing.assert_allclose(maps["commanded_m"], direct, rtol=0, atol=1e-9 * np.abs(direct).max())
    assert len(segment_outlines(s)) == len(s.names) == 7  # central mirror and six petals


@pytest.mark.slow
@pytest.mark.mystran
def test_run_metrics_carry_the_surface_numbers_and_the_report_shows_them(run, tmp_path):
    _, cfg, out, name, _, metrics = run
    stored = read_surface_metrics(out / "results" / f"{name}.h5")
    assert cfg.output.wavelength_m == stored.wavelength_m == 1064e-9  # the study file's default (config.py)
    assert metrics["surface_rms_nm"] == pytest.approx(stored.rms_m.max() * 1e9, rel=1e-12)
    assert metrics["surface_pv_nm"] == pytest.approx(stored.pv_m.max() * 1e9, rel=1e-12)
    np.testing.assert_allclose(stored.wavefront_rms_m, 2 * stored.rms_ptt_removed_m, rtol=1e-15)
    assert metrics["wavefront_rms_nm"] == pytest.approx(2e9 * stored.rms_ptt_removed_m.max(), rel=1e-12)
    wf = 2 * stored.rms_ptt_removed_m
    assert metrics["strehl_min"] == pytest.approx(np.exp(-(2 * math.pi * wf / 1064e-9) ** 2).min(), rel=1e-12)
    assert all(math.isfinite(metrics[k]) for k in SURFACE_SUMMARY)
    case = CaseOutcome("default", name, "ok", metrics)
    text = write_report(tmp_path, [StudyOutcome("sim01_step", "step", "§11", (case,), ())], settings={},
                        not_yet={}, wall_s=1.0).read_text()
    row = next(line for line in text.splitlines() if line.startswith(f"| {name} | ok |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2:7] == [format_value(metrics[k]) for k in ("max_error_end_nm", *SURFACE_SUMMARY)]


@pytest.mark.slow
@pytest.mark.mystran
def test_vtu_series_of_the_run_holds_the_stored_surfaces(run):
    _, _, out, name, _, _ = run
    maps = read_surface_maps(out / "results" / f"{name}.h5")
    folder = out / "vtu" / name
    pvd = (folder / f"{name}.pvd").read_text()
    assert pvd.count("<DataSet") == maps["settled_m"].shape[0]
    for k, t in enumerate(maps["step_end_s"]):
        assert f'timestep="{float(t):.9g}"' in pvd
        mesh = meshio.read(folder / f"{name}_{k:04d}.vtu")
        np.testing.assert_allclose(mesh.point_data["surface_error_m"], maps["settled_m"][k], rtol=0, atol=0)
