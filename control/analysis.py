"""Linear analysis of the mirror loop: closed-loop eigenvalues, stability margin, lowest stable control frequency,
and the convergence of the sub-stepping iteration (reference study §7, §8 eq. (68)–(84)).

The closed loop is the linear part of :class:`~activemirror.control.mirror.MirrorController` (no noise,
quantization, saturation or friction; ``α = β = 1``; feedforward terms are exogenous and do not change the
poles) around a linear modal plant

``q̈_i + 2 ξ_i ω_i q̇_i + ω_i² q_i = X[:, i]ᵀ F``,  ``S_k = X q(t_k) + D F_{k-1}``,

driven by the controller's two piecewise-constant forces per sample (``F_held`` on ``[t_k, t_k + τ)``,
``F_new`` on ``[t_k + τ, t_{k+1})``), where ``F_{k-1}`` in the residual-flexibility term eq. (26) is the force
acting just before ``t_k`` (``F_new`` of the previous sample).  The plant is discretized exactly per mode; the
controller matrices are built from the same discretizations the controller uses, so a simulation of the
controller on that plant reproduces the iteration of :attr:`ClosedLoop.a` to rounding.

Cost: the closed-loop matrix is dense with ``2 n_m + n_c n_a (+ n_a with D)`` states, ``n_c <= 7`` controller
states per actuator (states nothing reads are dropped; each adds an eigenvalue 0).  Its eigenvalues cost
``O(N³)`` (N ≈ 1900 for 186 actuators and 300 modes, a few dozen for the test plants); a frequency search
repeats them once per trial frequency.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from activemirror.control.actuator import lag_matrix
from activemirror.control.config import MirrorConfig
from activemirror.control.delay import ExtrapolationCoefficients
from activemirror.control.filters import derivative_cascade, discretize, lowpass
from activemirror.control.pd2 import scaled_gains
from activemirror.errors import ConfigError, UnstableLoopError

__all__ = [
    "ModalPlant",
    "ClosedLoop",
    "modal_discretization",
    "controller_matrices",
    "closed_loop",
    "closed_loop_eigenvalues",
    "stability_margin",
    "lowest_stable_control_frequency",
    "ultimate_gain",
    "UltimateGain",
    "substep_iteration_matrix",
    "substep_spectral_radius",
    "GainScaleChoice",
    "gain_scale_grid",
    "scale_pd2",
    "spectral_radius",
    "stable_gain_scale",
]

logger = logging.getLogger(__name__)

_N_CONTROLLER_STATES = 7  # sensor, 2 derivative, F^C_{k-1}, F^C_{k-2}, u_{k-1} (= F^app_{k-1}), actuator y


@dataclass(frozen=True)
class ModalPlant:
    """A linear modal plant seen at the actuators, as plain arrays.

    Parameters
    ----------
    omega_rad_s : ndarray (n_m,)
        Modal angular frequencies [rad/s] (0 allowed for rigid modes).
    damping_ratio : ndarray (n_m,)
        Modal damping ratios [-].
    mode_shapes : ndarray (n_a, n_m)
        Actuator rows ``X`` of the mass-normalised mode shapes [1/sqrt(kg)].
    residual_flexibility_m_per_n : ndarray (n_a, n_a), optional
        Static residual flexibility ``D = K̄⁻¹ - X ω⁻² Xᵀ`` of eq. (26) [m/N].
    """

    omega_rad_s: np.ndarray
    damping_ratio: np.ndarray
    mode_shapes: np.ndarray
    residual_flexibility_m_per_n: np.ndarray | None = None

    def __post_init__(self):
        w = np.asarray(self.omega_rad_s, float)
        x = np.atleast_2d(np.asarray(self.mode_shapes, float))
        xi = np.broadcast_to(np.asarray(self.damping_ratio, float), w.shape)
        if w.ndim != 1 or x.shape[1] != w.size or np.any(w < 0) or np.any(xi < 0):
            raise ConfigError(f"ModalPlant: omega_rad_s (n_m,) >= 0 [rad/s], damping_ratio >= 0 and mode_shapes "
                              f"(n_a, n_m) needed; got {w.shape}, {x.shape}")
        object.__setattr__(self, "omega_rad_s", w)
        object.__setattr__(self, "damping_ratio", np.array(xi))
        object.__setattr__(self, "mode_shapes", x)
        d = self.residual_flexibility_m_per_n
        if d is not None:
            d = np.asarray(d, float)
            if d.shape != (x.shape[0], x.shape[0]):
                raise ConfigError(f"ModalPlant.residual_flexibility_m_per_n must be {(x.shape[0],) * 2} [m/N]")
            object.__setattr__(self, "residual_flexibility_m_per_n", d)

    @property
    def n_actuators(self) -> int:
        return self.mode_shapes.shape[0]

    @property
    def n_modes(self) -> int:
        return self.mode_shapes.shape[1]


def _modal_expm(plant: ModalPlant, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-mode ``(Φ(T) (n_m,2,2), Γ(T) (n_m,2))`` for a unit modal force held for ``T`` [s]."""
    w, xi = plant.omega_rad_s, plant.damping_ratio
    m = np.zeros((w.size, 3, 3))
    m[:, 0, 1] = 1.0
    m[:, 1, 0] = -w * w
    m[:, 1, 1] = -2.0 * xi * w
    m[:, 1, 2] = 1.0
    e = scipy.linalg.expm(m * duration)
    return e[:, :2, :2], e[:, :2, 2]


