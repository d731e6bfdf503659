"""Figures of the reference model (matplotlib, Agg) and VTU files for ParaView (meshio).

``figures/actuator_map.png`` (like study Fig. 2a), ``figures/mesh_top.png``, ``figures/mesh_3d.png``,
``figures/petal_mode.png`` (first petal-hinge mode, cf. Fig. 3), ``figures/spike_mode.png``;
``vtk/reference_mesh.vtu`` with the first 30 mode shapes as point vectors ``mode_NNN`` (field data
``frequencies_hz``).
"""

from __future__ import annotations

import logging
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import meshio
import numpy as np
from mpl_toolkits.mplot3d.art3d import Line3DCollection

__all__ = ["write_all", "actuator_map", "write_vtu"]

logger = logging.getLogger(__name__)

_N_VTU_MODES = 30


def _agg() -> None:
    """Draw off-screen (the Agg backend), as the figures are only written to files."""
    matplotlib.use("Agg")


def _cells(model) -> dict:
    """Node-index connectivity per VTK cell type from the model's element blocks."""
    index = {int(g): i for i, g in enumerate(model.grid_ids)}
    cells = {"triangle": [], "quad": [], "line": []}
    kind = {"CTRIA3": "triangle", "CQUAD4": "quad", "CBAR": "line"}
    for block in model.elements:
        k = kind.get(block.element_type)
        if k is None:
            continue
        n = {"triangle": 3, "quad": 4, "line": 2}[k]
        cells[k].append(np.vectorize(index.get)(block.node_ids[:, :n]))
    return {k: np.vstack(v) for k, v in cells.items() if v}


