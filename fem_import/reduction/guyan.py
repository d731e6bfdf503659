r"""Irons–Guyan static condensation (study §5, eq. (41)–(47)).

With the DOFs split into masters d and slaves s (eq. (42)), the slaves follow the masters statically,
:math:`S_s = -K_{ss}^{-1}K_{sd} S_d`, so that with :math:`T = [I;\ -K_{ss}^{-1}K_{sd}]`

.. math::
    \tilde K = K_{dd} - K_{ds}K_{ss}^{-1}K_{sd} \quad (44), \qquad
    \tilde M = M_{dd} - M_{ds}K_{ss}^{-1}K_{sd} - K_{ds}K_{ss}^{-1}(M_{sd} - M_{ss}K_{ss}^{-1}K_{sd}) \quad (45),

i.e. :math:`\tilde K = T^TKT`, :math:`\tilde M = T^TMT`. K_ss is factorised once (sparse LU); the slave
columns of T are solved for all masters at once.

Masters (:class:`MasterSelection`, study §5: "the degrees of freedom ... at the point and in the direction
of application of the actuators forces"): for each actuator the translation along its axis at both
attachment grids (mirror and actuator body), or the SPOINT itself where it is a DOF of the matrix set; the
three bus rotations; the six DOFs of each line-of-sight grid; plus any listed extra DOFs. A translation
along an actuator axis that is not a basic axis becomes a coordinate by rotating that grid's translations to
a frame whose first axis is the actuator axis (DOF component label 7; 8 and 9 are the two transverse
directions). Because the actuator force pairs act on masters only, the Guyan model is exact in statics: its
actuator flexibility equals K̄⁻¹.

Damping (§5: "there is not a simple way to determine the reduced matrix for the structural damping"):
stiffness-proportional C̃ = βK̃ with β = 2ξ/ω_ref, so that the ratio is ξ at the reference frequency and
grows linearly with frequency above it; or Rayleigh C̃ = αM̃ + βK̃ with ξ at two frequencies.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from activemirror.errors import ConfigError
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
from activemirror.fem_import.reduction.modal import DEFAULT_DAMPING, model_grids
from activemirror.fem_import.reduction.signals import Signals

__all__ = ["MasterSelection", "GuyanModel", "guyan_reduce", "guyan_model", "guyan_model_from_reduced", "AXIAL_COMPONENT",
           "DEFAULT_REFERENCE_HZ"]

logger = logging.getLogger(__name__)

#: DOF component label of a translation along a (non-basic) actuator axis.
AXIAL_COMPONENT = 7
#: Default reference frequency of the stiffness-proportional damping [Hz]: the 500 Hz controller band (§3).
DEFAULT_REFERENCE_HZ = 500.0
#: Smallest accepted ratio of LU pivots of K_ss: a rigid-body motion or mechanism leaves a pivot at round-off
#: (ε times the largest); genuinely soft DOFs (the study's 1 N/m actuator bearings next to 1e11 N/m) stay above.
_PIVOT_RATIO = 10.0 * np.finfo(float).eps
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
    promote_soft : bool
        Make slave DOFs masters whose LU pivot in K_ss is below ``soft_ratio`` times the largest (nearly free
        parts: mechanisms, spinning stingers, drilling chains), until K_ss is regular; the promoted DOFs are
        logged (a heuristic: on the reference model small LU pivots were spread over the mesh and did not
        converge). False (default): refuse a singular K_ss instead.
    soft_ratio : float
    """

    actuators: bool = True
    bus_rotations: bool = True
    los_points: bool = True
    extra: tuple[tuple[int, int], ...] = ()
    promote_soft: bool = False
    soft_ratio: float = 1e-13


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