def modal_discretization(plant: ModalPlant, dt: float, delay_fraction: float):
    """Exact per-mode update ``x_{k+1} = Φ x_k + g_held f_held + g_new f_new`` for modal states ``(q, q̇)``.

    Returns ``(Φ (n_m,2,2), g_held (n_m,2), g_new (n_m,2))`` for unit modal forces.
    """
    tau, rest = delay_fraction * dt, (1.0 - delay_fraction) * dt
    phi, _ = _modal_expm(plant, dt)
    phi_rest, g_rest = _modal_expm(plant, rest)
    _, g_tau = _modal_expm(plant, tau)
    return phi, np.einsum("mij,mj->mi", phi_rest, g_tau), g_rest


def controller_matrices(config: MirrorConfig, dt: float, kp: np.ndarray, kda: np.ndarray, kd2a: np.ndarray):
    """Linear per-actuator controller ``z_{k+1} = A z_k + B S_k``, ``F_held = C_h z + D_h S``, ``F_new = …``.

    States per actuator (in this order): sensor filter, two derivative-cascade states, ``F^C_{k-1}``,
    ``F^C_{k-2}``, ``u_{k-1}``, actuator output ``y``.  Returns ``A (n,7,7), B (n,7), held (n,8), new (n,8)``
    where the last two hold ``[C | D]`` rows.
    """
    n = kp.size
    basis = np.eye(_N_CONTROLLER_STATES + 1)

    def e(i):
        return np.broadcast_to(basis[i], (n, basis.shape[0]))

    s_in = e(_N_CONTROLLER_STATES)
    if config.sensor.filter_hz is None:
        pf, xs_next = s_in, 0.0 * s_in
    else:
        ss = discretize(*lowpass(2 * math.pi * config.sensor.filter_hz), dt, "foh")
        pf = ss.c[0, 0] * e(0) + ss.d[0] * s_in
        xs_next = ss.a[0, 0] * e(0) + ss.b[0] * s_in
    dd = discretize(*derivative_cascade(2 * math.pi * config.pd2.derivative_filter_hz), dt, "foh")
    v = dd.c[0, 0] * e(1) + dd.c[0, 1] * e(2) + dd.d[0] * pf
    acc = dd.c[1, 0] * e(1) + dd.c[1, 1] * e(2) + dd.d[1] * pf
    xd1 = dd.a[0, 0] * e(1) + dd.a[0, 1] * e(2) + dd.b[0] * pf
    xd2 = dd.a[1, 0] * e(1) + dd.a[1, 1] * e(2) + dd.b[1] * pf
    fc = -kp[:, None] * pf - kda[:, None] * v - kd2a[:, None] * acc
    c = (ExtrapolationCoefficients.from_delay(config.delay.fraction) if config.delay.extrapolation
         else ExtrapolationCoefficients.identity())
    fapp = c.epsilon * fc + c.zeta * e(3) + c.eta * e(4) + c.delta * e(5)
    lag = lag_matrix(config.actuator.filter_hz, dt, config.delay.fraction)
    held, new, y_next = (lag[r, 0] * e(5) + lag[r, 1] * e(6) + lag[r, 2] * fapp for r in range(3))
    nxt = np.stack([xs_next, xd1, xd2, fc, e(3), fapp, y_next], axis=1)
    return nxt[:, :, :-1], nxt[:, :, -1], held, new


