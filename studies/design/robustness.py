"""Robustness of a study's mirror loop: how much structural damping the design needs, and what the hinge
frequency, the delay and a stiffness-identification error do to it.

Each point changes the study's modal plant (:func:`~activemirror.studies.design.margins.study_loop`) or its
controller and takes the closed-loop eigenvalues (:func:`~activemirror.control.analysis.closed_loop_eigenvalues`):
the spectral radius ``max |z|`` (stable below 1) and the least damped closed-loop pole.  The families are the
modal damping ``ξ`` of every mode, ``ξ`` of the modes in named frequency bands (around the hinge and interface
modes) with the others at the study's value, the frequencies of a band scaled by ``s`` (a stiffer or softer
hinge: ``ω → s ω`` for its modes), the delay fraction (its eq. (63) compensation kept as the study sets it),
and a relative error ``ε`` of the identified stiffness ``K̄_I = K̄ (1 + ε)`` (uniform) or ``K̄ ∘ (1 + ε N)``
(seeded symmetric ``N``): it changes the gains only where they are scaled with ``γ != 0``, and the sub-step
iteration eq. (68), whose spectral radius is listed.  The *needed damping* is the smallest ``ξ`` (bisected
in ``log ξ``) above which the loop stays stable, for every mode and per band.  The points are independent:
with ``workers`` > 1 they run on Dask (:func:`~activemirror.studies.sweep.dask_map`), the same numbers.

Parts: :class:`RobustnessSettings`, :class:`Point`, :func:`evaluate`, :func:`needed_damping`,
:func:`run_robustness`, :func:`write_robustness` (``robustness.json``, ``robustness.md``, ``robustness.png``),
:func:`study_robustness` (a study file's loop).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from activemirror.atomic import atomic_write, atomic_write_text
from activemirror.control.analysis import ModalPlant, closed_loop_eigenvalues, substep_spectral_radius
from activemirror.control.margins import least_damped_poles
from activemirror.errors import ConfigError
from activemirror.studies.design.margins import study_loop
from activemirror.studies.setup.config import StudyConfig
from activemirror.studies.sweep import dask_map

__all__ = ["RobustnessSettings", "Point", "evaluate", "needed_damping", "run_robustness", "write_robustness",
           "default_bands", "study_robustness"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class RobustnessSettings:
    """What to vary (SI units; frequencies in Hz).

    Attributes
    ----------
    damping : tuple of float
        Modal damping ratios ``ξ`` given to every mode [-].
    bands : tuple of (name, f_lo_hz, f_hi_hz)
        Frequency bands of modes treated apart (e.g. the petal-hinge modes).
    band_damping : tuple of float
        ``ξ`` of the modes of each band, the others at the study's value [-].
    band_scale : tuple of float
        Factors on the frequencies of each band's modes [-] (1: the model).
    delay_fraction : tuple of float
        Delay as a fraction of the sample period [-].
    identification_error : tuple of float
        Relative errors ``ε`` of the identified stiffness [-].
    seed : int
        Seed of the random error pattern ``N``.
    needed_range : (float, float)
        Bracket of the needed-damping bisection [-]; ``needed_tol`` its relative tolerance.
    """

    damping: tuple[float, ...] = (1e-4, 3e-4, 1e-3, 3e-3, 5e-3, 1e-2, 2e-2)
    bands: tuple[tuple[str, float, float], ...] = ()
    band_damping: tuple[float, ...] = (1e-4, 1e-3, 5e-3, 2e-2)
    band_scale: tuple[float, ...] = (0.5, 0.75, 1.5, 2.0)
    delay_fraction: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75)
    identification_error: tuple[float, ...] = (-0.3, -0.1, 0.1, 0.3)
    seed: int = 2007
    needed_range: tuple[float, float] = (1e-6, 2e-2)
    needed_tol: float = 0.05

    def __post_init__(self):
        for name in ("damping", "band_damping"):
            if any(not (0.0 <= x < 1.0) for x in getattr(self, name)):
                raise ConfigError(f"robustness: {name} = {getattr(self, name)}: damping ratios in [0, 1)")
        if any(not s > 0 for s in self.band_scale):
            raise ConfigError(f"robustness: band_scale = {self.band_scale}: factors must be > 0")
        if any(not (0.0 <= d < 1.0) for d in self.delay_fraction):
            raise ConfigError(f"robustness: delay_fraction = {self.delay_fraction}: each in [0, 1)")
        if any(not (-1.0 < e) for e in self.identification_error):
            raise ConfigError(f"robustness: identification_error = {self.identification_error}: each > -1")
        for name, lo, hi in self.bands:
            if not 0 <= lo < hi:
                raise ConfigError(f"robustness: band {name!r} = [{lo}, {hi}] Hz needs 0 <= f_lo < f_hi")
        lo, hi = self.needed_range
        if not 0 < lo < hi < 1:
            raise ConfigError(f"robustness: needed_range = {self.needed_range}: need 0 < lo < hi < 1")


def default_bands(fe) -> tuple[tuple[str, float, float], ...]:
    """The petal-hinge band ``[0.6, 1.4] ×`` the model's hinge target frequency, when its metadata has one."""
    f = fe.metadata.get("hinge_target_hz") if hasattr(fe, "metadata") else None
    return () if not f else (("hinge", 0.6 * float(f), 1.4 * float(f)),)


