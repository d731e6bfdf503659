"""The mirror surface error on every mirror grid, and what an optician reads from it.

The normal displacement of mirror grid ``g`` is ``w_g = n_gᵀ (Φ_g q + R_g F)``: mass-normalised mode shapes
``Φ_g`` of the kept modes, modal coordinates ``q``, actuator forces ``F`` and the residual flexibility
``R_g = G_g - Σ_i φ_g,i x_iᵀ / ω_i²`` of the modes left out (eq. (26) on the grids, from the grid influence
functions ``G_g`` when the model has them).  At a settled command step ``q_i = x_iᵀ F / ω_i²`` and
``w = n·G F``.  Norms over the aperture use the linear interpolation on the mirrors' shell triangles, weighted
by their area projected on the optical axis: ``RMS² = wᵀ M w / A`` with the consistent mass matrix ``M`` of
unit density.  Zernike terms (Noll order, aotools' radial polynomials) are fitted by least squares in the same
inner product over the full aperture and per segment; an orthonormal basis on the real aperture (its gaps
included) follows from a Cholesky factor of the Gram matrix.  The wavefront error of a mirror is twice the
surface error; the Strehl ratio ``exp(-(2π σ_wf / λ)²)`` uses the wavefront RMS after piston, tip and tilt of
the full aperture (pointing) are removed.

Parts: :class:`MirrorSurface` / :func:`mirror_surface`, :class:`SurfaceModel` / :func:`surface_model`,
:func:`surface_error`, :func:`static_surface`, :func:`zernike`, :func:`zernike_fit`, :func:`orthonormal_basis`,
:class:`SurfaceMetrics` / :func:`surface_metrics`, :func:`write_surface_metrics` / :func:`read_surface_metrics`,
:func:`write_surface_maps` / :func:`read_surface_maps`, :func:`surface_map` (top view with
:func:`segment_outlines`), :func:`write_vtu_series` (ParaView), :func:`step_surfaces`, :func:`study_surface`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import h5py
import matplotlib.pyplot as plt
import meshio
import numpy as np
import scipy.sparse as sp
from aotools.functions.zernike import zernikeRadialFunc, zernIndex

from activemirror.atomic import atomic_write, atomic_write_text
from activemirror.errors import ConfigError, ModelFileError
from activemirror.studies.engine.figures import surface_map_figure
from activemirror.studies.engine.recorder import read_results

__all__ = ["MirrorSurface", "mirror_surface", "SurfaceModel", "surface_model", "surface_error", "static_surface",
           "zernike", "zernike_fit", "orthonormal_basis", "SurfaceMetrics", "surface_metrics",
           "write_surface_metrics", "read_surface_metrics", "surface_map", "write_vtu_series",
           "step_surfaces", "study_surface", "has_mirror_surface", "DEFAULT_WAVELENGTH_M", "segment_outlines",
           "write_surface_maps", "read_surface_maps"]

logger = logging.getLogger(__name__)

#: Default wavelength of the Strehl ratio [m]: 1064 nm, the Nd:YAG line common in LIDAR.
DEFAULT_WAVELENGTH_M = 1064e-9
_SHELLS = {"CTRIA3": ((0, 1, 2),), "CTRIA6": ((0, 1, 2),), "CQUAD4": ((0, 1, 2), (0, 2, 3)),
           "CQUAD8": ((0, 1, 2), (0, 2, 3))}


@dataclass(frozen=True)
class MirrorSurface:
    """The mirrors' grids and shell triangles (module docstring).

    Attributes
    ----------
    grid_index : (n_s,) int
        Rows of the mirror grids in ``fe.grid_ids``.
    xyz, normal : (n_s, 3)
        Basic coordinates [m] and unit surface normals (towards the actuator axes).
    xy : (n_s, 2)
        Top-view coordinates in the aperture plane [m] (origin on the optical axis).
    axis : (3,)
        Optical axis (the projected-area-weighted mean normal).
    mirror : (n_s,) int
        Mirror (actuator group) of each grid; ``names`` their names.
    triangles : (n_t, 3) int
        Shell triangles in local grid numbering; ``triangle_mirror`` (n_t,) their mirror.
    mass : (n_s, n_s) sparse
        Consistent mass matrix of unit areal density on the projected triangles [m²].
    """

    grid_index: np.ndarray
    xyz: np.ndarray
    normal: np.ndarray
    xy: np.ndarray
    axis: np.ndarray
    mirror: np.ndarray
    names: tuple[str, ...]
    triangles: np.ndarray
    triangle_mirror: np.ndarray
    mass: sp.csr_matrix

    @property
    def area_m2(self) -> float:
        """Projected aperture area [m²]."""
        return float(self.mass.sum())

    def restricted(self, k: int) -> tuple[np.ndarray, sp.csr_matrix]:
        """``(grid rows, mass matrix)`` of mirror ``k`` alone (its own triangles)."""
        rows = np.flatnonzero(self.mirror == k)
        return rows, _mass(self.xy, self.triangles[self.triangle_mirror == k], self.xy.shape[0])[rows][:, rows]


def _mass(xy: np.ndarray, tri: np.ndarray, n: int) -> sp.csr_matrix:
    p = xy[tri]
    area = 0.5 * np.abs((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
                        - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1]))
    local = (np.ones((3, 3)) + np.eye(3)) / 12.0
    rows = np.repeat(tri, 3, axis=1).ravel()
    cols = np.tile(tri, (1, 3)).ravel()
    vals = (area[:, None, None] * local[None]).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


def mirror_surface(fe) -> MirrorSurface:
    """The shell triangles of the mirror components (the components named like the actuator groups)."""
    if fe.actuators is None:
        raise ModelFileError(f"model {fe.name!r} has no actuators: no mirror groups to take the surface from")
    names = tuple(fe.actuators.group_names)
    comps = {fe.component_names.index(n): k for k, n in enumerate(names) if n in fe.component_names}
    if not comps:
        raise ModelFileError(f"model {fe.name!r}: no component is named like an actuator group {names}; the "
                             "mirror surface is read from the shell elements of those components")
    tris, owner = [], []
    for block in fe.elements:
        if block.element_type not in _SHELLS:
            continue
        for c, k in comps.items():
            nodes = np.asarray(block.node_ids)[np.asarray(block.component) == c]
            for corners in _SHELLS[block.element_type]:
                tris.append(nodes[:, list(corners)])
                owner.append(np.full(nodes.shape[0], k))
    tri_ids = np.concatenate(tris) if tris else np.zeros((0, 3), np.int64)
    if tri_ids.shape[0] == 0:
        raise ModelFileError(f"model {fe.name!r}: the mirror components {names} have no shell elements")
    tri_owner = np.concatenate(owner)
    ids, local = np.unique(tri_ids, return_inverse=True)
    tri = local.reshape(-1, 3)
    rows = fe.grid_index(ids)
    xyz = np.asarray(fe.grid_xyz[rows], float)
    groups = np.asarray(fe.actuators.group)
    group_axis = np.array([np.mean(fe.actuators.axes[groups == k], axis=0) if np.any(groups == k) else np.zeros(3)
                           for k in range(len(names))])
    p = xyz[tri]
    area_vec = 0.5 * np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    flip = np.einsum("ij,ij->i", area_vec, group_axis[tri_owner]) < 0
    area_vec[flip] *= -1.0
    axis = area_vec.sum(axis=0)
    axis /= np.linalg.norm(axis)
    normal = np.zeros_like(xyz)
    for c in range(3):
        np.add.at(normal, tri[:, c], area_vec)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    e1 = np.eye(3)[int(np.argmin(np.abs(axis)))]
    e1 = e1 - axis * (e1 @ axis)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    xy0 = np.column_stack([xyz @ e1, xyz @ e2])
    mass0 = _mass(xy0, tri, ids.size)
    centre = (mass0.sum(axis=1).A1 @ xy0) / mass0.sum()
    xy = xy0 - centre
    mirror = np.empty(ids.size, np.int64)
    mirror[tri.ravel()] = np.repeat(tri_owner, 3)
    return MirrorSurface(rows, xyz, normal, xy, axis, mirror, names, tri, tri_owner, mass0)


@dataclass(frozen=True)
class SurfaceModel:
    """Normal displacements of the mirror grids per modal coordinate and per actuator force.

    Attributes
    ----------
    surface : MirrorSurface
    shapes : (n_m, n_s)
        ``n·φ`` of the kept modes [m per unit modal coordinate]; ``omega_rad_s`` (n_m,) their frequencies.
    actuator_shapes : (n_m, n_a)
        Their actuator rows ``x`` [m per unit modal coordinate].
    static : (n_s, n_a) or None
        ``n·G``: static normal displacement per unit actuator force [m/N] (grid influence functions).
    residual : (n_s, n_a)
        ``n·G - Σ n·φ_i x_iᵀ / ω_i²`` over the elastic kept modes [m/N] (zero without ``static``).
    """

    surface: MirrorSurface
    shapes: np.ndarray
    omega_rad_s: np.ndarray
    actuator_shapes: np.ndarray
    static: np.ndarray | None
    residual: np.ndarray


def surface_model(fe, surface: MirrorSurface | None = None, *, modes: np.ndarray | None = None) -> SurfaceModel:
    """:class:`SurfaceModel` from ``fe``'s modes (``modes``: indices of the kept ones, default all) and its grid
    influence functions (when present; without them the residual flexibility is left out, with a warning)."""
    s = mirror_surface(fe) if surface is None else surface
    if fe.modes is None:
        raise ModelFileError(f"model {fe.name!r} has no modes: the surface needs its mode shapes")
    keep = np.arange(fe.modes.count) if modes is None else np.asarray(modes, int)
    g = fe.modes.grid_shapes[keep][:, s.grid_index, :3]
    shapes = np.einsum("mgk,gk->mg", g, s.normal)
    omega = np.sqrt(np.abs(fe.modes.eigenvalues[keep]))
    x = fe.modes.spoint_shapes[keep][:, fe.spoint_index(fe.actuators.spoint_ids)]
    static = None
    residual = np.zeros((s.grid_index.size, x.shape[1]))
    inf = fe.influence
    if inf is not None and inf.grid_displacements is not None:
        rows = np.searchsorted(inf.load_spoint_ids, fe.actuators.spoint_ids)
        if not np.array_equal(inf.load_spoint_ids[np.clip(rows, 0, inf.load_spoint_ids.size - 1)],
                              fe.actuators.spoint_ids):
            raise ModelFileError(f"model {fe.name!r}: the grid influence functions do not load every actuator")
        gi = inf.grid_displacements[rows][:, s.grid_index, :3]
        static = np.einsum("agk,gk->ga", gi, s.normal)
        elastic = omega > 1e-6 * max(omega.max(), 1.0)
        residual = static - (shapes[elastic].T / omega[elastic] ** 2) @ x[elastic]
    else:
        logger.warning("model %r has no grid influence functions: the mirror surface holds the kept modes only, "
                       "without the residual flexibility of the others", fe.name)
    return SurfaceModel(s, shapes, omega, x, static, residual)


def surface_error(model: SurfaceModel, q: np.ndarray, forces_n: np.ndarray, reference_m: np.ndarray | None = None
                  ) -> np.ndarray:
    """``w = n·(Φ q + R F) - w_ref`` (n_t, n_s) [m] for modal coordinates ``q`` (n_t, n_m) and forces (n_t, n_a)."""
    w = np.atleast_2d(q) @ model.shapes + np.atleast_2d(forces_n) @ model.residual.T
    return w if reference_m is None else w - reference_m


def static_surface(model: SurfaceModel, forces_n: np.ndarray) -> np.ndarray:
    """Settled surface ``n·G F`` (n_t, n_s) [m]: the modes at ``q = Ω⁻² Xᵀ F`` plus the residual."""
    f = np.atleast_2d(forces_n)
    elastic = model.omega_rad_s > 1e-6 * max(model.omega_rad_s.max(), 1.0)
    q = np.zeros((f.shape[0], model.omega_rad_s.size))
    q[:, elastic] = (f @ model.actuator_shapes[elastic].T) / model.omega_rad_s[elastic] ** 2
    return surface_error(model, q, f)


def zernike(n_terms: int, xy: np.ndarray, centre=(0.0, 0.0), radius: float | None = None) -> np.ndarray:
    """Noll-normalised Zernike terms ``Z_1 … Z_n`` at points ``xy`` (n_p, 2) [-], on the disk ``centre``, ``radius``
    (default: the farthest point); Noll's order and radial polynomials from aotools.

    Examples
    --------
    >>> z = zernike(4, np.array([[0.5, 0.0], [0.0, 1.0]]))
    >>> np.round(z, 6).tolist()           # piston, tip (x), tilt (y), defocus √3 (2ρ² - 1)
    [[1.0, 1.0, 0.0, -0.866025], [1.0, 0.0, 2.0, 1.732051]]
    """
    p = np.asarray(xy, float) - np.asarray(centre, float)
    rho = np.hypot(p[:, 0], p[:, 1])
    r = float(rho.max()) if radius is None else float(radius)
    if not r > 0:
        raise ConfigError(f"zernike: radius = {r} m must be > 0")
    rho, theta = rho / r, np.arctan2(p[:, 1], p[:, 0])
    out = np.empty((p.shape[0], n_terms))
    for j in range(1, n_terms + 1):
        n, m = zernIndex(j)
        radial = zernikeRadialFunc(n, abs(m), rho)
        if m == 0:
            out[:, j - 1] = math.sqrt(n + 1) * radial
        else:
            trig = np.cos if m > 0 else np.sin
            out[:, j - 1] = math.sqrt(2 * (n + 1)) * radial * trig(abs(m) * theta)
    return out


def zernike_fit(w: np.ndarray, basis: np.ndarray, mass) -> np.ndarray:
    """Least-squares coefficients ``c`` (n_t, n_z) of ``w ≈ Z c`` in the ``M`` inner product, ``w`` (n_t, n_p)."""
    mz = mass @ basis
    return np.linalg.solve(basis.T @ mz, (np.atleast_2d(w) @ mz).T).T


def orthonormal_basis(basis: np.ndarray, mass) -> tuple[np.ndarray, np.ndarray]:
    """``(B, L)`` with ``B = Z L⁻ᵀ`` orthonormal on the aperture, ``Bᵀ M B / A = I``, ``L`` the Cholesky factor of
    the Gram matrix ``Zᵀ M Z / A``; coefficients map as ``b = Lᵀ c``."""
    area = float(mass.sum())
    lower = np.linalg.cholesky(basis.T @ (mass @ basis) / area)
    return np.linalg.solve(lower, basis.T).T, lower


@dataclass(frozen=True)
class SurfaceMetrics:
    """Surface metrics per command step (SI units; ``*_m`` surface values, ``wavefront_*`` twice those).

    Attributes
    ----------
    rms_m, pv_m : (n_t,)
        Full aperture: RMS about zero and peak-to-valley.
    rms_ptt_removed_m : (n_t,)
        RMS after the full-aperture piston, tip and tilt.
    zernike_m : (n_t, n_z)
        Full-aperture Noll coefficients [m].
    segment_rms_m, segment_rms_piston_removed_m, segment_pv_m : (n_t, n_mirrors)
    segment_zernike_m : (n_t, n_mirrors, n_z)
        Coefficients on each segment's own disk.
    wavefront_rms_m : (n_t,)
        ``2 × rms_ptt_removed_m``; ``strehl`` (n_t,) at ``wavelength_m``.
    """

    rms_m: np.ndarray
    pv_m: np.ndarray
    rms_ptt_removed_m: np.ndarray
    zernike_m: np.ndarray
    segment_rms_m: np.ndarray
    segment_rms_piston_removed_m: np.ndarray
    segment_pv_m: np.ndarray
    segment_zernike_m: np.ndarray
    wavefront_rms_m: np.ndarray
    strehl: np.ndarray
    wavelength_m: float
    names: tuple[str, ...]


def _rms(w: np.ndarray, mass) -> np.ndarray:
    return np.sqrt(np.maximum(np.einsum("ti,ti->t", w, (mass @ w.T).T), 0.0) / float(mass.sum()))


def surface_metrics(surface: MirrorSurface, w: np.ndarray, *, wavelength_m: float = DEFAULT_WAVELENGTH_M,
                    n_zernike: int = 15) -> SurfaceMetrics:
    """RMS, PV, Zernike terms over the full aperture and per segment, wavefront RMS and Strehl of ``w`` (n_t, n_s)."""
    if not (math.isfinite(wavelength_m) and wavelength_m > 0):
        raise ConfigError(f"surface metrics: wavelength_m = {wavelength_m} m must be > 0")
    w = np.atleast_2d(np.asarray(w, float))
    m = surface.mass
    z = zernike(n_zernike, surface.xy)
    coeff = zernike_fit(w, z, m)
    ptt = w - zernike_fit(w, z[:, :3], m) @ z[:, :3].T  # the best-fit piston, tip and tilt alone
    rms_ptt = _rms(ptt, m)
    k = len(surface.names)
    seg_rms, seg_rms_p, seg_pv = (np.zeros((w.shape[0], k)) for _ in range(3))
    seg_z = np.full((w.shape[0], k, n_zernike), np.nan)
    for g in range(k):
        rows, mg = surface.restricted(g)
        if rows.size == 0:
            continue
        wg = w[:, rows]
        weights = mg.sum(axis=1).A1
        centre = weights @ surface.xy[rows] / weights.sum()
        zg = zernike(n_zernike, surface.xy[rows], centre)
        seg_z[:, g] = zernike_fit(wg, zg, mg) if rows.size >= 3 * n_zernike else np.nan
        seg_rms[:, g] = _rms(wg, mg)
        seg_rms_p[:, g] = _rms(wg - (wg @ weights / weights.sum())[:, None], mg)
        seg_pv[:, g] = wg.max(axis=1) - wg.min(axis=1)
    wf = 2.0 * rms_ptt
    return SurfaceMetrics(_rms(w, m), w.max(axis=1) - w.min(axis=1), rms_ptt, coeff, seg_rms, seg_rms_p, seg_pv,
                          seg_z, wf, np.exp(-(2.0 * math.pi * wf / wavelength_m) ** 2), float(wavelength_m),
                          surface.names)


_GROUP = "surface"


def write_surface_metrics(path: str | Path, metrics: SurfaceMetrics) -> None:
    """Store ``metrics`` in the results file ``path`` (HDF5 group ``surface``, replaced if present)."""
    with h5py.File(path, "a") as h5:
        if _GROUP in h5:
            del h5[_GROUP]
        grp = h5.create_group(_GROUP)
        grp.attrs["wavelength_m"] = metrics.wavelength_m
        grp.attrs["names"] = list(metrics.names)
        for name in SurfaceMetrics.__dataclass_fields__:
            if name not in ("wavelength_m", "names"):
                grp.create_dataset(name, data=getattr(metrics, name))


def read_surface_metrics(path: str | Path) -> SurfaceMetrics:
    """The :class:`SurfaceMetrics` stored by :func:`write_surface_metrics`."""
    with h5py.File(path, "r") as h5:
        if _GROUP not in h5:
            raise ModelFileError(f"{path}: no surface metrics (group {_GROUP!r})")
        grp = h5[_GROUP]
        arrays = {k: np.asarray(grp[k]) for k in grp if k in SurfaceMetrics.__dataclass_fields__}
        return SurfaceMetrics(**arrays, wavelength_m=float(grp.attrs["wavelength_m"]),
                              names=tuple(str(n) for n in grp.attrs["names"]))


_MAPS = "maps"


def write_surface_maps(path: str | Path, grid_ids: np.ndarray, step_end_s: np.ndarray, settled_m: np.ndarray,
                       commanded_m: np.ndarray | None, *, error_step: int, shape_step: int) -> None:
    """Store the fields of a run's surface figures in the results file ``path`` (HDF5 group ``surface/maps``:
    ``grid_ids`` (n_s,) the mirror grids, ``step_end_s``, ``settled_m`` (n_k, n_s) [m] the settled surface error of every step,
    ``commanded_m`` (n_s,) [m] the surface of the commanded shape; attributes ``error_step`` and
    ``shape_step``, the steps the maps draw; needs the group of :func:`write_surface_metrics`)."""
    with h5py.File(path, "a") as h5:
        grp = h5[_GROUP]
        if _MAPS in grp:
            del grp[_MAPS]
        maps = grp.create_group(_MAPS)
        maps.create_dataset("grid_ids", data=np.asarray(grid_ids))
        maps.create_dataset("step_end_s", data=np.asarray(step_end_s, float))
        maps.create_dataset("settled_m", data=np.atleast_2d(settled_m))
        if commanded_m is not None:
            maps.create_dataset("commanded_m", data=np.asarray(commanded_m, float))
        maps.attrs["error_step"] = int(error_step)
        maps.attrs["shape_step"] = int(shape_step)


def read_surface_maps(path: str | Path) -> dict:
    """The datasets and attributes stored by :func:`write_surface_maps` (a plain dict of arrays and ints)."""
    with h5py.File(path, "r") as h5:
        if _GROUP not in h5 or _MAPS not in h5[_GROUP]:
            raise ModelFileError(f"{path}: no surface maps (group {_GROUP}/{_MAPS})")
        maps = h5[_GROUP][_MAPS]
        return {**{k: np.asarray(maps[k]) for k in maps}, **{k: int(v) for k, v in maps.attrs.items()}}


def segment_outlines(surface: MirrorSurface) -> list[np.ndarray]:
    """Boundary edges (n_e, 2, 2) [m] of each mirror's triangulation in the top view (its outline and holes)."""
    out = []
    for g in range(len(surface.names)):
        tri = surface.triangles[surface.triangle_mirror == g]
        edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
        uniq, count = np.unique(edges, axis=0, return_counts=True)
        out.append(surface.xy[uniq[count == 1]])
    return out


