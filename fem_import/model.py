"""The finite-element model as plain arrays: :class:`FEModel` and its HDF5 file.

Everything a Nastran run tells the downstream pipeline, in SI units (m, kg, s, N, rad, Hz), in the basic
coordinate system. Mode shapes and influence functions are stored per GRID (six components T1 T2 T3 R1 R2 R3,
rotated to basic) and per SPOINT (one value each).
"""

from __future__ import annotations

import dataclasses
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from activemirror.atomic import atomic_write
from activemirror.errors import ModelFileError

__all__ = [
    "SCHEMA_VERSION",
    "FEMODEL_FILE",
    "MODEL_FILES",
    "model_file",
    "ActuatorMap",
    "ElementBlock",
    "Modes",
    "Influence",
    "MassProperties",
    "attitude_axes",
    "EQUAL_MOMENTS_RTOL",
    "FEModel",
    "save_femodel",
    "load_femodel",
]

logger = logging.getLogger(__name__)

#: File name of a saved FEModel inside a model folder (``solve --out``, ``model build``, ``identify MODEL_DIR``).
FEMODEL_FILE = "femodel.h5"
#: File names under which a model folder may hold its FEModel, the preferred first.
MODEL_FILES = (FEMODEL_FILE, "model.h5")

#: Version of the HDF5 layout written by :func:`save_femodel`; :func:`load_femodel` accepts only this one.
SCHEMA_VERSION = 1


@dataclass(frozen=True)
class ActuatorMap:
    """Which SPOINT measures which actuator (study §2: SPOINT = stinger minus actuator-body displacement).

    Attributes
    ----------
    spoint_ids : (n_a,) int64
        The scalar point of each actuator, the controlled and sensed DOF.
    mirror_grid_ids : (n_a,) int64
        Grid on the stinger side (the mirror attachment).
    body_grid_ids : (n_a,) int64
        Grid of the actuator body (back-plane side).
    axes : (n_a, 3) float64
        Unit actuator axis in basic; SPOINT = axesᵀ (u_mirror − u_body).
    group : (n_a,) int64
        Mirror index of each actuator (reference model: 0 = central mirror, 1…6 = petals).
    group_names : tuple of str
        Name of each group index.
    """

    spoint_ids: np.ndarray
    mirror_grid_ids: np.ndarray
    body_grid_ids: np.ndarray
    axes: np.ndarray
    group: np.ndarray
    group_names: tuple[str, ...]

    @property
    def count(self) -> int:
        """Number of actuators."""
        return int(self.spoint_ids.size)


@dataclass(frozen=True)
class ElementBlock:
    """Elements of one type: ids, connectivity and owning component.

    Attributes
    ----------
    element_type : str
        Nastran card name, e.g. ``"CQUAD4"``.
    element_ids : (n_e,) int64
    node_ids : (n_e, n_nodes) int64
        Grid ids per element (0 where a node is absent, e.g. a CBUSH to ground).
    component : (n_e,) int64
        Index into :attr:`FEModel.component_names`.
    property_ids : (n_e,) int64
    """

    element_type: str
    element_ids: np.ndarray
    node_ids: np.ndarray
    component: np.ndarray
    property_ids: np.ndarray


@dataclass(frozen=True)
class Modes:
    """Normal modes on every grid and SPOINT of the model.

    Attributes
    ----------
    eigenvalues : (n_m,) float64
        ω² [rad²/s²].
    grid_shapes : (n_m, n_g, 6) float64
        Shapes at :attr:`FEModel.grid_ids`, T1 T2 T3 [m] R1 R2 R3 [rad] in basic, per unit modal coordinate.
    spoint_shapes : (n_m, n_s) float64
        Shapes at :attr:`FEModel.spoint_ids` [m].
    normalization : {"mass", "max", "unknown"}
        ``"mass"`` means Φᵀ M Φ = I [kg·m² units folded into q].
    """

    eigenvalues: np.ndarray
    grid_shapes: np.ndarray
    spoint_shapes: np.ndarray
    normalization: str

    @property
    def frequencies_hz(self) -> np.ndarray:
        """f = √|ω²| / 2π [Hz]."""
        return np.sqrt(np.abs(self.eigenvalues)) / (2.0 * np.pi)

    @property
    def count(self) -> int:
        """Number of modes."""
        return int(self.eigenvalues.size)


