"""Running a slow controller beside a fast loop (attitude at 4 Hz beside the mirrors at 4 kHz, §6)."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from activemirror.control.protocol import Controller
from activemirror.errors import ConfigError

__all__ = ["rate_ratio", "HeldController"]

logger = logging.getLogger(__name__)


def rate_ratio(fast_dt: float, slow_dt: float, rtol: float = 1e-9) -> int:
    """Integer number of fast samples per slow sample; ConfigError if ``slow_dt/fast_dt`` is not an integer.

    Examples
    --------
    >>> rate_ratio(1 / 4000, 1 / 4)
    1000
    """
    r = slow_dt / fast_dt
    n = round(r)
    if n < 1 or abs(r - n) > rtol * r:
        raise ConfigError(f"slow_dt / fast_dt = {r} must be a positive integer (slow {slow_dt} s, fast {fast_dt} s)")
    return n


class HeldController:
    """A slow controller seen from the fast loop: ``step`` every fast sample, the inner ``step`` every ``ratio``
    samples (the first at the first call), its command held in between (zero-order hold).

    Parameters
    ----------
    inner : Controller
        The slow controller (its ``dt`` is the slow period).
    fast_dt : float
        Period of the loop calling :meth:`step` [s].
    """

    def __init__(self, inner: Controller, fast_dt: float):
        self.inner = inner
        self.dt = float(fast_dt)
        self.ratio = rate_ratio(fast_dt, inner.dt)
        self.reset()

    def reset(self) -> None:
        self.inner.reset()
        self._k = 0
        self._held: Any = None

    def command(self, t: float, request: np.ndarray) -> None:
        self.inner.command(t, request)

    def step(self, t: float, measured: np.ndarray) -> Any:
        if self._k % self.ratio == 0:
            self._held = self.inner.step(t, measured)
        self._k += 1
        return self._held
