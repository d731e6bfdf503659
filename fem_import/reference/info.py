"""``model info``: mass budget, frequencies with their dominant component, and the K̄⁻¹ checks.

The dominant component of a mode is the one holding the largest share of its kinetic energy
T_c = Σ_{g ∈ c} m_g |φ_g|² (translational lumped masses of :mod:`.builder`, the mass model MYSTRAN uses).
The petal-hinge frequency is the lowest mode above 1 Hz whose largest share belongs to the six petal
back-planes together (study §2, Fig. 3: petals rotating about their hinges), the spike-bending frequency the
lowest whose largest share is the spike with the secondary mirror (§11).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from activemirror.fem_import.model import FEMODEL_FILE, FEModel, load_femodel
from activemirror.fem_import.reference.builder import COMPONENTS
from activemirror.fem_import.reference.components import COMPONENTS_FILE, load_components, rigid_properties

__all__ = ["model_info", "first_mode_of", "energy_shares", "dominant_components", "category_of", "format_info", "mass_budget"]

logger = logging.getLogger(__name__)

#: Component groups used to recognise the named modes.
CATEGORIES = {
    "mirrors": [n for n in COMPONENTS if n == "central_mirror" or (n.startswith("petal_") and "backplane" not in n)],
    "petal_backplanes": [n for n in COMPONENTS if n.startswith("petal_backplane_")],
    "central_backplane": ["central_backplane"], "actuators": ["actuators"],
    "payload_repository": ["payload_repository"], "bus": ["bus"], "solar_panels": ["solar_panels"],
    "baffle": ["baffle"], "spike": ["spike"],
}
RIGID_HZ = 0.05
#: Study Table 1: attitude PD gains K_P [N·m/rad] and K_D [N·m·s/rad].
ATTITUDE_KP, ATTITUDE_KD = 50.0, 700.0


def category_of(component: str) -> str:
    """The category (:data:`CATEGORIES`) of a component name."""
    return next(cat for cat, names in CATEGORIES.items() if component in names)


def energy_shares(grid_shapes: np.ndarray, grid_mass: np.ndarray, grid_component: np.ndarray) -> np.ndarray:
    """Kinetic-energy share of every component in every mode, (n_modes, n_components), rows summing to 1."""
    t = np.einsum("mgk,mgk,g->mg", grid_shapes[..., :3], grid_shapes[..., :3], grid_mass)
    shares = np.zeros((grid_shapes.shape[0], len(COMPONENTS)))
    for c in range(len(COMPONENTS)):
        shares[:, c] = t[:, grid_component == c].sum(axis=1)
    return shares / np.maximum(shares.sum(axis=1, keepdims=True), 1e-300)


def dominant_components(shares: np.ndarray) -> list[str]:
    """Name of the component with the largest energy share of each mode."""
    return [COMPONENTS[i] for i in np.argmax(shares, axis=1)]


def _category_shares(shares: np.ndarray) -> tuple[list[str], np.ndarray]:
    names = list(CATEGORIES)
    out = np.stack([shares[:, [COMPONENTS.index(n) for n in CATEGORIES[c]]].sum(axis=1) for c in names], axis=1)
    return names, out


def first_mode_of(category: str, freqs: np.ndarray, shares: np.ndarray, above_hz: float = 1.0,
                  min_share: float | None = None) -> tuple[float | None, int | None]:
    """Frequency [Hz] and index of the lowest mode above ``above_hz`` in which ``category``
    (:data:`CATEGORIES`) holds the largest share of the kinetic energy, or at least ``min_share`` of it when
    given; (None, None) if there is none."""
    names, cat = _category_shares(shares)
    k = names.index(category)
    for i, f in enumerate(freqs):
        if f > above_hz and (np.argmax(cat[i]) == k if min_share is None else cat[i, k] >= min_share):
            return float(f), i
    return None, None


def mass_budget(comp: dict) -> dict:
    """Components' mass [kg], centre of mass [m] and principal inertias [kg·m²] from ``components.h5``."""
    table = {}
    for name, c in comp["components"].items():
        table[name] = {"mass_kg": c["mass"], "center_of_mass_m": np.round(c["center_of_mass"], 4).tolist(),
                       "principal_inertia_kgm2": np.round(np.linalg.eigvalsh(c["inertia"]), 3).tolist()}
    return table


