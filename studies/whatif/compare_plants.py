"""Modal engine vs Exudyn Guyan path vs Exudyn FFRF system on one reference model (a what-if).

The same command history and the same Table 2 mirror controller (4000 Hz, true K̄ feedforward, Table 1
attitude loop) drive the three plants of one built reference model through
:func:`~.runner.run_closed_loop`; for each plant the table gives

* the first ``n_modes`` elastic eigenfrequencies against the FE (MYSTRAN SOL 103) modes of the model, max
  relative error (modal engine: its modes, eq. (24)–(26); Guyan path: eigenvalues of the condensed K̃, M̃ of
  eq. (43); FFRF: Exudyn's linearization at rest); rigid-body modes (below :data:`RIGID_HZ`) are left out;
* the static flexibility at the actuators against K̄⁻¹ (eq. (22)/(39)), max over the checked columns of each
  column's error relative to its norm (all columns for the modal engine and the Guyan path, closed form;
  :data:`STATIC_COLUMNS` for the FFRF system); the self-equilibrated actuator pairs see the elastic modes only;
* the end-of-step precision (max |error| over the settled part of every command step, §11) [nm];
* the line-of-sight radii (all samples, end of step) [nm] (§10);
* the CPU time (``time.process_time``) and wall time per simulated second.

Why the plants' responses to the §7 noise differ (the Exudyn integrator's input timing, the FFRF system's
modes and damping) is explained in ``docs/design/plant-comparison.md``; :func:`ffrf_modal_plant` is the FFRF
system's linear plant as the mirror loop sees it.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from activemirror.atomic import atomic_write_text
from activemirror.control.analysis import ModalPlant
from activemirror.errors import ConfigError
from activemirror.exudyn_model.damping import damping_matrix
from activemirror.exudyn_model.plant import linearized_modes, linearized_system
from activemirror.exudyn_model.structure import actuator_motion, held_coordinates, linearized_matrices
from activemirror.fem_import.reduction.modal import modal_model
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import Recorder
from activemirror.studies.engine.runner import run_closed_loop
from activemirror.studies.setup.config import ControllerConfig, HistoryConfig
from activemirror.studies.setup.plants import exudyn_plant, reduced_guyan
from activemirror.studies.setup.study import (
    TOLERANCE_M,
    los_geometry,
    make_controllers,
    make_history,
    with_shaping,
)

__all__ = ["PLANT_KINDS", "RIGID_HZ", "PlantRow", "ComparisonSettings", "elastic", "modal_plant_data",
           "guyan_plant_data", "ffrf_plant_data", "ffrf_modal_plant", "run_plant", "compare_plants",
           "comparison_markdown"]

logger = logging.getLogger(__name__)

#: Plants compared, in table order.
PLANT_KINDS = ("modal", "guyan", "exudyn")
#: Modes below this are rigid-body modes [Hz] (the reference model's lowest elastic mode is 0.497 Hz).
RIGID_HZ = 0.05
#: Default actuator columns of the static check: central mirror, petal 1, petal 3 (coarse/standard numbering).
STATIC_COLUMNS = (0, 40, 100)


@dataclass(frozen=True)
class ComparisonSettings:
    """What is run on each plant.

    Attributes
    ----------
    steps : int
        Command steps.
    step_s : float
        Command step duration [s] (the study's 0.5 s; the shaping is scaled to last half a step).
    amplitude_m : float
        Step amplitude on all actuators [m] (``kind = "step"``) or random amplitude (``"random"``).
    kind : {"step", "random"}
        History kind (:class:`~.config.HistoryConfig`).
    ideal : bool
        Sensor/actuator noise and quantization off (the difference is then the plants' alone).
    n_modes : int
        Elastic frequencies compared.
    seed : int
        History and noise seed (the same for the three plants).
    """

    steps: int = 2
    step_s: float = 0.5
    amplitude_m: float = 1e-6
    kind: str = "step"
    ideal: bool = False
    n_modes: int = 20
    seed: int = 0


@dataclass(frozen=True)
class PlantRow:
    """One plant's line of the table (units in the names)."""

    plant: str
    frequencies_hz: tuple
    max_frequency_error: float
    max_static_error: float
    static_columns: int
    end_of_step_precision_nm: float
    los_all_nm: float
    los_end_nm: float
    cpu_per_simulated_s: float
    wall_per_simulated_s: float


def elastic(frequencies_hz, n: int) -> np.ndarray:
    """The first ``n`` frequencies above :data:`RIGID_HZ` (ascending)."""
    f = np.sort(np.asarray(frequencies_hz, float))
    return f[f > RIGID_HZ][:n]


def _elastic_flexibility(w2: np.ndarray, phi: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """C Φ diag(1/ω²) Φᵀ B over the elastic modes of mass-normalised Φ (rigid null space projected out)."""
    keep = np.sqrt(np.abs(w2)) / (2 * np.pi) > RIGID_HZ
    return (c @ phi[:, keep]) @ np.diag(1.0 / w2[keep]) @ (phi[:, keep].T @ b)


def modal_plant_data(fe, *, cutoff_hz: float = 1000.0, damping: float = 0.005):
    """(plant, frequencies [Hz], static actuator flexibility [m/N]) of the modal engine (eq. (24)–(26))."""
    model = modal_model(fe, cutoff_hz=cutoff_hz, damping=damping, residualize=True)
    ins, outs = model.inputs.slice("actuator_force"), model.outputs.slice("actuator_displacement")
    n = model.omega.size
    flex = _elastic_flexibility(model.omega ** 2, np.eye(n), model.B[:, ins], model.C_q[outs]) + model.D[outs, ins]
    return ModalEngine(model), model.frequencies_hz, flex


def guyan_plant_data(fe, model_dir, *, control_dt_s: float, delay_fraction: float, damping: float = 0.005):
    """(plant, frequencies [Hz], static actuator flexibility [m/N]) of the Guyan path (eq. (41)–(47))."""
    gm = reduced_guyan(fe, model_dir, damping=damping)
    w2, phi = sla.eigh(0.5 * (gm.K + gm.K.T), 0.5 * (gm.M + gm.M.T))
    flex = _elastic_flexibility(w2, phi, gm.B[:, gm.inputs.slice("actuator_force")],
                                gm.C_q[gm.outputs.slice("actuator_displacement")])
    plant = exudyn_plant("guyan", fe, model_dir, control_dt_s=control_dt_s, delay_fraction=delay_fraction,
                         zeta=damping)
    return plant, np.sqrt(np.abs(w2)) / (2 * np.pi), flex


def ffrf_plant_data(fe, model_dir, *, control_dt_s: float, delay_fraction: float, n_modes: int,
                    columns=STATIC_COLUMNS, damping: float = 0.005):
    """(plant, frequencies [Hz], static flexibility columns ``columns`` [m/N], (n_a, len(columns))) of the
    Exudyn FFRF system, from one Exudyn linearization at rest.

    The static response to a unit actuator force pair: Exudyn's stiffness Jacobian with the Euler-parameter
    constraints projected out and the bus body clamped (the pair is self-equilibrated, so the relative
    displacements do not depend on the support), outputs linearized by finite differences of the exact
    actuator displacements (as tests/exudyn_model/test_reference_model.py).
    """
    plant = exudyn_plant("exudyn", fe, model_dir, control_dt_s=control_dt_s, delay_fraction=delay_fraction,
                         zeta=damping)
    settings = plant.stepper.simulation_settings
    mats = linearized_system(plant.exu, plant.mbs, settings)
    w2, _ = linearized_modes(plant.exu, plant.mbs, settings, n_modes + 6, matrices=mats)
    _, k, c_ae = mats
    sy = plant.system
    n2 = k.shape[0]
    bus = sy.bodies[plant.structure.bus].rigid_coords
    keep = np.setdiff1d(np.arange(n2), bus)
    basis = sla.null_space(c_ae[np.ix_(np.flatnonzero(np.abs(c_ae[:, bus]).sum(axis=1) == 0), keep)])
    k_n = basis.T @ k[np.ix_(keep, keep)] @ basis
    q0 = sy.q_total()
    y0 = sy.actuator_displacement(q0)
    fd = 1e-8
    c_out = np.column_stack([(sy.actuator_displacement(q0 + fd * e) - y0) / fd for e in np.eye(n2)])
    cols = []
    for j in columns:
        u = np.zeros(plant.n_actuators)
        u[j] = 1.0
        sy.paths.set_force(u)
        q = np.zeros(n2)
        for g in sy.paths.groups:
            q[g.ltg] += g.user_force(np.zeros(g.ltg.size), np.zeros(g.ltg.size))
        x = np.zeros(n2)
        x[keep] = basis @ np.linalg.solve(k_n, basis.T @ q[keep])
        cols.append(c_out @ x)
    sy.paths.set_force(np.zeros(plant.n_actuators))
    plant.reset()
    return plant, np.sqrt(np.abs(w2)) / (2 * np.pi), np.column_stack(cols)


def ffrf_modal_plant(structure, *, cutoff_hz: float = 1000.0) -> ModalPlant:
    r"""The FFRF structure's linear plant as the mirror loop sees it (:class:`~activemirror.control.analysis.ModalPlant`).

    The undamped modes of :func:`~activemirror.exudyn_model.structure.linearized_matrices` (held frames
    eliminated; dense ``eigh``), the modes below ``cutoff_hz`` [Hz] with the diagonal of their damping
    :math:`\zeta_i = \varphi_i^TC\varphi_i / 2\omega_i` (:func:`~activemirror.exudyn_model.damping.damping_matrix`;
    exact for the system modal damping, whose modes below its cut-off do not couple), the actuator rows
    :math:`X = a_i^T(\text{mirror} - \text{base})\Phi` (collocated force pairs) and the residual flexibility of
    the elastic modes above ``cutoff_hz`` (eq. (26)), as the modal engine's loop is formed
    (:func:`~activemirror.studies.design.control_limit.actuator_modal_plant`).
    """
    m, k, blocks = linearized_matrices(structure)
    free = np.setdiff1d(np.arange(m.shape[0]), held_coordinates(structure, blocks))
    m, k = m[np.ix_(free, free)], k[np.ix_(free, free)]
    c = damping_matrix(structure)[np.ix_(free, free)]
    w2, phi = sla.eigh(k, m)
    acts = structure.actuators
    x = np.vstack([acts.axis[i] @ actuator_motion(structure, i, blocks)[:, free] for i in range(acts.n)]) @ phi
    w = np.sqrt(np.maximum(w2, 0.0))
    elastic = w > 2 * np.pi * RIGID_HZ
    low = elastic & (w <= 2 * np.pi * cutoff_hz)
    high = elastic & ~low
    seen = low & (np.abs(x).max(axis=0) > 1e-12 * np.abs(x).max())
    zeta = np.einsum("ij,ij->j", phi[:, seen], c @ phi[:, seen]) / (2 * w[seen])
    return ModalPlant(w[seen], zeta, x[:, seen], (x[:, high] / w2[high]) @ x[:, high].T)


def _static_error(flex: np.ndarray, reference: np.ndarray) -> float:
    """Max over columns of ‖flex_j − K̄⁻¹_j‖ / ‖K̄⁻¹_j‖."""
    return float(np.max(np.linalg.norm(flex - reference, axis=0) / np.linalg.norm(reference, axis=0)))


def run_plant(plant, fe, settings: ComparisonSettings, *, warm_up: bool = False) -> dict:
    """Run the comparison's history on ``plant``: end-of-step precision, LOS radii [nm], CPU and wall time per
    simulated second, and the actuator displacement history [m] (every sample).

    ``warm_up``: first run a 5 ms step untimed (then ``plant.reset()``), so that the timing leaves out the
    one-time compilation of the modal engine's loop; the Exudyn plants' first Jacobian stays in their time."""
    s = settings
    history = make_history(HistoryConfig(kind=s.kind, amplitude_m=s.amplitude_m, steps=s.steps, step_s=s.step_s,
                                         seed=s.seed), fe)
    mirror, attitude = make_controllers(ControllerConfig(noise=not s.ideal, quantization=not s.ideal, seed=s.seed),
                                        fe, s.step_s)
    mirror = with_shaping(mirror, 2.0 / s.step_s, seed=s.seed)  # half the step, as the study's 4 Hz for 0.5 s
    rec = Recorder(plant.n_actuators, mirror.dt, s.step_s, decimate=1, tolerance_m=TOLERANCE_M,
                   n_los=plant.n_los)
    if warm_up:  # compile the modal engine's fused loop (numba) outside the timed run
        short = make_history(HistoryConfig(kind="step", amplitude_m=s.amplitude_m, steps=1, step_s=0.005), fe)
        run_closed_loop(plant, with_shaping(mirror, 400.0), short, attitude=None, progress=False,
                        recorder=Recorder(plant.n_actuators, mirror.dt, 0.005, n_los=plant.n_los))
        plant.reset()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    run_closed_loop(plant, mirror, history, attitude=attitude, recorder=rec, progress=False)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    out = {"end_of_step_precision_nm": float(np.max(rec.step_metric("max_error_settled_m")) * 1e9),
           "cpu_per_simulated_s": cpu / history.duration_s, "wall_per_simulated_s": wall / history.duration_s,
           "displacement_m": rec.history("displacement_m"), "los_all_nm": float("nan"), "los_end_nm": float("nan")}
    los = los_geometry(fe)
    if los is not None and rec.history("los_points").size:
        out["los_all_nm"] = float(np.max(np.linalg.norm(los.error(rec.history("los_points")), axis=-1)) * 1e9)
        out["los_end_nm"] = float(np.max(np.linalg.norm(los.error(rec.step_metric("los_points_end")), axis=-1))
                                  * 1e9)
    return out


def compare_plants(fe, model_dir, settings: ComparisonSettings = ComparisonSettings(), *,
                   plants=PLANT_KINDS, out_dir: Path | None = None) -> tuple[list[PlantRow], dict]:
    """Build and run the plants of the reference model in ``model_dir`` (``fe`` its femodel); return the rows
    and the actuator displacement histories per plant; write ``out_dir/compare_plants.{md,json}`` if given.

    Raises
    ------
    ConfigError
        For an unknown plant or a model folder that is not a built reference model (:mod:`.plants`).
    """
    unknown = [p for p in plants if p not in PLANT_KINDS]
    if unknown:
        raise ConfigError(f"plants {unknown}: allowed {list(PLANT_KINDS)}")
    c = ControllerConfig()  # Table 2 at 4000 Hz, half-sample delay (§7)
    dt, delay = 1.0 / c.control_hz, c.delay_fraction
    reference = fe.actuator_flexibility()
    fe_modes = elastic(fe.modes.frequencies_hz, settings.n_modes)
    columns = tuple(j for j in STATIC_COLUMNS if j < reference.shape[0])
    rows, histories = [], {}
    for kind in plants:
        cols = tuple(range(reference.shape[0]))  # every actuator column (closed-form flexibilities)
        if kind == "modal":
            plant, f, flex = modal_plant_data(fe)
        elif kind == "guyan":
            plant, f, flex = guyan_plant_data(fe, model_dir, control_dt_s=dt, delay_fraction=delay)
        else:  # a static solve and finite-difference outputs per column: the STATIC_COLUMNS only
            cols = columns
            plant, f, flex = ffrf_plant_data(fe, model_dir, control_dt_s=dt, delay_fraction=delay,
                                             n_modes=settings.n_modes, columns=columns)
        f = elastic(f, settings.n_modes)
        m = min(f.size, fe_modes.size)
        run = run_plant(plant, fe, settings, warm_up=kind == "modal")
        histories[kind] = run.pop("displacement_m")
        rows.append(PlantRow(kind, tuple(float(x) for x in f), float(np.max(np.abs(f[:m] / fe_modes[:m] - 1))),
                             _static_error(flex, reference[:, list(cols)]), len(cols), **run))
        logger.info("compare-plants: %s done (%.0f s CPU per simulated s)", kind, run["cpu_per_simulated_s"])
    if out_dir is not None:
        write_comparison(Path(out_dir), rows, settings, fe, fe_modes)
    return rows, histories


def comparison_markdown(rows: list[PlantRow], settings: ComparisonSettings, fe_modes: np.ndarray,
                        model: str = "") -> str:
    """The markdown table of :func:`compare_plants`."""
    head = ("| plant | max rel. freq. error (first {n} elastic) | max rel. static error vs K̄⁻¹ | end-of-step "
            "precision [nm] | LOS all [nm] | LOS end-of-step [nm] | CPU s / simulated s | wall s / simulated s |")
    lines = [f"# Modal vs Guyan vs FFRF{f' ({model})' if model else ''}", "",
             f"History: {settings.kind}, {settings.steps} × {settings.step_s:g} s, amplitude "
             f"{settings.amplitude_m * 1e6:g} µm; Table 2 controller at 4000 Hz"
             f"{' (noise and quantization off)' if settings.ideal else ''}; shaping at {2 / settings.step_s:g} Hz.",
             "", head.format(n=len(fe_modes)), "|" + "---|" * 8]
    for r in rows:
        lines.append(f"| {r.plant} | {r.max_frequency_error:.3g} | {r.max_static_error:.3g} | "
                     f"{r.end_of_step_precision_nm:.4g} | {r.los_all_nm:.4g} | {r.los_end_nm:.4g} | "
                     f"{r.cpu_per_simulated_s:.4g} | {r.wall_per_simulated_s:.4g} |")
    lines += ["", "Static error: max over the checked actuator columns of ‖flexibility_j − K̄⁻¹_j‖ / ‖K̄⁻¹_j‖ ("
              + ", ".join(f"{r.plant}: {r.static_columns}" for r in rows) + " columns)."]
    lines += ["", "| mode | FE [Hz] | " + " | ".join(f"{r.plant} [Hz]" for r in rows) + " |",
              "|" + "---|" * (2 + len(rows))]
    for i, f0 in enumerate(fe_modes):
        cells = [f"{r.frequencies_hz[i]:.4g}" if i < len(r.frequencies_hz) else "" for r in rows]
        lines.append(f"| {i + 1} | {f0:.4g} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_comparison(out_dir: Path, rows: list[PlantRow], settings: ComparisonSettings, fe,
                     fe_modes: np.ndarray) -> Path:
    """Write ``compare_plants.md`` and ``compare_plants.json`` atomically; return the markdown path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    md = out_dir / "compare_plants.md"
    atomic_write_text(md, comparison_markdown(rows, settings, fe_modes, fe.name))
    data = {"model": fe.name, "deck_hash": fe.deck_hash, "settings": dataclasses.asdict(settings),
            "fe_frequencies_hz": [float(x) for x in fe_modes], "rows": [dataclasses.asdict(r) for r in rows]}
    atomic_write_text(out_dir / "compare_plants.json", json.dumps(data, indent=1))
    return md
