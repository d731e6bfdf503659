"""Margins of the decentralised mirror loop in the frequency domain, and its least damped closed-loop poles.

On the loop ``L(e^{jωΔt})`` of :mod:`activemirror.control.loopsplit` (negative feedback, ``S = (I + L)⁻¹``,
``T = I - S``): gain and phase margins where a characteristic locus ``λ(ω) ∈ eig L`` crosses the negative real
axis or the unit circle (for one loop, the classical margins; for a set of loops, a common gain or phase
change in all of them), the stability margin ``min |1 + l|``, the balanced disk margin
``α = 1 / max_ω σ̄(S - I/2)`` (exact for one loop; for several, a full-block bound, so conservative for
independent changes per loop) with its gain range ``[(2 - α)/(2 + α), (2 + α)/(2 - α)]`` and phase
``±2 atan(α/2)``, the loop-at-a-time disk margins from ``[S]_jj`` and the singular-value peaks
``‖S‖∞``, ``‖T‖∞``.  A group of channels ``G`` sees, with every other loop closed, ``L_G = ([S]_GG)⁻¹ - I``.
Crossings found on a grid are refined by root finding.  The verdict of the generalized Nyquist criterion
(winding of ``det(I + L)`` around 0, open-loop poles outside the unit circle counted) is independent of the
closed-loop eigenvalues, whose least damped ones :func:`least_damped_poles` lists (``s = ln z / Δt``).

Parts: :class:`Margins`, :func:`siso_margins`, :func:`loci_margins`, :func:`group_loop`,
:func:`frequency_grid`, :func:`nyquist_winding`, :func:`least_damped_poles`, :class:`GroupMargins`,
:class:`LoopMargins`, :func:`loop_margins`, :func:`noise_rms` / :func:`noise_gains` (quantization as white
noise ``q²/12``).
Background: ``docs/design/loop-margins.md``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.integrate
import scipy.optimize

from activemirror.control.loopsplit import LoopSplit, controller_response, loop_response, plant_response
from activemirror.errors import ConfigError

__all__ = ["noise_rms", "noise_gains", "quantization_std", "Margins", "siso_margins", "loci_margins", "group_loop", "frequency_grid", "nyquist_winding", "winding_grid",
           "open_loop_unstable_poles", "least_damped_poles", "Pole", "GroupMargins", "LoopMargins",
           "loop_margins", "disk_limits"]

logger = logging.getLogger(__name__)

_CHUNK = 48  # frequencies per batch of full-loop responses


@dataclass(frozen=True)
class Margins:
    """Margins of one loop (or a common change in a set of loops).

    Attributes
    ----------
    gain_margin : float
        ``1 / |λ|`` at the phase crossing nearest to 1 in ``|log|`` (``inf``: none); below 1 means that a gain
        *decrease* by that factor destabilises.
    phase_margin_deg : float
        ``arg λ - 180°`` (in ``(-180, 180]``) at the gain crossing with the smallest magnitude (``inf``: none).
    stability_margin : float
        Smallest distance of the locus to ``-1`` (``nan`` for a set of loops).
    phase_crossover_rad_s, gain_crossover_rad_s, stability_margin_rad_s : float
        Where they are [rad/s] (``nan`` when absent).
    disk_margin : float
        Balanced disk margin ``α`` (``nan`` for a set of loops' loci).
    disk_rad_s : float
        Frequency of the disk margin [rad/s].
    """

    gain_margin: float
    phase_margin_deg: float
    stability_margin: float
    phase_crossover_rad_s: float
    gain_crossover_rad_s: float
    stability_margin_rad_s: float
    disk_margin: float = math.nan
    disk_rad_s: float = math.nan

    @property
    def gain_margin_db(self) -> float:
        return 20.0 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf

    def to_json(self) -> dict:
        """Plain data, SI units; infinities and NaNs as None."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        return {k: (float(v) if math.isfinite(v) else None) for k, v in out.items()}


def disk_limits(alpha: float) -> tuple[float, float, float]:
    """``(lowest gain, highest gain, phase [deg])`` that a balanced disk margin ``α`` guarantees together."""
    if not alpha > 0:
        return 1.0, 1.0, 0.0
    hi = (2.0 + alpha) / (2.0 - alpha) if alpha < 2.0 else math.inf
    return (2.0 - alpha) / (2.0 + alpha) if alpha < 2.0 else 0.0, hi, math.degrees(2.0 * math.atan(alpha / 2.0))


def _brent(f, a: float, b: float) -> float:
    return float(scipy.optimize.brentq(f, a, b, xtol=1e-13 * max(abs(a), abs(b), 1.0), rtol=1e-15, maxiter=200))


def _refine_extremum(f, omega: np.ndarray, values: np.ndarray, sign: float) -> tuple[float, float]:
    """Refine the grid extremum of ``sign · values`` (max) by a bounded scalar search between its neighbours."""
    i = int(np.argmax(sign * values))
    lo, hi = omega[max(i - 1, 0)], omega[min(i + 1, omega.size - 1)]
    if hi <= lo:
        return float(omega[i]), float(values[i])
    res = scipy.optimize.minimize_scalar(lambda w: -sign * f(w), bounds=(lo, hi), method="bounded",
                                         options={"xatol": 1e-12 * max(hi, 1.0), "maxiter": 500})
    refined = -sign * float(res.fun)
    if sign * refined >= sign * values[i]:
        return float(res.x), refined
    return float(omega[i]), float(values[i])


def _candidates(omega, lam) -> tuple[list[tuple[int, complex]], list[tuple[int, complex]]]:
    """Grid intervals ``(i, estimate)`` of the phase crossings (``Im λ = 0``, ``Re λ <= 0``) and the gain
    crossings (``|λ| = 1``) of one branch, the estimate interpolated linearly (``i = -1 - k``: exactly at
    grid point ``k``)."""
    im, mag = lam.imag, np.abs(lam) - 1.0
    phase = [(-1 - int(k), complex(lam[k])) for k in np.flatnonzero((im == 0.0) & (lam.real <= 0.0))]
    for i in np.flatnonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0):
        t = im[i] / (im[i] - im[i + 1])
        v = lam[i] + t * (lam[i + 1] - lam[i])
        if v.real <= 0.0:
            phase.append((int(i), complex(v)))
    gain = []
    for i in np.flatnonzero(np.sign(mag[:-1]) * np.sign(mag[1:]) < 0):
        t = mag[i] / (mag[i] - mag[i + 1])
        gain.append((int(i), complex(lam[i] + t * (lam[i + 1] - lam[i]))))
    return phase, gain


