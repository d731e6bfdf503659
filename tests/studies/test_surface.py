"""Mirror surface metrics against independent references.

* Our Zernike terms equal aotools' own pixel maps (``zernike_noll``) at the pixel centres.
* Fits are exact on synthetic surfaces made of known Zernike terms, over the full gapped aperture of the coarse
  reference model and on each segment; the orthonormalised basis is orthonormal on that aperture (the raw terms
  are not, because of the gaps), and Parseval's identity gives the RMS after piston, tip and tilt.
* The surface RMS from the modal data (precomputed normal shapes, consistent mass matrix) equals a direct
  computation on the FE grids: the grid displacements of the mode shapes in basic, the area-weighted normals
  and the exact integral of the linear interpolant per triangle; the settled surface of the modes plus the
  residual flexibility equals the SOL 101 grid influence functions.
* Metrics round-trip through the results file; the VTU series and the map are written.
"""

import math

import meshio
import numpy as np
import pytest
from aotools.functions.zernike import zernike_noll

from activemirror.fem_import.model import load_femodel
from activemirror.studies.engine.surface import (
    mirror_surface,
    orthonormal_basis,
    read_surface_metrics,
    static_surface,
    surface_error,
    surface_map,
    surface_metrics,
    surface_model,
    write_surface_metrics,
    write_vtu_series,
    zernike,
    zernike_fit,
)


def test_zernike_terms_equal_aotools_pixel_maps():
    n = 64
    c = (np.arange(n) - n / 2 + 0.5) / (n / 2)  # aotools' pixel centres on the unit disk
    x, y = np.meshgrid(c, c)
    inside = np.hypot(x, y) <= 1.0
    ours = zernike(21, np.column_stack([x[inside], y[inside]]), radius=1.0)
    for j in range(1, 22):
        assert np.allclose(ours[:, j - 1], zernike_noll(j, n)[inside], rtol=0, atol=1e-12), j


@pytest.fixture(scope="module")
def coarse(tmp_path_factory, coarse_model):
    path = coarse_model(tmp_path_factory.mktemp("coarse_surface"))
    fe = load_femodel(path)
    return fe, mirror_surface(fe)




@pytest.mark.slow
@pytest.mark.mystran
def test_zernike_fit_is_exact_on_the_gapped_aperture_and_per_segment(coarse):
    _, s = coarse
    rng = np.random.default_rng(7)
    z = zernike(21, s.xy)
    truth = rng.normal(size=(3, 21)) * 1e-7
    assert np.allclose(zernike_fit(truth @ z.T, z, s.mass), truth, rtol=0, atol=1e-16)
    for g in range(len(s.names)):
        rows, mg = s.restricted(g)
        zg = zernike(10, s.xy[rows], s.xy[rows].mean(axis=0))
        tg = rng.normal(size=(2, 10)) * 1e-7
        assert np.allclose(zernike_fit(tg @ zg.T, zg, mg), tg, rtol=0, atol=1e-16)


@pytest.mark.slow
@pytest.mark.mystran
def test_orthonormal_basis_on_the_real_aperture_and_parseval(coarse):
    _, s = coarse
    z = zernike(21, s.xy)
    area = s.area_m2
    gram_raw = z.T @ (s.mass @ z) / area
    assert np.abs(gram_raw - np.eye(21)).max() > 1e-2  # gaps and the central hole: the raw terms are not orthonormal
    b, lower = orthonormal_basis(z, s.mass)
    assert np.allclose(b.T @ (s.mass @ b) / area, np.eye(21), rtol=0, atol=1e-12)
    assert np.allclose(lower @ lower.T, gram_raw, rtol=1e-12, atol=1e-14)
    # basis terms from the 4th on are orthogonal to piston, tip, tilt (B spans Z_1..3 first): Parseval
    coeff = np.zeros(21)
    coeff[[3, 6, 10, 15]] = [40e-9, -25e-9, 10e-9, 5e-9]
    m = surface_metrics(s, coeff @ b.T, wavelength_m=1064e-9, n_zernike=21)
    expected = math.sqrt(np.sum(coeff**2))
    assert m.rms_ptt_removed_m[0] == pytest.approx(expected, rel=1e-10)
    assert m.wavefront_rms_m[0] == pytest.approx(2 * expected, rel=1e-10)
    assert m.strehl[0] == pytest.approx(math.exp(-(2 * math.pi * 2 * expected / 1064e-9) ** 2), rel=1e-10)
    flat = surface_metrics(s, (3e-6 + 2e-6 * s.xy[:, 0] - 1e-6 * s.xy[:, 1])[None])  # piston + tip + tilt
    assert flat.rms_ptt_removed_m[0] < 1e-12 * flat.rms_m[0] and flat.strehl[0] == pytest.approx(1.0, abs=1e-12)


