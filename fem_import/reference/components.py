"""Per-component data of the reference model for the Exudyn bodies and the mass budget (``components.h5``).

Layout (all SI, basic frame)::

    /grids/ids, /grids/mass                 every grid and its translational lumped mass [kg]
    /components/<name>/grid_ids             grids of the component
    /components/<name>/mass                 [kg]
    /components/<name>/center_of_mass       (3,) [m]
    /components/<name>/inertia              (3, 3) about its centre of mass [kg·m²] (I = Σ m(rᵀr·1 − r rᵀ)
                                            + CONM2 own inertias)
    /interfaces/hinges                      (12, 2) grid ids (payload-repository side, petal side)
    /interfaces/hinge_petal                 (12,) petal index 1…6
    /actuators/{spoint,stinger,body,mirror_attachment,backplane,group}
    /los/{triangle_grids,secondary_grid,sensor_grid}   study §10
    attrs: hinge_stiffness [N·m/rad], hinge_inertia [kg·m²], modal_damping

The masses are the ones booked while the deck was written (:mod:`.builder`), the independent reference for
MYSTRAN's grid-point weight generator.
"""

from __future__ import annotations

import logging
import os
import tempfile
from pathlib import Path

import h5py
import numpy as np

from activemirror.errors import ModelFileError
from activemirror.fem_import.reference.builder import COMPONENTS

__all__ = ["COMPONENTS_FILE", "rigid_properties", "component_table", "save_components", "load_components"]

logger = logging.getLogger(__name__)

COMPONENTS_FILE = "components.h5"


def rigid_properties(xyz: np.ndarray, mass: np.ndarray, own_inertia: np.ndarray | None = None):
    """Mass [kg], centre of mass [m] and inertia about it [kg·m²] of point masses plus own inertias.

    Parameters
    ----------
    xyz : (n, 3)
    mass : (n,)
    own_inertia : (3, 3), optional
        Sum of the rotary inertias carried by the points (CONM2 I), added as is.
    """
    total = float(mass.sum())
    if total <= 0.0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    cg = (mass @ xyz) / total
    r = xyz - cg
    inertia = np.eye(3) * float(np.sum(mass * np.einsum("ij,ij->i", r, r))) - np.einsum("i,ij,ik->jk", mass, r, r)
    if own_inertia is not None:
        inertia = inertia + own_inertia
    return total, cg, inertia


def component_table(grid_xyz, grid_component, grid_mass, conm2_inertia) -> dict:
    """Mass budget: name → (mass, centre of mass, inertia about it) for every component and the total."""
    table = {}
    for c, name in enumerate(COMPONENTS):
        sel = grid_component == c
        table[name] = rigid_properties(grid_xyz[sel], grid_mass[sel], conm2_inertia[c])
    table["total"] = rigid_properties(grid_xyz, grid_mass, conm2_inertia.sum(axis=0))
    return table


def save_components(rd, model, path: Path) -> Path:
    """Write ``components.h5`` for reference deck ``rd`` and its :class:`FEModel` ``model`` (atomically)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    os.close(fd)
    table = component_table(rd.grid_xyz, rd.grid_component, rd.grid_mass, rd.conm2_inertia)
    try:
        with h5py.File(tmp, "w") as h5:
            h5.attrs["format"] = "activemirror.reference.components"
            h5.attrs["hinge_stiffness"] = rd.hinge_stiffness
            h5.attrs["hinge_inertia"] = rd.hinge_inertia
            h5.attrs["modal_damping"] = rd.params.modal_damping
            h5.attrs["deck_hash"] = model.deck_hash
            h5.create_dataset("grids/ids", data=rd.grid_ids)
            h5.create_dataset("grids/mass", data=rd.grid_mass)
            h5.create_dataset("grids/component", data=rd.grid_component)
            for c, name in enumerate(COMPONENTS):
                g = h5.create_group(f"components/{name}")
                mass, cg, inertia = table[name]
                g.create_dataset("grid_ids", data=rd.grid_ids[rd.grid_component == c])
                g.attrs["mass"] = mass
                g.create_dataset("center_of_mass", data=cg)
                g.create_dataset("inertia", data=inertia)
            pairs = np.asarray(rd.special["hinge_pairs"], dtype=np.int64)
            h5.create_dataset("interfaces/hinges", data=pairs)
            h5.create_dataset("interfaces/hinge_petal", data=np.repeat(np.arange(1, 7), 2))
            for key, value in (("spoint", rd.spoint_ids), ("stinger", rd.actuator_stinger), ("body", rd.actuator_body),
                               ("mirror_attachment", rd.actuator_mirror), ("backplane", rd.actuator_backplane),
                               ("group", rd.actuator_group)):
                h5.create_dataset(f"actuators/{key}", data=value)
            h5.create_dataset("los/triangle_grids", data=np.asarray(rd.special["los_grids"], dtype=np.int64))
            h5.attrs["secondary_grid"] = int(rd.special["secondary_grid"])
            h5.attrs["sensor_grid"] = int(rd.special["sensor_grid"])
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_components(path: Path) -> dict:
    """Read ``components.h5`` into a dict of arrays (see the module docstring for the keys)."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{path}: no components file (run `activemirror model build`)")
    out: dict = {}
    with h5py.File(path, "r") as h5:
        out["attrs"] = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in h5.attrs.items()}
        out["grid_ids"] = h5["grids/ids"][()]
        out["grid_mass"] = h5["grids/mass"][()]
        out["grid_component"] = h5["grids/component"][()]
        out["components"] = {name: {"grid_ids": g["grid_ids"][()], "mass": float(g.attrs["mass"]),
                                    "center_of_mass": g["center_of_mass"][()], "inertia": g["inertia"][()]}
                             for name, g in h5["components"].items()}
        out["hinges"] = h5["interfaces/hinges"][()]
        out["actuators"] = {k: v[()] for k, v in h5["actuators"].items()}
        out["los_grids"] = h5["los/triangle_grids"][()]
    return out
