"""activemirror.identification: the stiffness matrix K̄_I and offset F₀ of the static feedforward (§9).

Plain numpy/scipy.  Data flow: commands → steady data (static response here, or a closed-loop run) → least
squares → errors against a reference.  Module map (one concept each):

``least_squares``    eq. (85)–(91): batch LDLᵀ and QR solutions, scaling, rank test
``recursive``        eq. (92)–(93): recursive LDLᵀ started from εI, usable on line
``static_response``  eq. (94)–(103): steady state of many commands with one LU, averaging errors, §11 noise levels
``commands``         random commands and the optimized commands of eq. (104)–(107) with the rigid shift
``metrics``          eq. (108)/(109) references, Fig. 8 percentage errors, one-step position error eq. (68)
``simulated``        recorder of settled-end averages for a closed-loop run without feedforward (§9)

The workflow that runs the closed loop on an FE model (the simulated process, ``activemirror identify``, the
Fig. 39 noise study) is built on these in :mod:`activemirror.studies.identify`.
"""

from activemirror.identification.commands import OptimizedCommands, optimized_commands, random_commands
from activemirror.identification.least_squares import (
    PositionScaling,
    StiffnessEstimate,
    check_command_count,
    design_matrix,
    identify_ldl,
    identify_qr,
)
from activemirror.identification.metrics import (
    StiffnessErrors,
    format_error_table,
    one_step_position_error,
    reference_from_flexibility,
    residual_over_noise,
    stiffness_errors,
)
from activemirror.identification.recursive import RecursiveLDL
from activemirror.identification.simulated import SettledAverages
from activemirror.identification.static_response import (
    NOISE_LEVELS,
    NoiseModel,
    StaticPlant,
    SteadyData,
    add_averaging_errors,
    n_averaged,
    noise_level,
    sigma_from_run,
    steady_response,
)

__all__ = [
    "StiffnessEstimate",
    "PositionScaling",
    "design_matrix",
    "check_command_count",
    "identify_ldl",
    "identify_qr",
    "RecursiveLDL",
    "StaticPlant",
    "SteadyData",
    "NoiseModel",
    "NOISE_LEVELS",
    "noise_level",
    "n_averaged",
    "steady_response",
    "add_averaging_errors",
    "sigma_from_run",
    "SettledAverages",
    "random_commands",
    "optimized_commands",
    "OptimizedCommands",
    "reference_from_flexibility",
    "StiffnessErrors",
    "stiffness_errors",
    "format_error_table",
    "one_step_position_error",
    "residual_over_noise",
]