@dataclass(frozen=True)
class Point:
    """One loop: what was changed, ``max |z|``, the least damped pole (Hz, ξ) and, for the identification
    error, the sub-step spectral radius eq. (68) (NaN otherwise)."""

    family: str
    value: float
    spectral_radius: float
    least_damping: float
    least_damped_hz: float
    substep_radius: float = math.nan

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0


def _poles(plant, config, dt, stiffness=None) -> tuple[float, float, float]:
    z = closed_loop_eigenvalues(plant, config, dt, stiffness_n_per_m=stiffness)
    p = least_damped_poles(z, dt, 1)
    return float(np.abs(z).max()), (p[0].damping_ratio if p else math.nan), (p[0].frequency_hz if p else math.nan)


def _in_band(plant: ModalPlant, lo_hz: float, hi_hz: float) -> np.ndarray:
    f = plant.omega_rad_s / (2 * math.pi)
    return (f >= lo_hz) & (f <= hi_hz)


def _with_damping(plant: ModalPlant, xi: float, mask: np.ndarray | None = None) -> ModalPlant:
    d = plant.damping_ratio.copy()
    d[slice(None) if mask is None else mask] = xi
    return dataclasses.replace(plant, damping_ratio=d)


def _random_pattern(n: int, seed: int) -> np.ndarray:
    g = np.random.default_rng(seed).normal(size=(n, n))
    return (g + g.T) / 2.0


@dataclass(frozen=True)
class _Job:
    """One point to evaluate: the changed loop, or only the sub-step radius (``solve`` False)."""

    family: str
    value: float
    plant: ModalPlant
    config: object
    dt: float
    stiffness: np.ndarray | None
    substep_radius: float = math.nan
    solve: bool = True


def _point(job: _Job) -> Point:
    radius = _poles(job.plant, job.config, job.dt, job.stiffness) if job.solve else (math.nan,) * 3
    return Point(job.family, job.value, *radius, substep_radius=job.substep_radius)


def _jobs(plant: ModalPlant, config, dt: float, stiffness_n_per_m, settings: RobustnessSettings) -> list[_Job]:
    k = stiffness_n_per_m
    jobs = [_Job("nominal", math.nan, plant, config, dt, k)]
    jobs += [_Job("damping, every mode", xi, _with_damping(plant, xi), config, dt, k) for xi in settings.damping]
    for name, lo, hi in settings.bands:
        mask = _in_band(plant, lo, hi)
        if not mask.any():
            logger.warning("robustness: no mode in band %r [%g, %g] Hz", name, lo, hi)
            continue
        jobs += [_Job(f"damping, {name} band", xi, _with_damping(plant, xi, mask), config, dt, k)
                 for xi in settings.band_damping]
        for s in settings.band_scale:
            w = plant.omega_rad_s.copy()
            w[mask] *= s
            jobs.append(_Job(f"frequency scale, {name} band", s, dataclasses.replace(plant, omega_rad_s=w), config,
                             dt, k))
    for f in settings.delay_fraction:
        cfg = dataclasses.replace(config, delay=dataclasses.replace(config.delay, fraction=f))
        jobs.append(_Job("delay fraction", f, plant, cfg, dt, k))
    return jobs + _identification_jobs(plant, config, dt, k, settings)