def _flexibility(model: FEModel) -> dict:
    f = model.actuator_flexibility()
    sym = 0.5 * (f + f.T)
    eig = np.linalg.eigvalsh(sym)
    return {"n_actuators": int(f.shape[0]),
            "symmetry_error": float(np.max(np.abs(f - f.T)) / np.max(np.abs(f))),
            "min_eigenvalue_m_per_N": float(eig[0]), "max_eigenvalue_m_per_N": float(eig[-1]),
            "diagonal_min_m_per_N": float(np.min(np.diag(f))), "diagonal_max_m_per_N": float(np.max(np.diag(f)))}


def _attitude_check(principal: np.ndarray) -> list[dict]:
    """Closed-loop natural frequency √(K_P/I) [rad/s] and damping ratio K_D/(2√(K_P I)) of the study's
    attitude PD (Table 1) about each principal axis: the gains suit inertias of about 10³ kg·m²."""
    return [{"inertia_kgm2": float(i), "omega_rad_s": float(np.sqrt(ATTITUDE_KP / i)),
             "damping_ratio": float(ATTITUDE_KD / (2.0 * np.sqrt(ATTITUDE_KP * i)))} for i in principal]


def model_info(model_dir: Path, *, model: FEModel | None = None, deck=None) -> dict:
    """Facts of a built reference model (see ``activemirror model info --help`` for the keys).

    Parameters
    ----------
    model_dir : Path
        Folder written by :func:`.build.build_reference_model`.
    model, deck : optional
        Already loaded :class:`FEModel` and :class:`.deck.ReferenceDeck` (saves reading the files).
    """
    model_dir = Path(model_dir)
    model = model if model is not None else load_femodel(model_dir / FEMODEL_FILE)
    comp = load_components(model_dir / COMPONENTS_FILE)
    index = np.searchsorted(comp["grid_ids"], model.grid_ids)
    grid_mass = comp["grid_mass"][index]
    modes = model.modes
    freqs = modes.frequencies_hz
    shares = energy_shares(modes.grid_shapes, grid_mass, model.grid_component)
    dominant = dominant_components(shares)
    petal_hz, _ = first_mode_of("petal_backplanes", freqs, shares)
    spike_hz, _ = first_mode_of("spike", freqs, shares)
    mass = model.mass
    values, axes = mass.attitude_axes  # principal_axes[i] = attitude axis i (column i of the axes)
    booked = rigid_properties(model.grid_xyz, grid_mass, None)
    meta = model.metadata
    n_rigid = int(np.sum(freqs < RIGID_HZ))
    mirror_axial = [float(f) for f, d in zip(freqs, dominant, strict=True)
                    if RIGID_HZ <= f < 1.0 and category_of(d) == "mirrors"]
    return {
        "name": model.name, "preset": meta.get("preset"), "deck_hash": model.deck_hash,
        "total_mass_kg": mass.mass, "center_of_mass_m": mass.center_of_mass.tolist(),
        "inertia_about_com_kgm2": mass.inertia.tolist(), "principal_inertia_kgm2": values.tolist(),
        "principal_axes": axes.T.tolist(), "mass_source": mass.source,
        "booked_mass_kg": booked[0], "gpwg_vs_booked_mass_rel": abs(mass.mass - booked[0]) / booked[0],
        "n_grids": int(model.grid_ids.size), "n_spoints": int(model.spoint_ids.size),
        "dof_modal_deck": 6 * int(model.grid_ids.size), "dof_static_deck": 6 * int(model.grid_ids.size) + int(model.spoint_ids.size),
        "n_modes": modes.count, "n_modes_le_1000hz": int(np.sum(freqs <= 1000.0)),
        "n_modes_le_1000hz_is_lower_bound": bool(freqs[-1] < 1000.0),
        "highest_kept_hz": float(freqs[-1]), "cutoff_reached": meta.get("cutoff_reached") == "True",
        "n_rigid_modes": n_rigid, "min_eigenvalue_rad2_s2": float(modes.eigenvalues.min()),
        "mirror_axial_modes_hz": mirror_axial,
        "first_frequencies": [{"mode": i + 1, "hz": float(freqs[i]), "dominant": dominant[i],
                               "share": float(shares[i].max())} for i in range(min(30, freqs.size))],
        "petal_hinge_hz": petal_hz, "spike_bending_hz": spike_hz,
        "hinge_stiffness_Nm_per_rad": float(comp["attrs"]["hinge_stiffness"]),
        "hinge_inertia_kgm2": float(comp["attrs"]["hinge_inertia"]),
        "hinge_target_hz": None if meta.get("hinge_target_hz") in (None, "None") else float(meta["hinge_target_hz"]),
        "spoint_flexibility": _flexibility(model),
        "modal_damping": float(comp["attrs"]["modal_damping"]),
        # slices run concurrently (eigen_workers): the elapsed time, not the sum of the slices' wall times
        "solve_wall_s": {"modal": float(meta.get("modal_elapsed_s", meta.get("modal_wall_s", "nan"))),
                         "static": float(meta.get("static_wall_s", "nan"))},
        "eigen_workers": int(float(meta.get("eigen_workers", 1))),
        # models built before build version 5 had MYSTRAN SOL 103 slices only
        "eigen_solver": meta.get("eigen_solver", "mystran"),
        "modal_round_cpu_s": float(meta.get("modal_round_cpu_s", "nan")),
        "mass_budget": mass_budget(comp),
        "attitude_pd_table1": _attitude_check(values),
    }