def _refine(omega, lam, i: int, estimate: complex, kind: str, value_at) -> tuple[float, complex]:
    """Solve one crossing of a branch in its grid interval by Brent's method.

    ``value_at(w, guess)`` is the branch's value at ``w`` (for a set of loops, the locus nearest ``guess``, here
    the branch interpolated linearly in the interval); where the refined branch does not change sign in the
    interval (two loci too close to tell apart), the linear estimate stays.
    """
    if i < 0:
        return float(omega[-1 - i]), estimate
    a, b = omega[i], omega[i + 1]

    def at(x):
        return value_at(x, lam[i] + (x - a) / (b - a) * (lam[i + 1] - lam[i]))

    f = (lambda x: at(x).imag) if kind == "phase" else (lambda x: abs(at(x)) - 1.0)
    try:
        w = _brent(f, a, b)
    except ValueError:
        logger.debug("crossing near %.6g rad/s kept at its grid estimate", a)
        t = (lam[i].imag / (lam[i].imag - lam[i + 1].imag) if kind == "phase" else
             (abs(lam[i]) - 1.0) / (abs(lam[i]) - abs(lam[i + 1])))
        return float(a + t * (b - a)), estimate
    return w, at(w)


def _branch_crossings(omega, lam, value_at, *, best: int | None = None):
    """Refined ``(phase, gain)`` crossings ``[(ω, λ)]`` of one branch (of its ``best`` candidates of each kind
    nearest to the gain and phase margins, when given)."""
    phase, gain = _candidates(omega, lam)
    if best is not None:
        with np.errstate(divide="ignore"):
            phase = sorted(phase, key=lambda c: abs(math.log(abs(c[1]))) if abs(c[1]) > 0 else math.inf)[:best]
        gain = sorted(gain, key=lambda c: abs(np.remainder(np.degrees(np.angle(c[1])), 360.0) - 180.0))[:best]
    phase = [_refine(omega, lam, i, v, "phase", value_at) for i, v in phase]
    gain = [_refine(omega, lam, i, v, "gain", value_at) for i, v in gain]
    return [(w, v) for w, v in phase if v.real <= 0.0], gain