def evaluate(plant: ModalPlant, config, dt: float, stiffness_n_per_m: np.ndarray | None,
             settings: RobustnessSettings, *, workers: int = 1) -> list[Point]:
    """Every point of the families of the module docstring (one closed-loop eigenvalue problem each), one after
    the other or, with ``workers`` > 1, on a Dask ``LocalCluster`` of that many processes (the same points)."""
    jobs = _jobs(plant, config, dt, stiffness_n_per_m, settings)
    if workers > 1 and len(jobs) > 1:
        return dask_map(jobs, _point, workers)
    return [_point(j) for j in jobs]


def _identification_jobs(plant, config, dt, stiffness, settings) -> list[_Job]:
    if stiffness is None:
        logger.info("robustness: no stiffness in the study (controller.stiffness): the identification error is "
                    "not evaluated")
        return []
    k = np.asarray(stiffness, float)
    pattern = _random_pattern(k.shape[0], settings.seed)
    kp = config.pd2.kp_n_per_m
    gains_move = config.pd2.gamma != 0.0
    out = []
    for kind, make in (("uniform", lambda e: k * (1.0 + e)), ("random", lambda e: k * (1.0 + e * pattern))):
        for e in settings.identification_error:
            k_i = make(e)
            out.append(_Job(f"identification error, {kind}", e, plant, config, dt, k_i,
                            substep_radius=substep_spectral_radius(k, k_i, kp), solve=gains_move))
    return out


def needed_damping(stable_at: Callable[[float], bool], lo: float, hi: float, rel_tol: float = 0.05) -> float:
    """Smallest ``ξ`` in ``[lo, hi]`` above which ``stable_at(ξ)`` holds, bisected in ``log ξ`` (``lo`` when it
    is stable there, ``inf`` when not even at ``hi``; stability is assumed to grow with the damping)."""
    if stable_at(lo):
        return lo
    if not stable_at(hi):
        return math.inf
    while hi / lo > 1.0 + rel_tol:
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if stable_at(mid) else (mid, hi)
    return hi


def run_robustness(plant: ModalPlant, config, dt: float, stiffness_n_per_m: np.ndarray | None,
                   settings: RobustnessSettings, *, workers: int = 1) -> dict:
    """:func:`evaluate` (on ``workers`` processes) and the needed damping, every mode and per band (bisections,
    here): plain data for :func:`write_robustness`."""
    points = evaluate(plant, config, dt, stiffness_n_per_m, settings, workers=workers)
    lo, hi = settings.needed_range

    def stable(p):
        return _poles(p, config, dt, stiffness_n_per_m)[0] < 1.0

    needed = {"every mode": needed_damping(lambda xi: stable(_with_damping(plant, xi)), lo, hi, settings.needed_tol)}
    for name, f_lo, f_hi in settings.bands:
        mask = _in_band(plant, f_lo, f_hi)
        if mask.any():
            needed[f"{name} band"] = needed_damping(lambda xi, m=mask: stable(_with_damping(plant, xi, m)), lo, hi,
                                                    settings.needed_tol)
    return {"points": points, "needed": needed, "settings": settings, "control_hz": 1.0 / dt,
            "n_modes": plant.n_modes}


def _json(result: dict) -> dict:
    def num(x):
        return None if not math.isfinite(x) else float(x)

    return {"control_hz": result["control_hz"], "n_modes": result["n_modes"],
            "settings": dataclasses.asdict(result["settings"]),
            "needed_damping": {k: num(v) for k, v in result["needed"].items()},
            "points": [{"family": p.family, "value": num(p.value), "spectral_radius": num(p.spectral_radius),
                        "stable": p.stable if math.isfinite(p.spectral_radius) else None,
                        "least_damping": num(p.least_damping), "least_damped_hz": num(p.least_damped_hz),
                        "substep_radius": num(p.substep_radius)} for p in result["points"]]}


