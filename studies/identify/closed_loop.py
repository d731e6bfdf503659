"""Closed-loop runs of the identification workflow on the modal engine (§9, §11).

Three runs, all through ``activemirror.studies.engine.runner.run_closed_loop`` with the Table 2 (4 kHz) mirror
controller and, where the model has the three attitude outputs, the Table 1 attitude loop:

* :func:`simulated_data` — the simulated identification process (§9): feedforward off, the sensor and actuator
  noise and 16-bit quantization of a §11 noise level (level 0: neither, and no attitude noise), settled-end
  averages of every command step (:class:`.simulated.SettledAverages`);
* :func:`reference_noise` — the §9 reference run that gives ``σ_p``, ``σ_F`` for eq. (102): the same loop at a
  constant (zero) requested position for a few command steps;
* :func:`closed_loop_precision` — operation with ``K̄_I`` in the incremental static feedforward (eq. (57)/(62)),
  level-1 noise, the largest settled error per step (Fig. 39, ±200 nm required).

**Actuator saturation in the precision check.**  Table 3 limits the force to ±0.2 N (16-bit D/A, 6.1 µN step);
§11's random shapes have forces "beyond the saturation level" and still settle within 30–80 nm, so the study's
loop did not clip them.  Here ±100 µm shapes need far more (in-plane stiffening through the hinged stingers) and
a clipped loop with incremental feedforward diverges, so :func:`saturation_free_actuator` widens the D/A range
by powers of two with as many more bits (Table 3's resolution kept), when asked (``lift_saturation``).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import numpy as np

from activemirror.control.attitude import AttitudeController
from activemirror.control.config import DynamicFeedforwardConfig, StaticFeedforwardConfig
from activemirror.control.mirror import MirrorController
from activemirror.control.presets import table1, table2
from activemirror.identification.simulated import SettledAverages
from activemirror.identification.static_response import NoiseModel, SteadyData, noise_level
from activemirror.studies.engine.histories import step_of
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import Recorder
from activemirror.studies.engine.runner import CommandHistory, run_closed_loop

__all__ = ["pre_operational_config", "attitude_controller", "simulated_run", "simulated_data", "reference_noise",
           "saturation_free_actuator", "PrecisionRun", "closed_loop_precision", "static_error_prediction"]

logger = logging.getLogger(__name__)


def pre_operational_config(config, level: int, step_s: float):
    """The mirror controller of the identification phase (§9): no feedforward, the §11 ``level``'s noise.

    Parameters
    ----------
    config : activemirror.control.config.MirrorConfig
        The operating controller (Table 2).
    level : int
        §11 noise level: the sensor and actuator noise ``σ_p``, ``σ_F`` of :data:`.NOISE_LEVELS`; 16-bit
        quantization from level 1 on.
    step_s : float
        Command step [s]; the command and force profiles last half of it (Table 2: 4 Hz for 0.5 s).
    """
    noise = noise_level(level)
    sensor = dataclasses.replace(config.sensor, noise_std_m=noise.sigma_p_m,
                                 bits=None if level == 0 else config.sensor.bits)
    actuator = dataclasses.replace(config.actuator, noise_std_n=noise.sigma_f_n,
                                   bits=None if level == 0 else config.actuator.bits)
    return dataclasses.replace(
        config, sensor=sensor, actuator=actuator,
        command_shaping=dataclasses.replace(config.command_shaping, frequency_hz=2.0 / step_s),
        force_shaping=dataclasses.replace(config.force_shaping, frequency_hz=2.0 / step_s),
        static_feedforward=StaticFeedforwardConfig("off", command_period_s=step_s),
        dynamic_feedforward=DynamicFeedforwardConfig("constant", (0.0,), (0.0,)))


def attitude_controller(modal, rng: np.random.Generator, *, noise: bool = True):
    """The Table 1 attitude controller where ``modal`` has the three attitude outputs, else None.

    ``noise=False`` removes its angle and torque noise (noise level 0, "without Gaussian noises", §11).
    """
    if modal.outputs.sizes[modal.outputs.names.index("attitude")] != 3:
        return None
    att = table1()
    config = att.config if noise else dataclasses.replace(att.config, angle_noise_std_rad=0.0,
                                                            torque_noise_std_nm=0.0)
    return AttitudeController(config, att.dt_s, rng)


def _settled_run(fe, modal, p_req: np.ndarray, *, level: int, step_s: float, settle_fraction: float,
                 rng: np.random.Generator, keep_samples: bool, progress: bool, name: str) -> SettledAverages:
    preset = table2(4000)
    config = pre_operational_config(preset.config, level, step_s)
    mirror = MirrorController(config, preset.dt_s, rng, fe.actuators.group)
    attitude = attitude_controller(modal, rng, noise=level != 0)
    rec = SettledAverages(fe.actuators.count, preset.dt_s, step_s, settle_fraction, keep_samples=keep_samples)
    history = CommandHistory(step_s, np.asarray(p_req, float), np.zeros((len(p_req), 3)), name)
    run_closed_loop(ModalEngine(modal), mirror, history, attitude=attitude, recorder=rec, progress=progress)
    return rec


def simulated_run(fe, modal, p_req: np.ndarray, *, level: int, step_s: float, settle_fraction: float,
                  rng: np.random.Generator, progress: bool = True) -> SettledAverages:
    """Simulated identification process (§9): the recorder of the settled-end averages of the commands ``p_req``.

    One closed-loop run without feedforward over ``len(p_req)`` steps of ``step_s`` [s]; per step the averages
    of the measured position and the commanded force over its last ``1 - settle_fraction``
    (:meth:`.SettledAverages.steady_data`) and the drift across that window (:meth:`.SettledAverages.window_drift`).
    """
    return _settled_run(fe, modal, p_req, level=level, step_s=step_s, settle_fraction=settle_fraction, rng=rng,
                        keep_samples=False, progress=progress, name="identification")


def simulated_data(fe, modal, p_req: np.ndarray, *, level: int, step_s: float, settle_fraction: float,
                   rng: np.random.Generator, progress: bool = True) -> tuple[SteadyData, int]:
    """:func:`simulated_run`'s steady data of the commands ``p_req`` [m] and eq. (103)'s ``n``."""
    rec = simulated_run(fe, modal, p_req, level=level, step_s=step_s, settle_fraction=settle_fraction, rng=rng,
                        progress=progress)
    return rec.steady_data(), rec.n_avg


def reference_noise(fe, modal, *, level: int, step_s: float = 0.5, settle_fraction: float = 0.5,
                    steps: int = 4, rng: np.random.Generator, progress: bool = True) -> NoiseModel:
    """``σ_p``, ``σ_F`` of the §9 reference run for eq. (102) (its first two bullets).

    The pre-operational loop of :func:`pre_operational_config` at the constant requested position 0 for
    ``steps`` command steps of ``step_s`` [s] ("a few times the command step length"), with the noise and
    quantization of ``level`` and the attitude loop on; the standard deviations about each step's mean over its
    settled end, RMS over steps and actuators (:meth:`.SettledAverages.noise`).  The quantization is inside
    them (``lsb = 0``).  Level 0 has no noise source at all, so both are 0.
    """
    p_req = np.zeros((steps, fe.actuators.count))
    rec = _settled_run(fe, modal, p_req, level=level, step_s=step_s, settle_fraction=settle_fraction, rng=rng,
                       keep_samples=True, progress=progress, name=f"reference run, noise {level}")
    return rec.noise()


def saturation_free_actuator(actuator, peak_force_n: float, margin: float = 2.0):
    """``actuator`` with its D/A range widened to cover ``margin × peak_force_n`` and no saturation.

    The range grows by ``2^k`` and the converter by ``k`` bits, so the force resolution (Table 3: 16 bits over
    ±0.2 N, 6.1 µN) is unchanged; ``k = 0`` (the forces fit) returns ``actuator`` as it is.  Module Notes say
    why the Fig. 39 check needs it.
    """
    need = margin * float(peak_force_n)
    if need <= actuator.range_n:
        return actuator
    k = int(math.ceil(math.log2(need / actuator.range_n)))
    bits = None if actuator.bits is None else actuator.bits + k
    logger.warning("forces up to %.3g N, %.3g N with the ×%g margin, exceed the ±%.3g N actuator range: the "
                   "precision check lifts the saturation, D/A range ±%.4g N with %s bits (same resolution)",
                   peak_force_n, need, margin, actuator.range_n, actuator.range_n * 2**k, bits)
    return dataclasses.replace(actuator, range_n=actuator.range_n * 2**k, bits=bits, saturation_n=None)


@dataclass(frozen=True)
class PrecisionRun:
    """One Fig. 39 closed-loop check.

    Attributes
    ----------
    max_error_m : ndarray (steps,)
        Largest actuator error ``|S - p_req|`` over the last 20 % of each step [m] (§11: within ±200 nm).
    max_force_n : ndarray (steps,)
        Largest commanded force per step [N].
    time_s : ndarray (rows,)
        Times of the decimated error history [s].
    error_m : ndarray (rows, n_act)
        Decimated ``S - p_req`` [m] against each step's target.
    force_range_n : float
        The actuator D/A half range used [N] (0.2 N unless the saturation was lifted).
    """

    max_error_m: np.ndarray
    max_force_n: np.ndarray
    time_s: np.ndarray
    error_m: np.ndarray
    force_range_n: float


def closed_loop_precision(fe, modal, stiffness_n_per_m: np.ndarray, history, *, rng: np.random.Generator,
                          lift_saturation: bool = False, reference_n_per_m: np.ndarray | None = None,
                          decimate: int = 20, progress: bool = True,
                          operating: tuple | None = None) -> PrecisionRun:
    """Closed loop with ``K̄_I`` in the feedforward over ``history`` (Fig. 39); the settled error per step.

    Parameters
    ----------
    fe, modal : FEModel and its ModalModel (the modal engine's plant)
    stiffness_n_per_m : ndarray (n_act, n_act)
        ``K̄_I`` [N/m] of the static feedforward (incremental, eq. (57)).
    history : activemirror.studies.engine.runner.CommandHistory
        Requested positions (§11 uses random shapes of ±100 µm, ``studies.histories.random_shapes``).
    rng : numpy.random.Generator
        Noise of the controllers (seed it identically to compare stiffness matrices on the same noise).
    lift_saturation : bool
        Widen the actuator range to twice the largest static force ``|K̄ p_req|`` (module docstring).
    reference_n_per_m : ndarray, optional
        ``K̄`` [N/m] for that force estimate (default ``stiffness_n_per_m``).
    decimate : int
        Keep every ``decimate``-th sample of the error history.
    operating : (float, MirrorConfig), optional
        Sample period [s] and configuration of the operating mirror controller (e.g. the 10 kHz / 3-sub-step loop
        of §11 simulation 9, :mod:`activemirror.studies.campaign.noise_substeps`); default Table 2 at 4 kHz.

    Notes
    -----
    The default operating controller is Table 2 at 4 kHz: level-1 sensor and actuator noise, 16-bit converters,
    incremental static and constant dynamic feedforward, half-sample delay with eq. (63) compensation.
    """
    if operating is None:
        preset = table2(4000)
        operating = (preset.dt_s, preset.config)
    dt_s, config = operating
    if lift_saturation:
        k_ref = stiffness_n_per_m if reference_n_per_m is None else reference_n_per_m
        peak = float(np.max(np.abs(history.positions_m @ k_ref.T)))
        config = dataclasses.replace(config, actuator=saturation_free_actuator(config.actuator, peak))
    mirror = MirrorController(config, dt_s, rng, fe.actuators.group, stiffness_n_per_m=stiffness_n_per_m)
    attitude = attitude_controller(modal, rng)
    engine = ModalEngine(modal)
    rec = Recorder(fe.actuators.count, dt_s, history.step_s, decimate=decimate, n_los=engine.n_los)
    run_closed_loop(engine, mirror, history, attitude=attitude, recorder=rec, progress=progress)
    time_s = rec.history("time_s")
    step = step_of(time_s, history.step_s, history.n_steps)
    error = rec.history("displacement_m") - history.positions_m[step]
    return PrecisionRun(rec.step_metric("max_error_settled_m"), rec.step_metric("max_force_n"), time_s, error,
                        float(config.actuator.range_n))


def static_error_prediction(k_true: np.ndarray, k_identified: np.ndarray, kp_n_per_m: np.ndarray,
                            positions_m: np.ndarray) -> np.ndarray:
    """Steady error [m] at the end of each step of incremental feedforward with ``K̄_I`` (eq. (67)–(68)), (n, n_act).

    ``p̄_j - p_j = (K̄ + K_P)⁻¹ (K̄ - K̄_I)(p̄_{j-1} - p_j)`` from rest (``p̄_{-1} = 0``), the previous step's
    own error carried over: the precision floor of the identification error without noise or dynamics.

    Examples
    --------
    >>> k = np.array([[2e3]])
    >>> e = static_error_prediction(k, 0.99 * k, np.array([1e3]), np.array([[1e-5], [0.0]]))
    >>> np.round(e[:, 0] * 1e9, 3).tolist()   # -66.667 nm, then (20 N/m)(1e-5 m - 66.7 nm)/(3e3 N/m)
    [-66.667, 66.222]
    """
    a = np.linalg.solve(k_true + np.diag(kp_n_per_m), k_true - k_identified)
    previous = np.zeros(positions_m.shape[1])
    out = np.empty_like(np.asarray(positions_m, float))
    for j, target in enumerate(positions_m):
        out[j] = a @ (previous - target)
        previous = target + out[j]
    return out
