"""``model info`` for any model folder: mass properties, modes with their dominant component, K̄⁻¹ checks.

The dominant component of a mode is the one holding the largest share of its kinetic energy
T_c = Σ_{g ∈ c} m_g |φ_g|², with m_g the translational mass of grid g on the A-set mass matrix (the mean of its
translational diagonal terms: lumped masses exactly, in any CD frame) when the folder has ``matrices.npz``; the
component masses listed are these A-set masses (mass on SPC'd grids or dependent DOFs is not in them). A mode
is rigid when a rigid motion fits its translations (:func:`.importer.rigid_mode_count`).
The actuator flexibility K̄⁻¹ (study eq. (22)/(39)) should be symmetric (Maxwell–Betti) and positive definite.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from activemirror.fem_import.importer import rigid_mode_count
from activemirror.fem_import.model import FEModel, load_femodel, model_file
from activemirror.fem_import.reduction.matrices import MATRICES_FILE, FEMatrices, load_matrices

__all__ = ["grid_masses", "folder_info", "format_folder_info"]

logger = logging.getLogger(__name__)

#: Frequencies listed by ``model info``.
N_LISTED = 30


def grid_masses(model: FEModel, matrices: FEMatrices) -> np.ndarray:
    """Translational mass [kg] of every grid of ``model``: the mean of its translational diagonal terms of the A-set
    mass matrix (0 for grids without translations in it)."""
    diag = matrices.mass.diagonal()
    out = np.zeros(model.grid_ids.size)
    trans = (matrices.dofs[:, 1] >= 1) & (matrices.dofs[:, 1] <= 3)
    rows = np.searchsorted(model.grid_ids, matrices.dofs[trans, 0])
    ok = (rows < model.grid_ids.size) & (model.grid_ids[np.minimum(rows, model.grid_ids.size - 1)] ==
                                          matrices.dofs[trans, 0])
    count = np.zeros(model.grid_ids.size)
    np.add.at(out, rows[ok], diag[trans][ok])
    np.add.at(count, rows[ok], 1.0)
    return np.divide(out, count, out=np.zeros_like(out), where=count > 0)


def _flexibility(model: FEModel) -> dict | None:
    if model.actuators is None or model.influence is None:
        return None
    f = model.actuator_flexibility()
    eig = np.linalg.eigvalsh(0.5 * (f + f.T))
    return {"n_actuators": int(f.shape[0]),
            "symmetry_error": float(np.max(np.abs(f - f.T)) / np.max(np.abs(f))),
            "min_eigenvalue_m_per_N": float(eig[0]), "max_eigenvalue_m_per_N": float(eig[-1]),
            "positive_definite": bool(eig[0] > 0.0)}


def _modes(model: FEModel, grid_mass: np.ndarray | None) -> dict:
    modes = model.modes
    if modes is None:
        return {"n_modes": 0, "n_rigid_modes": 0, "first_frequencies": []}
    freqs = modes.frequencies_hz
    rows = []
    if grid_mass is not None and len(model.component_names):
        t = np.einsum("mgk,mgk,g->mg", modes.grid_shapes[..., :3], modes.grid_shapes[..., :3], grid_mass)
        shares = np.stack([t[:, model.grid_component == c].sum(axis=1) for c in range(len(model.component_names))],
                          axis=1)
        shares /= np.maximum(shares.sum(axis=1, keepdims=True), 1e-300)
    else:
        shares = None
    for i in range(min(N_LISTED, modes.count)):
        row = {"mode": i + 1, "hz": float(freqs[i])}
        if shares is not None:
            c = int(np.argmax(shares[i]))
            row |= {"dominant": model.component_names[c], "share": float(shares[i, c])}
        rows.append(row)
    meta = model.metadata
    return {"n_modes": modes.count, "n_rigid_modes": rigid_mode_count(modes, model.grid_xyz),
            "highest_hz": float(freqs[-1]) if freqs.size else None,
            "complete_to_hz": float(meta["complete_to_hz"]) if "complete_to_hz" in meta else None,
            "normalization": modes.normalization, "first_frequencies": rows}


def folder_info(model_dir: Path) -> dict:
    """Facts of any model folder (``femodel.h5`` or ``model.h5``, and ``matrices.npz`` when present)."""
    model_dir = Path(model_dir)
    model = load_femodel(model_file(model_dir))
    matrices = load_matrices(model_dir / MATRICES_FILE) if (model_dir / MATRICES_FILE).is_file() else None
    grid_mass = grid_masses(model, matrices) if matrices is not None else None
    info = {"name": model.name, "source": model.source, "deck_hash": model.deck_hash,
            "solver": model.metadata.get("solver"), "eigen_solver": model.metadata.get("eigen_solver"),
            "n_grids": int(model.grid_ids.size), "n_spoints": int(model.spoint_ids.size),
            "n_actuators": 0 if model.actuators is None else model.actuators.count,
            "components": {name: int(np.count_nonzero(model.grid_component == c))
                           for c, name in enumerate(model.component_names)},
            "a_set_dofs": None if matrices is None else matrices.size}
    if model.mass is not None:
        values, axes = model.mass.attitude_axes  # principal_axes[i] = attitude axis i (column i of the axes)
        info |= {"total_mass_kg": model.mass.mass, "center_of_mass_m": model.mass.center_of_mass.tolist(),
                 "inertia_about_com_kgm2": model.mass.inertia.tolist(), "principal_inertia_kgm2": values.tolist(),
                 "principal_axes": axes.T.tolist(), "mass_source": model.mass.source}
    if grid_mass is not None:
        info["component_a_set_mass_kg"] = {name: float(grid_mass[model.grid_component == c].sum())
                                     for c, name in enumerate(model.component_names)}
    info |= _modes(model, grid_mass)
    info["spoint_flexibility"] = _flexibility(model)
    info["support"] = model.metadata.get("support") or None
    return info


def format_folder_info(info: dict) -> str:
    """Human-readable report of :func:`folder_info`."""
    lines = [f"model {info['name']} from {info['source']} ({info['solver']}; deck {info['deck_hash'][:12]}…)",
             f"{info['n_grids']} grids, {info['n_spoints']} SPOINTs, {info['n_actuators']} actuators"
             + (f", {info['a_set_dofs']} A-set DOFs" if info["a_set_dofs"] else "")]
    masses = info.get("component_a_set_mass_kg", {})
    for name, n in info["components"].items():
        lines.append(f"  {name:<22}{n:6d} grids" + (f"  {masses[name]:11.5g} kg on the A-set" if name in masses else ""))
    if "total_mass_kg" in info:
        lines.append(f"mass {info['total_mass_kg']:.6g} kg ({info['mass_source']}), centre of mass "
                     f"{np.round(info['center_of_mass_m'], 6).tolist()} m, principal inertias "
                     f"{np.round(info['principal_inertia_kgm2'], 6).tolist()} kg·m²")
    complete = "" if info.get("complete_to_hz") is None else f", complete to {info['complete_to_hz']:.6g} Hz"
    lines.append(f"{info['n_modes']} modes ({info['n_rigid_modes']} rigid-body{complete})"
                 + (f"; support of the influence functions: {info['support']}" if info.get("support") else ""))
    for r in info["first_frequencies"]:
        extra = f"  {r['dominant']:<20} ({r['share']:.2f})" if "dominant" in r else ""
        lines.append(f"  mode {r['mode']:3d} {r['hz']:12.6g} Hz{extra}")
    fl = info["spoint_flexibility"]
    if fl is not None:
        lines.append(f"K̄⁻¹ ({fl['n_actuators']}×{fl['n_actuators']}): symmetry error {fl['symmetry_error']:.2e}, "
                     f"eigenvalues {fl['min_eigenvalue_m_per_N']:.4e} … {fl['max_eigenvalue_m_per_N']:.4e} m/N"
                     + ("" if fl["positive_definite"] else " (NOT positive definite)"))
    return "\n".join(lines)