def _pick(phase, gain) -> tuple[float, float, float, float]:
    gm, w_pc, pm, w_gc = math.inf, math.nan, math.inf, math.nan
    if phase:
        with np.errstate(divide="ignore"):
            g = np.array([1.0 / abs(v) for _, v in phase])
            i = int(np.argmin(np.abs(np.log(g))))
        gm, w_pc = float(g[i]), phase[i][0]
    if gain:
        p = np.array([np.remainder(np.degrees(np.angle(v)), 360.0) - 180.0 for _, v in gain])
        i = int(np.argmin(np.abs(p)))
        pm, w_gc = float(p[i]), gain[i][0]
    return gm, w_pc, pm, w_gc


def siso_margins(loop: Callable[[np.ndarray], np.ndarray], omega_rad_s: np.ndarray, *,
                 max_levels: int = 12) -> Margins:
    """Gain, phase, stability and balanced disk margins of one loop ``l(ω)`` (vectorised) on a grid [rad/s].

    The grid (increasing, within ``[0, π/Δt]``) is refined where ``l`` changes by more than 0.1 in
    ``|Δ arg| + |Δ ln|·|``| between neighbours (up to ``max_levels`` halvings); each crossing is then refined by
    Brent's method, the extrema by a bounded search.

    Examples
    --------
    >>> l = lambda w: 2.0 / (1j * np.asarray(w) + 1.0) ** 3     # 2 / (s + 1)³: GM 4 at √3 rad/s
    >>> m = siso_margins(l, np.linspace(0.0, 10.0, 1001))
    >>> round(m.gain_margin, 12), round(m.phase_crossover_rad_s ** 2, 12)
    (4.0, 3.0)
    """
    w = np.asarray(omega_rad_s, float)
    if w.ndim != 1 or w.size < 3 or np.any(np.diff(w) <= 0) or w[0] < 0:
        raise ConfigError("siso_margins: omega_rad_s must be an increasing grid of >= 3 frequencies >= 0 [rad/s]")

    def one(x, _guess=None):
        return complex(np.asarray(loop(np.array([x])))[0])

    lam = np.asarray(loop(w), complex)
    for _ in range(max_levels):
        step = np.abs(np.angle(lam[1:] / lam[:-1])) + np.abs(np.log(np.abs(lam[1:] / lam[:-1])))
        big = np.flatnonzero(step > 0.1)
        if big.size == 0:
            break
        mid = 0.5 * (w[big] + w[big + 1])
        w, lam = np.insert(w, big + 1, mid), np.insert(lam, big + 1, np.asarray(loop(mid), complex))
    phase, gain = _branch_crossings(w, lam, one)
    gm, w_pc, pm, w_gc = _pick(phase, gain)
    w_sm, sm = _refine_extremum(lambda x: abs(1.0 + one(x)), w, np.abs(1.0 + lam), -1.0)

    def half(x):
        v = one(x)
        return abs((1.0 - v) / (2.0 * (1.0 + v)))

    w_dm, peak = _refine_extremum(half, w, np.abs((1.0 - lam) / (2.0 * (1.0 + lam))), 1.0)
    return Margins(gm, pm, sm, w_pc, w_gc, w_sm, 1.0 / peak, w_dm)


def _track(loci: np.ndarray) -> np.ndarray:
    """Order the eigenvalues of each row so that each column is a continuous branch (nearest matching)."""
    out = loci.copy()
    for k in range(1, out.shape[0]):
        cost = np.abs(out[k - 1][:, None] - out[k][None, :])
        _, col = scipy.optimize.linear_sum_assignment(cost)
        out[k] = out[k][col]
    return out