def surface_map(surface: MirrorSurface, w: np.ndarray, path: str | Path, *, title: str = "",
                label: str = "surface error along the normal [nm]", symmetric: bool = True) -> Path:
    """Top view of one field ``w`` (n_s,) [m] on the mirror grids in nm with the segment outlines
    (:func:`~.figures.surface_map_figure`), written as PNG."""
    fig = surface_map_figure(surface.xy, surface.triangles, w, segment_outlines(surface), title=title, label=label,
                             symmetric=symmetric)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight"))
    plt.close(fig)
    return path


def write_vtu_series(surface: MirrorSurface, w: np.ndarray, times_s: np.ndarray, folder: str | Path,
                     name: str = "surface") -> Path:
    """One VTU per step (the mirror triangles, the normal error and its displacement vector) and a PVD collection
    ``<name>.pvd`` that ParaView opens as a time series; returns the PVD path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    w = np.atleast_2d(w)
    entries = []
    for k, (t, wk) in enumerate(zip(np.atleast_1d(times_s), w, strict=True)):
        mesh = meshio.Mesh(surface.xyz, [("triangle", surface.triangles)],
                           point_data={"surface_error_m": wk, "displacement_m": surface.normal * wk[:, None],
                                       "mirror": surface.mirror.astype(np.int32)})
        file = folder / f"{name}_{k:04d}.vtu"
        atomic_write(file, lambda tmp, mesh=mesh: meshio.write(tmp, mesh, file_format="vtu"))
        entries.append(f'    <DataSet timestep="{float(t):.9g}" part="0" file="{file.name}"/>')
    pvd = folder / f"{name}.pvd"
    atomic_write_text(pvd, '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                      + "\n".join(entries) + "\n  </Collection>\n</VTKFile>\n")
    return pvd


def has_mirror_surface(fe) -> bool:
    """Whether ``fe`` has modes, actuators, grid influence functions and shell components named like its
    actuator groups (what :func:`study_surface` needs)."""
    if fe.modes is None or fe.actuators is None or fe.influence is None or fe.influence.grid_displacements is None:
        return False
    comps = [fe.component_names.index(n) for n in fe.actuators.group_names if n in fe.component_names]
    return any(b.element_type in _SHELLS and np.isin(b.component, comps).any() for b in fe.elements)


def step_surfaces(model: SurfaceModel, results: dict, stiffness_n_per_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t_end (n_k,) [s], w (n_k, n_s) [m])``: the settled surface error at the end of every command step of a
    run (:func:`~.recorder.read_results`), ``n·G K̄ (S - p_req)``: the static surface through the actuator
    errors, with the condensed stiffness ``K̄`` (``stiffness_n_per_m``).

    The actively held mirror is not in static equilibrium with its forces at any instant (the loop supplies
    the stiffness), so the surface is carried by the true actuator displacements ``S`` and the structure's
    own static shapes between them.
    """
    t = np.asarray(results["history"]["time_s"], float)
    starts = np.asarray(results["steps"]["step_start_s"], float)
    ends = np.append(starts[1:], t[-1] + 1.0)
    idx = np.clip(np.searchsorted(t, ends - 1e-9 * max(abs(t[-1]), 1.0), side="right") - 1, 0, t.size - 1)
    error = (np.asarray(results["history"]["displacement_m"], float)[idx]
             - np.asarray(results["history"]["requested_m"], float)[idx])
    return t[idx], static_surface(model, error @ np.asarray(stiffness_n_per_m, float).T)