def _read_states(ac: np.ndarray, ch: np.ndarray, cn: np.ndarray) -> np.ndarray:
    """Indices of the controller states that the forces depend on, directly or through other such states.

    A state nothing reads adds only an eigenvalue 0 (its column of the closed-loop matrix is zero).
    """
    used = np.any(ch != 0, axis=0) | np.any(cn != 0, axis=0)
    while True:
        more = used | np.any(ac[:, used, :] != 0, axis=(0, 1))
        if np.array_equal(more, used):
            return np.flatnonzero(used)
        used = more


@dataclass(frozen=True)
class ClosedLoop:
    """Discrete closed loop ``x_{k+1} = a x_k`` with actuator displacements ``S_k = c_s x_k``.

    State order: modal ``(q_i, q̇_i)`` pairs, then the kept controller states actuator by actuator
    (``controller_states`` names them), then the previous forces when a residual flexibility is present.
    """

    a: np.ndarray
    c_s: np.ndarray
    n_modal: int
    controller_states: tuple[int, ...]
    dt: float


def closed_loop(plant: ModalPlant, config: MirrorConfig, dt: float, *,
                stiffness_n_per_m: np.ndarray | None = None) -> ClosedLoop:
    """Assemble the dense closed-loop matrix of the mirror loop (module docstring).

    ``stiffness_n_per_m`` (its diagonal) is needed only for gains scaled with ``γ != 0``.
    """
    x = plant.mode_shapes
    n_a, n_m = x.shape
    nmod = 2 * n_m
    kdiag = None if stiffness_n_per_m is None else np.diag(stiffness_n_per_m)
    kp, kda, kd2a = scaled_gains(config.pd2, kdiag, n_a)
    ac, bc, held, new = controller_matrices(config, dt, kp, kda, kd2a)
    nc = _N_CONTROLLER_STATES
    keep = _read_states(ac, held[:, :nc], new[:, :nc])
    ac, bc = ac[:, keep][:, :, keep], bc[:, keep]
    ch, dh, cn, dn = held[:, keep], held[:, nc], new[:, keep], new[:, nc]
    k = keep.size
    phi, g_h, g_n = modal_discretization(plant, dt, config.delay.fraction)
    xo = np.zeros((n_a, nmod))
    xo[:, 0::2] = x
    gh = (g_h[:, :, None] * x.T[:, None, :]).reshape(nmod, n_a)
    gn = (g_n[:, :, None] * x.T[:, None, :]).reshape(nmod, n_a)
    d = plant.residual_flexibility_m_per_n
    nw = 0 if d is None else n_a
    dim = nmod + k * n_a + nw
    a = np.zeros((dim, dim))
    zs = slice(nmod, nmod + k * n_a)
    idx = np.arange(n_m)
    for r in range(2):
        for col in range(2):
            a[2 * idx + r, 2 * idx + col] = phi[:, r, col]
    gd = gh * dh[None, :] + gn * dn[None, :]
    a[:nmod, :nmod] += gd @ xo
    a[:nmod, zs] = (gh[:, :, None] * ch[None] + gn[:, :, None] * cn[None]).reshape(nmod, k * n_a)
    a[zs, :nmod] = (bc[:, :, None] * xo[:, None, :]).reshape(k * n_a, nmod)
    blocks = nmod + (np.arange(n_a)[:, None, None] * k + np.arange(k)[None, :, None])
    a[blocks, np.swapaxes(blocks, 1, 2)] = ac
    c_s = np.zeros((n_a, dim))
    c_s[:, :nmod] = xo
    if d is not None:
        ws = slice(nmod + k * n_a, dim)
        a[:nmod, ws] = gd @ d
        a[zs, ws] = (bc[:, :, None] * d[:, None, :]).reshape(k * n_a, n_a)
        a[ws, :nmod] = dn[:, None] * xo
        rows = nmod + k * n_a + np.arange(n_a)
        a[rows[:, None], nmod + np.arange(n_a)[:, None] * k + np.arange(k)[None, :]] = cn
        a[ws, ws] = dn[:, None] * d
        c_s[:, ws] = d
    return ClosedLoop(a, c_s, nmod, tuple(int(i) for i in keep), float(dt))


