"""Reduced structural models built from an :class:`~activemirror.fem_import.model.FEModel`.

Three reductions, each checked against the full finite-element solution:

* :func:`modal_model` — global normal modes up to a cutoff, three rigid rotations kept, translations removed,
  high-frequency residualization of the actuator outputs (study §3–4, eq. (18)–(40));
* :func:`guyan_model` — Irons–Guyan static condensation on actuator, bus-rotation and line-of-sight DOFs
  (study §5, eq. (41)–(47));
* :func:`craig_bampton_reduce` / :func:`component_models` — fixed-interface component models for Exudyn's
  ``ObjectFFRFreducedOrder`` (docs/design/exudyn.md §2.1), with :func:`assemble_components` to check them;
  a one-body structure (no connectors) gets the Guyan masters as its boundary (:func:`master_boundary_model`).
  A deck's matrices are prepared for the split (RBE2s, condensed connector grids) by :func:`prepare_components`.

K and M come as :class:`FEMatrices` (sparse, labelled ``(id, component)``): from MYSTRAN through
:mod:`~activemirror.fem_import.reduction.nastran` (:func:`deck_matrices`: sparse A-set printout; G-set
OUTPUT4, SOL 31 Guyan matrices), or from any other source. :func:`reduction_report` measures every model
against the full FE solution; :mod:`~activemirror.fem_import.reduction.cli` is ``activemirror reduce``;
:mod:`~activemirror.fem_import.reduction.examples` builds the toy models the tests use.
"""

from activemirror.fem_import.reduction.component_prep import PreparedComponents, prepare_components
from activemirror.fem_import.reduction.craig_bampton import (
    AssembledModel,
    ComponentModel,
    assemble_components,
    component_models,
    craig_bampton_reduce,
    load_components,
    save_components,
    split_components,
)
from activemirror.fem_import.reduction.guyan import (
    GuyanModel,
    MasterSelection,
    guyan_model,
    guyan_model_from_reduced,
    guyan_reduce,
)
from activemirror.fem_import.reduction.master_boundary import master_boundary_model
from activemirror.fem_import.reduction.matrices import (
    MATRICES_FILE,
    FEMatrices,
    actuator_output_map,
    load_matrices,
    motion_map,
    rigid_body_modes,
    save_matrices,
)
from activemirror.fem_import.reduction.modal import ModalModel, ModeSelection, modal_model, select_modes
from activemirror.fem_import.reduction.nastran import a_set_matrices, deck_matrices
from activemirror.fem_import.reduction.report import ReductionReport, reduction_report, write_report

__all__ = [
    "FEMatrices",
    "MATRICES_FILE",
    "save_matrices",
    "load_matrices",
    "rigid_body_modes",
    "actuator_output_map",
    "motion_map",
    "ModalModel",
    "ModeSelection",
    "select_modes",
    "modal_model",
    "GuyanModel",
    "MasterSelection",
    "guyan_reduce",
    "guyan_model",
    "guyan_model_from_reduced",
    "ComponentModel",
    "AssembledModel",
    "split_components",
    "craig_bampton_reduce",
    "component_models",
    "assemble_components",
    "save_components",
    "load_components",
    "master_boundary_model",
    "PreparedComponents",
    "prepare_components",
    "a_set_matrices",
    "deck_matrices",
    "ReductionReport",
    "reduction_report",
    "write_report",
]