def format_info(info: dict) -> str:
    """Human-readable report: mass budget table, frequencies, checks."""
    lines = [f"reference model {info['name']} (deck {info['deck_hash'][:12]}…)",
             f"{'component':<22}{'mass [kg]':>11}   centre of mass [m]          principal inertia [kg·m²]"]
    for name, row in info["mass_budget"].items():
        com = ", ".join(f"{v:7.3f}" for v in row["center_of_mass_m"])
        pi = ", ".join(f"{v:9.3f}" for v in row["principal_inertia_kgm2"])
        lines.append(f"{name:<22}{row['mass_kg']:11.3f}   ({com})   ({pi})")
    lines.append(f"GPWG total {info['total_mass_kg']:.3f} kg (booked {info['booked_mass_kg']:.3f} kg, "
                 f"rel. diff {info['gpwg_vs_booked_mass_rel']:.1e}); centre of mass "
                 f"{np.round(info['center_of_mass_m'], 4).tolist()} m; principal inertias "
                 f"{np.round(info['principal_inertia_kgm2'], 2).tolist()} kg·m²")
    lines.append(f"DOF: {info['dof_modal_deck']} (modal deck), {info['dof_static_deck']} (static deck); "
                 f"{info['n_modes']} modes kept, {info['n_modes_le_1000hz']} ≤ 1000 Hz, highest {info['highest_kept_hz']:.2f} Hz"
                 + ("" if info["cutoff_reached"] else " (the eigen-solution stopped below the cut-off)")
                 + f"; eigen-solver {info.get('eigen_solver', 'mystran')}")
    att = ", ".join(f"I {a['inertia_kgm2']:.0f}: ω {a['omega_rad_s']:.3f} rad/s, ζ {a['damping_ratio']:.2f}"
                    for a in info["attitude_pd_table1"])
    lines.append(f"attitude PD of study Table 1 (K_P 50, K_D 700) about the principal axes: {att}")
    lines.append(f"rigid-body modes (< {RIGID_HZ} Hz): {info['n_rigid_modes']}; petal hinge {info['petal_hinge_hz']} Hz; "
                 f"spike bending {info['spike_bending_hz']} Hz")
    lines += [f"  mode {r['mode']:3d} {r['hz']:10.4f} Hz  {r['dominant']:<20} ({r['share']:.2f})" for r in info["first_frequencies"]]
    fl = info["spoint_flexibility"]
    lines.append(f"K̄⁻¹ ({fl['n_actuators']}×{fl['n_actuators']}): symmetry error {fl['symmetry_error']:.2e}, "
                 f"eigenvalues {fl['min_eigenvalue_m_per_N']:.3e} … {fl['max_eigenvalue_m_per_N']:.3e} m/N")
    return "\n".join(lines)


def write_info(model_dir: Path) -> Path:
    """Recompute ``info.json`` of ``model_dir``."""
    info = model_info(model_dir)
    path = Path(model_dir) / "info.json"
    path.write_text(json.dumps(info, indent=1))
    return path