def loci_margins(loci: np.ndarray, omega_rad_s: np.ndarray,
                 loop_at: Callable[[float], np.ndarray], *, tracked: bool = False, best: int = 4) -> Margins:
    """Common gain and phase margins of a set of loops from its characteristic loci ``eig L(ω)`` (n_w, n).

    ``loop_at(ω)`` returns the loop matrix at one frequency; the ``best`` grid candidates of each kind (nearest
    to a gain of 1 in ``|log|``, to 180° in phase) are refined with it.  ``tracked`` says that the columns of
    ``loci`` are already continuous branches.
    """
    w = np.asarray(omega_rad_s, float)
    branches = np.asarray(loci, complex) if tracked else _track(np.asarray(loci, complex))

    def nearest(x, guess):
        ev = np.linalg.eigvals(loop_at(x))
        return complex(ev[int(np.argmin(np.abs(ev - guess)))])

    phase, gain = [], []
    for b in range(branches.shape[1]):
        p, g = _candidates(w, branches[:, b])
        phase += [(b, i, v) for i, v in p]
        gain += [(b, i, v) for i, v in g]
    with np.errstate(divide="ignore"):
        phase = sorted(phase, key=lambda c: abs(math.log(abs(c[2]))) if abs(c[2]) > 0 else math.inf)[:best]
    gain = sorted(gain, key=lambda c: abs(np.remainder(np.degrees(np.angle(c[2])), 360.0) - 180.0))[:best]
    phase = [_refine(w, branches[:, b], i, v, "phase", nearest) for b, i, v in phase]
    phase = [(x, v) for x, v in phase if v.real <= 0.0]
    gain = [_refine(w, branches[:, b], i, v, "gain", nearest) for b, i, v in gain]
    gm, w_pc, pm, w_gc = _pick(phase, gain)
    return Margins(gm, pm, math.nan, w_pc, w_gc, math.nan)


def group_loop(loop: np.ndarray, group: np.ndarray) -> np.ndarray:
    """Loop seen by the channels ``group`` with all the others closed: ``([S]_GG)⁻¹ - I`` (..., n_G, n_G)."""
    n = loop.shape[-1]
    eye = np.eye(n)
    s = np.linalg.inv(eye + loop)
    g = np.asarray(group)
    return np.linalg.inv(s[..., g[:, None], g[None, :]]) - np.eye(g.size)


def frequency_grid(split: LoopSplit, n_base: int = 600, *, per_mode: int = 9, span: float = 6.0,
                   lowest_rad_s: float | None = None) -> np.ndarray:
    """Frequencies [rad/s] up to ``π/Δt``: a log grid and ``per_mode`` points within ``±span ξ ω`` of each mode."""
    top = split.nyquist_rad_s
    om = split.plant.omega_rad_s
    elastic = om[(om > 0) & (om < top)]
    lo = lowest_rad_s or (0.1 * elastic.min() if elastic.size else 1e-3 * top)
    parts = [np.geomspace(lo, top, n_base)]
    if per_mode > 0 and elastic.size:
        xi = np.maximum(split.plant.damping_ratio[(om > 0) & (om < top)], 1e-6)
        t = np.linspace(-span, span, per_mode)
        parts.append((elastic[:, None] * (1.0 + xi[:, None] * t[None, :])).ravel())
    w = np.unique(np.concatenate(parts))
    return w[(w >= lo) & (w <= top)]


def open_loop_unstable_poles(split: LoopSplit, tol: float = 1e-12) -> tuple[int, int]:
    """``(outside, on)``: open-loop poles of ``P`` and ``K`` outside and on the unit circle (within ``tol``)."""
    zs = [np.linalg.eigvals(split.phi).ravel(), np.array([split.lag[2, 1]])]
    zs += [np.linalg.eigvals(a) for a in np.unique(split.ctrl_a, axis=0)]
    r = np.abs(np.concatenate(zs))
    return int(np.sum(r > 1.0 + tol)), int(np.sum(np.abs(r - 1.0) <= tol))


