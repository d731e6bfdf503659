"""The one place where activemirror imports Exudyn; every other module takes Exudyn's names from here.

Exudyn chooses between its checked module (``exudynCPP``) and its fast module without range checks
(``exudynCPPfast``) once, at its first import, from the attribute ``sys.exudynFast``. This module sets that
attribute before it imports Exudyn: to the default :attr:`SolverSettings.fast_module`, unless the caller set
``sys.exudynFast`` before importing ``activemirror.exudyn_model``. It then imports Exudyn and its submodules
(item interface, FEM interface, rigid-body utilities), so that no other import can load the other module
first. The choice cannot change within the process: :func:`load` returns the loaded module and logs a
request for the other one (:func:`fast_module_loaded` tells which is loaded).
"""

from __future__ import annotations

import io
import logging
import os
import sys

from activemirror.exudyn_model.settings import SolverSettings

logger = logging.getLogger(__name__)

if "exudyn" not in sys.modules:
    sys.exudynFast = bool(getattr(sys, "exudynFast", SolverSettings.fast_module))
os.environ.setdefault("EXUDYN_SUPPRESS_UI_WINDOW_OPEN", "1")  # never open the OpenGL window (headless)
_stdout = sys.stdout
sys.stdout = _banner = io.StringIO()  # Exudyn prints notes at import; they go to the log
try:
    import exudyn
    from exudyn.FEM import FEMinterface, ObjectFFRFreducedOrderInterface
    from exudyn.itemInterface import (
        LoadTorqueVector,
        MarkerBodyPosition,
        MarkerBodyRigid,
        MarkerNodeRigid,
        MarkerSuperElementPosition,
        MarkerSuperElementRigid,
        NodeGenericODE2,
        ObjectConnectorCartesianSpringDamper,
        ObjectConnectorRigidBodySpringDamper,
        ObjectGenericODE2,
        ObjectGround,
        ObjectJointGeneric,
        VObjectConnectorCartesianSpringDamper,
        VObjectConnectorRigidBodySpringDamper,
        VObjectGenericODE2,
        VObjectJointGeneric,
    )
    from exudyn.utilities import RigidBodyInertia
finally:
    sys.stdout = _stdout
for _line in _banner.getvalue().splitlines():
    logger.debug("exudyn: %s", _line)
#: The error Exudyn's solver raises (e.g. a singular system Jacobian), of whichever compiled module is loaded.
SolverError = exudyn.SolverError

__all__ = ["load", "fast_module_loaded", "exudyn", "FEMinterface", "ObjectFFRFreducedOrderInterface",
           "LoadTorqueVector", "MarkerBodyPosition", "MarkerBodyRigid", "MarkerNodeRigid", "MarkerSuperElementPosition",
           "MarkerSuperElementRigid", "NodeGenericODE2", "ObjectConnectorCartesianSpringDamper",
           "ObjectConnectorRigidBodySpringDamper", "ObjectGenericODE2", "ObjectGround", "ObjectJointGeneric",
           "VObjectConnectorCartesianSpringDamper", "VObjectConnectorRigidBodySpringDamper", "VObjectGenericODE2",
           "VObjectJointGeneric", "RigidBodyInertia", "SolverError"]


def fast_module_loaded() -> bool:
    """Whether the loaded Exudyn is the fast module ``exudynCPPfast``."""
    return "exudyn.exudynCPPfast" in sys.modules


def load(fast: bool = True):
    """The loaded Exudyn module; a request ``fast`` for the other compiled module is logged and ignored."""
    if fast != fast_module_loaded():
        logger.info("Exudyn is loaded with fast module = %s; the request fast = %s is ignored (the module is "
                    "chosen once per process, at the import of activemirror.exudyn_model)", fast_module_loaded(), fast)
    return exudyn