def guyan_reduce(K, M, masters: np.ndarray, *, check_tol: float = 1e-8) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K̃, M̃ of eq. (44)–(45) and the condensation T (n, n_d) with T[masters] = I.

    Parameters
    ----------
    K, M : (n, n) sparse or dense
    masters : (n_d,) int
        Row indices of the master DOFs, in the order of the reduced matrices.
    check_tol : float
        Largest accepted relative residual of K_ss T_s = −K_sd (a singular K_ss fails it).

    Raises
    ------
    ConfigError
        If the masters repeat or K_ss is singular (the slaves can move without straining: add masters
        that hold every rigid-body motion and mechanism, e.g. all six DOFs of one grid).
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
        kss = K[slaves][:, slaves].tocsc()
        ksd = K[slaves][:, masters].toarray()
        try:
            lu = spla.splu(kss)
        except RuntimeError as err:
            raise ConfigError(f"K_ss is singular with {masters.size} masters ({err}); add masters that hold "
                              "every rigid-body motion, e.g. all six DOFs of one grid") from err
        pivots = np.abs(lu.U.diagonal())
        if pivots.min() < _PIVOT_RATIO * pivots.max():
            raise ConfigError(f"K_ss is singular with {masters.size} masters (smallest LU pivot "
                              f"{pivots.min():.1e} of {pivots.max():.1e}); add masters that hold every rigid-body "
                              "motion and mechanism, e.g. all six DOFs of one grid")
        ts = -lu.solve(ksd)
        resid = np.abs(kss @ ts + ksd).max() / max(np.abs(ksd).max(), np.finfo(float).tiny)
        if not np.isfinite(resid) or resid > check_tol or not np.all(np.isfinite(ts)):
            raise ConfigError(f"K_ss is singular with {masters.size} masters (solve residual {resid:.1e}); add "
                              "masters that hold every rigid-body motion, e.g. all six DOFs of one grid")
        T[slaves] = ts
    kt, mt = (K @ T), (M @ T)
    k_red, m_red = T.T @ kt, T.T @ mt
    return 0.5 * (k_red + k_red.T), 0.5 * (m_red + m_red.T), T


def _axis_frames(dofs: np.ndarray, actuators) -> tuple[sp.csr_matrix, np.ndarray]:
    """Orthogonal A with u_basic = A u_local and the local labels: grids on a non-basic actuator axis get a
    translation frame whose first axis is the actuator axis (components 7, 8, 9)."""
    n = dofs.shape[0]
    spoints = set(dofs[dofs[:, 1] == 0, 0].tolist())
    frames: dict[int, np.ndarray] = {}
    for a in range(actuators.count):
        if int(actuators.spoint_ids[a]) in spoints:
            continue
        axis = np.asarray(actuators.axes[a], float)
        if np.count_nonzero(axis) == 1:
            continue
        for grid in (int(actuators.mirror_grid_ids[a]), int(actuators.body_grid_ids[a])):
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


def _promote_soft(K, m_rows: np.ndarray, ratio: float, labels: np.ndarray, rounds: int = 4) -> np.ndarray:
    """Add slave DOFs with LU pivots below ``ratio`` × the largest to the masters (see MasterSelection)."""
    n = K.shape[0]
    for _ in range(rounds):
        slaves = np.setdiff1d(np.arange(n), m_rows)
        if not slaves.size:
            return m_rows
        try:
            lu = spla.splu(K[slaves][:, slaves].tocsc())
        except RuntimeError:  # exactly singular: SuperLU gives no factor to inspect
            return m_rows
        pivots = np.abs(lu.U.diagonal())
        soft = slaves[lu.perm_c[np.flatnonzero(pivots < ratio * pivots.max())]]
        if not soft.size:
            return m_rows
        if soft.size > max(50, m_rows.size):
            raise ConfigError(f"{soft.size} slave DOFs are nearly free (LU pivot < {ratio:g} of the largest), more than "
                              "the masters; choose masters on the soft parts or raise soft_ratio")
        logger.info("Guyan: %d nearly free slave DOFs become masters: %s%s", soft.size,
                    [tuple(x) for x in labels[soft][:8].tolist()], " …" if soft.size > 8 else "")
        m_rows = np.r_[m_rows, np.sort(soft)]
    return m_rows


def _check_rigid(T: np.ndarray, rigid: np.ndarray, m_rows: np.ndarray, labels: np.ndarray) -> None:
    """The condensation must carry rigid-body motion exactly (K R = 0 ⇒ T R_d = R); a nearly singular K_ss
    that passed the pivot test would not. Checked on the translations: the rotations of curved shell grids
    without drilling stiffness are nearly singular, massless and ill-determined (reference model: 0.13 rad per
    rad at petal drilling DOFs while the translations agree to 8e-8), and matter to no output."""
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


