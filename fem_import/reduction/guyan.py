r"""Irons–Guyan static condensation (study §5, eq. (41)–(47)).

With the DOFs split into masters d and slaves s (eq. (42)), the slaves follow the masters statically,
:math:`S_s = -K_{ss}^{-1}K_{sd} S_d`, so that with :math:`T = [I;\ -K_{ss}^{-1}K_{sd}]`

.. math::
    \tilde K = K_{dd} - K_{ds}K_{ss}^{-1}K_{sd} \quad (44), \qquad
    \tilde M = M_{dd} - M_{ds}K_{ss}^{-1}K_{sd} - K_{ds}K_{ss}^{-1}(M_{sd} - M_{ss}K_{ss}^{-1}K_{sd}) \quad (45),

i.e. :math:`\tilde K = T^TKT`, :math:`\tilde M = T^TMT`, K_ss factorised once (sparse LU). Masters
(:class:`MasterSelection`, study §5): the translation along each actuator axis at both attachment grids (or the
SPOINT), the three bus rotations, the six DOFs of each line-of-sight grid, any extra DOFs; an inclined actuator
axis becomes component 7 of a rotated grid frame. The actuator force pairs act on masters only, so the statics
are exact (K̄⁻¹). A (near-)mechanism of the slaves, a small pivot of the Jacobi-scaled K_ss, gets a master of
its own (:func:`slave_mechanisms`); ``slave_cutoff_hz`` adds masters until the lowest fixed-interface frequency
exceeds it (:func:`fixed_interface_masters`). Damping (§5): stiffness-proportional C̃ = βK̃, β = 2ξ/ω_ref, or
Rayleigh C̃ = αM̃ + βK̃. The attitude is read, and its torque spread, on the bus patch (:mod:`.attitude`)
through T. The mechanism test, the added masters and why K̃, M̃ are formed here rather than by MYSTRAN
SOL 31: ``docs/design/fem_import.md``, "Guyan condensation".
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from activemirror.errors import ConfigError
from activemirror.fem_import.model import attitude_axes
from activemirror.fem_import.reduction.attitude import attitude_patch, inertia_about_cg, mean_axis_map
from activemirror.fem_import.reduction.linalg import (
    constrained_static,
    dense_frf,
    free_rigid_modes,
    generalized_eigh,
)
from activemirror.fem_import.reduction.matrices import (
    FEMatrices,
    actuator_output_map,
    dof_index,
    motion_map,
    rigid_body_modes,
)
from activemirror.fem_import.reduction.modal import DEFAULT_DAMPING, find_rigid_modes, model_grids
from activemirror.fem_import.reduction.signals import Signals

__all__ = ["MasterSelection", "MasterSet", "master_set", "GuyanModel", "guyan_reduce", "guyan_model", "guyan_model_from_reduced", "AXIAL_COMPONENT",
           "DEFAULT_REFERENCE_HZ", "DEFAULT_MECHANISM_TOL", "slave_mechanisms", "fixed_interface_masters"]

logger = logging.getLogger(__name__)

#: DOF component label of a translation along a (non-basic) actuator axis.
AXIAL_COMPONENT = 7
#: Default reference frequency of the stiffness-proportional damping [Hz]: the 500 Hz controller band (§3).
DEFAULT_REFERENCE_HZ = 500.0
#: Smallest accepted pivot (and eigenvalue) of the Jacobi-scaled K_ss (unit diagonal): an exact mechanism leaves
#: round-off near machine precision, the softest physical slave fields of the reference models (the petal hinge
#: rotations) stay orders of magnitude above the bound; round-off in the slave solve is amplified by at most 1/tol.
DEFAULT_MECHANISM_TOL = 1e-10
#: Fixed-interface modes asked for per round of :func:`fixed_interface_masters`.
_MODES_PER_ROUND = 24
#: Largest accepted relative error of the condensation on the rigid-body fields, ‖T R_d − R‖ / ‖R‖.
_RIGID_TOL = 1e-6


@dataclass(frozen=True)
class MasterSelection:
    """Which DOFs the Guyan model keeps.

    Attributes
    ----------
    actuators : bool
        Both attachment grids' translations along each actuator axis (or the SPOINT where it is a DOF).
    bus_rotations : bool
        R1 R2 R3 of the bus grid.
    los_points : bool
        All six DOFs of each line-of-sight grid.
    extra : tuple of (int, int)
        Further ``(grid id, component 1…6)`` or ``(SPOINT id, 0)`` DOFs, e.g. to improve the dynamics (§5).
    slave_cutoff_hz : float, optional
        Add masters until the lowest fixed-interface frequency (slaves vibrating with every master held) is at
        least this [Hz] (module docstring; :func:`fixed_interface_masters`). The Guyan frequencies well below
        it are then accurate (§5). None (default): the masters above only.
    max_added : int
        Most masters ``slave_cutoff_hz`` may add (a ConfigError beyond: ask for a lower cutoff, or use the
        Craig–Bampton model).
    hold_mechanisms : bool
        Make one DOF per mechanism of K_ss a master (a warning names them); False: refuse a singular K_ss with
        a ConfigError that names the mechanisms.
    mechanism_tol : float
        Pivot and eigenvalue threshold of the Jacobi-scaled K_ss (:data:`DEFAULT_MECHANISM_TOL`).
    """

    actuators: bool = True
    bus_rotations: bool = True
    los_points: bool = True
    extra: tuple[tuple[int, int], ...] = ()
    slave_cutoff_hz: float | None = None
    max_added: int = 2000
    hold_mechanisms: bool = True
    mechanism_tol: float = DEFAULT_MECHANISM_TOL

    def __post_init__(self):
        if self.slave_cutoff_hz is not None and not self.slave_cutoff_hz > 0.0:
            raise ConfigError(f"MasterSelection.slave_cutoff_hz = {self.slave_cutoff_hz!r}: give a positive "
                              "frequency [Hz] or None")
        if not 0.0 < self.mechanism_tol < 1.0:
            raise ConfigError(f"MasterSelection.mechanism_tol = {self.mechanism_tol!r}: give a value in (0, 1) "
                              f"(default {DEFAULT_MECHANISM_TOL:g})")
        if self.max_added < 0:
            raise ConfigError(f"MasterSelection.max_added = {self.max_added!r}: give a count >= 0")


@dataclass(frozen=True)
class GuyanModel:
    r"""Coupled second-order model :math:`\tilde M\ddot S_d + \tilde C\dot S_d + \tilde K S_d = B u` (eq. (43)), :math:`y = C_q S_d`.

    Attributes
    ----------
    M, C, K : (n_d, n_d) float64
        Reduced mass [kg …], damping [N·s/m …] and stiffness [N/m …] on the masters.
    B : (n_d, n_in) float64
    C_q : (n_out, n_d) float64
    D : (n_out, n_in) float64
        Zero (the static condensation needs no residual, §5).
    inputs, outputs : Signals
    master_dofs : (n_d, 2) int64
        ``(id, component)`` of each master; component 7 = translation along the actuator axis.
    rigid_modes : (n_d, k) float64
        Rigid-body fields on the masters that K̃ annihilates (k = 6 free-floating, 0 supported).
    alpha, beta : float
        Damping coefficients, C̃ = αM̃ + βK̃ [1/s, s].
    master_sources : tuple of str
        Why each master is one: ``"actuator"``, ``"bus"``, ``"los"``, ``"extra"``, ``"mechanism"`` or
        ``"slave mode"`` (see :class:`MasterSelection`); empty when the matrices came from elsewhere.
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    B: np.ndarray
    C_q: np.ndarray
    D: np.ndarray
    inputs: Signals
    outputs: Signals
    master_dofs: np.ndarray
    rigid_modes: np.ndarray
    alpha: float
    beta: float
    master_sources: tuple[str, ...] = ()

    def with_(self, **changes) -> GuyanModel:
        """Return a copy with the given fields replaced."""
        return replace(self, **changes)

    @property
    def n_dofs(self) -> int:
        """Number of master DOFs."""
        return int(self.K.shape[0])

    def eigenvalues(self) -> np.ndarray:
        """ω² of the reduced model [rad²/s²], ascending (rigid-body ones ≈ 0 first)."""
        return generalized_eigh(self.K, self.M)[0]

    def static_response(self, inputs: str | Sequence[str] = "actuator_force",
                        outputs: str | Sequence[str] = "actuator_displacement") -> np.ndarray:
        """Static gain C_q K̃⁻¹ B for self-equilibrated inputs, in mean axes (rigid modes held by RᵀM̃x = 0).

        Raises
        ------
        ConfigError
            If an input does work on a rigid-body mode (its static response is unbounded).
        """
        cols, rows = self.inputs.rows(inputs), self.outputs.rows(outputs)
        b = self.B[:, cols]
        work = self.rigid_modes.T @ b
        if work.size and np.abs(work).max() > 1e-8 * max(np.abs(b).max(), np.finfo(float).tiny) * \
                np.abs(self.rigid_modes).max():
            raise ConfigError(f"inputs {inputs!r} do work on the rigid-body modes: their static response is "
                              "unbounded; ask for the actuator_force inputs")
        return self.C_q[rows] @ constrained_static(self.K, self.M, self.rigid_modes, b)

    def frequency_response(self, frequencies_hz, inputs: str | Sequence[str] = "actuator_force",
                           outputs: str | Sequence[str] = "actuator_displacement") -> np.ndarray:
        """H(jΩ) = C_q (K̃ − Ω²M̃ + jΩC̃)⁻¹ B; shape (n_f, n_out, n_in)."""
        cols, rows = self.inputs.rows(inputs), self.outputs.rows(outputs)
        return dense_frf(self.K, self.C, self.M, self.B[:, cols], self.C_q[rows], np.atleast_1d(frequencies_hz))