def closed_loop_eigenvalues(plant: ModalPlant, config: MirrorConfig, dt: float, *,
                            stiffness_n_per_m: np.ndarray | None = None) -> np.ndarray:
    """Eigenvalues (complex, ``z``-plane) of the closed mirror loop; stable iff all ``|z| < 1``.

    Examples
    --------
    >>> from activemirror.control.config import MirrorConfig, PD2Gains
    >>> plant = ModalPlant(np.array([2 * np.pi * 20.0]), np.array([0.005]), np.array([[1.0]]))
    >>> cfg = MirrorConfig(pd2=PD2Gains(0.0, 0.0, 0.0))        # no feedback: the open-loop plant poles
    >>> z = closed_loop_eigenvalues(plant, cfg, 1e-3)
    >>> bool(np.isclose(np.abs(z).max(), np.exp(-0.005 * 2 * np.pi * 20.0 * 1e-3)))
    True
    """
    cl = closed_loop(plant, config, dt, stiffness_n_per_m=stiffness_n_per_m)
    return scipy.linalg.eigvals(cl.a, overwrite_a=True, check_finite=False)


def stability_margin(eigenvalues: np.ndarray) -> float:
    """``1 - max |z|``: positive for a stable discrete loop (the distance of the slowest pole to the unit circle)."""
    return 1.0 - float(np.max(np.abs(eigenvalues)))


def lowest_stable_control_frequency(plant: ModalPlant, config, f_min_hz: float, f_max_hz: float,
                                    *, tol_hz: float = 1.0, n_grid: int = 12,
                                    stiffness_n_per_m: np.ndarray | None = None) -> float:
    """Lowest control frequency [Hz] in ``[f_min_hz, f_max_hz]`` above which the loop stays stable.

    ``config`` is a :class:`MirrorConfig`, whose gains and filter frequencies are kept while only ``dt = 1/f``
    changes, or a function ``f [Hz] -> MirrorConfig`` giving the controller at each trial frequency (e.g. the
    gains and filters of :func:`activemirror.control.presets.mirror_preset`).  A logarithmic grid of
    ``n_grid`` frequencies locates the highest unstable one below ``f_max_hz`` (the loop must be stable at
    ``f_max_hz``), and bisection refines that crossing to ``tol_hz``.  Returns ``f_min_hz`` when the grid is
    stable everywhere.  The study's 2800 Hz / 1600 Hz limits (§7) were also set by the 200 nm accuracy, so
    they sit at or above this stability limit.

    Raises
    ------
    UnstableLoopError
        If the loop is unstable at ``f_max_hz``.
    """
    if not (0 < f_min_hz < f_max_hz):
        raise ConfigError(f"need 0 < f_min_hz < f_max_hz [Hz], got {f_min_hz}, {f_max_hz}")

    config_at = config if callable(config) else (lambda f: config)

    def stable(f):
        z = closed_loop_eigenvalues(plant, config_at(f), 1.0 / f, stiffness_n_per_m=stiffness_n_per_m)
        return stability_margin(z) > 0.0

    grid = np.geomspace(f_min_hz, f_max_hz, n_grid)
    if not stable(grid[-1]):
        raise UnstableLoopError(f"the mirror loop is unstable at the highest frequency tried, {f_max_hz} Hz")
    hi = grid[-1]
    for f in grid[-2::-1]:
        if not stable(f):
            lo = f
            break
        hi = f
    else:
        logger.info("mirror loop stable on the whole grid down to %g Hz", f_min_hz)
        return float(f_min_hz)
    while hi - lo > tol_hz:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if stable(mid) else (mid, hi)
    return float(hi)


