"""Commanded histories of the study's simulations (§11).

Each function returns a :class:`~.runner.CommandHistory`: one row of requested actuator positions [m] per
command step of ``step_s`` seconds (study: 0.5 s, i.e. 2 Hz), and requested attitude angles [rad];
:func:`step_of` gives the command step of recorded sample times.

With all actuators parallel to the spin axis and hinged to the mirrors, the only rigid motion a mirror can make
freely is the piston along the actuator axis (§11, simulation 4); tip/tilt would move the attachment points
sideways by different amounts on the curved mirror, so it is offered only as an explicit option.
"""

from __future__ import annotations

import numpy as np

from activemirror.errors import ConfigError
from activemirror.studies.engine.runner import CommandHistory

__all__ = [
    "single_step",
    "random_shapes",
    "rigid_motions",
    "rigid_plus_deformation",
    "chess_square",
    "mode_shapes",
    "with_attitude",
    "step_of",
]

#: A sample this close below a step boundary, or on it, belongs to the step before [s] (far below any sample
#: period, far above the round-off of k·dt).
_BOUNDARY_S = 1e-9


def step_of(time_s, step_s: float, n_steps: int) -> np.ndarray:
    """Index of the command step of ``step_s`` [s] each sample time ``time_s`` [s] belongs to. A sample at a step
    boundary is recorded at the end of the step before (the runner records after advancing), so it belongs to
    that step; times beyond the last step give ``n_steps - 1``."""
    return np.minimum(((np.asarray(time_s, float) - _BOUNDARY_S) // step_s).astype(int), n_steps - 1)


def _history(positions: np.ndarray, step_s: float, name: str) -> CommandHistory:
    positions = np.asarray(positions, dtype=float)
    return CommandHistory(step_s=step_s, positions_m=positions, attitude_rad=np.zeros((positions.shape[0], 3)),
                          name=name)


def _check_amplitude(amplitude_m: float, limit_m: float = 5e-4) -> None:
    if not (0.0 < amplitude_m <= limit_m):
        raise ConfigError(f"amplitude = {amplitude_m} m must be in (0, {limit_m}] m (the ±0.5 mm sensor range)")


def single_step(n_actuators: int, amplitude_m: float = 1e-6, *, step_s: float = 0.5, n_steps: int = 2) -> CommandHistory:
    """All actuators to +amplitude, then back to 0 (simulation 1)."""
    _check_amplitude(amplitude_m)
    positions = np.zeros((n_steps, n_actuators))
    positions[::2] = amplitude_m
    return _history(positions, step_s, "single step")


def random_shapes(rng: np.random.Generator, n_actuators: int, amplitude_m: float, n_steps: int, *,
                  step_s: float = 0.5) -> CommandHistory:
    """Independent uniform positions in ±amplitude per actuator and step (simulations 2 and 3)."""
    _check_amplitude(amplitude_m)
    return _history(rng.uniform(-amplitude_m, amplitude_m, (n_steps, n_actuators)), step_s,
                    f"random ±{amplitude_m:.3g} m")


def _rigid_rows(rng: np.random.Generator, groups: np.ndarray, xyz: np.ndarray, amplitude_m: float, n_steps: int,
                tip_tilt: bool) -> np.ndarray:
    positions = np.zeros((n_steps, groups.size))
    for g in np.unique(groups):
        sel = groups == g
        piston = rng.uniform(-amplitude_m, amplitude_m, n_steps)
        positions[:, sel] = piston[:, None]
        if tip_tilt:
            local = xyz[sel, :2] - xyz[sel, :2].mean(axis=0)
            radius = max(np.abs(local).max(), 1e-12)
            slopes = rng.uniform(-1, 1, (n_steps, 2)) * (amplitude_m - np.abs(piston))[:, None] / (2 * radius)
            positions[:, sel] += slopes @ local.T
    return positions


def rigid_motions(rng: np.random.Generator, groups, xyz, amplitude_m: float, n_steps: int, *, step_s: float = 0.5,
                  tip_tilt: bool = False) -> CommandHistory:
    """Random rigid piston of every mirror in ±amplitude (simulation 4: ±0.5 mm), optional tip/tilt.

    Parameters
    ----------
    groups : (n_a,) int
        Mirror of each actuator.
    xyz : (n_a, 3)
        Actuator positions [m] (used for tip/tilt only).
    """
    _check_amplitude(amplitude_m)
    groups = np.asarray(groups)
    rows = _rigid_rows(rng, groups, np.asarray(xyz, float), amplitude_m, n_steps, tip_tilt)
    return _history(rows, step_s, f"rigid motions ±{amplitude_m:.3g} m")


def rigid_plus_deformation(rng: np.random.Generator, groups, xyz, amplitude_m: float, n_steps: int, *,
                           deformation_fraction: float = 0.1, step_s: float = 0.5) -> CommandHistory:
    """Rigid pistons plus a random deformation, together within ±amplitude (simulation 5: ±0.25 mm)."""
    _check_amplitude(amplitude_m)
    if not 0.0 < deformation_fraction < 1.0:
        raise ConfigError(f"deformation_fraction = {deformation_fraction} must be in (0, 1)")
    groups = np.asarray(groups)
    rigid = _rigid_rows(rng, groups, np.asarray(xyz, float), (1 - deformation_fraction) * amplitude_m, n_steps, False)
    deformation = rng.uniform(-1, 1, rigid.shape) * deformation_fraction * amplitude_m
    return _history(rigid + deformation, step_s, f"rigid + deformation ±{amplitude_m:.3g} m")


def chess_square(groups, xyz, group: int, amplitude_m: float, *, cell_m: float, n_steps: int = 2,
                 step_s: float = 0.5) -> CommandHistory:
    """Chess-board deformation of one mirror (simulation 6: a petal, ±2.5 µm): ±amplitude on alternating
    squares of side ``cell_m`` [m] in the x–y plane, sign flipping every step; other mirrors at 0."""
    _check_amplitude(amplitude_m)
    groups, xyz = np.asarray(groups), np.asarray(xyz, float)
    sel = groups == group
    if not sel.any():
        raise ConfigError(f"group {group} has no actuators; groups are {sorted(set(groups.tolist()))}")
    cells = np.floor((xyz[sel, :2] - xyz[sel, :2].min(axis=0)) / cell_m).astype(int)
    pattern = np.where((cells.sum(axis=1) % 2) == 0, 1.0, -1.0)
    positions = np.zeros((n_steps, groups.size))
    for k in range(n_steps):
        positions[k, sel] = amplitude_m * pattern * (1 if k % 2 == 0 else -1)
    return _history(positions, step_s, f"chess square, mirror {group}")


def mode_shapes(shapes: np.ndarray, amplitude_m: float, *, step_s: float = 0.5) -> CommandHistory:
    """One mode shape per step, each scaled to a largest |position| of ``amplitude`` (simulation 7: the first
    100 mirror modes, ±50 µm).

    Parameters
    ----------
    shapes : (n_modes, n_a)
        Mode shapes at the actuators (e.g. the SPOINT rows of the elastic mirror modes).
    """
    _check_amplitude(amplitude_m)
    shapes = np.asarray(shapes, dtype=float)
    scale = np.abs(shapes).max(axis=1, keepdims=True)
    if np.any(scale == 0):
        raise ConfigError("a mode shape is zero at every actuator; select modes that move the mirrors")
    return _history(amplitude_m * shapes / scale, step_s, f"{shapes.shape[0]} mode shapes")


def with_attitude(history: CommandHistory, angles_rad) -> CommandHistory:
    """The same history with requested attitude angles [rad] (one triple for all steps, or one per step)."""
    angles = np.broadcast_to(np.asarray(angles_rad, dtype=float), (history.n_steps, 3)).copy()
    return CommandHistory(step_s=history.step_s, positions_m=history.positions_m, attitude_rad=angles,
                          name=history.name + " + attitude")