def _table(result: dict, name: str) -> str:
    s = result["settings"]
    lines = [f"# Robustness of the mirror loop: {name}", "",
             f"Mirror loop at {result['control_hz']:g} Hz, {result['n_modes']} modes; each row one closed-loop "
             "eigenvalue problem (linear loop: no noise, quantization or saturation).", "",
             "## How much damping the design needs", "",
             "Smallest modal damping ratio above which the loop is stable (bisected in log ξ between "
             f"{s.needed_range[0]:g} and {s.needed_range[1]:g}; the lower end means stable even there).", "",
             "| modes | needed ξ |", "|---|---|"]
    lines += [f"| {k} | {'not stable at ' + format(s.needed_range[1], 'g') if math.isinf(v) else format(v, '.3g')} |"
              for k, v in result["needed"].items()]
    lines += ["", "## Points", "",
              "| family | value | max \\|z\\| | stable | least damped pole [Hz] | its ξ | sub-step radius eq. (68) |",
              "|---|---|---|---|---|---|---|"]
    for p in result["points"]:
        radius = "-" if math.isnan(p.spectral_radius) else f"{p.spectral_radius:.9f}"
        stable = "-" if math.isnan(p.spectral_radius) else ("yes" if p.stable else "no")
        lines.append(f"| {p.family} | {'-' if math.isnan(p.value) else format(p.value, 'g')} | {radius} | {stable} | "
                     f"{'-' if math.isnan(p.least_damped_hz) else format(p.least_damped_hz, '.4g')} | "
                     f"{'-' if math.isnan(p.least_damping) else format(p.least_damping, '.3g')} | "
                     f"{'-' if math.isnan(p.substep_radius) else format(p.substep_radius, '.4g')} |")
    return "\n".join(lines) + "\n"


def _figure(result: dict, path: Path) -> None:
    matplotlib.use("Agg")
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    fams = {}
    for p in result["points"]:
        fams.setdefault(p.family, []).append(p)
    for fam, pts in fams.items():
        if fam.startswith("damping"):
            ax.semilogx([p.value for p in pts], [p.spectral_radius - 1.0 for p in pts], "o-", label=fam)
        elif not fam.startswith(("nominal", "identification")):
            bx.plot([p.value for p in pts], [p.spectral_radius - 1.0 for p in pts], "o-", label=fam)
    for a, xl in ((ax, "modal damping ratio ξ [-]"), (bx, "scale or delay fraction [-]")):
        a.axhline(0.0, color="k", lw=0.8)
        a.set(xlabel=xl, ylabel="max |z| - 1 (stable below 0)")
        a.legend(fontsize=7)
        a.grid(True, alpha=0.3)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight"))
    plt.close(fig)


def write_robustness(result: dict, name: str, out_dir: Path, *, figures: bool = True) -> dict[str, Path]:
    """Write ``robustness.json``, ``robustness.md`` and (with ``figures``) ``robustness.png`` under ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "robustness.json", "md": out / "robustness.md"}
    atomic_write_text(paths["json"], json.dumps({"study": name, **_json(result)}, indent=2, allow_nan=False))
    atomic_write_text(paths["md"], _table(result, name))
    if figures:
        paths["png"] = out / "robustness.png"
        _figure(result, paths["png"])
    return paths


def study_robustness(study: StudyConfig, fe, out_dir: Path, settings: RobustnessSettings | None = None, *,
                     cutoff_hz: float | None = None, figures: bool = True, workers: int = 1) -> dict[str, Path]:
    """:func:`run_robustness` on the study's mirror loop (bands default to :func:`default_bands`; ``workers``
    Dask processes) and :func:`write_robustness` under ``out_dir``."""
    settings = settings or RobustnessSettings(bands=default_bands(fe))
    loop = study_loop(study, fe, cutoff_hz=cutoff_hz)
    result = run_robustness(loop.plant, loop.config, loop.dt, loop.stiffness_n_per_m, settings, workers=workers)
    return write_robustness(result, study.name, out_dir, figures=figures)
