"""Scalar metrics of one closed-loop run, read from its results file (:func:`.recorder.read_results`).

These are the quantities the study's §11 statements are about; the campaign compares them with the study
and sweeps tabulate and plot them. Per-command-step quantities come from the recorder's full-rate metrics;
quantities over time (tracking, per-actuator forces, line of sight, attitude) come from the decimated
histories, so they are maxima over the stored samples (``output.decimate``). The surface metrics
(:func:`surface_summary`) come from the run's mirror-surface step (:func:`.surface.study_surface`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from activemirror.studies.engine.los import LineOfSight, enclosing_radius

__all__ = ["METRICS", "ActuatorGeometry", "run_metrics", "surface_summary", "SURFACE_SUMMARY"]

#: name → (unit, meaning)
METRICS = {
    "command_steps": ("-", "command steps completed"),
    "max_error_end_nm": ("nm", "largest |actuator error| over the final settled window (last 20 %) of any step"),
    "median_error_end_nm": ("nm", "median over steps of the settled-window error"),
    "max_error_unsaturated_nm": ("nm", "max_error_end_nm over the steps in which no actuator force saturated"),
    "surface_rms_nm": ("nm", "largest RMS of the settled mirror-surface error over the full aperture (every mirror "
                       "grid; the worst command step; NaN without a mirror surface), beside the ±200 nm at the "
                       "actuator points"),
    "surface_pv_nm": ("nm", "largest peak-to-valley of the settled mirror-surface error (the worst command step)"),
    "wavefront_rms_nm": ("nm", "largest wavefront RMS: twice the surface RMS after the full-aperture piston, tip and "
                         "tilt (the worst command step)"),
    "strehl_min": ("-", "smallest Strehl ratio exp(-(2π σ_wf / λ)²) of a settled step, at output.wavelength_m"),
    "settle_fraction_max": ("-", "largest fraction of a step after which all actuators stay within ±200 nm"),
    "max_force_n": ("N", "largest |actuator force|"),
    "saturated": ("-", "any actuator force saturated (0.2 N)"),
    "force_central_n": ("N", "largest |force| of the central-mirror actuator nearest the axis"),
    "force_outer_petal_n": ("N", "largest |force| of the petal actuator farthest from the axis"),
    "tracking_rms_nm": ("nm", "RMS of displacement minus the shaped request, all actuators and samples"),
    "los_all_nm": ("nm", "radius enclosing every LOS projection on the sensor plane (Fig. 17 red)"),
    "los_end_nm": ("nm", "radius enclosing the end-of-step LOS projections (Fig. 17 green)"),
    "los_settled_nm": ("nm", "radius enclosing the LOS projections over the final 20 % of every step"),
    "attitude_max_rad": ("rad", "largest |attitude angle|"),
    "attitude_final_fraction": ("-", "max over axes of |final angle - command| / |command| (commanded axes)"),
    "torque_max_nm": ("N m", "largest |attitude torque|"),
    "wall_per_simulated_s": ("-", "wall-clock seconds per simulated second"),
    "sensor_range_exceeded": ("-", "fraction of the control samples with some |actuator displacement| beyond the "
                              "position-sensor range (Table 2: ±0.5 mm), where the measurement clips (runner)"),
    "sensor_range_first_s": ("s", "time of the first sample beyond the position-sensor range (NaN: none)"),
}


@dataclass(frozen=True)
class ActuatorGeometry:
    """Where the actuators are: positions [m] (basic frame, z = spin axis) and mirror of each (0 = central)."""

    xyz: np.ndarray
    group: np.ndarray

    @classmethod
    def of(cls, fe) -> ActuatorGeometry:
        """From an :class:`~activemirror.fem_import.model.FEModel` (mirror attachment grids of the actuators)."""
        act = fe.actuators
        return cls(np.asarray(fe.grid_xyz[fe.grid_index(act.mirror_grid_ids)], float), np.asarray(act.group))

    def central_and_outer(self) -> tuple[int, int]:
        """Index of the central-mirror actuator nearest the axis and of the actuator farthest from it (§11,
        Fig. 20 vs Fig. 21)."""
        radius = np.hypot(self.xyz[:, 0], self.xyz[:, 1])
        central = np.flatnonzero(self.group == 0)
        inner = int(central[np.argmin(radius[central])]) if central.size else int(np.argmin(radius))
        return inner, int(np.argmax(radius))


def _settled_mask(time_s: np.ndarray, step_s: float, fraction: float) -> np.ndarray:
    phase = np.mod(time_s - 1e-12, step_s) / step_s
    return phase >= 1.0 - fraction


def run_metrics(results: dict, geometry: ActuatorGeometry | None = None, los: LineOfSight | None = None,
                attitude_command_rad=None) -> dict:
    """The :data:`METRICS` of one run (those that need missing inputs are NaN).

    Parameters
    ----------
    results : dict
        From :func:`~.recorder.read_results`.
    geometry : ActuatorGeometry, optional
    los : LineOfSight, optional
    attitude_command_rad : (3,) array, optional
        Commanded attitude [rad] of the last step.
    """
    steps, h, attrs = results["steps"], results["history"], results["attrs"]
    nan = float("nan")
    err = np.asarray(steps["max_error_settled_m"], float)
    sat = np.asarray(steps["any_saturated"], bool)
    out = {
        "command_steps": int(err.size),
        "max_error_end_nm": float(err.max() * 1e9) if err.size else nan,
        "median_error_end_nm": float(np.median(err) * 1e9) if err.size else nan,
        "max_error_unsaturated_nm": float(err[~sat].max() * 1e9) if (~sat).any() else nan,
        "settle_fraction_max": float(np.max(steps["settle_fraction"])) if err.size else nan,
        "max_force_n": float(np.max(steps["max_force_n"])) if err.size else nan,
        "saturated": bool(np.any(steps["any_saturated"])),
        "wall_per_simulated_s": float(attrs.get("wall_per_simulated_s", nan)),
        # counted by the runner at every control sample (files written before it have none: NaN)
        "sensor_range_exceeded": float(attrs.get("sensor_range_exceeded", nan)),
        "sensor_range_first_s": float(attrs.get("sensor_range_first_s", nan)),
    }
    force = np.abs(np.asarray(h["force_n"], float))
    if geometry is not None and force.size:
        inner, outer = geometry.central_and_outer()
        out["force_central_n"] = float(force[:, inner].max())
        out["force_outer_petal_n"] = float(force[:, outer].max())
    else:
        out["force_central_n"] = out["force_outer_petal_n"] = nan
    if h["displacement_m"].size:
        out["tracking_rms_nm"] = float(np.sqrt(np.mean((h["displacement_m"] - h["requested_m"]) ** 2)) * 1e9)
    else:
        out["tracking_rms_nm"] = nan
    out.update(_los_metrics(results, los))
    out.update(_attitude_metrics(h, attitude_command_rad))
    out.update(surface_summary(None))  # filled in from the run's surface step (surface.study_surface)
    return out


#: The surface metrics of :func:`surface_summary`.
SURFACE_SUMMARY = ("surface_rms_nm", "surface_pv_nm", "wavefront_rms_nm", "strehl_min")


def surface_summary(surface=None) -> dict[str, float]:
    """The :data:`SURFACE_SUMMARY` metrics of a run's :class:`~.surface.SurfaceMetrics` ``surface`` (per command
    step): the worst step of each, in nm; NaN for a run without a mirror surface (None)."""
    if surface is None or np.size(surface.rms_m) == 0:
        return dict.fromkeys(SURFACE_SUMMARY, float("nan"))
    return {"surface_rms_nm": float(np.max(surface.rms_m) * 1e9), "surface_pv_nm": float(np.max(surface.pv_m) * 1e9),
            "wavefront_rms_nm": float(np.max(surface.wavefront_rms_m) * 1e9),
            "strehl_min": float(np.min(surface.strehl))}


def _los_metrics(results: dict, los: LineOfSight | None) -> dict:
    h = results["history"]
    if los is None or not h["los_points"].size:
        return {"los_all_nm": float("nan"), "los_end_nm": float("nan"), "los_settled_nm": float("nan")}
    err = los.error(h["los_points"])
    settled = _settled_mask(h["time_s"], float(results["attrs"]["command_step_s"]),
                            float(results["attrs"].get("settled_fraction", 0.2)))
    return {"los_all_nm": enclosing_radius(err) * 1e9,
            "los_end_nm": enclosing_radius(los.error(results["steps"]["los_points_end"])) * 1e9,
            "los_settled_nm": enclosing_radius(err[settled]) * 1e9}


def _attitude_metrics(h: dict, command) -> dict:
    att = np.asarray(h["attitude_rad"], float)
    torque = np.asarray(h["torque_nm"], float)
    out = {"attitude_max_rad": float(np.abs(att).max()) if att.size else float("nan"),
           "torque_max_nm": float(np.abs(torque).max()) if torque.size else float("nan"),
           "attitude_final_fraction": float("nan")}
    if command is not None and att.size:
        command = np.asarray(command, float)
        axes = np.abs(command) > 0
        if axes.any():
            out["attitude_final_fraction"] = float(np.max(np.abs(att[-1, axes] - command[axes]) / np.abs(command[axes])))
    return out