def spectral_radius(plant: ModalPlant, config: MirrorConfig, dt: float, *,
                    stiffness_n_per_m: np.ndarray | None = None) -> tuple[float, float]:
    """``(max |z|, f [Hz])`` of the closed mirror loop: its spectral radius and the frequency ``|arg z| / (2π dt)``
    of the pole that sets it (0 for a real pole)."""
    z = closed_loop_eigenvalues(plant, config, dt, stiffness_n_per_m=stiffness_n_per_m)
    i = int(np.argmax(np.abs(z)))
    return float(abs(z[i])), float(abs(np.angle(z[i])) / (2.0 * math.pi * dt))


def scale_pd2(config: MirrorConfig, scale: float) -> MirrorConfig:
    """``config`` with the feedback gains ``K_P``, ``K_Da``, ``K_D2a`` of eq. (52) multiplied by ``scale``; the
    filters, the feedforward gains ``K_Db``, ``K_D2b`` and the rest unchanged."""
    g = config.pd2
    return replace(config, pd2=replace(g, kp_n_per_m=g.kp_n_per_m * scale, kda_n_s_per_m=g.kda_n_s_per_m * scale,
                                       kd2a_n_s2_per_m=g.kd2a_n_s2_per_m * scale))


def gain_scale_grid(top: float, ratio: float) -> tuple[float, ...]:
    """``top, top/ratio, top/ratio², …`` down to ``√ratio``, then 1: the trial gain scales of
    :func:`stable_gain_scale`, from the highest down (a point nearer 1 than half a step is dropped).  With
    ``ratio`` equal to the gain margin the margin check of one scale is the scale tried before it.

    Examples
    --------
    >>> [round(s, 4) for s in gain_scale_grid(2.5, 1.25)]       # 10 kHz over the 4 kHz Table 2 column
    [2.5, 2.0, 1.6, 1.28, 1.0]
    >>> gain_scale_grid(1.0, 1.25)
    (1.0,)
    """
    if not (math.isfinite(top) and top >= 1.0 and ratio > 1.0):
        raise ConfigError(f"gain_scale_grid: need top >= 1 and ratio > 1, got top = {top}, ratio = {ratio}")
    out, s = [], float(top)
    while s >= math.sqrt(ratio) * (1.0 - 1e-12):
        out.append(s)
        s /= ratio
    return (*out, 1.0)


@dataclass(frozen=True)
class GainScaleChoice:
    """The gain scale chosen by :func:`stable_gain_scale`.

    Attributes
    ----------
    scale : float
        Factor ``s`` on the base PD² gains.
    spectral_radius : float
        ``max |z|`` of the loop at ``s``; ``pole_hz`` [Hz] the frequency of that pole.
    margin : float
        Gain margin asked for (the loop must also be stable at ``s × margin``).
    margin_radius : float
        ``max |z|`` at ``s × margin`` (NaN when not computed: ``s`` itself unstable).
    tried : tuple of (s, max |z|, f [Hz])
        Every scale whose loop was computed, in the order computed.
    """

    scale: float
    spectral_radius: float
    pole_hz: float
    margin: float
    margin_radius: float
    tried: tuple[tuple[float, float, float], ...]

    @property
    def stable(self) -> bool:
        """The loop at ``scale`` is stable (``max |z| < 1``)."""
        return self.spectral_radius < 1.0

    @property
    def margin_met(self) -> bool:
        """The loop is stable at ``scale × margin`` too."""
        return self.stable and self.margin_radius < 1.0