def nyquist_winding(det_at: Callable[[np.ndarray], np.ndarray], omega_rad_s: np.ndarray, *,
                    max_levels: int = 24) -> float:
    """Counter-clockwise turns of ``det(I + L)`` around 0 as ``z`` goes once round the unit circle.

    ``det_at(ω)`` returns ``det(I + L(e^{jωΔt}))`` on an array; the grid must run from 0 to ``π/Δt`` (the lower
    half circle mirrors the upper one for a real system).  Intervals whose phase step exceeds π/8 or whose
    magnitude changes by more than a factor e^0.5 are halved, up to ``max_levels`` times.  With ``N`` turns and ``P`` open-loop poles outside the circle, the closed loop
    has ``P - N`` poles outside it.
    """
    w = np.asarray(omega_rad_s, float)
    d = np.asarray(det_at(w), complex)
    for _ in range(max_levels):
        ratio = d[1:] / d[:-1]
        big = np.flatnonzero((np.abs(np.angle(ratio)) > math.pi / 8) | (np.abs(np.log(np.abs(ratio))) > 0.5))
        if big.size == 0:
            break
        mid = 0.5 * (w[big] + w[big + 1])
        w = np.insert(w, big + 1, mid)
        d = np.insert(d, big + 1, np.asarray(det_at(mid), complex))
    else:
        logger.warning("nyquist_winding: det(I + L) not resolved after %d refinements", max_levels)
    total = float(np.sum(np.angle(d[1:] / d[:-1])))
    return 2.0 * total / (2.0 * math.pi)


@dataclass(frozen=True)
class Pole:
    """A closed-loop pole ``z`` with ``s = ln z / Δt``: ``frequency_hz = |s| / 2π``, ``damping_ratio = -Re s / |s|``."""

    z: complex
    frequency_hz: float
    damping_ratio: float


def least_damped_poles(eigenvalues: np.ndarray, dt: float, n: int = 10) -> tuple[Pole, ...]:
    """The ``n`` poles of a discrete loop with the lowest damping ratio (one of each conjugate pair; ``z = 0``
    left out)."""
    z = np.asarray(eigenvalues, complex)
    z = z[(np.abs(z) > 1e-12) & (z.imag >= -1e-14 * np.abs(z))]
    s = np.log(z) / dt
    mag = np.abs(s)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(mag > 0, -s.real / mag, 0.0)
    order = np.argsort(zeta, kind="stable")[:n]
    return tuple(Pole(complex(z[i]), float(mag[i] / (2 * math.pi)), float(zeta[i])) for i in order)


@dataclass(frozen=True)
class GroupMargins:
    """Margins of one group of channels with all the other loops closed.

    ``common`` are the margins of one gain or phase change applied to every channel of the group (its
    characteristic loci); ``disk_margin`` the full-block disk margin of the group, ``loop_at_a_time_disk`` the
    smallest disk margin of one channel of the group alone (the others closed) and ``worst_channel`` which one.
    """

    name: str
    channels: tuple[int, ...]
    common: Margins
    disk_margin: float
    loop_at_a_time_disk: float
    worst_channel: int


@dataclass(frozen=True)
class LoopMargins:
    """Frequency-domain picture of the whole loop (:func:`loop_margins`).

    Attributes
    ----------
    at : str
        Break point (``"input"``: the commanded forces, ``"output"``: the measured displacements).
    omega_rad_s : ndarray (n_w,)
        Grid [rad/s].
    sigma_loop : ndarray (n_w, n_a)
        Singular values of ``L``, largest first.
    sigma_s, sigma_t : ndarray (n_w,)
        ``σ̄(S)``, ``σ̄(T)``.
    peak_s, peak_t : float
        ``‖S‖∞``, ``‖T‖∞`` on the grid; ``peak_s_rad_s``, ``peak_t_rad_s`` where.
    whole : GroupMargins
        The decentralised loop as a whole (every channel in the group).
    groups : tuple of GroupMargins
        Per actuator group.
    winding : float
        Turns of ``det(I + L)`` (:func:`nyquist_winding`); ``open_loop_outside`` poles outside the unit circle.
    loci : ndarray (n_w, n_a)
        Characteristic loci ``eig L`` (tracked branches).
    s_diagonal : ndarray (n_w, n_a)
        ``[S]_jj``: each channel's loop with the others closed is ``1 / [S]_jj - 1``.
    """

    at: str
    omega_rad_s: np.ndarray
    sigma_loop: np.ndarray
    sigma_s: np.ndarray
    sigma_t: np.ndarray
    peak_s: float
    peak_s_rad_s: float
    peak_t: float
    peak_t_rad_s: float
    whole: GroupMargins
    groups: tuple[GroupMargins, ...]
    winding: float
    open_loop_outside: int
    open_loop_on_circle: int
    loci: np.ndarray
    s_diagonal: np.ndarray

    @property
    def nyquist_stable(self) -> bool | None:
        """The generalized Nyquist verdict (None when open-loop poles lie on the unit circle)."""
        if self.open_loop_on_circle:
            return None
        return int(round(self.winding)) == self.open_loop_outside


