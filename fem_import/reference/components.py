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
from pathlib import Path

import h5py
import numpy as np

from activemirror.atomic import atomic_write
from activemirror.errors import ModelFileError
from activemirror.fem_import.reduction.component_prep import prepare_components
from activemirror.fem_import.reference.builder import COMPONENTS

__all__ = ["COMPONENTS_FILE", "CB_GROUPS", "rigid_properties", "component_table", "save_components",
           "load_components", "reference_grids", "actuator_path_condensation", "prepare_craig_bampton",
           "reference_cb_prepare"]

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
    table = component_table(rd.grid_xyz, rd.grid_component, rd.grid_mass, rd.conm2_inertia)

    def write(tmp: Path) -> None:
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

    atomic_write(path, write)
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


def reference_grids(model_dir: Path) -> tuple[int | None, tuple[int, ...] | None]:
    """Bus grid (heaviest grid of the ``bus`` component) and LOS grids from a reference ``components.h5``.

    ``(None, None)`` when ``model_dir`` holds no components file.
    """
    path = Path(model_dir) / COMPONENTS_FILE
    if not path.is_file():
        return None, None
    with h5py.File(path, "r") as h5:
        los = tuple(int(g) for g in h5["los/triangle_grids"][()]) + (int(h5.attrs["sensor_grid"]),)
        bus = None
        if "components/bus/grid_ids" in h5:
            ids, mass = h5["grids/ids"][()], h5["grids/mass"][()]
            bus_ids = h5["components/bus/grid_ids"][()]
            sel = np.isin(ids, bus_ids)
            bus = int(ids[sel][np.argmax(mass[sel])]) if sel.any() else None
    return bus, los


#: Craig–Bampton bodies of the reference model (one Exudyn body each): every FE component is a body of its own
#: except these. The payload repository and the baffle join the bus (the central structure); the actuator
#: grids (stingers and actuator bodies) are condensed into the actuator path between the mirror attachment
#: grid and the back-plane grid.
CB_GROUPS = {"payload_repository": "bus", "baffle": "bus", "actuators": None}


def actuator_path_condensation(data: dict) -> dict:
    """The :func:`~activemirror.fem_import.reduction.component_prep.prepare_components` ``condensed`` entry of
    the reference model, from :func:`load_components` data.

    Each actuator path (deck.py, Fig. 2b) has four grids: upper and lower stinger grid (ids s_l − 1, s_l) and
    upper and lower body grid (b_l − 1, b_l). The stinger is pinned to the mirror attachment grid and rigid
    along the axis, so its translational mass joins that grid; the body hangs on the back-plane grid through
    its housing bars, so its mass moves rigidly with it (offset ±depth/2 included). The stiffness of the
    path (stinger bending, two bearings of 6000 kN/m across and 1 N/m along the axis, housing) is condensed
    exactly onto the two grids.
    """
    act = data["actuators"]
    s_l, b_l = np.asarray(act["stinger"], np.int64), np.asarray(act["body"], np.int64)
    mirror, back = np.asarray(act["mirror_attachment"], np.int64), np.asarray(act["backplane"], np.int64)
    grids = np.concatenate([s_l - 1, s_l, b_l - 1, b_l])
    lump_to = np.concatenate([mirror, mirror, back, back])
    rigid = np.repeat([False, False, True, True], s_l.size)
    order = np.argsort(grids)
    return {"grids": grids[order], "lump_to": lump_to[order], "rigid": rigid[order], "mirror_grids": mirror,
            "body_grids": back}


def prepare_craig_bampton(model_dir, fe, matrices):
    """The reference model's FE model and matrices ready for the Craig–Bampton split.

    Bodies: central mirror, six petal mirrors, central back-plane, six petal back-planes, spike, solar panels
    and the bus (with the payload repository and the baffle, :data:`CB_GROUPS`); the RBE2s become internal
    (the payload repository's top grids and the spike hub join the central back-plane, whose edge and hub
    they carry); the 744 actuator grids are condensed into 186 two-node actuator paths
    (:func:`actuator_path_condensation`). Returns a
    :class:`~activemirror.fem_import.reduction.component_prep.PreparedComponents`.
    """
    data = load_components(Path(model_dir) / COMPONENTS_FILE)
    return prepare_components(fe, matrices, groups=CB_GROUPS, condensed=actuator_path_condensation(data),
                              notes=("reference model: payload repository and baffle in the bus body; RBE2 "
                                     "independent grids in their dependents' body; actuator paths condensed",))


def reference_cb_prepare(model_dir: Path):
    """The Craig–Bampton preparation ``(fe, matrices) -> PreparedComponents`` of a reference model
    (:func:`prepare_craig_bampton` on ``components.h5`` in ``model_dir``), else None."""
    if not (Path(model_dir) / COMPONENTS_FILE).is_file():
        return None
    return lambda fe, matrices: prepare_craig_bampton(model_dir, fe, matrices)