def guyan_reduce(K, M, masters: np.ndarray, *, check_tol: float = 1e-8,
                 mechanism_tol: float = DEFAULT_MECHANISM_TOL,
                 labels: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K̃, M̃ of eq. (44)–(45) and the condensation T (n, n_d) with T[masters] = I.

    Parameters
    ----------
    K, M : (n, n) sparse or dense
    masters : (n_d,) int
        Row indices of the master DOFs, in the order of the reduced matrices.
    check_tol : float
        Largest accepted relative residual of K_ss T_s = −K_sd.
    mechanism_tol : float
        Smallest accepted pivot of the Jacobi-scaled K_ss (module docstring).
    labels : (n, 2) int, optional
        ``(id, component)`` of the rows, to name the mechanism DOFs in the error.

    Raises
    ------
    ConfigError
        If the masters repeat or K_ss is singular (the slaves can move without straining); the message names
        the DOFs of each mechanism (add masters there, e.g. with ``MasterSelection.hold_mechanisms``).
    """
    K, M = sp.csc_matrix(K), sp.csc_matrix(M)
    n = K.shape[0]
    masters = np.asarray(masters, dtype=np.int64)
    if np.unique(masters).size != masters.size:
        raise ConfigError("guyan_reduce: master DOFs repeat; give each DOF once")
    slaves = np.setdiff1d(np.arange(n), masters)
    T = np.zeros((n, masters.size))
    T[masters] = np.eye(masters.size)
    if slaves.size:
        try:
            solve = _slave_solver(K[slaves][:, slaves], mechanism_tol)
        except _Singular as err:
            raise ConfigError(_mechanism_message(K, slaves, masters.size, str(err), mechanism_tol, labels)) from None
        ksd = K[slaves][:, masters].toarray()
        ts = -solve(ksd)
        resid = np.abs(K[slaves][:, slaves] @ ts + ksd).max() / max(np.abs(ksd).max(), np.finfo(float).tiny)
        if not np.isfinite(resid) or resid > check_tol or not np.all(np.isfinite(ts)):
            raise ConfigError(f"K_ss is singular with {masters.size} masters (solve residual {resid:.1e}); add "
                              "masters that hold every rigid-body motion, e.g. all six DOFs of one grid")
        T[slaves] = ts
    kt, mt = (K @ T), (M @ T)
    k_red, m_red = T.T @ kt, T.T @ mt
    return 0.5 * (k_red + k_red.T), 0.5 * (m_red + m_red.T), T


class _Singular(Exception):
    """K_ss failed the scaled pivot test (internal; turned into a ConfigError naming the mechanisms)."""


def _jacobi_scaled(kss) -> tuple[sp.csc_matrix, np.ndarray]:
    """S = D K_ss D with D = diag(K_ss)^(-1/2), and D; raises _Singular for a slave without stiffness."""
    d = np.asarray(kss.diagonal(), dtype=float)
    if np.any(d <= 0.0):
        raise _Singular(f"{int((d <= 0.0).sum())} slave DOFs have no stiffness")
    scale = 1.0 / np.sqrt(d)
    dm = sp.diags(scale)
    return (dm @ sp.csc_matrix(kss) @ dm).tocsc(), scale


def _slave_solver(kss, mechanism_tol: float):
    """x ↦ K_ss⁻¹ x through an LDLᵀ (diagonal pivots) of the Jacobi-scaled K_ss; raises _Singular."""
    S, scale = _jacobi_scaled(kss)
    try:
        lu = spla.splu(S, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError as err:  # an exactly zero pivot
        raise _Singular(str(err)) from err
    pivots = lu.U.diagonal()
    if pivots.min() < mechanism_tol * np.abs(pivots).max():
        raise _Singular(f"smallest pivot of the Jacobi-scaled K_ss {pivots.min():.1e} (of {np.abs(pivots).max():.1e}, "
                        f"limit {mechanism_tol:g})")
    return lambda rhs: scale[:, None] * lu.solve(scale[:, None] * np.asarray(rhs, dtype=float))


def slave_mechanisms(K, slaves: np.ndarray, *, tol: float = DEFAULT_MECHANISM_TOL) -> np.ndarray:
    """Mechanisms of the slave set: fields that strain nothing while every other DOF is held.

    Parameters
    ----------
    K : (n, n) sparse
    slaves : (n_s,) int
    tol : float
        Eigenvalue threshold of the Jacobi-scaled K_ss (module docstring).

    Returns
    -------
    (n_s, k) float64
        A basis of the mechanisms in physical units (columns scaled to a largest entry of 1); k = 0 when
        K_ss is regular. Slaves without stiffness are mechanisms by themselves (unit columns).
    """
    kss = sp.csc_matrix(K)[slaves][:, slaves]
    d = np.asarray(kss.diagonal(), dtype=float)
    free = np.flatnonzero(d <= 0.0)
    cols = [np.eye(slaves.size)[:, free]] if free.size else []
    rest = np.flatnonzero(d > 0.0)
    if rest.size:
        S, scale = _jacobi_scaled(kss[rest][:, rest])
        vals, vecs = _smallest_eigenpairs(S, tol)
        basis = np.zeros((slaves.size, int((vals < tol).sum())))
        basis[rest] = scale[:, None] * vecs[:, vals < tol]
        cols.append(basis)
    out = np.hstack(cols) if cols else np.zeros((slaves.size, 0))
    return out / np.maximum(np.abs(out).max(axis=0, initial=0.0), np.finfo(float).tiny)


#: Largest K_ss solved densely where ARPACK does not converge (an n² float64 array of 200 MB).
_DENSE_FALLBACK = 5000


def _smallest_eigenpairs(S, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Eigenpairs of the scaled K_ss nearest zero, enough to hold every eigenvalue below ``tol``."""
    n = S.shape[0]
    if n <= 200:
        return sla.eigh(S.toarray())
    k = 12
    while True:
        k = min(k, n - 2)
        # shift-invert about a small negative shift: S + 1e-6 I is positive definite even if S is singular;
        # a fixed start vector (ARPACK's default is random) and, where it does not converge on a cluster of
        # eigenvalues at zero, the dense solve while that fits
        try:
            vals, vecs = spla.eigsh(S, k=k, sigma=-1e-6, which="LM", v0=np.ones(n))
        except spla.ArpackNoConvergence:
            if n > _DENSE_FALLBACK:
                raise
            return sla.eigh(S.toarray())
        if (vals < tol).sum() < k or k == n - 2:
            return vals, vecs
        k *= 2


def _pick_dofs(shapes: np.ndarray, count: int) -> np.ndarray:
    """``count`` rows that hold all columns of ``shapes`` (column-pivoted QR of its transpose)."""
    _, _, piv = sla.qr(shapes.T, mode="economic", pivoting=True)
    return piv[:count]


def _describe(shapes: np.ndarray, rows: np.ndarray, labels: np.ndarray | None, limit: int = 4) -> list[str]:
    """Per mechanism, its largest DOFs as ``(id, component)`` (row indices without labels)."""
    out = []
    for j in range(min(shapes.shape[1], limit)):
        top = rows[np.argsort(-np.abs(shapes[:, j]))[:4]]
        out.append(str([tuple(x) for x in labels[top].tolist()] if labels is not None else top.tolist()))
    return out + ([f"... ({shapes.shape[1] - limit} more)"] if shapes.shape[1] > limit else [])


def _mechanism_message(K, slaves, n_masters, reason, tol, labels) -> str:
    shapes = slave_mechanisms(K, slaves, tol=tol)
    where = "; ".join(_describe(shapes, slaves, labels)) if shapes.shape[1] else \
        "none below the eigenvalue threshold (nearly singular)"
    return (f"K_ss is singular with {n_masters} masters ({reason}): {shapes.shape[1]} mechanism(s) of the slaves, "
            f"largest DOFs {where}; add masters that hold every rigid-body motion and mechanism (e.g. all six "
            "DOFs of one grid, or MasterSelection(hold_mechanisms=True))")


def _mechanism_masters(K, m_rows: np.ndarray, tol: float, labels: np.ndarray, rounds: int = 4) -> np.ndarray:
    """Rows to add so that K_ss is regular: one DOF per mechanism (see :func:`slave_mechanisms`)."""
    added = np.zeros(0, dtype=np.int64)
    for _ in range(rounds):
        slaves = np.setdiff1d(np.arange(K.shape[0]), np.r_[m_rows, added])
        if not slaves.size:
            return added
        try:
            _slave_solver(K[slaves][:, slaves], tol)
            return added
        except _Singular as err:
            reason = str(err)
        shapes = slave_mechanisms(K, slaves, tol=tol)
        if not shapes.shape[1]:  # a small pivot but no eigenvalue below tol: hold the worst-conditioned field
            shapes = slave_mechanisms(K, slaves, tol=10.0 * tol)
        if not shapes.shape[1]:
            break
        new = slaves[_pick_dofs(shapes, shapes.shape[1])]
        logger.warning("Guyan: K_ss has %d mechanism(s) (%s), largest DOFs %s; making %s masters", shapes.shape[1],
                       reason, "; ".join(_describe(shapes, slaves, labels)), [tuple(x) for x in labels[new].tolist()])
        added = np.r_[added, new]
    slaves = np.setdiff1d(np.arange(K.shape[0]), np.r_[m_rows, added])
    raise ConfigError(_mechanism_message(K, slaves, m_rows.size + added.size, "after adding mechanism masters",
                                         tol, labels))


def fixed_interface_masters(K, M, m_rows: np.ndarray, cutoff_hz: float, *, labels: np.ndarray | None = None,
                            max_added: int = 2000, mechanism_tol: float = DEFAULT_MECHANISM_TOL) -> np.ndarray:
    """Masters to add until the lowest fixed-interface frequency is at least ``cutoff_hz`` (module docstring).

    Each round computes the lowest fixed-interface modes (K_ss, M_ss) and, for each below the cutoff, makes
    the slave DOF with the largest kinetic energy φ_i (M_ss φ)_i a master (one DOF per mode, none twice).

    Parameters
    ----------
    K, M : (n, n) sparse
    m_rows : (n_d,) int
        Current masters (K_ss must be regular).
    cutoff_hz : float
        [Hz]
    max_added : int
        Most DOFs to add.

    Returns
    -------
    (k,) int64
        Added rows, in the order they were chosen.

    Raises
    ------
    ConfigError
        If more than ``max_added`` masters would be needed.
    """
    K, M = sp.csc_matrix(K), sp.csc_matrix(M)
    w2_cut = (2.0 * np.pi * cutoff_hz) ** 2
    added: list[int] = []
    while True:
        slaves = np.setdiff1d(np.arange(K.shape[0]), np.r_[m_rows, np.asarray(added, dtype=np.int64)])
        if not slaves.size:
            return np.asarray(added, dtype=np.int64)
        w2, phi = _fixed_interface_modes(K[slaves][:, slaves], M[slaves][:, slaves], mechanism_tol)
        low = np.flatnonzero(w2 < w2_cut)
        if not low.size:
            logger.info("Guyan: lowest fixed-interface frequency %.4g Hz >= %g Hz after %d added masters",
                        np.sqrt(max(w2.min(initial=np.inf), 0.0)) / (2 * np.pi), cutoff_hz, len(added))
            return np.asarray(added, dtype=np.int64)
        energy = phi[:, low] * (M[slaves][:, slaves] @ phi[:, low])
        new = []
        for j in range(low.size):
            for i in np.argsort(-energy[:, j])[:8]:
                if slaves[i] not in new:
                    new.append(int(slaves[i]))
                    break
        if len(added) + len(new) > max_added:
            raise ConfigError(f"MasterSelection.slave_cutoff_hz = {cutoff_hz:g} Hz needs more than max_added = "
                              f"{max_added} extra masters (fixed-interface modes left below it at "
                              f"{np.sqrt(np.abs(w2[low[:3]])) / (2 * np.pi)} Hz); lower the cutoff or use the "
                              "Craig-Bampton model")
        logger.info("Guyan: %d fixed-interface modes below %g Hz (lowest %.4g Hz); %d masters added%s", low.size,
                    cutoff_hz, np.sqrt(max(w2[low[0]], 0.0)) / (2 * np.pi), len(new),
                    f", e.g. {[tuple(x) for x in labels[new[:4]].tolist()]}" if labels is not None else "")
        added += new


def _fixed_interface_modes(kss, mss, mechanism_tol: float) -> tuple[np.ndarray, np.ndarray]:
    """The lowest ω² [rad²/s²] and shapes of K_ss φ = ω² M_ss φ (massless DOFs allowed), ascending."""
    n = kss.shape[0]
    if n <= 400:
        w2, phi = generalized_eigh(kss.toarray(), mss.toarray())
        finite = np.isfinite(w2)
        return w2[finite][:_MODES_PER_ROUND], phi[:, finite][:, :_MODES_PER_ROUND]
    kss, mss = sp.csc_matrix(kss), sp.csc_matrix(mss)
    # shift-invert about σ = −1 rad²/s² with the scaled LDLᵀ of K_ss − σM_ss (positive definite once the
    # mechanisms are held; a quarter of the fill and time of SuperLU's default unsymmetric LU)
    try:
        solve = _slave_solver(kss + mss, mechanism_tol)
    except _Singular as err:
        raise ConfigError(f"fixed-interface modes: K_ss + M_ss is singular ({err}); hold the mechanisms first "
                          "(MasterSelection.hold_mechanisms)") from None
    op = spla.LinearOperator((n, n), matvec=lambda x: solve(np.reshape(x, (-1, 1)))[:, 0], dtype=float)
    k = min(_MODES_PER_ROUND, n - 2)
    w2, phi = spla.eigsh(kss, k=k, M=mss, sigma=-1.0, which="LM", OPinv=op)
    order = np.argsort(w2)
    return w2[order], phi[:, order]


def _axis_frames(dofs: np.ndarray, actuators, grid_ids: np.ndarray, grid_rotation) -> tuple[sp.csr_matrix, np.ndarray]:
    """Orthogonal A with u_set = A u_local and the local labels: grids whose actuator axis is not one of their
    CD axes get a translation frame whose first axis is the actuator axis (components 7, 8, 9)."""
    n = dofs.shape[0]
    spoints = set(dofs[dofs[:, 1] == 0, 0].tolist())
    frames: dict[int, np.ndarray] = {}
    for a in range(actuators.count):
        if int(actuators.spoint_ids[a]) in spoints:
            continue
        for grid in (int(actuators.mirror_grid_ids[a]), int(actuators.body_grid_ids[a])):
            t = np.asarray(grid_rotation[np.searchsorted(grid_ids, grid)], float)
            axis = t.T @ np.asarray(actuators.axes[a], float)  # the axis in the grid's CD frame
            axis[np.abs(axis) < 1e-12] = 0.0
            if np.count_nonzero(axis) == 1:
                continue
            if grid in frames and not np.allclose(frames[grid][:, 0], axis):
                raise ConfigError(f"grid {grid} carries actuators on two different axes; the Guyan masters "
                                  "need one axis per attachment grid")
            frames[grid] = _frame_from_axis(axis)
    A = sp.lil_matrix((n, n))
    A.setdiag(1.0)
    labels = dofs.copy()
    for grid, frame in frames.items():
        rows = dof_index(dofs, [grid] * 3, [1, 2, 3])
        A[np.ix_(rows, rows)] = frame
        labels[rows, 1] = [AXIAL_COMPONENT, AXIAL_COMPONENT + 1, AXIAL_COMPONENT + 2]
    return A.tocsr(), labels


def _check_rigid(T: np.ndarray, rigid: np.ndarray, m_rows: np.ndarray, labels: np.ndarray) -> None:
    """The condensation must carry rigid-body motion exactly (K R = 0 ⇒ T R_d = R); a nearly singular K_ss
    that passed the pivot test would not. Checked on the translations: the rotations of curved shell grids
    without drilling stiffness are nearly singular, massless and ill-determined (on the reference model far off
    at the petal drilling DOFs while the translations agree), and matter to no output."""
    if not rigid.shape[1]:
        return
    rows = np.flatnonzero(np.isin(labels[:, 1], [1, 2, 3, AXIAL_COMPONENT, AXIAL_COMPONENT + 1, AXIAL_COMPONENT + 2]))
    err = np.abs(T[rows] @ rigid[m_rows] - rigid[rows]).max() / np.abs(rigid).max()
    logger.info("Guyan condensation of the rigid-body fields: relative error %.1e", err)
    if err > _RIGID_TOL:
        raise ConfigError(f"the Guyan condensation does not reproduce rigid-body motion (relative error {err:.1e} > "
                          f"{_RIGID_TOL:g}): K_ss is nearly singular; add masters on the soft parts")


def _frame_from_axis(axis: np.ndarray) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    e2 = np.cross(axis, helper)
    e2 /= np.linalg.norm(e2)
    return np.column_stack([axis, e2, np.cross(axis, e2)])


def _used_columns(matrix) -> list[int]:
    coo = sp.coo_matrix(matrix)
    return np.unique(coo.col[np.abs(coo.data) > 1e-12 * max(np.abs(coo.data).max(initial=0.0), 1e-300)]).tolist()


def _master_rows(labels, u_local, selection: MasterSelection, bus_map, los_map) -> tuple[np.ndarray, list[str]]:
    """Master rows and their sources: the DOFs the actuator, bus-rotation and line-of-sight outputs read
    (RBE2-dependent output grids contribute their independent grid's DOFs), then the extra ones."""
    rows: list[int] = []
    sources: list[str] = []
    groups = [("actuator", selection.actuators, u_local), ("bus", selection.bus_rotations, bus_map),
              ("los", selection.los_points, los_map)]
    for source, wanted, matrix in groups:
        if wanted:
            cols = _used_columns(matrix)
            rows += cols
            sources += [source] * len(cols)
    for ident, comp in selection.extra:
        cols = dof_index(labels, ident, comp).tolist()
        rows += cols
        sources += ["extra"] * len(cols)
    _, first = np.unique(np.asarray(rows, dtype=np.int64), return_index=True)
    first = np.sort(first)
    return np.asarray(rows, dtype=np.int64)[first], [sources[i] for i in first]


def _added_masters(K, M, m_rows, sources, selection: MasterSelection, labels) -> tuple[np.ndarray, list[str]]:
    """``m_rows`` plus the mechanism masters and the fixed-interface masters of ``selection``."""
    if selection.hold_mechanisms:
        new = _mechanism_masters(K, m_rows, selection.mechanism_tol, labels)
        m_rows, sources = np.r_[m_rows, new], sources + ["mechanism"] * new.size
    if selection.slave_cutoff_hz is not None:
        new = fixed_interface_masters(K, M, m_rows, selection.slave_cutoff_hz, labels=labels,
                                      max_added=selection.max_added, mechanism_tol=selection.mechanism_tol)
        m_rows, sources = np.r_[m_rows, new], sources + ["slave mode"] * new.size
    return m_rows, sources


def damping_coefficients(damping: float, reference_hz: float, rayleigh_hz: tuple[float, float] | None):
    """(α, β) of C̃ = αM̃ + βK̃: β = 2ξ/ω_ref, or Rayleigh with ratio ξ at both ``rayleigh_hz``."""
    if not 0.0 <= damping < 1.0:
        raise ConfigError(f"damping = {damping!r}; give a damping ratio in [0, 1) (study §3: 0.005)")
    if rayleigh_hz is not None:
        f1, f2 = (float(f) for f in rayleigh_hz)
        if not 0.0 < f1 < f2:
            raise ConfigError(f"rayleigh_hz = {rayleigh_hz!r}; give two frequencies 0 < f1 < f2 [Hz]")
        w1, w2 = 2 * np.pi * f1, 2 * np.pi * f2
        return 2.0 * damping * w1 * w2 / (w1 + w2), 2.0 * damping / (w1 + w2)
    if not reference_hz > 0.0:
        raise ConfigError(f"reference_hz = {reference_hz!r}; give a positive frequency [Hz] (default 500 Hz)")
    return 0.0, 2.0 * damping / (2.0 * np.pi * reference_hz)


@dataclass(frozen=True)
class MasterSet:
    """The Guyan masters of a model with its matrices in the master frames (:func:`master_set`).

    Attributes
    ----------
    K, M : (n, n) scipy.sparse.csc_matrix
        AᵀKA and AᵀMA: translations of grids on a non-basic actuator axis rotated to the axis frame.
    labels : (n, 2) int64
        ``(id, component)`` of each row; component 7 = translation along the actuator axis.
    actuator_map, bus_map, los_map : scipy.sparse.csr_matrix
        Actuator displacements, bus-grid rotations (they choose the bus masters) and line-of-sight grid
        motions per DOF (local frames).
    rows : (n_d,) int64
        Master rows, in the order of the reduced matrices.
    sources : tuple of str
        Why each master is one (:attr:`GuyanModel.master_sources`).
    rigid : (n, k) float64
        Rigid-body fields that K annihilates, local frames (k = 6 free-floating, 0 supported).
    attitude_map : scipy.sparse.csr_matrix
        (3, n) the attitude angles about the attitude axes per DOF: the bus patch of
        :func:`~.attitude.attitude_patch`, or without a bus grid the mean-axis rotation of a free model
        (:func:`~.attitude.mean_axis_map`; (0, n) for a supported one); its transpose spreads the torque.
    """

    K: sp.csc_matrix
    M: sp.csc_matrix
    labels: np.ndarray
    actuator_map: sp.csr_matrix
    bus_map: sp.csr_matrix
    los_map: sp.csr_matrix
    rows: np.ndarray
    sources: tuple[str, ...]
    rigid: np.ndarray
    attitude_map: sp.csr_matrix


def master_set(fe, matrices: FEMatrices, masters: MasterSelection | None = None, *, bus_grid: int | None = None,
               los_grids: Sequence[int] | None = None) -> MasterSet:
    """The masters of :class:`MasterSelection` on ``matrices`` (mechanism and fixed-interface masters added).

    Shared by :func:`guyan_model` and the Craig–Bampton model of a one-body structure, whose boundary they are
    (:func:`~activemirror.fem_import.reduction.master_boundary.master_boundary_model`).
    """
    masters = MasterSelection() if masters is None else masters
    bus_grid, los_grids = model_grids(fe, bus_grid, los_grids)
    mats = matrices.without_null_dofs()
    rot = fe.grid_cd_rotation
    A, labels = _axis_frames(mats.dofs, fe.actuators, fe.grid_ids, rot)
    K, M = (A.T @ mats.stiffness @ A).tocsc(), (A.T @ mats.mass @ A).tocsc()
    u_local = (actuator_output_map(mats.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                                   rigid_links=mats.rigid_links, grid_rotation=rot,
                                   held_grids=mats.held_grids) @ A).tocsr()
    u_local.data[np.abs(u_local.data) < 1e-12] = 0.0  # axisᵀR = [1, 0, 0] up to round-off
    u_local.eliminate_zeros()
    bus_map = motion_map(mats.dofs, fe.grid_ids, fe.grid_xyz, [bus_grid], mats.rigid_links, grid_rotation=rot)[3:6] @ A \
        if bus_grid is not None else sp.csr_matrix((0, mats.size))
    los_map = motion_map(mats.dofs, fe.grid_ids, fe.grid_xyz, los_grids, mats.rigid_links,
                         grid_rotation=rot) @ A if los_grids else \
        sp.csr_matrix((0, mats.size))
    m_rows, sources = _master_rows(labels, u_local, masters, bus_map, los_map)
    m_rows, sources = _added_masters(K, M, m_rows, sources, masters, labels)
    fields = A.T @ rigid_body_modes(mats.dofs, fe.grid_ids, fe.grid_xyz, grid_rotation=rot, actuators=fe.actuators)
    rigid = free_rigid_modes(K, fields)
    attitude_map = sp.csr_matrix((0, mats.size))
    free = rigid.shape[1] == 6 or (fe.modes is not None and find_rigid_modes(fe, 1e-4).size == 6)  # select_modes' default
    if bus_grid is not None or free:
        cg, inertia = inertia_about_cg(fields.T @ (M @ fields))
        if fe.mass is not None:
            cg, inertia = np.asarray(fe.mass.center_of_mass, float), np.asarray(fe.mass.inertia, float)
    if bus_grid is not None:
        present = {int(g) for g in mats.dofs[mats.dofs[:, 1] > 0, 0]}
        links = {} if mats.rigid_links is None else {int(d): int(i) for d, i in np.asarray(mats.rigid_links)}
        held = set() if mats.held_grids is None else {int(g) for g in mats.held_grids}
        still = [g for g in fe.grid_ids.tolist() if g in held or (g not in present and links.get(g) not in present)]
        patch = attitude_patch(fe, bus_grid, inertia, exclude=still)
        attitude_map = sp.csr_matrix(patch.gain @ (motion_map(mats.dofs, fe.grid_ids, fe.grid_xyz, patch.grid_ids,
                                                              mats.rigid_links, grid_rotation=rot) @ A))
    elif free:
        logger.info("model %r: no bus grid; attitude = mean-axis rigid rotation", fe.name)
        about = A.T @ rigid_body_modes(mats.dofs, fe.grid_ids, fe.grid_xyz, about=cg, grid_rotation=rot,
                                       actuators=fe.actuators)[:, 3:]
        attitude_map = sp.csr_matrix(mean_axis_map(about, M, inertia))
    return MasterSet(K=K, M=M, labels=labels, actuator_map=u_local, bus_map=sp.csr_matrix(bus_map),
                     los_map=sp.csr_matrix(los_map), rows=m_rows, sources=tuple(sources), rigid=rigid,
                     attitude_map=attitude_map)


def guyan_model(fe, matrices: FEMatrices, *, masters: MasterSelection | None = None,
                bus_grid: int | None = None, los_grids: Sequence[int] | None = None,
                damping: float = DEFAULT_DAMPING, reference_hz: float = DEFAULT_REFERENCE_HZ,
                rayleigh_hz: tuple[float, float] | None = None) -> GuyanModel:
    """Build the Guyan model of study §5 from an FE model and its K, M.

    Parameters
    ----------
    fe : FEModel
        Geometry and actuator map.
    matrices : FEMatrices
        K and M on an independent set (SPOINTs without stiffness and mass are dropped).
    masters : MasterSelection, optional
        Default :class:`MasterSelection()` (actuators, bus rotations, line-of-sight grids).
    bus_grid, los_grids : optional
        As in :func:`~activemirror.fem_import.reduction.modal.modal_model` (defaults from ``fe.metadata``).
    damping : float
        ξ at ``reference_hz`` (or at both ``rayleigh_hz``).
    reference_hz : float
        Frequency [Hz] where the stiffness-proportional damping has ratio ``damping`` (default 500 Hz).
    rayleigh_hz : (float, float), optional
        Use Rayleigh damping with ratio ``damping`` at these two frequencies [Hz] instead.
    """
    masters = MasterSelection() if masters is None else masters
    ms = master_set(fe, matrices, masters, bus_grid=bus_grid, los_grids=los_grids)
    k_red, m_red, T = guyan_reduce(ms.K, ms.M, ms.rows, mechanism_tol=masters.mechanism_tol, labels=ms.labels)
    c_act = np.asarray(ms.actuator_map @ T)
    bus, los = np.asarray(ms.attitude_map @ T), np.asarray(ms.los_map @ T)
    _check_rigid(T, ms.rigid, ms.rows, ms.labels)
    logger.info("Guyan model of %r: %d masters of %d DOFs (%s), %d rigid-body modes", fe.name, ms.rows.size,
                ms.K.shape[0], ", ".join(f"{ms.sources.count(k)} {k}" for k in dict.fromkeys(ms.sources)),
                ms.rigid.shape[1])
    return _model(k_red, m_red, c_act, bus, los, ms.labels[ms.rows], ms.rigid[ms.rows],
                  damping_coefficients(damping, reference_hz, rayleigh_hz), ms.sources)


def guyan_model_from_reduced(fe, stiffness: np.ndarray, mass: np.ndarray, master_dofs: np.ndarray, *,
                             bus_grid: int | None = None, los_grids: Sequence[int] | None = None,
                             damping: float = DEFAULT_DAMPING, reference_hz: float = DEFAULT_REFERENCE_HZ,
                             rayleigh_hz: tuple[float, float] | None = None, rigid_links=None) -> GuyanModel:
    """A :class:`GuyanModel` from reduced K̃, M̃ computed elsewhere (e.g. :func:`~.nastran.sol31_guyan`).

    Every output must be a master: both attachment DOFs of each actuator (basic-axis actuators), the bus
    rotations and the six DOFs of each line-of-sight grid.

    Raises
    ------
    NastranImportError
        If an output DOF is not among ``master_dofs``.
    """
    bus_grid, los_grids = model_grids(fe, bus_grid, los_grids)
    master_dofs = np.asarray(master_dofs, dtype=np.int64)
    rot = fe.grid_cd_rotation
    geo = {"grid_ids": fe.grid_ids, "grid_xyz": fe.grid_xyz, "grid_rotation": rot}
    c_act = actuator_output_map(master_dofs, fe.actuators, rigid_links=rigid_links, **geo).toarray()
    n = master_dofs.shape[0]
    los = motion_map(master_dofs, fe.grid_ids, fe.grid_xyz, los_grids, rigid_links,
                     grid_rotation=rot).toarray() if los_grids else np.zeros((0, n))
    k_red, m_red = 0.5 * (stiffness + stiffness.T), 0.5 * (mass + mass.T)
    fields = rigid_body_modes(master_dofs, fe.grid_ids, fe.grid_xyz, grid_rotation=rot, actuators=fe.actuators)
    rigid = free_rigid_modes(k_red, fields)
    bus = np.zeros((0, n))
    if bus_grid is not None:   # the bus grid's own rotations (the patch's grids are not masters here)
        inertia = fe.mass.inertia if fe.mass is not None else inertia_about_cg(fields.T @ m_red @ fields)[1]
        bus = attitude_axes(inertia)[1].T @ motion_map(master_dofs, fe.grid_ids, fe.grid_xyz, [bus_grid],
                                                       rigid_links, grid_rotation=rot)[3:6].toarray()
    return _model(k_red, m_red, c_act, bus, los, master_dofs, rigid,
                  damping_coefficients(damping, reference_hz, rayleigh_hz))


def _model(k_red, m_red, c_act, bus, los, master_dofs, rigid, coefficients, sources=()) -> GuyanModel:
    alpha, beta = coefficients
    inputs = Signals(("actuator_force", "attitude_torque"), (c_act.shape[0], bus.shape[0]))
    outputs = Signals(("actuator_displacement", "attitude", "los_points"),
                      (c_act.shape[0], bus.shape[0], los.shape[0]))
    return GuyanModel(
        M=m_red, C=alpha * m_red + beta * k_red, K=k_red, B=np.hstack([c_act.T, bus.T]),
        C_q=np.vstack([c_act, bus, los]), D=np.zeros((outputs.total, inputs.total)), inputs=inputs,
        outputs=outputs, master_dofs=master_dofs, rigid_modes=rigid, alpha=float(alpha), beta=float(beta),
        master_sources=tuple(sources),
    )