def _loop_at(split: LoopSplit, at: str):
    def f(w):
        return loop_response(split, np.atleast_1d(w), at)
    return f


def winding_grid(split: LoopSplit, omega_rad_s: np.ndarray, step: float = 0.004) -> np.ndarray:
    """``omega_rad_s`` with 0 and a log grid of relative ``step`` up to ``π/Δt`` added [rad/s]: the grid of
    :func:`nyquist_winding` in :func:`loop_margins`."""
    w = np.asarray(omega_rad_s, float)
    positive = w[w > 0]
    n = int(math.ceil(math.log(split.nyquist_rad_s / positive[0]) / step))
    return np.unique(np.concatenate([[0.0], w, np.geomspace(positive[0], split.nyquist_rad_s, n)]))


def _det_chunks(eye, full, x):
    return np.concatenate([np.linalg.det(eye + full(x[i:i + _CHUNK])) for i in range(0, x.size, _CHUNK)])


def loop_margins(split: LoopSplit, groups: Sequence[tuple[str, Sequence[int]]] = (), *, at: str = "input",
                 omega_rad_s: np.ndarray | None = None, winding_step: float = 0.004) -> LoopMargins:
    """Singular values, sensitivity peaks, margins per group and of the whole loop, and the Nyquist verdict.

    ``groups`` are ``(name, channel indices)``; ``omega_rad_s`` the grid (default :func:`frequency_grid`).
    The winding of ``det(I + L)`` uses that grid plus a log grid of relative step ``winding_step``: a
    closed-loop resonance narrower than the step away from the open-loop modes can hide a turn, and a
    verdict that disagrees with the eigenvalues says so.
    """
    w = frequency_grid(split) if omega_rad_s is None else np.asarray(omega_rad_s, float)
    n = split.n_actuators
    full = _loop_at(split, at)
    eye = np.eye(n)
    gidx = [(name, np.asarray(ch, int)) for name, ch in groups]
    sig, ss, st, sdisk, sjj = (np.empty((w.size, n)), np.empty(w.size), np.empty(w.size), np.empty(w.size),
                               np.empty((w.size, n), complex))
    loci = np.empty((w.size, n), complex)
    gloci = [np.empty((w.size, g.size), complex) for _, g in gidx]
    gdisk = [np.empty(w.size) for _ in gidx]
    dets = np.empty(w.size, complex)
    for start in range(0, w.size, _CHUNK):
        sl = slice(start, start + _CHUNK)
        lw = full(w[sl])
        dets[sl] = np.linalg.det(eye + lw)
        sens = np.linalg.inv(eye + lw)
        sig[sl] = np.linalg.svd(lw, compute_uv=False)
        ss[sl] = np.linalg.norm(sens, 2, axis=(1, 2))
        st[sl] = np.linalg.norm(eye - sens, 2, axis=(1, 2))
        sdisk[sl] = np.linalg.norm(sens - 0.5 * eye, 2, axis=(1, 2))
        sjj[sl] = np.diagonal(sens, axis1=1, axis2=2)
        loci[sl] = np.linalg.eigvals(lw)
        for k, (_, g) in enumerate(gidx):
            sg = sens[:, g[:, None], g[None, :]]
            gloci[k][sl] = np.linalg.eigvals(np.linalg.inv(sg) - np.eye(g.size))
            gdisk[k][sl] = np.linalg.norm(sg - 0.5 * np.eye(g.size), 2, axis=(1, 2))
    lat = np.abs(sjj - 0.5).max(axis=0)  # per channel, the peak of |S_jj - 1/2|

    loci = _track(loci)

    def group(name, g, lw_loci, disk_peak, loop_of):
        common = loci_margins(lw_loci, w, loop_of, tracked=lw_loci is loci)
        j = int(g[np.argmax(lat[g])])
        return GroupMargins(name, tuple(int(c) for c in g), common, 1.0 / float(disk_peak.max()),
                            1.0 / float(lat[j]), j)

    whole = group("whole loop", np.arange(n), loci, sdisk, lambda x: full(x)[0])
    per = tuple(group(name, g, gloci[k], gdisk[k], lambda x, g=g: group_loop(full(x)[0], g))
                for k, (name, g) in enumerate(gidx))
    outside, on = open_loop_unstable_poles(split)
    winding = math.nan
    if not on:
        known = dict(zip(w.tolist(), dets.tolist(), strict=True))

        def det_at(x):  # the grid's own values again, the others computed
            out = np.array([known.get(v, np.nan) for v in x.tolist()], complex)
            todo = np.flatnonzero(np.isnan(out))
            if todo.size:
                out[todo] = _det_chunks(eye, full, x[todo])
            return out

        winding = nyquist_winding(det_at, winding_grid(split, w, winding_step))
    i_s, i_t = int(np.argmax(ss)), int(np.argmax(st))
    return LoopMargins(at, w, sig, ss, st, float(ss[i_s]), float(w[i_s]), float(st[i_t]), float(w[i_t]), whole, per,
                       winding, outside, on, loci, sjj)


