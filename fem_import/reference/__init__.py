"""The reference LIDAR telescope satellite deck (study §2): a parametric stand-in for the study's Nastran model.

:func:`build_reference_model` writes the deck, solves it with MYSTRAN and saves the FEModel;
:func:`model_info` reports its mass budget, frequencies and actuator-flexibility checks. Modules:
:mod:`.params` (all parameters, presets), :mod:`.layout` (actuator positions), :mod:`.mesh` (ring meshes),
:mod:`.builder` / :mod:`.deck` / :mod:`.structure` (the BDF), :mod:`.eigen` (sliced Lanczos),
:mod:`.build`, :mod:`.components`, :mod:`.info`, :mod:`.figures`, :mod:`.cli`.
"""

from activemirror.fem_import.reference.build import build_reference_model
from activemirror.fem_import.reference.info import model_info

__all__ = ["build_reference_model", "model_info"]
