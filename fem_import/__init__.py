"""Nastran data in, a plain :class:`FEModel` out; the reduced models and the reference satellite built on it.

Readers of Nastran/MYSTRAN results (OP2, OP4, F06, DMIG) and :func:`import_results` turn a deck and its results
into an :class:`FEModel`; :func:`solve_deck` runs MYSTRAN first; :func:`import_deck` writes a complete model
folder from a deck (:func:`import_op2` from the user's own OP2s). :mod:`.reduction` builds the modal, Guyan and
Craig–Bampton models, :mod:`.reference` the reference LIDAR telescope satellite. pyNastran and MYSTRAN are used
only inside this package.
"""

from activemirror.errors import (
    ModelFileError,
    NastranImportError,
    SolverNotFoundError,
    SolverRunError,
    UnsupportedCardError,
)
from activemirror.fem_import.actuators import ComponentMap, read_component_map
from activemirror.fem_import.dmig import read_dmig
from activemirror.fem_import.f06 import EigenvalueTable, read_f06_eigenvalues
from activemirror.fem_import.frequencies import frequencies_of
from activemirror.fem_import.importer import ImportFacts, import_deck, import_op2
from activemirror.fem_import.info import folder_info
from activemirror.fem_import.model import (
    FEMODEL_FILE,
    ActuatorMap,
    ElementBlock,
    FEModel,
    Influence,
    MassProperties,
    Modes,
    load_femodel,
    save_femodel,
)
from activemirror.fem_import.mystran import MystranRun, find_mystran, run_mystran
from activemirror.fem_import.op2 import (
    mass_normalized,
    read_op2_eigenvalues,
    read_op2_gpwg,
    read_op2_modes,
    read_op2_static,
)
from activemirror.fem_import.op4 import read_mystran_output4, read_op4
from activemirror.fem_import.reduction.craig_bampton import ComponentModel, component_models, split_components
from activemirror.fem_import.reduction.guyan import GuyanModel, guyan_model
from activemirror.fem_import.reduction.matrices import MATRICES_FILE, FEMatrices, load_matrices, save_matrices
from activemirror.fem_import.reduction.modal import ModalModel, modal_model
from activemirror.fem_import.reference.build import build_reference_model
from activemirror.fem_import.reference.info import model_info
from activemirror.fem_import.results import LabeledMatrix, ModalResult, StaticResult
from activemirror.fem_import.solve import import_results, read_bulk, solve_deck

__all__ = [
    # the model and its file
    "FEModel",
    "ActuatorMap",
    "ElementBlock",
    "Modes",
    "Influence",
    "MassProperties",
    "FEMODEL_FILE",
    "load_femodel",
    "save_femodel",
    # decks, MYSTRAN and results
    "ComponentMap",
    "read_component_map",
    "read_bulk",
    "solve_deck",
    "import_results",
    "import_deck",
    "import_op2",
    "ImportFacts",
    "folder_info",
    "MystranRun",
    "find_mystran",
    "run_mystran",
    "ModalResult",
    "StaticResult",
    "LabeledMatrix",
    "EigenvalueTable",
    "read_op2_modes",
    "read_op2_eigenvalues",
    "read_op2_static",
    "read_op2_gpwg",
    "mass_normalized",
    "read_op4",
    "read_mystran_output4",
    "read_f06_eigenvalues",
    "read_dmig",
    "frequencies_of",
    # reduced models
    "FEMatrices",
    "MATRICES_FILE",
    "load_matrices",
    "save_matrices",
    "ModalModel",
    "modal_model",
    "GuyanModel",
    "guyan_model",
    "ComponentModel",
    "split_components",
    "component_models",
    # the reference satellite
    "build_reference_model",
    "model_info",
    # errors
    "NastranImportError",
    "UnsupportedCardError",
    "ModelFileError",
    "SolverRunError",
    "SolverNotFoundError",
]
