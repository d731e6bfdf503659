"""The one place where activemirror imports Exudyn.

Exudyn chooses between its checked module (``exudynCPP``) and its fast module without range checks
(``exudynCPPfast``, AVX2, 20–35 % faster, shared/notes/exudyn.md §6) once, at its first import, from the
attribute ``sys.exudynFast``. :func:`load` sets that attribute from the settings before the first import;
once Exudyn is loaded the choice cannot change within the process, so a later request for the other module
is logged and the loaded one is used (:func:`fast_module_loaded` tells which).
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import sys

logger = logging.getLogger(__name__)

__all__ = ["load", "fast_module_loaded"]

_loaded = None


def load(fast: bool = True):
    """Import Exudyn (the fast module if ``fast`` and nothing was imported yet) and return the module."""
    global _loaded
    if _loaded is not None:
        if fast != fast_module_loaded():
            logger.info("Exudyn is already loaded with fast module = %s; the request fast = %s is ignored "
                        "(the module is chosen once per process, at the first import)", fast_module_loaded(), fast)
        return _loaded
    if "exudyn" not in sys.modules:
        sys.exudynFast = bool(fast)
    os.environ.setdefault("EXUDYN_SUPPRESS_UI_WINDOW_OPEN", "1")  # never open the OpenGL window (headless)
    banner = io.StringIO()
    with contextlib.redirect_stdout(banner):  # Exudyn prints notes at import; keep them in the log
        import exudyn
    for line in banner.getvalue().splitlines():
        logger.debug("exudyn: %s", line)
    _loaded = exudyn
    if fast != fast_module_loaded():
        logger.info("Exudyn was imported elsewhere first (fast module = %s); fast = %s ignored",
                    fast_module_loaded(), fast)
    return exudyn


def fast_module_loaded() -> bool:
    """Whether the loaded Exudyn is the fast module ``exudynCPPfast``."""
    return "exudyn.exudynCPPfast" in sys.modules