@dataclass(frozen=True)
class Influence:
    """Static responses to unit loads on SPOINTs (SOL 101 influence functions).

    Attributes
    ----------
    load_spoint_ids : (n_l,) int64
        SPOINT carrying the unit load [N] of each load case.
    spoint_displacements : (n_l, n_s) float64
        Displacement of every SPOINT per load case [m/N]; with a load on every SPOINT this is the condensed
        flexibility K̄⁻¹ of study eq. (22)/(39) (row = load case).
    grid_displacements : (n_l, n_g, 6) float64 or None
        Grid response per load case in basic [m/N, rad/N], when requested.
    """

    load_spoint_ids: np.ndarray
    spoint_displacements: np.ndarray
    grid_displacements: np.ndarray | None = None


@dataclass(frozen=True)
class MassProperties:
    """Rigid-body mass properties.

    Attributes
    ----------
    mass : float
        Total mass [kg].
    center_of_mass : (3,) float64
        In basic [m].
    inertia : (3, 3) float64
        Inertia tensor about the centre of mass, basic axes [kg·m²] (positive products convention:
        I = ∫(rᵀr·1 − r rᵀ) dm).
    source : str
        Where it came from, e.g. ``"GPWG"``.
    """

    mass: float
    center_of_mass: np.ndarray
    inertia: np.ndarray
    source: str

    @property
    def principal_inertia(self) -> tuple[np.ndarray, np.ndarray]:
        """Principal moments [kg·m²] (ascending) and axes (columns, basic)."""
        values, axes = np.linalg.eigh(0.5 * (self.inertia + self.inertia.T))
        return values, axes

    @property
    def attitude_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """The satellite's attitude axes: :func:`attitude_axes` of :attr:`inertia`."""
        return attitude_axes(self.inertia)


#: Gap between principal moments, relative to the largest, below which they count as equal: their axes are then
#: the orthonormal ones of the eigen-space closest to the basic axes. Axes of nearly equal moments are
#: ill-conditioned (a change δI of the tensor turns them by about δI/gap), and barely matter for the dynamics.
EQUAL_MOMENTS_RTOL = 1e-3


