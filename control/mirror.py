"""The decentralized mirror controller: measurement chain, PD², static and dynamic feedforward, delay, eq. (62).

Per sample ``t_k`` (all actuators at once, no loop over actuators):

1. measurement: ``p_mes = Q_p(H_s(S) + w_p)`` — sensor filter eq. (17) (FOH-exact), noise, 16-bit A/D;
2. filtered derivatives ``ṗ_mes, p̈_mes`` eq. (53)–(54) (FOH-exact cascade);
3. shaped request ``p_req, ṗ_req, p̈_req`` and shaped static feedforward ``F2`` (:mod:`.shaping`);
4. ``F^C = F2 + F1 + F3`` with ``F1 = K_P (p_req - p_mes)^α - K_Da ṗ_mes^β - K_D2a p̈_mes`` and
   ``F3`` eq. (59)–(61): this is eq. (62), whose ``F̄_k + K̄_I (p_req - p̄_k)`` is ``F2`` in incremental form;
5. delay compensation eq. (63) (:mod:`.delay`), then the actuator chain (:mod:`.actuator`).

Commands: at each command-step boundary the runner calls :meth:`MirrorController.command` with the new
requested positions, *before* :meth:`~MirrorController.step` at the same time.  The static feedforward uses the
averages of force and measured position over the last ``averaging_fraction`` of the previous (sub-)step and is
re-evaluated ``substeps`` times per command step (§8).

``step`` returns a :class:`MirrorCommand`: the force held on ``[t_k, t_k + τ)`` (the delayed previous
command, through the actuator dynamics), the force on ``[t_k + τ, t_{k+1})``, the next sample's held force
(already known: :attr:`MirrorCommand.force_next_held_n`) and the components the results file records.
:meth:`MirrorController.kernel_state` exposes the controller-level state to a compiled loop.
"""

from __future__ import annotations

import copy
import logging
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from activemirror.control.actuator import ActuatorChain
from activemirror.control.config import MirrorConfig
from activemirror.control.delay import ExtrapolationCoefficients, ParabolicExtrapolator
from activemirror.control.feedforward import (
    DynamicFeedforward,
    SteadyAverager,
    lumped_masses,
    static_feedforward,
)
from activemirror.control.filters import VectorFilter, derivative_cascade, discretize, lowpass
from activemirror.control.pd2 import pd2_force, scaled_gains, with_feedback_output
from activemirror.control.quantize import NoiseSource, Quantizer
from activemirror.control.shaping import Shaper
from activemirror.errors import ConfigError

__all__ = ["MirrorCommand", "MirrorController", "MirrorState"]

logger = logging.getLogger(__name__)


class MirrorCommand(NamedTuple):
    """Output of one mirror-controller sample (an immutable record; arrays (n_a,), not to be modified).

    A named tuple rather than a frozen dataclass because it is built 4000 times per simulated second.

    Attributes
    ----------
    force_held_n : ndarray
        Force acting on ``[t_k, t_k + delay_s)`` [N] (the previous command, still held).
    force_n : ndarray
        Force acting on ``[t_k + delay_s, t_{k+1})`` [N].
    delay_s : float
        A/D/A plus computation delay τ [s].
    delay_fraction : float
        τ as a fraction of the sample period [-].
    pd2_n, static_n, dynamic_n : ndarray
        Components ``F1`` (PD²), shaped ``F2`` (static feedforward) and ``F3`` (dynamic feedforward) of the
        computed force ``F^C`` before delay compensation and the actuator chain [N].
    saturated : ndarray of bool
        Actuators whose command (noise included) exceeded the saturation or the D/A range this sample.
    measured_m, requested_m : ndarray
        Measured position ``p_mes`` and shaped requested position ``p_req`` [m].
    force_next_held_n : ndarray or None
        Force [N] the next sample holds on ``[t_{k+1}, t_{k+1} + delay_s)`` (its ``force_held_n``), known now
        because the output is delayed (:meth:`.ActuatorChain.next_held_force`); None when not known (Coulomb
        friction: it depends on the next displacements).
    """

    force_held_n: np.ndarray
    force_n: np.ndarray
    delay_s: float
    delay_fraction: float
    pd2_n: np.ndarray
    static_n: np.ndarray
    dynamic_n: np.ndarray
    saturated: np.ndarray
    measured_m: np.ndarray
    requested_m: np.ndarray
    force_next_held_n: np.ndarray | None = None

    @property
    def mean_force_n(self) -> np.ndarray:
        """Time average of the force over the sample [N] (for plants that hold one value per sample)."""
        s = self.delay_fraction
        return self.force_n if s == 0.0 else s * self.force_held_n + (1.0 - s) * self.force_n