def study_surface(fe, results_file: str | Path, figures_dir: str | Path, name: str, *,
                  wavelength_m: float = DEFAULT_WAVELENGTH_M, n_zernike: int = 15,
                  vtu_dir: str | Path | None = None) -> SurfaceMetrics:
    """The settled surface error of every command step of the run in ``results_file`` (:func:`step_surfaces`):
    metrics and the fields drawn stored in its ``surface`` group (:func:`write_surface_metrics`,
    :func:`write_surface_maps`); two top views (:func:`surface_map`): ``figures_dir/<name>_surface.png``, the
    step with the largest RMS after piston, tip and tilt, and ``<name>_shape.png``, the mirror surface of the
    largest commanded shape (``n·G K̄ p``, the static shape through the commanded actuator positions ``p``);
    with ``vtu_dir`` also :func:`write_vtu_series` there."""
    model = surface_model(fe)
    flex = fe.actuator_flexibility()
    stiffness = np.linalg.inv(0.5 * (flex + flex.T))
    results = read_results(results_file)
    t_end, w = step_surfaces(model, results, stiffness)
    if vtu_dir is not None:
        write_vtu_series(model.surface, w, t_end, vtu_dir, name)
    metrics = surface_metrics(model.surface, w, wavelength_m=wavelength_m, n_zernike=n_zernike)
    write_surface_metrics(results_file, metrics)
    targets = np.asarray(results["steps"]["target_m"], float)
    ks = int(np.argmax(np.abs(targets).max(axis=1))) if targets.size else -1
    shape = static_surface(model, targets[ks] @ stiffness.T)[0] if ks >= 0 else None
    k = int(np.argmax(metrics.rms_ptt_removed_m))
    write_surface_maps(results_file, fe.grid_ids[model.surface.grid_index], t_end, w, shape, error_step=k,
                       shape_step=ks)
    figures_dir = Path(figures_dir)
    surface_map(model.surface, w[k], figures_dir / f"{name}_surface.png",
                title=f"{name}: step {k + 1}, {metrics.rms_ptt_removed_m[k] * 1e9:.3g} nm RMS (piston, tip, tilt "
                f"removed), Strehl {metrics.strehl[k]:.3g} at {wavelength_m * 1e9:.0f} nm")
    if shape is not None:
        surface_map(model.surface, shape, figures_dir / f"{name}_shape.png",
                    title=f"{name}: commanded shape, step {ks + 1}", label="mirror surface along the normal [nm]",
                    symmetric=False)
    return metrics
