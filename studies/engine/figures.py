"""Figures in the study's style (§11), drawn from a results dictionary (:func:`.recorder.read_results`).

Figures never rerun a simulation: they read what the run stored. All axes carry SI units. The mirror shape
of a run is drawn as a top view of the surface on every mirror grid with the segment outlines
(:func:`surface_map_figure`); the 3-D view over the actuator points (:func:`mirror_shape_figure`) is kept for
models without a mirror surface.
"""

from __future__ import annotations

import logging
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.tri import Triangulation  # noqa: E402

from activemirror.studies.engine.los import LineOfSight, enclosing_radius  # noqa: E402

__all__ = ["response_figure", "force_contributions_figure", "actuator_force_figure", "los_figure", "mirror_shape_figure",
           "surface_map_figure", "step_error_figure", "metric_figure", "save"]

logger = logging.getLogger(__name__)


def save(fig, path: Path) -> Path:
    """Write ``fig`` as PNG (150 dpi) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=150, bbox_inches="tight")
    plt.close(fig)
    logger.info("figure %s", path)
    return path


def response_figure(results: dict, actuators=(0,), title: str = "") -> plt.Figure:
    """Requested vs actual actuator displacement [µm], with a zoom on the end of the last command step and the
    ±200 nm tolerance band (Fig. 11/13)."""
    h = results["history"]
    t, disp, req = h["time_s"], h["displacement_m"], h["requested_m"]
    targets = results["steps"]["target_m"]
    step_s = float(results["attrs"]["command_step_s"])
    tol = float(results["attrs"]["tolerance_m"])
    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [2, 1]})
    for i, a in enumerate(actuators):
        ax.plot(t, disp[:, a] * 1e6, lw=0.8, color=f"C{i}", label=f"actuator {a}")
        ax.plot(t, req[:, a] * 1e6, "--", lw=0.8, color="k", label="requested (shaped)" if i == 0 else None)
    ax.set(xlabel="time [s]", ylabel="displacement [µm]", title=title or "response")
    ax.legend(fontsize=7, ncol=2)
    last = len(targets) - 1
    window = (t >= (last + 0.8) * step_s) & (t <= (last + 1) * step_s + 1e-12)
    for i, a in enumerate(actuators):
        zoom.plot(t[window], (disp[window, a] - targets[last, a]) * 1e9, lw=0.8, color=f"C{i}")
    zoom.axhspan(-tol * 1e9, tol * 1e9, color="g", alpha=0.15, label="±200 nm")
    zoom.set(xlabel="time [s]", ylabel="error [nm]", title="end of last command step")
    zoom.legend(fontsize=7)
    fig.tight_layout()
    return fig


def force_contributions_figure(results: dict, actuator: int = 0) -> plt.Figure:
    """Feedforward (static + dynamic) vs PD² force of one actuator [N] (Fig. 14)."""
    h = results["history"]
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(h["time_s"], h["static_n"][:, actuator] + h["dynamic_n"][:, actuator], lw=0.8, label="feedforward")
    ax.plot(h["time_s"], h["pd2_n"][:, actuator], lw=0.8, label="PD²")
    ax.set(xlabel="time [s]", ylabel="force [N]", title=f"force contributions, actuator {actuator}")
    ax.legend()
    fig.tight_layout()
    return fig


def actuator_force_figure(results: dict, actuators=(0,), saturation_n: float = 0.2) -> plt.Figure:
    """Total control force of chosen actuators [N] against the saturation (Fig. 15/20/21)."""
    h = results["history"]
    fig, ax = plt.subplots(figsize=(8, 4))
    for a in actuators:
        ax.plot(h["time_s"], h["force_n"][:, a], lw=0.8, label=f"actuator {a}")
    for s in (-saturation_n, saturation_n):
        ax.axhline(s, color="r", ls=":", lw=0.8)
    ax.set(xlabel="time [s]", ylabel="force [N]", title="control force")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def los_figure(results: dict, los: LineOfSight) -> tuple[plt.Figure, dict]:
    """Secondary-mirror centre projection on the sensor plane [nm] with the circles enclosing all projections
    and the end-of-step projections (Fig. 17); returns the figure and the two radii [m]."""
    err = los.error(results["history"]["los_points"])
    end = los.error(results["steps"]["los_points_end"])
    radii = {"los_radius_all_m": enclosing_radius(err), "los_radius_end_m": enclosing_radius(end)}
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot(err[:, 0] * 1e9, err[:, 1] * 1e9, lw=0.5, color="0.4")
    ax.plot(end[:, 0] * 1e9, end[:, 1] * 1e9, "o", ms=3, color="g")
    phi = np.linspace(0, 2 * np.pi, 200)
    for r, c in ((radii["los_radius_all_m"], "r"), (radii["los_radius_end_m"], "g")):
        ax.plot(r * 1e9 * np.cos(phi), r * 1e9 * np.sin(phi), c, lw=1)
    ax.set(xlabel="sensor plane u [nm]", ylabel="sensor plane v [nm]", title="line of sight", aspect="equal")
    fig.tight_layout()
    return fig, radii


def mirror_shape_figure(xyz, shape_m, group=None, title: str = "mirror shape") -> plt.Figure:
    """3D mirror shape at a command (Fig. 12, 18, 24, 33): the axial positions [µm] at the actuators, drawn over
    their attachment points (x, y [m]) as one triangulated surface per mirror (a run draws
    :func:`surface_map_figure` instead when its model has a mirror surface).

    Parameters
    ----------
    xyz : (n_a, 3) array
        Actuator attachment points on the mirrors [m] (FE model actuator coordinates).
    shape_m : (n_a,) array
        Position of each actuator [m] (a commanded step, or a measured displacement).
    group : (n_a,) int array, optional
        Mirror of each actuator (0 = central); one surface per mirror. Default: one surface.
    """
    xyz, shape = np.asarray(xyz, float), np.asarray(shape_m, float) * 1e6
    group = np.zeros(len(shape), int) if group is None else np.asarray(group)
    fig = plt.figure(figsize=(7, 5.5))
    ax = fig.add_subplot(projection="3d")
    vmax = max(float(np.abs(shape).max()), 1e-12)
    for g in np.unique(group):
        sel = group == g
        if sel.sum() >= 3:
            tri = Triangulation(xyz[sel, 0], xyz[sel, 1])
            ax.plot_trisurf(tri, shape[sel], cmap="coolwarm", vmin=-vmax, vmax=vmax, linewidth=0.1,
                            edgecolor="0.5", alpha=0.9)
    sc = ax.scatter(xyz[:, 0], xyz[:, 1], shape, c=shape, cmap="coolwarm", vmin=-vmax, vmax=vmax, s=6)
    fig.colorbar(sc, ax=ax, shrink=0.6, label="position [µm]")
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="position [µm]", title=title)
    fig.tight_layout()
    return fig


def surface_map_figure(xy, triangles, values_m, outlines=(), *, title: str = "",
                       label: str = "surface error along the normal [nm]", symmetric: bool = True) -> plt.Figure:
    """Top view of a field on the mirror grids [nm], linear on their triangles, with the segment outlines.

    Parameters
    ----------
    xy : (n_s, 2) array
        Grid coordinates in the aperture plane [m].
    triangles : (n_t, 3) int array
        Mirror triangles in the numbering of ``xy``.
    values_m : (n_s,) array
        The field [m] (drawn in nm, on a colour scale symmetric about zero).
    outlines : sequence of (n_e, 2, 2) arrays
        Boundary edges of each segment [m].
    symmetric : bool
        A diverging colour scale symmetric about zero (an error), else a sequential one over the field's range
        (a shape, whose variation may be small beside its mean).
    """
    xy, values_nm = np.asarray(xy, float), np.asarray(values_m, float) * 1e9
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    tr = Triangulation(xy[:, 0], xy[:, 1], np.asarray(triangles))
    if symmetric:
        lim = float(np.max(np.abs(values_nm))) or 1.0
        cmap, lo, hi = "RdBu_r", -lim, lim
    else:
        lo, hi = float(values_nm.min()), float(values_nm.max())
        cmap, pad = "viridis", 0.0 if hi > lo else max(abs(hi), 1.0) * 1e-3
        lo, hi = lo - pad, hi + pad
    pc = ax.tripcolor(tr, values_nm, shading="gouraud", cmap=cmap, vmin=lo, vmax=hi)
    for edges in outlines:
        ax.add_collection(LineCollection(np.asarray(edges), colors="k", linewidths=0.6))
    fig.colorbar(pc, ax=ax, label=label)
    ax.set(aspect="equal", xlabel="x [m]", ylabel="y [m]", title=title)
    return fig


def step_error_figure(results: dict) -> plt.Figure:
    """Largest actuator error over the settled window of each command step [nm] against ±200 nm (Fig. 37)."""
    err = np.asarray(results["steps"]["max_error_settled_m"]) * 1e9
    tol = float(results["attrs"]["tolerance_m"]) * 1e9
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.semilogy(np.arange(1, err.size + 1), np.maximum(err, 1e-3), "o-", ms=3, lw=0.8, label="max settled error")
    ax.axhline(tol, color="r", ls=":", label="±200 nm")
    ax.set(xlabel="command step", ylabel="error [nm]", title="maximum error per command step")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def metric_figure(x, y, *, xlabel: str, ylabel: str, title: str = "", requirement: float | None = None) -> plt.Figure:
    """One metric against one swept parameter (points sorted by the parameter)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    order = np.argsort(x)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(x[order], y[order], "o-", ms=4, lw=0.8)
    if requirement is not None:
        ax.axhline(requirement, color="r", ls=":", lw=0.8)
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    fig.tight_layout()
    return fig