@dataclass(frozen=True)
class MirrorState:
    """The controller-level part of what a compiled loop needs to run :meth:`MirrorController.step`.

    The elements hold the rest (each with its own ``kernel_state``): ``sensor``, ``derivative``,
    ``position_quantizer``, ``position_noise``, ``extrapolator``, ``actuator``, ``averager``, the shapers and
    ``dynamic``.

    Attributes
    ----------
    fused_feedback : bool
        Linear PD² with equal gains: the derivative filter's third output is the feedback of eq. (52), and
        ``F1 = K_P p_req + (third output)``; otherwise ``F1`` is eq. (49) from its first two outputs.
    kp, kda, kd2a : (n,) ndarray
        Per-actuator gains [N/m], [N·s/m], [N·s²/m] (eq. (50)–(51); read-only views).
    alpha, beta : float
        Exponents of eq. (49).
    samples_since_command : int
        Samples since the last :meth:`MirrorController.command` (sets the sub-steps, §8); write the advanced
        value back with :meth:`MirrorController.set_kernel_state`.
    primed : bool
        Whether the first sample has primed the filters (a loop takes over only a primed controller).
    """

    fused_feedback: bool
    kp: np.ndarray
    kda: np.ndarray
    kd2a: np.ndarray
    alpha: float
    beta: float
    samples_since_command: int
    primed: bool