def actuator_map(rd, path: Path) -> None:
    """Actuator positions and numbers on the seven mirrors (study Fig. 2a)."""
    _agg()
    m = rd.params.mirror
    fig, ax = plt.subplots(figsize=(8, 8))
    t = np.linspace(0, 2 * np.pi, 361)
    for r in (m.central_hole_radius, m.central_radius, m.petal_inner_radius, m.outer_radius):
        ax.plot(r * np.cos(t), r * np.sin(t), color="0.7", lw=0.8)
    for k in range(6):
        for s in (-1, 1):
            a = np.deg2rad(60 * k) + s * m.petal_half_angle
            ax.plot([m.petal_inner_radius * np.cos(a), m.outer_radius * np.cos(a)],
                    [m.petal_inner_radius * np.sin(a), m.outer_radius * np.sin(a)], color="0.7", lw=0.8)
    idx = np.searchsorted(rd.grid_ids, rd.actuator_mirror)
    xy = rd.grid_xyz[idx, :2]
    sc = ax.scatter(xy[:, 0], xy[:, 1], c=rd.actuator_group, cmap="tab10", s=30, zorder=3)
    for i, (x, y) in enumerate(xy):
        ax.annotate(str(i + 1), (x, y), fontsize=6, ha="center", va="bottom", xytext=(0, 3), textcoords="offset points")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"Actuator map: {rd.actuator_group.size} actuators (0 = central mirror, 1–6 = petals)")
    fig.colorbar(sc, ax=ax, shrink=0.7, label="mirror group")
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def _mesh_top(model, path: Path) -> None:
    _agg()
    cells = _cells(model)
    xyz = model.grid_xyz
    fig, axes = plt.subplots(1, 2, figsize=(14, 7))
    names = model.component_names
    for ax, wanted, title in ((axes[0], "mirror", "mirrors"), (axes[1], "backplane", "back-planes")):
        sel = np.array([(wanted in n) if wanted == "backplane" else (n == "central_mirror" or
                        (n.startswith("petal_") and "backplane" not in n)) for n in names])
        tri = cells["triangle"]
        keep = sel[model.grid_component[tri[:, 0]]]
        ax.triplot(xyz[:, 0], xyz[:, 1], tri[keep], lw=0.2)
        ax.set_aspect("equal")
        ax.set_title(f"{title}: {int(keep.sum())} CTRIA3")
        ax.set_xlabel("x [m]")
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def _lines_3d(ax, model, shape=None, scale=0.0, color="0.3", lw=0.3) -> None:
    cells = _cells(model)
    xyz = model.grid_xyz if shape is None else model.grid_xyz + scale * shape[:, :3]
    segs = []
    for k in ("triangle", "quad"):
        if k in cells:
            c = cells[k]
            segs += [xyz[c[:, [i, (i + 1) % c.shape[1]]]] for i in range(c.shape[1])]
    if "line" in cells:
        segs.append(xyz[cells["line"]])
    ax.add_collection3d(Line3DCollection(np.concatenate(segs), colors=color, linewidths=lw))
    lo, hi = model.grid_xyz.min(axis=0), model.grid_xyz.max(axis=0)
    mid, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def _petal_mode_figure(model, mode: int, path: Path) -> None:
    """Top views of the axial displacement of the mirrors and the back-planes in one mode (cf. study Fig. 3)."""
    _agg()
    cells = _cells(model)
    tri = cells["triangle"]
    xyz = model.grid_xyz
    uz = model.modes.grid_shapes[mode][:, 2]
    names = model.component_names
    comp_of_tri = model.grid_component[tri[:, 0]]
    fig, axes = plt.subplots(1, 2, figsize=(14, 6.5))
    for ax, want, title in ((axes[0], "mirror", "mirrors"), (axes[1], "backplane", "back-planes")):
        sel = np.array([("backplane" in n) if want == "backplane" else
                        (n == "central_mirror" or (n.startswith("petal_") and "backplane" not in n)) for n in names])
        keep = tri[sel[comp_of_tri]]
        lim = float(np.max(np.abs(uz[np.unique(keep)]))) or 1.0
        art = ax.tripcolor(xyz[:, 0], xyz[:, 1], keep, uz, shading="gouraud", cmap="coolwarm", vmin=-lim, vmax=lim)
        fig.colorbar(art, ax=ax, shrink=0.8, label="u_z per unit modal coordinate [m]")
        ax.set_aspect("equal")
        ax.set_title(title)
        ax.set_xlabel("x [m]")
    fig.suptitle(f"First petal-hinge mode: mode {mode + 1}, {model.modes.frequencies_hz[mode]:.3f} Hz")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _spike_mode_figure(model, mode: int, path: Path) -> None:
    """Side view (x–z and y–z) of the beam elements and the optics' outline, undeformed and deformed."""
    _agg()
    cells = _cells(model)
    lines = cells["line"]
    xyz = model.grid_xyz
    shape = model.modes.grid_shapes[mode][:, :3]
    spike = model.grid_component == model.component_names.index("spike")
    amp = float(np.max(np.linalg.norm(shape[spike], axis=1))) or 1.0
    moved = xyz + 0.3 / amp * shape
    fig, axes = plt.subplots(1, 2, figsize=(13, 6.5))
    for ax, (i, label) in zip(axes, ((0, "x [m]"), (1, "y [m]")), strict=True):
        for pts, color, lw in ((xyz, "0.75", 0.5), (moved, "tab:red", 0.8)):
            seg = pts[lines][:, :, [i, 2]]
            ax.plot(seg[:, :, 0].T, seg[:, :, 1].T, color=color, lw=lw)
        ax.set_aspect("equal")
        ax.set_xlabel(label)
        ax.set_ylabel("z [m]")
    fig.suptitle(f"First spike bending: mode {mode + 1}, {model.modes.frequencies_hz[mode]:.3f} Hz "
                 "(beam elements; spike top displaced 0.3 m)")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def write_vtu(model, path: Path) -> None:
    """Mesh with component ids and the first mode shapes as point data (meshio VTU)."""
    cells = _cells(model)
    point_data = {"component": model.grid_component.astype(np.int32)}
    n = min(_N_VTU_MODES, model.modes.count)
    for i in range(n):
        point_data[f"mode_{i + 1:03d}"] = model.modes.grid_shapes[i][:, :3]
    mesh = meshio.Mesh(model.grid_xyz, [(k, v) for k, v in cells.items()], point_data=point_data)
    mesh.field_data = {}
    meshio.write(path, mesh)


def write_all(rd, model, info: dict, out_dir: Path) -> None:
    """Every figure and the VTU file of a built model."""
    fig_dir = Path(out_dir) / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    actuator_map(rd, fig_dir / "actuator_map.png")
    _mesh_top(model, fig_dir / "mesh_top.png")
    _agg()
    fig = plt.figure(figsize=(9, 8))
    _lines_3d(fig.add_subplot(projection="3d"), model)
    fig.savefig(fig_dir / "mesh_3d.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    freqs = model.modes.frequencies_hz
    for key, name, draw in (("petal_hinge_hz", "petal_mode", _petal_mode_figure),
                            ("spike_bending_hz", "spike_mode", _spike_mode_figure)):
        if info.get(key) is not None:
            draw(model, int(np.argmin(np.abs(freqs - info[key]))), fig_dir / f"{name}.png")
    vtk_dir = Path(out_dir) / "vtk"
    vtk_dir.mkdir(exist_ok=True)
    write_vtu(model, vtk_dir / "reference_mesh.vtu")
    np.savetxt(vtk_dir / "frequencies_hz.txt", freqs[:_N_VTU_MODES], header="frequency [Hz] of mode_001 …")