def quantization_std(bits: int | None, half_range: float) -> float:
    """Standard deviation ``q / √12`` of a uniform quantization error, ``q = 2 half_range / 2^bits`` (0 without
    quantization)."""
    return 0.0 if bits is None else 2.0 * half_range / 2.0**bits / math.sqrt(12.0)


def noise_gains(split: LoopSplit, omega_rad_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(g_n, g_d)`` (n_a,) each: the variance of each actuator's true displacement per unit variance of white
    sensor noise ``n`` [m²/m²] and of white force noise ``d`` [m²/N²] (:func:`noise_rms`), both from one pass
    over the frequency grid."""
    w = np.asarray(omega_rad_s, float)
    n = split.n_actuators
    eye = np.eye(n)
    to_n, to_d = np.empty((w.size, n)), np.empty((w.size, n))
    for start in range(0, w.size, _CHUNK):
        sl = slice(start, start + _CHUNK)
        p = plant_response(split, w[sl])
        pk = p * controller_response(split, w[sl])[:, None, :]
        inv = np.linalg.inv(eye - pk)
        to_n[sl] = np.sum(np.abs(inv @ pk) ** 2, axis=2)
        to_d[sl] = np.sum(np.abs(inv @ p) ** 2, axis=2)
    theta = w * split.dt
    return (scipy.integrate.trapezoid(to_n, theta, axis=0) / math.pi,
            scipy.integrate.trapezoid(to_d, theta, axis=0) / math.pi)


def noise_rms(split: LoopSplit, omega_rad_s: np.ndarray, sensor_std_m: float, actuator_std_n: float) -> np.ndarray:
    """RMS [m] of each actuator's true displacement under white sensor noise ``n`` (std ``sensor_std_m`` per
    sample, on the measurement) and white force noise ``d`` (on the command), independent per channel.

    ``S = -(I - P K)⁻¹ P K n + (I - P K)⁻¹ P d``; the variance is ``(1/π) ∫₀^π Σ_j |H_ij(e^{jθ})|² dθ σ²`` with
    ``θ = ω Δt``, integrated by the trapezoidal rule on the grid ``omega_rad_s`` (from 0 to ``π/Δt``: it must
    resolve the resonances of the closed loop); :func:`noise_gains` gives the two integrals.
    """
    g_n, g_d = noise_gains(split, omega_rad_s)
    return np.sqrt(sensor_std_m**2 * g_n + actuator_std_n**2 * g_d)