def _read_only(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


def _warn_if_unsettled(config: MirrorConfig, substep_s: float) -> None:
    """Log a warning when a shaping profile outlasts the settled part of a (sub-)step (averages would be biased)."""
    settled = substep_s * (1.0 - config.static_feedforward.averaging_fraction)
    for name in ("command_shaping", "force_shaping"):
        sh = getattr(config, name)
        if sh.kind in ("polynomial", "one_minus_cos") and 1.0 / sh.frequency_hz > settled:
            logger.warning("%s lasts %.3g s, longer than the %.3g s before the averaging window of a sub-step",
                           name, 1.0 / sh.frequency_hz, settled)


def _sample_count(duration_s: float, dt: float, name: str) -> int:
    n = round(duration_s / dt)
    if n < 1:
        raise ConfigError(f"{name} = {duration_s} s is shorter than one sample period ({dt} s)")
    return n


class MirrorController:
    """Decentralized PD² + feedforward controller of ``n_a`` mirror actuators (module docstring).

    Parameters
    ----------
    config : MirrorConfig
    dt : float
        Sample period [s] (study: 1/4000 s).
    rng : numpy.random.Generator
        Source of the sensor and actuator noise; the controller draws from a child generator spawned from it
        (``rng.spawn``), so controllers sharing a parent get independent streams and :meth:`reset` replays
        exactly the same noise.
    groups : array_like of int, shape (n_a,)
        Mirror index of each actuator (0 = central mirror, 1.. = petals); selects the per-group feedforward
        gains and lumped masses.
    stiffness_n_per_m : ndarray (n_a, n_a), optional
        Stiffness ``K̄_I`` condensed at the actuators [N/m] (true ``K̄`` or identified); needed unless the
        static feedforward is off and no gain scaling or stiffness-based dynamic feedforward is used.
    group_masses_kg : array_like, optional
        Mass of each mirror [kg], for the lumped masses of eq. (60)–(61).
    initial_request_m : ndarray (n_a,), optional
        Requested positions before the first command [m] (default zeros).

    Notes
    -----
    The first :meth:`step` primes the sensor and derivative filters (and the delay and actuator memories)
    to the steady state of its own values, so a controller started on a plant at rest shows no start-up
    transient; priming is linear in the first measurement.  Before any sample the settled-end averages are
    zero, so the first incremental static feedforward equals eq. (56): the plant is assumed to start unloaded.

    Examples
    --------
    >>> from activemirror.control import reference_groups, table2
    >>> p, g = table2(4000), reference_groups()
    >>> c = MirrorController(p.config, p.dt_s, np.random.default_rng(0), g, stiffness_n_per_m=1e3 * np.eye(g.size))
    >>> c.command(0.0, np.full(g.size, 1e-6))
    >>> out = c.step(0.0, np.zeros(g.size))
    >>> out.force_n.shape, bool(np.abs(out.force_n).max() <= 0.2), out.delay_s == p.dt_s / 2
    ((186,), True, True)
    """

    def __init__(self, config: MirrorConfig, dt: float, rng: np.random.Generator, groups, *,
                 stiffness_n_per_m: np.ndarray | None = None, group_masses_kg=None,
                 initial_request_m: np.ndarray | None = None):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt = {dt!r} [s] must be > 0")
        self.config = config
        self.dt = float(dt)
        self.groups = np.asarray(groups, dtype=int)
        n = self.n_actuators = self.groups.size
        if self.groups.ndim != 1 or n == 0 or self.groups.min() < 0:
            raise ConfigError("groups must be a non-empty 1-D array of mirror indices >= 0")
        self.stiffness = None if stiffness_n_per_m is None else np.asarray(stiffness_n_per_m, dtype=float)
        if self.stiffness is not None and self.stiffness.shape != (n, n):
            raise ConfigError(f"stiffness_n_per_m must be ({n}, {n}) [N/m], got {self.stiffness.shape}")
        if config.static_feedforward.mode != "off" and self.stiffness is None:
            raise ConfigError(f"static feedforward {config.static_feedforward.mode!r} needs stiffness_n_per_m")
        self.delay_s = config.delay.fraction * self.dt
        kdiag = None if self.stiffness is None else np.diag(self.stiffness)
        self.kp, self.kda, self.kd2a = scaled_gains(config.pd2, kdiag, n)
        masses = None if group_masses_kg is None else lumped_masses(self.groups, group_masses_kg)
        self.dynamic = DynamicFeedforward(config.dynamic_feedforward, self.groups, config.pd2.beta, masses,
                                          self.stiffness)
        sff = config.static_feedforward
        self.samples_per_substep = _sample_count(sff.command_period_s / sff.substeps, self.dt,
                                                 "command_period_s / substeps")
        window = max(1, round(sff.averaging_fraction * self.samples_per_substep))
        _warn_if_unsettled(config, self.samples_per_substep * self.dt)
        self.averager = SteadyAverager(window, n)
        self._build_chain(rng.spawn(1)[0])
        self._initial = np.zeros(n) if initial_request_m is None else np.asarray(initial_request_m, float).copy()
        self.command_shaper = Shaper(config.command_shaping, self._initial)
        self.force_shaper = Shaper(config.force_shaping, np.zeros(n))
        self.reset()

    def _build_chain(self, rng: np.random.Generator) -> None:
        c, n, dt = self.config, self.n_actuators, self.dt
        self._rng0 = copy.deepcopy(rng)
        self.sensor = None
        if c.sensor.filter_hz is not None:
            self.sensor = VectorFilter(discretize(*lowpass(2 * math.pi * c.sensor.filter_hz), dt, "foh"), n)
        self.position_quantizer = Quantizer(c.sensor.bits, c.sensor.range_m)
        deriv = discretize(*derivative_cascade(2 * math.pi * c.pd2.derivative_filter_hz), dt, "foh")
        # equal linear gains: the derivative filter also outputs the feedback part of eq. (52)
        self._fused = c.pd2.is_linear and bool(np.all(self.kp == self.kp[0]) and np.all(self.kda == self.kda[0]))
        if self._fused:
            deriv = with_feedback_output(deriv, self.kp[0], self.kda[0], self.kd2a[0])
        self.derivative = VectorFilter(deriv, n)
        coef = (ExtrapolationCoefficients.from_delay(c.delay.fraction) if c.delay.extrapolation
                else ExtrapolationCoefficients.identity())
        self.extrapolator = ParabolicExtrapolator(coef, n)
        self.actuator = ActuatorChain(c.actuator, dt, c.delay.fraction, n, rng)

    def reset(self) -> None:
        """Return to the state right after construction (filters, shapers, averages, noise streams)."""
        rng = copy.deepcopy(self._rng0)
        self._position_noise = NoiseSource(rng, self.config.sensor.noise_std_m, self.n_actuators)
        self.actuator.reset(rng)
        for f in (self.sensor, self.derivative):
            if f is not None:
                f.reset()
        self.extrapolator.reset()
        self.averager.reset()
        self.command_shaper.reset()
        self.force_shaper.reset()
        self._primed = False
        self._k_cmd = 0  # samples since the last command

    @property
    def position_noise(self) -> NoiseSource:
        """The position-sensor noise ``w_p`` (drawn once per :meth:`step`, before the actuator noise)."""
        return self._position_noise

    def kernel_state(self) -> MirrorState:
        """The gains, the feedback form and the sample counter (:class:`MirrorState`).

        Examples
        --------
        >>> from activemirror.control import reference_groups, table2
        >>> p, g = table2(4000), reference_groups()
        >>> c = MirrorController(p.config, p.dt_s, np.random.default_rng(0), g, stiffness_n_per_m=np.eye(g.size))
        >>> c.command(0.0, np.zeros(g.size))
        >>> _ = c.step(0.0, np.zeros(g.size))
        >>> st = c.kernel_state()
        >>> st.fused_feedback, st.samples_since_command, st.primed
        (True, 1, True)
        """
        pd = self.config.pd2
        return MirrorState(self._fused, _read_only(self.kp), _read_only(self.kda), _read_only(self.kd2a),
                           float(pd.alpha), float(pd.beta), self._k_cmd, self._primed)

    def set_kernel_state(self, state: MirrorState) -> None:
        """Continue from ``state``'s sample counter (the samples a compiled loop ran since the last command).

        Raises
        ------
        ValueError
            If ``state`` is not primed or its counter is negative.
        """
        if not state.primed or state.samples_since_command < 0:
            raise ValueError("set_kernel_state needs a primed state with samples_since_command >= 0")
        self._k_cmd = int(state.samples_since_command)

    def command(self, t: float, p_req_m: np.ndarray) -> None:
        """Start a command step at ``t`` [s] towards the requested positions ``p_req_m`` (n_a,) [m]."""
        p = np.asarray(p_req_m, dtype=float)
        if p.shape != (self.n_actuators,):
            raise ValueError(f"p_req_m must have shape ({self.n_actuators},), got {p.shape}")
        self.command_shaper.restart(t, p)
        self._update_static(t)
        self._k_cmd = 0

    def _update_static(self, t: float) -> None:
        mode = self.config.static_feedforward.mode
        if mode == "off":
            return
        f_bar, p_bar = self.averager.average()
        target = static_feedforward(mode, self.stiffness, self.command_shaper.target, f_bar, p_bar)
        self.force_shaper.restart(t, target)

    def step(self, t: float, measured: np.ndarray) -> MirrorCommand:
        """One sample: true actuator displacements ``S(t_k)`` (n_a,) [m] in, :class:`MirrorCommand` out."""
        s = np.asarray(measured, dtype=float)
        if s.shape != (self.n_actuators,):
            raise ValueError(f"measured must have shape ({self.n_actuators},), got {s.shape}")
        if not self._primed and self.sensor is not None:
            self.sensor.prime(s)
        pf = s if self.sensor is None else self.sensor.step(s)[0]
        pm = self.position_quantizer(pf + self._position_noise.sample())
        if not self._primed:
            self.derivative.prime(pm)
            self._primed = True
        d = self.derivative.step(pm)
        k = self._k_cmd
        sps = self.samples_per_substep
        if k > 0 and k % sps == 0 and k // sps < self.config.static_feedforward.substeps:
            self._update_static(t)  # sub-stepping, §8
        req = self.command_shaper.evaluate(t)
        f2 = self.force_shaper.evaluate(t)[0]
        if self._fused:
            f1 = self.kp * req[0] + d[2]
        else:
            pd = self.config.pd2
            f1 = pd2_force(self.kp, self.kda, self.kd2a, req[0] - pm, d[0], d[1], pd.alpha, pd.beta)
        f3 = self.dynamic.force(req[1], req[2])
        f_app = self.extrapolator.step(f1 + f2 + f3)
        held, new, u, saturated = self.actuator.step(f_app, s)
        self.averager.record(u, pm)
        self._k_cmd = k + 1
        return MirrorCommand(held, new, self.delay_s, self.config.delay.fraction, f1, f2, f3, saturated, pm, req[0],
                             self.actuator.next_held_force())
