"""Loop margins of a study's mirror loop: ``activemirror margins STUDY.yaml --out DIR``.

The study's modal model (its reduction settings) seen at the actuators
(:func:`~activemirror.studies.design.control_limit.actuator_modal_plant`) and its mirror controller
(:func:`~activemirror.studies.setup.study.make_controllers`: the Table 2 column or its trend, delay and
extrapolation, filters) give the cut loop of :mod:`activemirror.control.loopsplit`; :mod:`activemirror.control.margins`
gives the singular values, ``‖S‖∞`` and ``‖T‖∞``, the margins of the whole decentralised loop and of each
actuator group (the central mirror, each petal) with the other loops closed, the Nyquist verdict and the
displacement RMS that quantization (white, ``q²/12``) and the sensor and force noise leave; the
closed-loop eigenvalues of :func:`~activemirror.control.analysis.closed_loop_eigenvalues` give the spectral
radius and the least damped poles.  The study's ±200 nm actuator-point requirement stays the pass/fail line
of a design; the margins sit beside it.

Parts: :class:`MarginSettings`, :func:`study_loop`, :func:`actuator_groups`, :class:`MarginReport`,
:func:`analyse`, :func:`write_margins` (``margins.json``, ``margins.md``, ``margins_sigma.png``,
``margins_nyquist.png``, ``margins_bode.png``, atomically), :func:`run_margins`.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from threadpoolctl import threadpool_limits

from activemirror.atomic import atomic_write, atomic_write_text
from activemirror.control.analysis import ModalPlant, closed_loop_eigenvalues
from activemirror.control.loopsplit import BREAK_POINTS, LoopSplit, loop_split
from activemirror.control.margins import (
    LoopMargins,
    Pole,
    disk_limits,
    frequency_grid,
    least_damped_poles,
    loop_margins,
    noise_gains,
    quantization_std,
)
from activemirror.errors import ConfigError
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.studies.design.control_limit import actuator_modal_plant
from activemirror.studies.setup.config import StudyConfig
from activemirror.studies.setup.study import make_controllers

__all__ = ["MarginSettings", "StudyLoop", "study_loop", "actuator_groups", "MarginReport", "analyse",
           "write_margins", "run_margins"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class MarginSettings:
    """Settings of the margin analysis.

    Attributes
    ----------
    at : str
        Break point: ``"input"`` (the commanded forces) or ``"output"`` (the measured displacements).
    n_base : int
        Log-spaced frequencies up to the Nyquist frequency (plus ``per_mode`` around each mode).
    per_mode : int
        Frequencies within ``±6 ξ ω`` of each mode.
    poles : int
        Least damped closed-loop poles to list (0: no closed-loop eigenvalue problem).
    cutoff_hz : float or None
        Modes above it enter as static flexibility only (eq. (26)), for a smaller problem; None: every mode.
    """

    at: str = "input"
    n_base: int = 400
    per_mode: int = 9
    poles: int = 12
    cutoff_hz: float | None = None

    def __post_init__(self):
        if self.at not in BREAK_POINTS:
            raise ConfigError(f"margins: at = {self.at!r}: choose one of {BREAK_POINTS}")
        if self.n_base < 10 or self.per_mode < 0 or self.poles < 0:
            raise ConfigError(f"margins: n_base = {self.n_base} (>= 10), per_mode = {self.per_mode} (>= 0), "
                              f"poles = {self.poles} (>= 0)")
        if self.cutoff_hz is not None and not self.cutoff_hz > 0:
            raise ConfigError(f"margins: cutoff_hz = {self.cutoff_hz} Hz must be > 0 (or None)")


@dataclass(frozen=True)
class StudyLoop:
    """The mirror loop of a study: its modal plant, controller configuration, sample period and the cut loop."""

    plant: ModalPlant
    config: object
    dt: float
    stiffness_n_per_m: np.ndarray | None
    split: LoopSplit


def study_loop(study: StudyConfig, fe, *, cutoff_hz: float | None = None, plant: ModalPlant | None = None
               ) -> StudyLoop:
    """The study's mirror loop on its modal model (``plant`` replaces the model's, e.g. for a robustness sweep)."""
    if plant is None:
        r = study.reduction
        model = modal_model(fe, cutoff_hz=r.cutoff_hz, damping=r.damping, residualize=r.residualize)
        plant = actuator_modal_plant(model, cutoff_hz)
    mirror, _ = make_controllers(study.controller, fe, study.history.step_s)
    stiffness = None if mirror.stiffness is None else np.asarray(mirror.stiffness, float)
    split = loop_split(plant, mirror.config, mirror.dt, stiffness_n_per_m=stiffness)
    return StudyLoop(plant, mirror.config, float(mirror.dt), stiffness, split)


def actuator_groups(fe) -> list[tuple[str, np.ndarray]]:
    """``(name, actuator indices)`` per mirror group: ``central`` for group 0, ``petal g`` for the others."""
    groups = np.asarray(fe.actuators.group)
    return [("central" if g == 0 else f"petal {int(g)}", np.flatnonzero(groups == g)) for g in np.unique(groups)]


@dataclass(frozen=True)
class MarginReport:
    """What :func:`analyse` finds: the frequency-domain picture, the closed-loop eigenvalue verdict and poles."""

    loop: LoopMargins
    spectral_radius: float
    eigen_stable: bool | None
    poles: tuple[Pole, ...]
    control_hz: float
    n_modes: int
    wall_s: float
    quantization_rms_m: float = math.nan
    noise_rms_m: float = math.nan

    @property
    def nyquist_stable(self) -> bool | None:
        return self.loop.nyquist_stable

    def to_json(self) -> dict:
        """Plain data, SI units (frequencies in Hz where the key says so)."""
        lm = self.loop

        def group(g):
            lo, hi, ph = disk_limits(g.disk_margin)
            return {"name": g.name, "channels": len(g.channels), "common": g.common.to_json(),
                    "disk_margin": g.disk_margin, "disk_gain_range": [lo, hi], "disk_phase_deg": ph,
                    "loop_at_a_time_disk": g.loop_at_a_time_disk, "worst_channel": g.worst_channel}

        return {"break_point": lm.at, "control_hz": self.control_hz, "n_modes": self.n_modes,
                "frequencies": int(lm.omega_rad_s.size), "peak_s": lm.peak_s, "peak_s_hz": lm.peak_s_rad_s / (2 * math.pi),
                "peak_t": lm.peak_t, "peak_t_hz": lm.peak_t_rad_s / (2 * math.pi),
                "whole": group(lm.whole), "groups": [group(g) for g in lm.groups],
                "nyquist": {"turns": None if math.isnan(lm.winding) else lm.winding,
                            "open_loop_outside": lm.open_loop_outside, "open_loop_on_circle": lm.open_loop_on_circle,
                            "stable": lm.nyquist_stable},
                "eigenvalues": {"spectral_radius": None if math.isnan(self.spectral_radius) else self.spectral_radius,
                                "stable": self.eigen_stable},
                "least_damped_poles": [{"frequency_hz": p.frequency_hz, "damping_ratio": p.damping_ratio,
                                        "abs_z": abs(p.z)} for p in self.poles],
                "quantization_rms_m": None if math.isnan(self.quantization_rms_m) else self.quantization_rms_m,
                "noise_rms_m": None if math.isnan(self.noise_rms_m) else self.noise_rms_m,
                "wall_s": self.wall_s}


def analyse(loop: StudyLoop, groups, settings: MarginSettings = MarginSettings()) -> MarginReport:
    """Margins, Nyquist verdict and (with ``settings.poles``) the closed-loop eigenvalues of ``loop``."""
    start = time.perf_counter()
    w = frequency_grid(loop.split, settings.n_base, per_mode=settings.per_mode)
    lm = loop_margins(loop.split, groups, at=settings.at, omega_rad_s=np.concatenate([[0.0], w]))
    radius, stable, poles = math.nan, None, ()
    if settings.poles:
        z = closed_loop_eigenvalues(loop.plant, loop.config, loop.dt, stiffness_n_per_m=loop.stiffness_n_per_m)
        radius = float(np.abs(z).max())
        stable = radius < 1.0
        poles = least_damped_poles(z, loop.dt, settings.poles)
    sensor, actuator = loop.config.sensor, loop.config.actuator
    grid = np.concatenate([[0.0], w])
    q_sensor, q_actuator = quantization_std(sensor.bits, sensor.range_m), quantization_std(actuator.bits,
                                                                                        actuator.range_n)
    quant = noise = math.nan
    if stable is not False:
        g_n, g_d = noise_gains(loop.split, grid)
        quant = float(np.sqrt(q_sensor**2 * g_n + q_actuator**2 * g_d).max())
        noise = float(np.sqrt((q_sensor**2 + sensor.noise_std_m**2) * g_n
                              + (q_actuator**2 + actuator.noise_std_n**2) * g_d).max())
    wall = time.perf_counter() - start
    if stable is not None and lm.nyquist_stable is not None and stable != lm.nyquist_stable:
        logger.warning("margins: the Nyquist verdict (%s) and the eigenvalues (%s, max |z| = %.9f) disagree; the "
                       "frequency grid may miss a feature", lm.nyquist_stable, stable, radius)
    return MarginReport(lm, radius, stable, poles, 1.0 / loop.dt, loop.plant.n_modes, wall, quant, noise)


def _fmt(x: float, spec: str = ".3g") -> str:
    return "inf" if math.isinf(x) else ("-" if math.isnan(x) else format(x, spec))


def _table(report: MarginReport, name: str) -> str:
    lm = report.loop
    hz = 1.0 / (2 * math.pi)
    verdict = {True: "stable", False: "unstable", None: "not determined"}
    lines = [f"# Loop margins: {name}", "",
             f"Mirror loop at {report.control_hz:g} Hz, {report.n_modes} modes, cut at the "
             f"{'commanded forces' if lm.at == 'input' else 'measured displacements'}; "
             f"{lm.omega_rad_s.size} frequencies. Nyquist: {verdict[lm.nyquist_stable]} "
             f"({_fmt(lm.winding, '.3f')} turns, {lm.open_loop_outside} open-loop poles outside the unit circle); "
             f"eigenvalues: {verdict[report.eigen_stable]} (max |z| = {_fmt(report.spectral_radius, '.9f')}).", "",
             f"‖S‖∞ = {lm.peak_s:.4g} at {lm.peak_s_rad_s * hz:.4g} Hz, ‖T‖∞ = {lm.peak_t:.4g} at "
             f"{lm.peak_t_rad_s * hz:.4g} Hz.", "",
             "Noise through the closed loop (white, per sample; largest RMS of a true actuator displacement): "
             f"quantization alone (q²/12 of the A/D and D/A steps) {_fmt(report.quantization_rms_m * 1e9, '.3g')} nm, "
             f"with the sensor and force noise {_fmt(report.noise_rms_m * 1e9, '.3g')} nm.", "",
             "Common margins: one gain or phase change in every channel of the group, the other loops closed. "
             "Disk margin: full-block bound of the group (gain range and phase it guarantees together); "
             "loop at a time: the worst single channel.", "",
             "| group | channels | gain margin | at [Hz] | phase margin [deg] | at [Hz] | disk margin | disk gains | "
             "disk phase [deg] | loop-at-a-time disk | worst channel |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for g in (lm.whole, *lm.groups):
        lo, hi, ph = disk_limits(g.disk_margin)
        c = g.common
        lines.append(f"| {g.name} | {len(g.channels)} | {_fmt(c.gain_margin, '.4g')} | "
                     f"{_fmt(c.phase_crossover_rad_s * hz, '.4g')} | {_fmt(c.phase_margin_deg, '.4g')} | "
                     f"{_fmt(c.gain_crossover_rad_s * hz, '.4g')} | {g.disk_margin:.4g} | {lo:.3f}–{_fmt(hi, '.3f')} | "
                     f"{ph:.3g} | {g.loop_at_a_time_disk:.4g} | {g.worst_channel} |")
    if report.poles:
        lines += ["", "Least damped closed-loop poles:", "", "| f [Hz] | damping ratio | \\|z\\| |", "|---|---|---|"]
        lines += [f"| {p.frequency_hz:.5g} | {p.damping_ratio:.4g} | {abs(p.z):.9f} |" for p in report.poles]
    return "\n".join(lines) + "\n"


def _figures(report: MarginReport, out: Path) -> dict[str, Path]:
    matplotlib.use("Agg")

    lm = report.loop
    f = lm.omega_rad_s / (2 * math.pi)
    keep = f > 0
    paths = {}
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.loglog(f[keep], lm.sigma_loop[keep, 0], label="σ̄(L)")
    ax.loglog(f[keep], lm.sigma_loop[keep, -1], label="σ_min(L)")
    ax.loglog(f[keep], lm.sigma_s[keep], label="σ̄(S)")
    ax.loglog(f[keep], lm.sigma_t[keep], label="σ̄(T)")
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set(xlabel="frequency [Hz]", ylabel="singular value [-]", title=f"loop cut at the {lm.at}")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    paths["sigma"] = out / "margins_sigma.png"
    atomic_write(paths["sigma"], lambda tmp: fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    for b in range(lm.loci.shape[1]):
        ax.plot(lm.loci[keep, b].real, lm.loci[keep, b].imag, lw=0.5)
    t = np.linspace(0, 2 * math.pi, 200)
    ax.plot(np.cos(t), np.sin(t), color="0.6", lw=0.8)
    ax.plot([-1], [0], "k+", ms=12)
    ax.set(xlim=(-3, 3), ylim=(-3, 3), xlabel="Re λ", ylabel="Im λ", title="characteristic loci of L (ω ≥ 0)")
    ax.set_aspect("equal")
    paths["nyquist"] = out / "margins_nyquist.png"
    atomic_write(paths["nyquist"], lambda tmp: fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight"))
    plt.close(fig)

    fig, (am, ap) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for g in lm.groups or (lm.whole,):
        l_j = 1.0 / lm.s_diagonal[keep, g.worst_channel] - 1.0
        am.loglog(f[keep], np.abs(l_j), lw=0.8, label=f"{g.name}: channel {g.worst_channel}")
        ap.semilogx(f[keep], np.degrees(np.angle(l_j)), lw=0.8)
    am.axhline(1.0, color="0.6", lw=0.8)
    am.set(ylabel="|l_j|", title="loop at a time, worst channel of each group")
    ap.set(xlabel="frequency [Hz]", ylabel="arg l_j [deg]")
    am.legend(fontsize=7)
    paths["bode"] = out / "margins_bode.png"
    atomic_write(paths["bode"], lambda tmp: fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight"))
    plt.close(fig)
    return paths


def write_margins(report: MarginReport, name: str, out_dir: Path, *, figures: bool = True) -> dict[str, Path]:
    """Write ``margins.json``, ``margins.md`` and (with ``figures``) the three figures under ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "margins.json", "md": out / "margins.md"}
    atomic_write_text(paths["json"], json.dumps({"study": name, **report.to_json()}, indent=2, allow_nan=False))
    atomic_write_text(paths["md"], _table(report, name))
    if figures:
        paths.update(_figures(report, out))
    return paths


def run_margins(study: StudyConfig, fe, out_dir: Path, settings: MarginSettings = MarginSettings(), *,
                figures: bool = True) -> tuple[MarginReport, dict[str, Path]]:
    """:func:`analyse` the study's loop and :func:`write_margins` under ``out_dir``."""
    if study.plant != "modal":
        logger.info("margins: the analysis uses the study's modal model (study plant = %s)", study.plant)
    with threadpool_limits(limits=1, user_api="blas"):
        loop = study_loop(study, fe, cutoff_hz=settings.cutoff_hz)
        report = analyse(loop, actuator_groups(fe), settings)
    return report, write_margins(report, study.name, out_dir, figures=figures)
