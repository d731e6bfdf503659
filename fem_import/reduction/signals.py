"""Named input and output groups of the reduced models (architecture note: the contracts).

Inputs: ``actuator_force`` (n_a) [N], ``attitude_torque`` (3) [N·m]. Outputs: ``actuator_displacement`` (n_a)
[m], ``attitude`` (3) [rad], ``los_points`` (6 per line-of-sight grid, T1 T2 T3 [m] R1 R2 R3 [rad] in basic).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from activemirror.errors import ConfigError

__all__ = ["Signals", "INPUTS", "OUTPUTS"]

logger = logging.getLogger(__name__)

INPUTS = ("actuator_force", "attitude_torque")
OUTPUTS = ("actuator_displacement", "attitude", "los_points")


@dataclass(frozen=True)
class Signals:
    """Consecutive named blocks of a signal vector.

    Attributes
    ----------
    names : tuple of str
    sizes : tuple of int
    """

    names: tuple[str, ...]
    sizes: tuple[int, ...]

    @property
    def total(self) -> int:
        """Length of the whole vector."""
        return int(sum(self.sizes))

    def slice(self, name: str) -> slice:
        """Rows of group ``name``."""
        start = 0
        for n, size in zip(self.names, self.sizes, strict=True):
            if n == name:
                return slice(start, start + size)
            start += size
        raise ConfigError(f"unknown signal group {name!r}; this model has {list(self.names)}")

    def rows(self, names: str | Sequence[str] | None = None) -> np.ndarray:
        """Row indices of one group, several groups (in the order given) or, for None, all rows."""
        if names is None:
            return np.arange(self.total)
        if isinstance(names, str):
            names = (names,)
        return np.concatenate([np.arange(self.total)[self.slice(n)] for n in names]).astype(np.int64)