def _master_rows(labels, u_local, selection: MasterSelection, bus_map, los_map) -> np.ndarray:
    """Master rows: the DOFs the actuator, bus-rotation and line-of-sight outputs read (RBE2-dependent
    output grids contribute their independent grid's DOFs), then the extra ones."""
    rows: list[int] = []
    if selection.actuators:
        rows += _used_columns(u_local)
    if selection.bus_rotations:
        rows += _used_columns(bus_map)
    if selection.los_points:
        rows += _used_columns(los_map)
    for ident, comp in selection.extra:
        rows += dof_index(labels, ident, comp).tolist()
    _, first = np.unique(np.asarray(rows, dtype=np.int64), return_index=True)
    return np.asarray(rows, dtype=np.int64)[np.sort(first)]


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
    bus_grid, los_grids = model_grids(fe, bus_grid, los_grids)
    mats = matrices.without_null_dofs()
    A, labels = _axis_frames(mats.dofs, fe.actuators)
    K, M = (A.T @ mats.stiffness @ A).tocsc(), (A.T @ mats.mass @ A).tocsc()
    u_local = (actuator_output_map(mats.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                                   rigid_links=mats.rigid_links) @ A).tocsr()
    u_local.data[np.abs(u_local.data) < 1e-12] = 0.0  # axisᵀR = [1, 0, 0] up to round-off
    u_local.eliminate_zeros()
    bus_map = motion_map(mats.dofs, fe.grid_ids, fe.grid_xyz, [bus_grid], mats.rigid_links)[3:6] @ A \
        if bus_grid is not None else sp.csr_matrix((0, mats.size))
    los_map = motion_map(mats.dofs, fe.grid_ids, fe.grid_xyz, los_grids, mats.rigid_links) @ A if los_grids else \
        sp.csr_matrix((0, mats.size))
    m_rows = _master_rows(labels, u_local, masters, bus_map, los_map)
    if masters.promote_soft:
        m_rows = _promote_soft(K, m_rows, masters.soft_ratio, labels)
    k_red, m_red, T = guyan_reduce(K, M, m_rows)
    c_act = np.asarray(u_local @ T)
    bus, los = np.asarray(bus_map @ T), np.asarray(los_map @ T)
    rigid = free_rigid_modes(K, A.T @ rigid_body_modes(mats.dofs, fe.grid_ids, fe.grid_xyz))
    _check_rigid(T, rigid, m_rows, labels)
    logger.info("Guyan model of %r: %d masters of %d DOFs, %d rigid-body modes", fe.name, m_rows.size, mats.size,
                rigid.shape[1])
    return _model(k_red, m_red, c_act, bus, los, labels[m_rows], rigid[m_rows],
                  damping_coefficients(damping, reference_hz, rayleigh_hz))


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
    geo = {"grid_ids": fe.grid_ids, "grid_xyz": fe.grid_xyz}
    c_act = actuator_output_map(master_dofs, fe.actuators, rigid_links=rigid_links, **geo).toarray()
    n = master_dofs.shape[0]
    bus = motion_map(master_dofs, fe.grid_ids, fe.grid_xyz, [bus_grid], rigid_links)[3:6].toarray() \
        if bus_grid is not None else np.zeros((0, n))
    los = motion_map(master_dofs, fe.grid_ids, fe.grid_xyz, los_grids, rigid_links).toarray() if los_grids else \
        np.zeros((0, n))
    k_red, m_red = 0.5 * (stiffness + stiffness.T), 0.5 * (mass + mass.T)
    rigid = free_rigid_modes(k_red, rigid_body_modes(master_dofs, fe.grid_ids, fe.grid_xyz))
    return _model(k_red, m_red, c_act, bus, los, master_dofs, rigid,
                  damping_coefficients(damping, reference_hz, rayleigh_hz))


def _model(k_red, m_red, c_act, bus, los, master_dofs, rigid, coefficients) -> GuyanModel:
    alpha, beta = coefficients
    inputs = Signals(("actuator_force", "attitude_torque"), (c_act.shape[0], bus.shape[0]))
    outputs = Signals(("actuator_displacement", "attitude", "los_points"),
                      (c_act.shape[0], bus.shape[0], los.shape[0]))
    return GuyanModel(
        M=m_red, C=alpha * m_red + beta * k_red, K=k_red, B=np.hstack([c_act.T, bus.T]),
        C_q=np.vstack([c_act, bus, los]), D=np.zeros((outputs.total, inputs.total)), inputs=inputs,
        outputs=outputs, master_dofs=master_dofs, rigid_modes=rigid, alpha=float(alpha), beta=float(beta),
    )
