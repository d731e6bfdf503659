"""The identified-stiffness file (``stiffness.h5``): K̄_I [N/m], F₀ [N] and the actuator SPOINT ids.

Written by ``activemirror identify`` (:func:`save_identified`), read by a study's ``controller.stiffness: path``
(:func:`load_identified`); :data:`SCHEMA` and :data:`SCHEMA_VERSION` name the format.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from activemirror.atomic import atomic_write
from activemirror.errors import ModelFileError
from activemirror.identification.least_squares import StiffnessEstimate

__all__ = ["Identified", "save_identified", "load_identified", "SCHEMA", "SCHEMA_VERSION"]

SCHEMA, SCHEMA_VERSION = "activemirror.identification", 1


@dataclass(frozen=True)
class Identified:
    """A stored identification: ``K̄_I`` [N/m], ``F₀`` [N], the actuator SPOINT ids and the run's attributes."""

    stiffness_n_per_m: np.ndarray
    f0_n: np.ndarray
    spoint_ids: np.ndarray
    attrs: dict


def save_identified(path: Path, est: StiffnessEstimate, spoint_ids: np.ndarray, attrs: dict,
                    extra: dict | None = None) -> Path:
    """Write ``stiffness_n_per_m``, ``f0_n``, ``spoint_ids`` (and ``extra`` arrays) with schema attributes,
    atomically (a temporary file renamed into place)."""
    def write(tmp: Path) -> None:
        with h5py.File(tmp, "w") as h5:
            h5.attrs.update({"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "method": est.method,
                             "n_commands": est.n_commands, "rank": est.rank, "condition": est.condition,
                             **{k: v for k, v in attrs.items() if v is not None}})
            h5["stiffness_n_per_m"] = est.stiffness_n_per_m
            h5["f0_n"] = est.f0_n
            h5["spoint_ids"] = np.asarray(spoint_ids)
            for name, value in (extra or {}).items():
                h5[name] = value

    return atomic_write(path, write)  # a reader never sees a half-written file


def load_identified(path: str | Path) -> Identified:
    """Read a file of :func:`save_identified`; ModelFileError if missing or of another schema/version."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"identified stiffness file {path} does not exist")
    try:
        h5 = h5py.File(path, "r")
    except OSError as err:
        raise ModelFileError(f"{path}: not an identified stiffness file (HDF5 written by `activemirror identify`): "
                             f"{err}") from None
    with h5:
        if h5.attrs.get("schema") != SCHEMA or int(h5.attrs.get("schema_version", -1)) != SCHEMA_VERSION:
            raise ModelFileError(f"{path} is not an {SCHEMA} v{SCHEMA_VERSION} file "
                                 f"(schema {h5.attrs.get('schema')!r}, version {h5.attrs.get('schema_version')!r})")
        k, f0, ids = h5["stiffness_n_per_m"][()], h5["f0_n"][()], h5["spoint_ids"][()]
        attrs = {key: (v.item() if hasattr(v, "item") else v) for key, v in h5.attrs.items()}
    return Identified(k, f0, ids, attrs)
