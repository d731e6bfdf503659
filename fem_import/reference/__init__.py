"""The reference LIDAR telescope satellite deck (study §2): a parametric stand-in for the study's Nastran model.

:func:`build_reference_model` writes the deck, solves it with MYSTRAN and saves the FEModel;
:func:`model_info` reports its mass budget, frequencies and actuator-flexibility checks. Modules:
:mod:`.params` (all parameters, presets), :mod:`.layout` (actuator positions), :mod:`.mesh` (ring meshes),
:mod:`.builder` / :mod:`.deck` / :mod:`.structure` (the BDF), :mod:`.eigen` (MYSTRAN SOL 103 slices),
:mod:`.eigen_scipy` (Sturm-checked shift-invert slices), :mod:`.build`, :mod:`.components` (``components.h5``
and the Craig–Bampton bodies), :mod:`.info`, :mod:`.figures`, :mod:`.cli`.
"""

from activemirror.fem_import.reference.build import EIGEN_SOLVERS, build_reference_model
from activemirror.fem_import.reference.components import (
    COMPONENTS_FILE,
    load_components,
    prepare_craig_bampton,
    reference_grids,
)
from activemirror.fem_import.reference.deck import ReferenceDeck, build_deck
from activemirror.fem_import.reference.info import format_info, model_info
from activemirror.fem_import.reference.params import HINGE_OPTIONS, PRESETS, ReferenceParams, reference_params

__all__ = [
    "build_reference_model",
    "EIGEN_SOLVERS",
    "model_info",
    "format_info",
    "ReferenceParams",
    "reference_params",
    "PRESETS",
    "HINGE_OPTIONS",
    "ReferenceDeck",
    "build_deck",
    "COMPONENTS_FILE",
    "load_components",
    "prepare_craig_bampton",
    "reference_grids",
]
