"""activemirror.control: the decentralized mirror controller (§7–8) and the attitude controller (§6).

Plain numpy/scipy code, driven one sample at a time by any plant: ``command = controller.step(t, measured)``
(:class:`Controller`).  Module map (one concept each):

``config``       frozen dataclasses of gains and options, in SI units (and the sign convention of the gains)
``presets``      Table 1 and the three Table 2 columns
``filters``      exact (ZOH/FOH) discretization of the sensor and derivative filters, vectorized
``quantize``     converters' quantization, saturation, Gaussian noise
``shaping``      second-order / polynomial / (1 - cos) pre-shaping with analytic derivatives
``pd2``          PD² feedback eq. (49)–(52)
``feedforward``  static eq. (56)–(57) and dynamic eq. (59)–(61) feedforward, settled-end averages
``delay``        A/D/A delay and the parabolic extrapolation eq. (63)
``actuator``     actuator chain (noise, D/A, saturation, first-order dynamics, friction)
``mirror``       the composed mirror controller, eq. (62)
``attitude``     PD attitude law eq. (48)
``multirate``    running the 4 Hz attitude loop beside the 4 kHz mirror loop
``analysis``     closed-loop eigenvalues, stability margin, lowest stable control frequency, sub-stepping
``protocol``     the :class:`Controller` protocol
``requirements`` the ±200 nm precision of §11, :data:`PRECISION_M`
"""

from activemirror.control.analysis import (
    ClosedLoop,
    GainScaleChoice,
    ModalPlant,
    UltimateGain,
    closed_loop,
    closed_loop_eigenvalues,
    gain_scale_grid,
    lowest_stable_control_frequency,
    scale_pd2,
    spectral_radius,
    stability_margin,
    stable_gain_scale,
    substep_iteration_matrix,
    substep_spectral_radius,
    ultimate_gain,
)
from activemirror.control.attitude import AttitudeCommand, AttitudeController
from activemirror.control.config import (
    ActuatorConfig,
    AttitudeConfig,
    DelayConfig,
    DynamicFeedforwardConfig,
    MirrorConfig,
    PD2Gains,
    SensorConfig,
    ShapingConfig,
    StaticFeedforwardConfig,
)
from activemirror.control.delay import ExtrapolationCoefficients
from activemirror.control.mirror import MirrorCommand, MirrorController
from activemirror.control.multirate import HeldController, rate_ratio
from activemirror.control.presets import (
    AttitudePreset,
    MirrorPreset,
    command_shaping_hz,
    mirror_preset,
    reference_groups,
    table1,
    table2,
)
from activemirror.control.protocol import Controller
from activemirror.control.requirements import PRECISION_M

__all__ = [
    "Controller",
    "MirrorController",
    "MirrorCommand",
    "AttitudeController",
    "AttitudeCommand",
    "HeldController",
    "rate_ratio",
    "MirrorConfig",
    "SensorConfig",
    "ActuatorConfig",
    "PD2Gains",
    "ShapingConfig",
    "StaticFeedforwardConfig",
    "DynamicFeedforwardConfig",
    "DelayConfig",
    "AttitudeConfig",
    "ExtrapolationCoefficients",
    "MirrorPreset",
    "AttitudePreset",
    "table1",
    "table2",
    "mirror_preset",
    "command_shaping_hz",
    "reference_groups",
    "PRECISION_M",
    "ModalPlant",
    "ClosedLoop",
    "closed_loop",
    "closed_loop_eigenvalues",
    "stability_margin",
    "lowest_stable_control_frequency",
    "substep_iteration_matrix",
    "substep_spectral_radius",
    "ultimate_gain",
    "UltimateGain",
    "spectral_radius",
    "scale_pd2",
    "gain_scale_grid",
    "stable_gain_scale",
    "GainScaleChoice",
]
