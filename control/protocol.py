"""The controller protocol shared by the mirror and attitude controllers.

A controller is a discrete-time map sampled every ``dt`` seconds,

``command_k = step(t_k, measured_k)``,  ``t_k = t_0 + k dt``,

whose command is held by the plant over ``[t_k, t_{k+1})`` (the mirror controller splits it at the delay
``τ``: the previous command acts on ``[t_k, t_k + τ)``).  Controllers are plain numpy objects, created with their
``dt`` and a seeded :class:`numpy.random.Generator`; ``reset()`` returns one to its state right after
construction, noise streams included.  Requests enter through ``command(t, request)``, called by the runner at
the request boundaries before ``step`` at the same time.  Controllers at different rates are run by the runner
at their own rates (:mod:`activemirror.control.multirate` helps).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Controller"]


@runtime_checkable
class Controller(Protocol):
    """``command_k = step(t_k, measured_k)`` every ``dt`` seconds (module docstring)."""

    dt: float

    def step(self, t: float, measured: np.ndarray) -> Any:
        """Consume the measurement at ``t`` [s] and return the command to hold until ``t + dt``."""
        ...

    def command(self, t: float, request: np.ndarray) -> None:
        """Set a new request (requested positions or angles) from ``t`` [s] on."""
        ...

    def reset(self) -> None:
        """Return to the state right after construction."""
        ...