def stable_gain_scale(radius_at, scales, margin: float = 1.25) -> GainScaleChoice:
    """The largest gain scale ``s`` of ``scales`` at which the loop is stable at ``s`` and at ``s × margin``.

    Parameters
    ----------
    radius_at : callable
        ``radius_at(s) -> (max |z|, f [Hz])`` of the loop with its gains × ``s`` (e.g. :func:`spectral_radius`
        of :func:`scale_pd2`); each call is one eigenvalue problem, so it is called at most once per scale.
    scales : sequence of float
        Trial scales, tried from the largest (e.g. :func:`gain_scale_grid`); the smallest is the fallback.
    margin : float
        Gain margin ``>= 1`` (1: stability at ``s`` only).

    Returns
    -------
    GainScaleChoice
        The first scale that passes; when none does, the smallest scale with what its loop gives
        (``margin_met`` False, and ``stable`` False when even that loop is unstable).

    Notes
    -----
    A scale whose ``s × margin`` is already known unstable is skipped without its own eigenvalue problem.  The
    search assumes nothing about monotonicity: a scale passes on its own two loops only.
    """
    if not margin >= 1.0:
        raise ConfigError(f"stable_gain_scale: margin = {margin} must be >= 1")
    order = sorted({float(s) for s in scales}, reverse=True)
    if not order or order[-1] <= 0.0:
        raise ConfigError(f"stable_gain_scale: scales {tuple(scales)} must be positive and not empty")
    memo: dict[float, tuple[float, float]] = {}
    tried: list[tuple[float, float, float]] = []

    def radius(s: float) -> tuple[float, float]:
        key = round(s, 12)
        if key not in memo:
            memo[key] = tuple(float(v) for v in radius_at(s))
            tried.append((s, *memo[key]))
            logger.info("gain scale %.4g: max|z| = %.8f (pole at %.1f Hz)", s, *memo[key])
        return memo[key]

    for s in order:
        known = memo.get(round(s * margin, 12))
        if known is not None and known[0] >= 1.0:
            continue
        r, f = radius(s)
        if r < 1.0:
            r_margin = radius(s * margin)[0] if margin > 1.0 else r
            if r_margin < 1.0:
                return GainScaleChoice(s, r, f, margin, r_margin, tuple(tried))
    s = order[-1]
    r, f = radius(s)
    r_margin = radius(s * margin)[0] if r < 1.0 else float("nan")
    logger.warning("no gain scale of %s is stable with the x%g margin: the smallest, %g, has max|z| = %.8f",
                   order, margin, s, r)
    return GainScaleChoice(s, r, f, margin, r_margin, tuple(tried))


@dataclass(frozen=True)
class UltimateGain:
    """Ziegler–Nichols ultimate point of the proportional-only mirror loop.

    Attributes
    ----------
    kp_n_per_m : float
        Ultimate gain ``K_u`` [N/m]: the lowest ``K_P`` (``K_Da = K_D2a = 0``) at which a closed-loop pole reaches
        the unit circle.
    period_s : float
        Ultimate period ``T_u`` [s] of that pole, ``2π dt / |arg z|`` (``inf`` for a real pole).
    pole : complex
        The critical pole ``z`` at ``K_u``.
    """

    kp_n_per_m: float
    period_s: float
    pole: complex


