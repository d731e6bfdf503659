"""activemirror: control design and verification of active mirrors on flexible telescope structures.

The pipeline is the folder layout (all quantities in SI units: m, kg, s, N, rad, Hz):

``fem_import``     Nastran decks and results (BDF, OP2, OP4, DMIG, F06) -> :class:`~activemirror.fem_import.FEModel`;
                   MYSTRAN is the embedded solver; the reference LIDAR satellite deck is generated here.
``exudyn_model``   Exudyn floating-frame-of-reference multibody plant and the Guyan ``ObjectGenericODE2`` path.
``control``        discrete mirror (PD², feedforward) and attitude (PD) controllers, numpy only.
``identification`` stiffness-matrix identification by least squares.
``studies``        YAML-configured campaigns, what-ifs and sweeps.
"""

import logging

__version__ = "0.1.0"

__all__ = ["__version__"]

# A library logs, the application decides what is shown: without a configured handler nothing is printed.
logging.getLogger("activemirror").addHandler(logging.NullHandler())