def _direct_rms(fe, s, u_grid: np.ndarray) -> float:
    """RMS over the mirrors of ``n·u`` straight from the FE grids: nodal normals averaged from the mirror
    triangles of ``fe.elements`` (oriented with +z, the actuator axes), exact ∫ of the linear interpolant squared
    on each triangle projected on the optical axis."""
    comps = [fe.component_names.index(n) for n in fe.actuators.group_names]
    tri = np.concatenate([b.node_ids[np.isin(b.component, comps)] for b in fe.elements if b.element_type == "CTRIA3"])
    rows = fe.grid_index(tri.ravel()).reshape(tri.shape)
    p = fe.grid_xyz[rows]
    area_vec = 0.5 * np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area_vec *= np.sign(area_vec[:, 2])[:, None]
    normal = np.zeros_like(fe.grid_xyz)
    for k in range(3):
        np.add.at(normal, rows[:, k], area_vec)
    used = np.linalg.norm(normal, axis=1) > 0
    normal[used] /= np.linalg.norm(normal[used], axis=1, keepdims=True)
    w = np.einsum("gk,gk->g", u_grid[:, :3], normal)[rows]  # (n_t, 3)
    a = np.abs(area_vec[:, 2])  # the projected area: the optical axis is z here
    integral = a / 6.0 * (np.sum(w**2, axis=1) + w[:, 0] * w[:, 1] + w[:, 1] * w[:, 2] + w[:, 2] * w[:, 0])
    return math.sqrt(integral.sum() / a.sum())


@pytest.mark.slow
@pytest.mark.mystran
def test_surface_rms_from_modal_data_equals_the_direct_fe_computation(coarse):
    fe, s = coarse
    assert np.allclose(s.axis, [0.0, 0.0, 1.0], atol=1e-12)  # the reference primary looks along +z
    model = surface_model(fe, s)
    rng = np.random.default_rng(3)
    q = rng.normal(size=fe.modes.count) * 1e-6
    ours = surface_metrics(s, surface_error(model, q[None], np.zeros((1, fe.actuators.count)))).rms_m[0]
    direct = _direct_rms(fe, s, np.einsum("m,mgk->gk", q, fe.modes.grid_shapes))
    assert ours == pytest.approx(direct, rel=1e-12)
    # settled: modes at q = Ω⁻² Xᵀ F plus the residual = the grid influence functions of SOL 101
    forces = rng.normal(size=(2, fe.actuators.count)) * 1e-3
    order = np.searchsorted(fe.influence.load_spoint_ids, fe.actuators.spoint_ids)
    g = np.einsum("fa,agk->fgk", forces, fe.influence.grid_displacements[order])
    settled = static_surface(model, forces)
    assert np.allclose(settled, np.einsum("fgk,gk->fg", g[:, s.grid_index, :3], s.normal),
                       rtol=1e-9, atol=1e-9 * np.abs(settled).max())
    assert surface_metrics(s, settled).rms_m[1] == pytest.approx(_direct_rms(fe, s, g[1]), rel=1e-9)


@pytest.mark.slow
@pytest.mark.mystran
def test_metrics_round_trip_and_exports(coarse, tmp_path):
    fe, s = coarse
    w = np.outer([1.0, -0.5], s.xy[:, 0] ** 2 - s.xy[:, 1]) * 1e-7
    m = surface_metrics(s, w, wavelength_m=633e-9)
    path = tmp_path / "run.h5"
    write_surface_metrics(path, m)
    back = read_surface_metrics(path)
    assert back.names == s.names and back.wavelength_m == 633e-9
    assert np.array_equal(back.segment_zernike_m, m.segment_zernike_m, equal_nan=True)
    assert np.array_equal(back.strehl, m.strehl)
    pvd = write_vtu_series(s, w, [0.0, 0.5], tmp_path / "vtu")
    assert pvd.read_text().count("<DataSet") == 2
    mesh = meshio.read(tmp_path / "vtu" / "surface_0001.vtu")
    assert np.allclose(mesh.point_data["surface_error_m"], w[1])
    assert surface_map(s, w[0], tmp_path / "map.png").stat().st_size > 1000


@pytest.mark.slow
@pytest.mark.mystran
def test_step_surfaces_are_the_static_shapes_through_the_actuator_errors(coarse):
    fe, s = coarse
    from activemirror.studies.engine.surface import step_surfaces

    n = fe.actuators.count
    rng = np.random.default_rng(11)
    t = np.arange(8) * 0.25
    requested = np.repeat(rng.normal(size=(2, n)) * 1e-6, 4, axis=0)
    error = rng.normal(size=(8, n)) * 1e-7
    results = {"history": {"time_s": t, "displacement_m": requested + error, "requested_m": requested},
               "steps": {"step_start_s": np.array([0.0, 1.0])}}
    flex = fe.actuator_flexibility()
    stiffness = np.linalg.inv(0.5 * (flex + flex.T))
    t_end, w = step_surfaces(surface_model(fe, s), results, stiffness)
    assert np.array_equal(t_end, [0.75, 1.75])
    order = np.searchsorted(fe.influence.load_spoint_ids, fe.actuators.spoint_ids)
    g = np.einsum("fa,agk->fgk", error[[3, 7]] @ stiffness.T, fe.influence.grid_displacements[order])
    assert np.allclose(w, np.einsum("fgk,gk->fg", g[:, s.grid_index, :3], s.normal), rtol=1e-9,
                       atol=1e-9 * np.abs(w).max())
