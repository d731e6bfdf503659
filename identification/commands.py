r"""Identification commands: uniform random ones, and the optimized commands of eq. (104)–(107).

Optimized commands impose high but feasible forces: draw ``F`` with ``F_min ≤ |F_i| ≤ F_max`` and a random
sign (eq. (104)), find the steady position ``p̄ = G (F - F₀)`` it produces (eq. (105), ``G`` the flexibility
at the actuator points, ``F₀`` of eq. (85)) and the command that makes the proportional feedback deliver it,
``F = K_P (p_req - p̄)`` (eq. (106)):

.. math:: p^{req} = K_P^{-1} F + G (F - F_0)  \qquad (107)

(the study writes ``K_P⁻¹(F - F₀) + G F``, its ``F`` being the total force; see
:mod:`activemirror.identification.static_response` for the sign of ``F₀``).

Commands that leave the stroke are moved by a rigid shift ``c_g`` per mirror group; :func:`optimized_commands`
computes the exact response of ``p̄`` to each shift (never assuming unchanged forces), so the data remain exact
equilibria of eq. (85).  ``equilibrate=True`` first removes each group's resultant from the target forces (only
the self-equilibrated part survives a shift on soft pistons); ``fit="scale"`` shrinks a command whose group
still spans more than the stroke.  Why: ``docs/design/identification.md``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from activemirror.errors import ConfigError
from activemirror.identification.static_response import StaticPlant, SteadyData, steady_response

__all__ = ["random_commands", "OptimizedCommands", "optimized_commands", "SHIFT_KINDS", "FIT_KINDS"]

logger = logging.getLogger(__name__)

SHIFT_KINDS = ("random", "center", "none")
FIT_KINDS = ("scale", "raise")


def random_commands(rng: np.random.Generator, n: int, n_act: int, half_range_m: float) -> np.ndarray:
    """``n`` commands (n, n_act) uniform in ``[-half_range_m, half_range_m]`` [m].

    Examples
    --------
    >>> c = random_commands(np.random.default_rng(0), 4, 3, 1e-5)
    >>> c.shape, bool(np.all(np.abs(c) <= 1e-5))
    ((4, 3), True)
    """
    if n < 1 or n_act < 1 or not half_range_m > 0.0:
        raise ConfigError(f"random_commands needs n >= 1, n_act >= 1 and half_range_m > 0 [m]; got {n}, "
                          f"{n_act}, {half_range_m}")
    return rng.uniform(-half_range_m, half_range_m, (n, n_act))


@dataclass(frozen=True)
class OptimizedCommands:
    """Optimized commands and the steady state they reach (noise-free).

    ``steady`` holds ``p_req`` (n, n_act) [m] after the shift, ``p̄`` [m] and the forces ``F̄`` [N];
    ``target_force_n`` the forces of eq. (104) before the shift; ``shift_m`` (n, n_groups) the ``c_g``.
    """

    steady: SteadyData
    target_force_n: np.ndarray
    shift_m: np.ndarray


def _target_forces(rng, n, n_act, f_min_n, f_max_n) -> np.ndarray:
    if not (0.0 <= f_min_n <= f_max_n) or f_max_n <= 0.0:
        raise ConfigError(f"force range needs 0 <= f_min_n <= f_max_n, f_max_n > 0 [N]; got {f_min_n}, {f_max_n}")
    mag = rng.uniform(f_min_n, f_max_n, (n, n_act))
    return mag * rng.choice(np.array([-1.0, 1.0]), (n, n_act))


def _interval(a: np.ndarray, b: np.ndarray, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the ``c`` with ``-limit ≤ a_i c + b_i ≤ limit`` for every column ``i`` (a (m,), b (n, m))."""
    lim = limit[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        e1, e2 = (-lim - b) / a, (lim - b) / a
    lo = np.where(a > 0, e1, np.where(a < 0, e2, -np.inf))
    hi = np.where(a > 0, e2, np.where(a < 0, e1, np.inf))
    lo, hi = lo.max(axis=1), hi.min(axis=1)
    fixed_bad = np.any((a == 0) & (np.abs(b) > lim), axis=1)
    return np.where(fixed_bad, np.inf, lo), hi


def _shift_response(plant: StaticPlant, member: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``ΔF`` and ``Δp̄`` (n_act, n_groups) per metre of rigid shift of each group (module Notes)."""
    kp = plant.kp_n_per_m
    du = np.linalg.solve(np.diag(1.0 / kp) + plant.flexibility_m_per_n, member)
    return du, member - du / kp[:, None]


def _equilibrate(f_target, plant, member, f_max_n) -> np.ndarray:
    """Zero-resultant projection of ``F - F₀`` per group, rescaled to ``max |F| ≤ F_max`` (module Notes)."""
    counts = member.sum(axis=0)
    dev = f_target - ((f_target @ member) / counts) @ member.T  # zero mean per group
    base = (plant.f0_n @ member / counts) @ member.T  # so that Σ_g (F - F₀) = 0
    head = np.maximum(f_max_n - np.abs(base), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(np.abs(dev) > 0, head / np.abs(dev), np.inf)
    factor = np.minimum(1.0, np.stack([ratio[:, member[:, g] > 0].min(axis=1)
                                       for g in range(member.shape[1])], axis=1))
    return base + dev * (factor @ member.T)


def _choose_shift(p_req, p_bar, member, ds, stroke_m, kind, rng) -> np.ndarray:
    """Shifts (n, n_groups) keeping commands and steady positions of each group within the stroke.

    Two passes: the first ignores the small effect of other groups' shifts on a group's positions, the second
    shrinks the stroke by that effect as found after the first.
    """
    n, n_groups = p_req.shape[0], member.shape[1]
    frac = rng.uniform(size=(n, n_groups)) if kind == "random" else np.full((n, n_groups), 0.5)
    off = ds * (1.0 - member)  # cross-group response
    margin = np.zeros(n)
    for _ in range(2):
        c = np.empty((n, n_groups))
        for g in range(n_groups):
            sel = member[:, g] > 0
            lim = stroke_m - margin
            lo1, hi1 = _interval(np.ones(sel.sum()), p_req[:, sel], lim)
            lo2, hi2 = _interval(ds[sel, g], p_bar[:, sel], lim)
            lo, hi = np.maximum(lo1, lo2), np.minimum(hi1, hi2)
            if np.any(lo > hi):
                k = int(np.argmax(lo - hi))
                raise ConfigError(f"command {k}: no rigid shift of group {g} keeps p_req and p̄ within "
                                  f"±{stroke_m:g} m (span too large): lower f_max_n")
            c[:, g] = lo + frac[:, g] * (hi - lo)
        margin = np.abs(c @ off.T).max(axis=1)
    return c


def _eq_105_107(f_target: np.ndarray, plant: StaticPlant) -> tuple[np.ndarray, np.ndarray]:
    """Steady positions ``p̄ = G (F - F₀)`` (eq. (105)) and commands ``p_req = K_P⁻¹ F + p̄`` (eq. (107))."""
    p_bar = (f_target - plant.f0_n) @ plant.flexibility_m_per_n.T
    return p_bar, f_target / plant.kp_n_per_m + p_bar


def _group_span(p_req: np.ndarray, p_bar: np.ndarray, member: np.ndarray) -> np.ndarray:
    """Largest spread (n,) over groups of the commands and steady positions of one group [m]."""
    spans = []
    for g in range(member.shape[1]):
        sel = member[:, g] > 0
        both = np.concatenate([p_req[:, sel], p_bar[:, sel]], axis=1)
        spans.append(both.max(axis=1) - both.min(axis=1))
    return np.max(spans, axis=0)


def _scale_to_stroke(f_target, plant, member, stroke_m, safety=0.97, iterations=20) -> np.ndarray:
    """Scale each command's deviation from its group means down until every group spans at most
    ``safety × 2 stroke`` (what a rigid shift can then centre); the group means carry ``F₀`` and stay."""
    counts = member.sum(axis=0)
    base = ((f_target @ member) / counts) @ member.T
    dev = f_target - base
    scale = np.ones(f_target.shape[0])
    for _ in range(iterations):
        f = base + dev * scale[:, None]
        span = _group_span(*_eq_105_107(f, plant)[::-1], member)
        over = span > safety * 2.0 * stroke_m
        if not over.any():
            break
        scale[over] *= safety * 2.0 * stroke_m / span[over]
    if np.any(scale < 1.0):
        logger.info("optimized commands: %d of %d force vectors scaled down to fit the stroke (smallest "
                    "factor %.3g)", int(np.sum(scale < 1.0)), scale.size, float(scale.min()))
    return base + dev * scale[:, None]


def optimized_commands(rng: np.random.Generator, plant: StaticPlant, n: int, f_min_n: float, f_max_n: float,
                       groups: np.ndarray, stroke_m: float, shift: str = "random",
                       equilibrate: bool = True, fit: str = "scale") -> OptimizedCommands:
    """Commands that impose forces in ``[F_min, F_max]`` (eq. (104)–(107)) plus a rigid shift per group.

    Parameters
    ----------
    rng : numpy.random.Generator
    plant : StaticPlant
        Gains, flexibility and ``F₀`` the commands are designed on (the design model).
    n : int
        Number of commands.
    f_min_n, f_max_n : float
        Range of the force magnitudes [N]; signs are random.
    groups : ndarray (n_act,) of int
        Mirror (rigid group) of each actuator, e.g. :func:`activemirror.control.reference_groups`.
    stroke_m : float
        Half range of positions and commands [m] (±0.5 mm in Table 3).
    shift : {"random", "center", "none"}
        Rigid shift (module Notes); ``"none"`` keeps eq. (107) as is.
    equilibrate : bool
        Zero-resultant projection of the targets per group (module Notes); needed where pistons are nearly
        free.
    fit : {"scale", "raise"}
        When a command spans more than the stroke within a group even after the best shift (soft elastic
        or tilt modes of a mirror): ``"scale"`` shrinks that command's forces about their group means until
        it fits (logged; ``target_force_n`` holds the scaled targets), ``"raise"`` raises ConfigError.

    Returns
    -------
    OptimizedCommands
        Shifted commands and their re-solved steady state: the forces differ from the targets by
        ``Σ_g c_g (K_P⁻¹ + G)⁻¹ r_g`` (module Notes).

    Raises
    ------
    ConfigError
        No shift keeps a group within the stroke, or the re-solved positions leave it.
    """
    if shift not in SHIFT_KINDS:
        raise ConfigError(f"shift = {shift!r}; allowed: {SHIFT_KINDS}")
    groups = np.asarray(groups)
    if groups.shape != (plant.n_act,):
        raise ConfigError(f"groups has shape {groups.shape}; expected ({plant.n_act},)")
    if not stroke_m > 0.0:
        raise ConfigError(f"stroke_m = {stroke_m!r} [m] must be positive")
    labels = np.unique(groups)
    member = (groups[:, None] == labels[None, :]).astype(float)
    if fit not in FIT_KINDS:
        raise ConfigError(f"fit = {fit!r}; allowed: {FIT_KINDS}")
    f_target = _target_forces(rng, n, plant.n_act, f_min_n, f_max_n)
    if equilibrate:
        f_target = _equilibrate(f_target, plant, member, f_max_n)
    if fit == "scale" and shift != "none":
        f_target = _scale_to_stroke(f_target, plant, member, stroke_m)
    p_bar, p_req = _eq_105_107(f_target, plant)
    shifts = np.zeros((n, labels.size))
    if shift != "none":
        _, ds = _shift_response(plant, member)
        shifts = _choose_shift(p_req, p_bar, member, ds, stroke_m, shift, rng)
        p_req = p_req + shifts @ member.T
    steady = steady_response(plant, p_req)
    worst = max(np.abs(steady.p_bar_m).max(), np.abs(steady.p_req_m).max())
    if shift != "none" and worst > stroke_m * (1.0 + 1e-9):
        raise ConfigError(f"after the rigid shift a position reaches {worst:.6g} m, beyond the stroke "
                          f"{stroke_m:g} m (strong coupling between groups): lower f_max_n")
    logger.info("optimized commands: %d × %d, |F| ≤ %g N, shift %s, max |ΔF| from the shift %.3g N",
                n, plant.n_act, f_max_n, shift, float(np.max(np.abs(steady.f_bar_n - f_target))))
    return OptimizedCommands(steady, f_target, shifts)
