"""Solver settings of the Exudyn plants, chosen for speed (``docs/design/exudyn.md`` §6).

One frozen :class:`SolverSettings` holds every choice; :func:`apply_settings` writes it into an
``exudyn.SimulationSettings``; :func:`steps_per` and :func:`split_pieces` give the integrator steps of an
interval and the node forces of a delay-split control sample (study Fig. 4a). The defaults are the fast
configuration: generalized-α with spectral radius 0.8, modified Newton with an absolute tolerance of 1e-5
(Exudyn's default 1e-10 never converges on the stiff actuator model and recomputes the Jacobian at every
iteration), the sparse Eigen solver, one thread, the fast Exudyn module, no solution file, no console output.

The compiled module (fast or checked) is chosen once per process, when the package is imported
(:mod:`._exudyn`); a setting that asks for the other one is logged and the loaded module is used.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

from activemirror.errors import ConfigError

__all__ = ["SolverSettings", "apply_settings", "steps_per", "split_pieces", "ROTATION_PARAMETERS", "ACTUATOR_INPUTS",
           "ACTUATOR_PATHS"]

#: Allowed rigid-body rotation coordinates.
ROTATION_PARAMETERS = ("EulerParameters", "Rxyz")
#: How the actuator forces enter (:mod:`.actuation`).
ACTUATOR_INPUTS = ("vector", "offset")
#: How the actuator paths are modelled (:mod:`.paths`, :mod:`.connectors`).
ACTUATOR_PATHS = ("kernel", "connectors")

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SolverSettings:
    """Time-integration settings of an Exudyn plant.

    Attributes
    ----------
    step_s : float
        Integrator step h [s]; the control period and every delay must be whole multiples of it
        (default 1/8000 s: two steps per 4 kHz control sample).
    newton_tolerance : float or None
        Absolute Newton tolerance (1e-5 … 1e-4 recommended: one iteration per step and one Jacobian per run
        on the toy satellites; 1e-6 can lie below the round-off level of the residual of the stiff paths
        and then never converges, like Exudyn's default 1e-10, ``docs/design/exudyn.md`` §6); None = linear
        mode (``newton.active = False``: one iteration per step, no convergence check — exact for linear
        models such as the Guyan path).
    spectral_radius : float
        Generalized-α spectral radius ρ∞ in [0, 1]; 1 = no numerical dissipation (energy-conserving
        trapezoidal rule for linear systems), < 1 damps the unresolved high-frequency modes.
    sparse : bool
        Sparse Eigen LU (True) or Exudyn's dense LU.
    threads : int
        Solver threads (1 is fastest on small models, §6).
    fast_module : bool
        Load ``exudynCPPfast`` (no range checks) if Exudyn is not yet imported.
    rotation_parameters : str
        Rigid-body node rotation coordinates of every body: "EulerParameters" (no singularity, one
        algebraic constraint per body; generalized-α then needs ρ∞ < 1) or "Rxyz" (Tait–Bryan angles, no
        constraint, singular at ±90° about the second axis; energy-conserving with ρ∞ = 1).
    actuator_paths : str
        "kernel" (default): every actuator path (transverse and axial spring-damper, body-fixed or
        global axes per :attr:`Actuators.formulation`) and its controlled force in one compiled user
        function per mirror/back-plane group (:mod:`.paths`); setting forces costs no Exudyn call.
        "connectors": one Exudyn connector per actuator (:mod:`.connectors`), forces per ``actuator_input``.
    actuator_input : str
        With ``actuator_paths = "connectors"``: "vector" (default): every actuator force through one ``ObjectGenericODE2`` force vector, one
        Exudyn call per update, along the back-plane's body-fixed axis (:mod:`.actuation`); "offset": one
        spring-offset call per actuator (the force follows the path connector's axes).
    rigid_marker_nodes : int
        Virtual nodes per single-node rigid marker (body-fixed actuator paths, single-node joints): 3
        (equilateral triangle, default, the cheapest) or 6 (symmetric triad); both exact (:mod:`.system`).
    compiled_measurement : bool
        With compiled paths, the measured actuator displacements (once per control sample) through their
        compiled kernel (:meth:`.paths.ActuatorPaths.actuator_displacement`, default) or numpy (False; slower,
        the same values to round-off).
    compiled_joints : bool
        Joints without node patches (hinges, interfaces) as compiled user functions, one Exudyn object per
        body pair (:func:`.connectors.add_joint_objects`, default), instead of one ``RigidBodySpringDamper`` on two
        rigid markers each (False).
    centred_split : bool
        Give the integrator the delay-split sample of the runner (Fig. 4a) as *centred* node forces
        (:func:`split_pieces`, default) instead of each piece's value on all its steps (False), which makes the
        generalized-α integrator see every zero-order-hold piece h/2 late: an extra loop delay of h/2.
    reuse_user_forces : bool
        In the linear Newton mode (``newton_tolerance = None``), compute the Python user forces (compiled
        paths and joints, system modal damper) once per step and hand that result to the residual Exudyn
        evaluates after its one update, which that mode does not use (:mod:`.residual_reuse`, default); False:
        every evaluation computes them (the same results bit for bit).
    """

    step_s: float = 1.0 / 8000.0
    newton_tolerance: float | None = 1.0e-5
    spectral_radius: float = 0.8
    sparse: bool = True
    threads: int = 1
    fast_module: bool = True
    rotation_parameters: str = "EulerParameters"
    actuator_paths: str = "kernel"
    actuator_input: str = "vector"
    rigid_marker_nodes: int = 3
    compiled_measurement: bool = True
    compiled_joints: bool = True
    centred_split: bool = True
    reuse_user_forces: bool = True

    def __post_init__(self):
        if self.actuator_paths not in ACTUATOR_PATHS:
            raise ConfigError(f"actuator_paths = {self.actuator_paths!r}; allowed: {ACTUATOR_PATHS}")
        if self.actuator_input not in ACTUATOR_INPUTS:
            raise ConfigError(f"actuator_input = {self.actuator_input!r}; allowed: {ACTUATOR_INPUTS}")
        if self.rigid_marker_nodes not in (3, 6):
            raise ConfigError(f"rigid_marker_nodes = {self.rigid_marker_nodes!r}; allowed: 3 (triangle) or 6 (triad)")
        if self.rotation_parameters not in ROTATION_PARAMETERS:
            raise ConfigError(f"rotation_parameters = {self.rotation_parameters!r}; allowed: {ROTATION_PARAMETERS}")
        if not (math.isfinite(self.step_s) and self.step_s > 0):
            raise ConfigError(f"step_s = {self.step_s!r} s must be a positive time step (e.g. 1/8000)")
        if self.newton_tolerance is not None and not (0 < self.newton_tolerance < 1):
            raise ConfigError(f"newton_tolerance = {self.newton_tolerance!r} must be in (0, 1) "
                              "(1e-6 … 1e-4 recommended) or None for the linear mode")
        if not 0.0 <= self.spectral_radius <= 1.0:
            raise ConfigError(f"spectral_radius = {self.spectral_radius!r} must be in [0, 1]")
        if int(self.threads) != self.threads or self.threads < 1:
            raise ConfigError(f"threads = {self.threads!r} must be a positive integer")

    def with_(self, **changes) -> SolverSettings:
        """Return a copy with the given fields replaced."""
        return replace(self, **changes)


def steps_per(duration_s: float, step_s: float, what: str = "interval") -> int:
    """Number of integrator steps in ``duration_s``, which must be a whole multiple of ``step_s``.

    Raises
    ------
    ConfigError
        If ``duration_s / step_s`` is not an integer (to 1e-9 relative).

    Examples
    --------
    >>> steps_per(2.5e-4, 1.25e-4)
    2
    """
    n = round(duration_s / step_s)
    if duration_s < 0 or abs(n * step_s - duration_s) > 1e-9 * max(duration_s, step_s):
        raise ConfigError(f"{what} = {duration_s!r} s is not a whole number of integrator steps h = {step_s!r} s; "
                          f"choose h = {duration_s!r}/k for an integer k (e.g. h = {duration_s / max(n, 1)!r} s)")
    return int(n)


def split_pieces(held, force, n_delay: int, n_steps: int, *, next_force=None, centred: bool = True) -> list:
    r"""The force of every integrator step of one delay-split control sample, as ``[(force, steps), ...]``.

    The runner holds ``held`` over the delay τ = ``n_delay`` · h and ``force`` over the rest of the sample
    (``n_steps`` steps of h in all, Fig. 4a). Exudyn's generalized-α integrator satisfies the equations of
    motion at the step ends, :math:`M\ddot q_{n+1} + \dots = g_{n+1}`, and its response to the node values
    :math:`g_n` is, to second order in h, the exact response to their linear interpolation. A piece's value
    given to the steps it covers (``centred = False``) puts each jump of a zero-order hold at the end of the
    step after it: the force signal arrives h/2 late (to first order in h for any spectral radius;
    ``tests/exudyn_model/test_split_timing.py``). Centred node values — the mean of the two pieces that meet at a node —
    interpolate the hold without delay: the node that ends the delay gets ``(held + force) / 2``, and the
    node that ends the sample ``(force + next_force) / 2``, ``next_force`` being the force the next sample
    holds over its delay (known when τ > 0: the controller's output is delayed). Without it the force is
    taken to continue (``next_force = force``), which is exact for an actuator without a first-order lag
    (its held force is the previous command).

    Parameters
    ----------
    held, force : (n_a,) ndarray
        Forces [N] on ``[t_k, t_k + τ)`` and ``[t_k + τ, t_{k+1})``.
    n_delay, n_steps : int
        Steps of h in the delay and in the sample (``0 <= n_delay <= n_steps``).
    next_force : (n_a,) ndarray, optional
        Force [N] on ``[t_{k+1}, t_{k+1} + τ)``.
    centred : bool
        Centred node values (default) or each piece's value on its steps.

    Examples
    --------
    >>> [(float(f), n) for f, n in split_pieces(1.0, 3.0, 2, 4)]
    [(1.0, 1), (2.0, 1), (3.0, 2)]
    >>> [(float(f), n) for f, n in split_pieces(1.0, 3.0, 1, 2, next_force=5.0)]
    [(2.0, 1), (4.0, 1)]
    """
    rest = n_steps - n_delay
    if not centred:
        pieces = [(held, n_delay), (force, rest)]
    else:
        pieces = [(held, n_delay - 1), (0.5 * (held + force), 1 if n_delay else 0)]
        if next_force is None or rest == 0:
            pieces.append((force, rest))
        else:
            pieces += [(force, rest - 1), (0.5 * (force + next_force), 1)]
    return [(f, n) for f, n in pieces if n > 0]


def apply_settings(exu, settings: SolverSettings, simulation_settings=None):
    """Write ``settings`` into an ``exu.SimulationSettings`` (a new one if None) and return it.

    Parameters
    ----------
    exu : module
        The loaded Exudyn module.
    settings : SolverSettings
    simulation_settings : exudyn.SimulationSettings, optional
    """
    s = simulation_settings if simulation_settings is not None else exu.SimulationSettings()
    ti = s.timeIntegration
    ti.verboseMode = 0
    ti.generalizedAlpha.spectralRadius = float(settings.spectral_radius)
    ti.generalizedAlpha.computeInitialAccelerations = True
    ti.newton.useModifiedNewton = True
    if settings.newton_tolerance is None:
        ti.newton.active = False
    else:
        ti.newton.active = True
        ti.newton.absoluteTolerance = float(settings.newton_tolerance)
        ti.newton.relativeTolerance = 1e-8
    ti.adaptiveStep = False
    ti.automaticStepSize = False
    ti.reuseConstantMassMatrix = True
    s.linearSolver.solverType = exu.LinearSolverType.EigenSparse if settings.sparse else exu.LinearSolverType.EXUdense
    s.parallel.numberOfThreads = int(settings.threads)
    s.solution.file.write = False
    s.solution.sensors.active = False
    s.show.statistics = False
    s.show.computationTime = False
    s.staticSolver.verboseMode = 0
    return s
