"""The one place that imports pyNastran: numpy compatibility and quiet, routed logging.

pyNastran 1.4.1 refers to ``np.in1d``, which NumPy 2.4 removed (nastran-io.md §1); the shim restores it as
``np.isin`` before pyNastran is imported. pyNastran's own logger prints to the screen; the readers pass
:func:`pynastran_log` instead, which forwards its warnings and errors to the Python logger ``"pyNastran"``.
"""

from __future__ import annotations

import logging

import numpy as np

if not hasattr(np, "in1d"):  # NumPy >= 2.4
    np.in1d = np.isin

from cpylog import SimpleLogger  # noqa: E402  (after the shim)
from pyNastran.bdf.bdf import BDF, read_bdf  # noqa: E402
from pyNastran.bdf.cards.constraints import MPC, MPCADD  # noqa: E402
from pyNastran.bdf.field_writer_8 import print_float_8  # noqa: E402
from pyNastran.bdf.field_writer_16 import print_card_16  # noqa: E402
from pyNastran.op2.op2 import OP2, read_op2  # noqa: E402
from pyNastran.op4.op4 import read_op4  # noqa: E402

__all__ = ["BDF", "MPC", "MPCADD", "OP2", "read_bdf", "read_op2", "read_op4", "print_float_8", "print_card_16", "pynastran_log", "new_bdf"]

logger = logging.getLogger(__name__)
#: pyNastran's own messages go to this logger (the name pyNastran itself would use)
_LOGGER = logging.getLogger("pyNastran")
_LEVELS = {"DEBUG": logging.DEBUG, "INFO": logging.INFO, "WARNING": logging.WARNING, "ERROR": logging.ERROR}


def _forward(typ: str, filename: str, lineno: int, msg: str) -> None:
    _LOGGER.log(_LEVELS.get(str(typ).upper(), logging.WARNING), "%s (%s:%s)", msg.rstrip(), filename, lineno)


def pynastran_log(level: str = "warning") -> SimpleLogger:
    """A pyNastran logger that writes nothing to the screen and forwards to ``logging.getLogger("pyNastran")``.

    Parameters
    ----------
    level : {"debug", "info", "warning", "error"}
        Lowest pyNastran message level that is forwarded.
    """
    return SimpleLogger(level=level, log_func=_forward)


def new_bdf() -> BDF:
    """An empty pyNastran :class:`BDF` using :func:`pynastran_log`."""
    return BDF(log=pynastran_log())
