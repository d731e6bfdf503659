"""Exudyn multibody plants of the satellite (issue 5): the only package that imports Exudyn.

* :class:`ExudynPlant` — flexible floating-frame-of-reference bodies (``ObjectFFRFreducedOrder``) joined by
  rigid-body spring-damper joints and actuator paths, a rigid or flexible bus, free floating; the
  :class:`~activemirror.plant.Plant` protocol plus a PreStep controller hook (study §7);
* :class:`GuyanPlant` — the statically condensed model (§5) as one dense ``ObjectGenericODE2``;
* :class:`Structure` and its parts (:class:`Joint`, :class:`Actuators`, :class:`FlexibleBody`,
  :class:`RigidBodyData`) — plain data; structural what-ifs are copies with other connector parameters;
* builders from the reductions: :func:`structure_from_components` (Craig–Bampton bodies),
  :func:`structure_from_split` (interface-reduced bodies from the component matrices) and
  :func:`reduce_interfaces` (system-level interface reduction of any structure's bodies);
* :class:`SolverSettings` — every solver and speed choice in one frozen object (Newton tolerance, sparse
  LU, fast module, compiled actuator paths, vectorized actuator forces, marker sizes); :func:`name_modes`.

Exudyn is imported lazily (first plant built), so that ``import activemirror.exudyn_model`` is cheap and the
fast module can still be chosen (:mod:`._exudyn`).
"""

from activemirror.exudyn_model.bases import attachment_body, free_free_body, hybrid_body
from activemirror.exudyn_model.bodies import FlexibleBody, RigidBodyData, body_from_component
from activemirror.exudyn_model.from_fe import structure_from_components, structure_from_split
from activemirror.exudyn_model.guyan import GUYAN_SETTINGS, GuyanPlant
from activemirror.exudyn_model.interface import InterfaceReduction, reduce_interfaces
from activemirror.exudyn_model.modes import name_modes, strain_energy_shares
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings, apply_settings, steps_per
from activemirror.exudyn_model.structure import Actuators, Joint, Structure

__all__ = [
    "ExudynPlant",
    "GuyanPlant",
    "GUYAN_SETTINGS",
    "Structure",
    "Joint",
    "Actuators",
    "FlexibleBody",
    "RigidBodyData",
    "free_free_body",
    "attachment_body",
    "hybrid_body",
    "body_from_component",
    "structure_from_components",
    "structure_from_split",
    "InterfaceReduction",
    "reduce_interfaces",
    "SolverSettings",
    "apply_settings",
    "steps_per",
    "name_modes",
    "strain_energy_shares",
]
