"""The catalogue of shipped studies: the package data ``activemirror.studies/reference/*.yaml``.

A file without a ``kind`` is a closed-loop study (:func:`reference_study_files`); one with a ``kind`` in
:data:`SPECIAL_KINDS` is a campaign entry run by another package (:func:`reference_special_files`).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import yaml

from activemirror.errors import ConfigError

__all__ = ["SPECIAL_KINDS", "special_kind", "reference_study_files", "reference_special_files"]

#: ``kind`` of shipped files that are not closed-loop study configs, run by their own package.
SPECIAL_KINDS = ("identification_noise",)


def _shipped_files() -> list[Path]:
    folder = resources.files("activemirror.studies") / "reference"
    return sorted(Path(str(p)) for p in folder.iterdir() if p.name.endswith(".yaml"))


def special_kind(path: Path) -> str | None:
    """The ``kind`` of a shipped file that is not a closed-loop study config (:data:`SPECIAL_KINDS`), else None."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError):
        return None
    kind = data.get("kind") if isinstance(data, dict) else None
    if kind is not None and kind not in SPECIAL_KINDS:
        raise ConfigError(f"{path}: kind = {kind!r}; allowed kinds are {list(SPECIAL_KINDS)} (or no kind: a study)")
    return kind


def reference_study_files() -> list[Path]:
    """The shipped closed-loop study files (package data ``activemirror.studies/reference/*.yaml`` without a
    ``kind``), sorted by name."""
    return [p for p in _shipped_files() if special_kind(p) is None]


def reference_special_files() -> list[Path]:
    """The shipped campaign entries run by another package (``kind`` in :data:`SPECIAL_KINDS`), sorted by name."""
    return [p for p in _shipped_files() if special_kind(p) is not None]
