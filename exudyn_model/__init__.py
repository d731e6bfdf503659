"""Exudyn multibody plants of the satellite: the only package that imports Exudyn.

* :class:`ExudynPlant` — flexible floating-frame-of-reference bodies (``ObjectFFRFreducedOrder``) joined by
  rigid-body spring-damper joints and actuator paths, a rigid or flexible bus, free floating; the
  :class:`~activemirror.plant.Plant` protocol plus a PreStep controller hook (study §7);
* :class:`GuyanPlant` — the statically condensed model (§5, eq. (43)) as one ``ObjectGenericODE2``;
* :class:`Structure` and its parts (:class:`Joint`, :class:`Actuators`, :class:`FlexibleBody`,
  :class:`RigidBodyData`) — plain data; structural what-ifs are copies with other connector parameters;
* builders: :func:`structure_from_reference` (a built reference model), :func:`structure_from_components`
  (Craig–Bampton bodies), :func:`structure_from_split` (interface-reduced bodies from the component matrices),
  :func:`reduce_interfaces` (system-level interface reduction) and :func:`hinge_patches`;
* linear analysis at rest: :func:`linearized_system`, :func:`linearized_damping`, :func:`linearized_modes`,
  :func:`damped_modes`, :func:`name_modes`, and the frequency check against the FE model
  :func:`linearized_check`;
* :class:`SolverSettings` — every solver and speed choice in one frozen object.

Exudyn's compiled module (fast or checked) is chosen when this package is imported (:mod:`._exudyn`).
"""

from activemirror.exudyn_model.bases import attachment_body, free_free_body, hybrid_body
from activemirror.exudyn_model.bodies import FlexibleBody, RigidBodyData, body_from_component
from activemirror.exudyn_model.from_fe import (
    hinge_joint_names,
    rbe2_dependents,
    structure_from_components,
    structure_from_reference,
    structure_from_split,
)
from activemirror.exudyn_model.guyan import GUYAN_SETTINGS, GuyanPlant
from activemirror.exudyn_model.interface import InterfaceReduction, reduce_interfaces
from activemirror.exudyn_model.modes import name_modes, strain_energy_shares
from activemirror.exudyn_model.plant import (
    ExudynPlant,
    damped_modes,
    linearized_damping,
    linearized_modes,
    linearized_system,
)
from activemirror.exudyn_model.settings import SolverSettings, apply_settings, steps_per
from activemirror.exudyn_model.structure import Actuators, Joint, Structure, linearized_matrices
from activemirror.exudyn_model.system import hinge_patches
from activemirror.exudyn_model.verification import LinearizedCheck, linearized_check

__all__ = [
    "ExudynPlant",
    "GuyanPlant",
    "GUYAN_SETTINGS",
    "SolverSettings",
    "apply_settings",
    "steps_per",
    "Structure",
    "Joint",
    "Actuators",
    "FlexibleBody",
    "RigidBodyData",
    "free_free_body",
    "attachment_body",
    "hybrid_body",
    "body_from_component",
    "structure_from_reference",
    "structure_from_components",
    "structure_from_split",
    "hinge_joint_names",
    "rbe2_dependents",
    "InterfaceReduction",
    "reduce_interfaces",
    "hinge_patches",
    "linearized_matrices",
    "linearized_system",
    "linearized_damping",
    "linearized_modes",
    "damped_modes",
    "name_modes",
    "strain_energy_shares",
    "LinearizedCheck",
    "linearized_check",
]