def attitude_axes(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The attitude axes of every plant: principal axes of ``inertia``, in the order and sense of basic x, y, z.

    The one convention of the attitude angles, rates and torques (study §6: rotations about the principal
    axes). Axis k is the principal axis assigned to basic axis k by the permutation that maximises the sum of
    the absolute direction cosines; axes 0 and 1 point to positive basic x and y, axis 2 completes a
    right-handed triad (``det = +1``). Moments equal to :data:`EQUAL_MOMENTS_RTOL` of the largest leave the axes
    free within their eigen-space; there they are the orthonormal ones closest to the basic axes (orthogonal
    Procrustes), so a satellite with the inertia of a sphere has the basic axes.

    Parameters
    ----------
    inertia : (3, 3) array_like
        Inertia tensor about the centre of mass, basic axes [kg·m²].

    Returns
    -------
    moments : (3,) ndarray
        Moment of inertia about each attitude axis [kg·m²] (``aᵢᵀ I aᵢ``).
    axes : (3, 3) ndarray
        The axes as columns in basic: an angle vector θ about the attitude axes is the rotation ``axes @ θ``
        about the basic axes.

    Examples
    --------
    >>> moments, axes = attitude_axes(np.diag([3.0, 1.0, 2.0]))
    >>> moments.tolist(), axes.tolist()
    ([3.0, 1.0, 2.0], [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    """
    inertia = np.asarray(inertia, dtype=float)
    values, vectors = np.linalg.eigh(0.5 * (inertia + inertia.T))
    scale = max(float(np.abs(values).max()), np.finfo(float).tiny)
    perms = ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0))
    best = max(perms, key=lambda p: sum(abs(vectors[k, p[k]]) for k in range(3)))
    values, axes = values[list(best)], vectors[:, list(best)]
    for k in range(3):  # equal moments: the members of a cluster closest to their basic axes
        cluster = np.flatnonzero(np.abs(values - values[k]) <= EQUAL_MOMENTS_RTOL * scale)
        if cluster.size > 1 and cluster[0] == k:
            u, _, vt = np.linalg.svd(axes[:, cluster].T @ np.eye(3)[:, cluster])
            axes[:, cluster] = axes[:, cluster] @ (u @ vt)
    for k in range(2):
        if axes[k, k] < 0.0:
            axes[:, k] = -axes[:, k]
    if np.linalg.det(axes) < 0.0:
        axes[:, 2] = -axes[:, 2]
    moments = np.einsum("ik,ij,jk->k", axes, 0.5 * (inertia + inertia.T), axes)
    return moments, axes


@dataclass(frozen=True)
class FEModel:
    """A finite-element model as plain arrays (see the module docstring for frames and units).

    Attributes
    ----------
    name : str
    source : str
        The deck (or result file) it was built from.
    deck_hash : str
        SHA-256 of the solved deck text (the model's identity in results files).
    grid_ids : (n_g,) int64, ascending
    grid_xyz : (n_g, 3) float64
        Basic coordinates [m].
    grid_cd_rotation : (n_g, 3, 3) float64
        T with u_basic = T u_cd for each grid's output frame (identity for CD = 0).
    grid_component : (n_g,) int64
        Index into :attr:`component_names` (-1 for grids of no component).
    component_names : tuple of str
    spoint_ids : (n_s,) int64, ascending
    elements : tuple of ElementBlock
    actuators : ActuatorMap or None
    modes : Modes or None
    influence : Influence or None
    mass : MassProperties or None
    metadata : dict of str
        Free-form provenance (solver version, preset, parameters), all values strings.
    """

    name: str
    source: str
    deck_hash: str
    grid_ids: np.ndarray
    grid_xyz: np.ndarray
    grid_cd_rotation: np.ndarray
    grid_component: np.ndarray
    component_names: tuple[str, ...]
    spoint_ids: np.ndarray
    elements: tuple[ElementBlock, ...] = ()
    actuators: ActuatorMap | None = None
    modes: Modes | None = None
    influence: Influence | None = None
    mass: MassProperties | None = None
    metadata: dict = field(default_factory=dict)

    def with_(self, **changes) -> FEModel:
        """Return a copy with the given fields replaced."""
        return dataclasses.replace(self, **changes)

    def grid_index(self, ids) -> np.ndarray:
        """Row indices of grid ``ids`` in :attr:`grid_ids`; raises ``KeyError`` naming missing ids."""
        return _index_of(self.grid_ids, ids, "grid")

    def spoint_index(self, ids) -> np.ndarray:
        """Row indices of SPOINT ``ids`` in :attr:`spoint_ids`; raises ``KeyError`` naming missing ids."""
        return _index_of(self.spoint_ids, ids, "SPOINT")

    def actuator_flexibility(self) -> np.ndarray:
        """The condensed flexibility K̄⁻¹ at the actuator SPOINTs [m/N] (study eq. (22)/(39)).

        Rows and columns follow :attr:`actuators` order. Requires influence functions with a unit load on
        every actuator SPOINT.
        """
        if self.actuators is None or self.influence is None:
            raise ModelFileError(f"model {self.name!r} has no actuators or no influence functions (SOL 101)")
        spoints = self.actuators.spoint_ids
        load_rows = _index_of(self.influence.load_spoint_ids, spoints, "loaded SPOINT")
        response_cols = self.spoint_index(spoints)
        return self.influence.spoint_displacements[np.ix_(load_rows, response_cols)]


def _index_of(all_ids: np.ndarray, ids, what: str) -> np.ndarray:
    ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
    order = np.argsort(all_ids, kind="stable")
    found = order[np.clip(np.searchsorted(all_ids, ids, sorter=order), 0, max(all_ids.size - 1, 0))]
    missing = ids[all_ids[found] != ids] if all_ids.size else ids
    if missing.size:
        raise KeyError(f"{what} ids not in the model: {missing[:10].tolist()}{' …' if missing.size > 10 else ''}")
    return found


# ---------------------------------------------------------------------------------------------- HDF5 file


#: Arrays above this many elements are stored uncompressed: full float64 mode shapes on every grid hardly
#: compress with gzip, which would cost most of the time of writing a large model.
_GZIP_MAX_ELEMENTS = 8_000_000


def _compression(value: np.ndarray) -> str | None:
    return "gzip" if 4096 < value.size <= _GZIP_MAX_ELEMENTS else None


def _write_dataclass(group: h5py.Group, obj) -> None:
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if value is None:
            continue
        if isinstance(value, np.ndarray):
            if value.dtype.kind == "U":
                group.create_dataset(f.name, data=value.astype("S"))
            else:
                group.create_dataset(f.name, data=value, compression=_compression(value))
        elif isinstance(value, tuple) and all(isinstance(v, str) for v in value):
            group.attrs[f.name] = np.array(value, dtype="S") if value else np.zeros(0, dtype="S1")
            group.attrs[f.name + ".__tuple__"] = True
        elif isinstance(value, str | int | float):
            group.attrs[f.name] = value
        else:
            raise TypeError(f"cannot store field {f.name!r} of type {type(value).__name__}")


def _read_dataclass(group: h5py.Group, cls, **extra):
    values = dict(extra)
    for f in dataclasses.fields(cls):
        if f.name in values:
            continue
        if f.name in group:
            data = group[f.name][()]
            values[f.name] = data.astype(str) if data.dtype.kind == "S" else np.asarray(data)
        elif f.name in group.attrs:
            value = group.attrs[f.name]
            if group.attrs.get(f.name + ".__tuple__", False):
                value = tuple(v.decode() if isinstance(v, bytes) else str(v) for v in value)
            elif isinstance(value, bytes):
                value = value.decode()
            elif isinstance(value, np.generic):
                value = value.item()
            values[f.name] = value
    return cls(**values)


def save_femodel(model: FEModel, path: str | os.PathLike) -> Path:
    """Write ``model`` to an HDF5 file atomically (a temporary file renamed into place).

    Returns the path written.
    """
    path = Path(path)

    def write(tmp: Path) -> None:
        with h5py.File(tmp, "w") as h5:
            h5.attrs["format"] = "activemirror.FEModel"
            h5.attrs["schema_version"] = SCHEMA_VERSION
            top = {f.name: getattr(model, f.name) for f in dataclasses.fields(model)}
            for key in ("name", "source", "deck_hash"):
                h5.attrs[key] = top[key]
            h5.attrs["component_names"] = np.array(model.component_names, dtype="S")
            for key in ("grid_ids", "grid_xyz", "grid_cd_rotation", "grid_component", "spoint_ids"):
                h5.create_dataset(key, data=top[key])
            meta = h5.create_group("metadata")
            for key, value in model.metadata.items():
                meta.attrs[key] = str(value)
            elements = h5.create_group("elements")
            for i, block in enumerate(model.elements):
                _write_dataclass(elements.create_group(f"{i:03d}"), block)
            for key in ("actuators", "modes", "influence", "mass"):
                if top[key] is not None:
                    _write_dataclass(h5.create_group(key), top[key])

    atomic_write(path, write)
    logger.info("saved FE model %r to %s", model.name, path)
    return path


def load_femodel(path: str | os.PathLike) -> FEModel:
    """Read a model written by :func:`save_femodel`.

    Raises
    ------
    ModelFileError
        If the file is missing, not an activemirror model, or of another schema version.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{path}: no such model file (write one with `activemirror solve` or `model build`)")
    try:
        h5 = h5py.File(path, "r")
    except OSError as err:
        raise ModelFileError(f"{path}: not a readable HDF5 file ({err})") from err
    with h5:
        if h5.attrs.get("format") != "activemirror.FEModel":
            raise ModelFileError(f"{path}: not an activemirror FEModel file (attribute 'format' missing)")
        version = int(h5.attrs.get("schema_version", -1))
        if version != SCHEMA_VERSION:
            raise ModelFileError(
                f"{path}: FEModel schema version {version}, this activemirror reads version {SCHEMA_VERSION}; "
                "rebuild the model with this version (`activemirror solve` / `activemirror model build`)"
            )
        try:
            return _read_model(h5)
        except (KeyError, TypeError) as err:
            raise ModelFileError(f"{path}: incomplete FEModel file ({err})") from err


def model_file(model_dir: Path) -> Path:
    """The FEModel file of ``model_dir``: the first of :data:`MODEL_FILES` that exists.

    Raises
    ------
    ModelFileError
        If the folder holds none of them.
    """
    for name in MODEL_FILES:
        if (model_dir / name).is_file():
            return model_dir / name
    raise ModelFileError(f"{model_dir}: no {' or '.join(MODEL_FILES)} (write the FE model with "
                         "`activemirror solve` or save_femodel)")


def _read_model(h5: h5py.File) -> FEModel:
    elements = tuple(_read_dataclass(h5["elements"][k], ElementBlock) for k in sorted(h5["elements"]))
    optional = {}
    for key, cls in (("actuators", ActuatorMap), ("modes", Modes), ("influence", Influence), ("mass", MassProperties)):
        optional[key] = _read_dataclass(h5[key], cls) if key in h5 else None
    if optional["mass"] is not None:
        optional["mass"] = dataclasses.replace(optional["mass"], mass=float(optional["mass"].mass))
    return FEModel(
        name=str(h5.attrs["name"]),
        source=str(h5.attrs["source"]),
        deck_hash=str(h5.attrs["deck_hash"]),
        grid_ids=h5["grid_ids"][()],
        grid_xyz=h5["grid_xyz"][()],
        grid_cd_rotation=h5["grid_cd_rotation"][()],
        grid_component=h5["grid_component"][()],
        component_names=tuple(v.decode() for v in h5.attrs["component_names"]),
        spoint_ids=h5["spoint_ids"][()],
        elements=elements,
        metadata={k: str(v) for k, v in h5["metadata"].attrs.items()},
        **optional,
    )
