"""Figures in the study's style (§11), drawn from a results dictionary (:func:`.recorder.read_results`).

Figures never rerun a simulation: they read what the run stored. All axes carry SI units.
"""

from __future__ import annotations

import logging
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .los import LineOfSight, enclosing_radius  # noqa: E402

__all__ = ["response_figure", "force_contributions_figure", "actuator_force_figure", "los_figure", "save"]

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
