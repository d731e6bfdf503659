"""Checks of a command's values made before any work starts: output folders, counts, finite numbers.

:func:`check_output_dir` refuses an output folder that exists as a file, lies under a file, or cannot be
written (a probe file is created and removed, so read-only file systems are caught as well as permissions).
:func:`check_values` checks the parsed options of a command by name: counts (:data:`COUNTS`, e.g. ``--n``)
are whole numbers >= 1, other whole numbers >= 0, every real number finite and those of
:data:`NON_NEGATIVE` >= 0 (except :data:`OWN_CHECKS`, which their command checks). Each failure is a :class:`~activemirror.errors.ConfigError` of one line naming the
option, its value and what would be right.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

from activemirror.errors import ConfigError

__all__ = ["check_output_dir", "check_values", "COUNTS", "NON_NEGATIVE", "OUTPUT_DIRS", "OWN_CHECKS"]

#: Options that count something (modes, steps, samples, processes): whole numbers >= 1.
COUNTS = frozenset({"n", "steps", "samples", "workers", "commands", "modes", "frf_points", "max_points",
                    "stability_grid", "reference_steps", "precision_steps"})
#: Real-valued options that may be zero but not negative.
NON_NEGATIVE = frozenset({"max_gb", "older_than_days", "timeout", "step_s", "amplitude_um", "sigma",
                          "resolution", "f_max", "f_min", "modes_up_to_hz", "command_hz", "stability_cutoff"})
#: Options their command checks itself, with a message naming the setting they feed.
OWN_CHECKS = frozenset({"ffrf_step_s", "min_duration"})
#: Options naming an output folder, checked by :func:`check_output_dir`.
OUTPUT_DIRS = ("out", "report")


def _option(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def check_output_dir(path: Path | str, option: str = "--out") -> Path:
    """``path`` if it is, or can be made, a writable folder; else a ConfigError naming ``option``.

    Nothing is created except a probe file, removed at once, in ``path`` or its nearest existing parent.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option} {path}: exists and is not a folder; give a folder (created if missing)")
    parent = path
    while not parent.exists():
        if parent.parent == parent:
            break
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"{option} {path}: {parent} is a file, so no folder can be made there; give another folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".activemirror-write-check-", dir=parent)
    except OSError as err:
        what = "folder" if parent == path else f"parent folder {parent}"
        raise ConfigError(f"{option} {path}: the {what} is not writable ({err.strerror or err}); give a folder "
                          "you can write to") from None
    os.close(fd)
    os.unlink(probe)
    return path


def _check_number(dest: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return
    option = _option(dest)
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{option} {value}: must be a finite number")
    if isinstance(value, int):
        if dest in COUNTS and value < 1:
            raise ConfigError(f"{option} {value}: must be a whole number >= 1")
        if value < 0:
            raise ConfigError(f"{option} {value}: must be a whole number >= 0")
    elif dest in NON_NEGATIVE and value < 0:
        raise ConfigError(f"{option} {value}: must be >= 0")


def check_values(values: dict, *, outputs: bool = True) -> None:
    """Check the parsed options ``values`` (``vars`` of a command's arguments) as the module docstring says.

    Raises
    ------
    ConfigError
        At the first value that breaks a rule (one line: option, value, what is allowed).
    """
    for dest, value in values.items():
        if dest in OWN_CHECKS:
            continue
        for item in value if isinstance(value, list | tuple) else [value]:
            _check_number(dest, item)
    if outputs:
        for dest in OUTPUT_DIRS:
            if isinstance(values.get(dest), Path):
                check_output_dir(values[dest], _option(dest))