def ultimate_gain(plant: ModalPlant, config: MirrorConfig, dt: float, *, kp_max_n_per_m: float = 1e6,
                  kp_min_n_per_m: float | None = None, rel_tol: float = 1e-4,
                  stiffness_n_per_m: np.ndarray | None = None) -> UltimateGain:
    """Ziegler–Nichols ultimate gain and period of the mirror loop with proportional feedback only (§7).

    The derivative gains of ``config`` are set to zero and ``K_P`` is bisected (geometrically) between
    ``kp_min_n_per_m`` (default ``1e-9 kp_max``) and ``kp_max_n_per_m`` for the loss of stability
    (:func:`stability_margin` crossing 0), to ``rel_tol``; the rest of the chain (filters, delay, eq. (63)
    extrapolation, actuator lag) is kept.  The loop must be stable at ``kp_min``: a plant with an uncontrolled
    rigid mode (``|z| = 1`` at any gain) or unstable open-loop poles has no ultimate point.  (A loop that is
    stable again above a first unstable range is not looked for: bisection finds one crossing.)

    Examples
    --------
    >>> from activemirror.control.config import MirrorConfig, SensorConfig, ActuatorConfig, DelayConfig
    >>> ideal = MirrorConfig(sensor=SensorConfig(filter_hz=None), actuator=ActuatorConfig(filter_hz=None),
    ...                      delay=DelayConfig(0.0, extrapolation=False))
    >>> plant = ModalPlant(np.array([2 * np.pi * 20.0]), np.array([0.01]), np.array([[1.0]]))
    >>> u = ultimate_gain(plant, ideal, 1e-3)       # sampled P control of a 20 Hz mode, ξ = 1 %, at 1 kHz
    >>> round(u.kp_n_per_m)                         # ≈ ω² (1 - e^{-2ξωh}) / (1 - cos ωh) = 5027 for small ωh
    5035
    >>> bool(abs(u.period_s - 2 * np.pi / np.sqrt((2 * np.pi * 20.0) ** 2 + u.kp_n_per_m)) < 1e-4)
    True

    Raises
    ------
    UnstableLoopError
        If the loop is unstable already at the tiny gain, or still stable at ``kp_max_n_per_m``.
    """
    def loop(kp):
        cfg = replace(config, pd2=replace(config.pd2, kp_n_per_m=float(kp), kda_n_s_per_m=0.0, kd2a_n_s2_per_m=0.0))
        return closed_loop_eigenvalues(plant, cfg, dt, stiffness_n_per_m=stiffness_n_per_m)

    lo = 1e-9 * kp_max_n_per_m if kp_min_n_per_m is None else float(kp_min_n_per_m)
    hi = float(kp_max_n_per_m)
    if not 0.0 < lo < hi:
        raise ConfigError(f"ultimate_gain: need 0 < kp_min < kp_max [N/m], got {lo}, {hi}")
    if stability_margin(loop(lo)) <= 0.0:
        raise UnstableLoopError(f"the proportional loop is not stable at K_P = {lo:.3g} N/m (an uncontrolled rigid "
                                "mode or an unstable plant): no Ziegler-Nichols ultimate point")
    if stability_margin(loop(hi)) > 0.0:
        raise UnstableLoopError(f"the proportional loop is still stable at K_P = {hi:.3g} N/m; raise kp_max_n_per_m")
    while hi / lo - 1.0 > rel_tol:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stability_margin(loop(mid)) > 0.0 else (lo, mid)
    z = loop(hi)
    pole = complex(z[int(np.argmax(np.abs(z)))])
    angle = abs(math.atan2(pole.imag, pole.real))
    return UltimateGain(float(hi), 2.0 * math.pi * dt / angle if angle > 0.0 else math.inf, pole)


def substep_iteration_matrix(stiffness_n_per_m: np.ndarray, identified_n_per_m: np.ndarray,
                             kp_n_per_m) -> np.ndarray:
    """``A⁻¹ ΔK = (K̄ + [K_P])⁻¹ (K̄ - K̄_I)``, the map of the settled-position error between sub-steps, eq. (68).

    By eq. (81) the settled positions obey ``p̄_k - p_req = (A⁻¹ΔK)^k (p̄_0 - p_req)``.
    """
    k = np.asarray(stiffness_n_per_m, float)
    kp = np.broadcast_to(np.asarray(kp_n_per_m, float), (k.shape[0],))
    return np.linalg.solve(k + np.diag(kp), k - np.asarray(identified_n_per_m, float))


def substep_spectral_radius(stiffness_n_per_m: np.ndarray, identified_n_per_m: np.ndarray, kp_n_per_m) -> float:
    """Spectral radius of eq. (68)'s iteration matrix: sub-stepping converges iff it is below 1 (eq. (82)–(83)).

    Examples
    --------
    >>> k = np.array([[2.0, -1.0], [-1.0, 2.0]])
    >>> substep_spectral_radius(k, k, 1.0)                  # exact identification: one step (eq. (83))
    0.0
    >>> round(substep_spectral_radius(k, np.zeros((2, 2)), 1.0), 6)   # no K̄_I, eq. (84): max λ/(λ+1) = 3/4
    0.75
    """
    return float(np.max(np.abs(np.linalg.eigvals(substep_iteration_matrix(stiffness_n_per_m, identified_n_per_m,
                                                                          kp_n_per_m)))))
