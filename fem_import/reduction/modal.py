r"""The global modal model of study §3–4: truncated normal modes with high-frequency residualization.

Each mode obeys eq. (1), :math:`\ddot q_i + 2\xi_i\omega_i\dot q_i + \omega_i^2 q_i = \phi_i^T F`, with
mass-normalised shapes. Outputs are :math:`y = C_q q + D u`; D is the residual flexibility of eq. (26)/(40),

.. math:: D = \bar K^{-1} - X_l [\omega_l^2]^{-1} X_l^T ,

added on the actuator-force → actuator-displacement block only (the study residualizes the SPOINTs, not the
satellite rotations). K̄⁻¹ comes from the FE influence functions (unit SLOAD per SPOINT).

Rigid-body modes (§3: the three rotations kept for the attitude controller, the translations removed): the FE
rigid basis, recognised by shape (within ``rigid_tol`` of the six geometric fields), is replaced by three
*exact* rotation modes :math:`\phi_{rot} = R_{rot}(c)\, J_c^{-1/2}` about the centre of mass c (inertia
:math:`J_c`), so that :math:`\phi_{rot}^T M \phi_{rot} = I` and :math:`\ddot\theta = J_c^{-1} T` (about the c.g. translations and
rotations are mass-decoupled). Mass and inertia come from :attr:`FEModel.mass`, else from the FE rigid modes
(:math:`\Phi_r = R A` mass-normalised: :math:`R^T M R = (A A^T)^{-1}`). The actuator force pairs and the
attitude torques do no work on the translations, so removing them is exact for these inputs.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from activemirror.errors import ConfigError, NastranImportError
from activemirror.fem_import.model import attitude_axes
from activemirror.fem_import.reduction.attitude import attitude_patch
from activemirror.fem_import.reduction.signals import Signals

__all__ = ["ModeSelection", "ModalModel", "select_modes", "modal_model", "rigid_mass_properties", "find_rigid_modes",
           "model_grids", "model_inertia"]

logger = logging.getLogger(__name__)

DEFAULT_CUTOFF_HZ = 1000.0
DEFAULT_DAMPING = 0.005


@dataclass(frozen=True)
class ModeSelection:
    """The modes a modal model keeps, as shapes on every grid and actuator.

    Attributes
    ----------
    eigenvalues : (n_m,) float64
        ω² [rad²/s²]; exactly 0 for the kept rigid rotations.
    grid_shapes : (n_m, n_g, 6) float64
        Mass-normalised shapes in basic.
    actuator_shapes : (n_m, n_a) float64
        X: actuator displacement per unit modal coordinate [m].
    mode_numbers : (n_m,) int64
        1-based FE mode number; 0 for the constructed rigid rotations.
    rigid : (n_m,) bool
    truncated : (n_t,) float64
        ω² of the FE elastic modes above the cutoff (left to the residual).
    rotation_map : (3, 3) float64
        J_c^{-1/2}: mean-axis rotation [rad] per unit rigid-rotation coordinate (zeros without rigid modes).
    """

    eigenvalues: np.ndarray
    grid_shapes: np.ndarray
    actuator_shapes: np.ndarray
    mode_numbers: np.ndarray
    rigid: np.ndarray
    truncated: np.ndarray
    rotation_map: np.ndarray


@dataclass(frozen=True)
class ModalModel:
    r"""Diagonal second-order model :math:`\ddot q + [2\xi\omega]\dot q + [\omega^2] q = B u`, :math:`y = C_q q + D u`.

    Attributes
    ----------
    omega : (n_m,) float64
        Natural circular frequencies [rad/s] (0 for the rigid rotations).
    zeta : (n_m,) float64
        Modal damping ratios.
    B : (n_m, n_in) float64
        Modal participation of the inputs (mass-normalised modes: M = I).
    C_q : (n_out, n_m) float64
    D : (n_out, n_in) float64
        Residual flexibility of eq. (26) on the actuator block [m/N]; zero elsewhere.
    inputs, outputs : Signals
    mode_numbers : (n_m,) int64
        1-based FE mode numbers (0 = constructed rigid rotation).
    rigid : (n_m,) bool
    cutoff_hz : float
    residualized : bool
    """

    omega: np.ndarray
    zeta: np.ndarray
    B: np.ndarray
    C_q: np.ndarray
    D: np.ndarray
    inputs: Signals
    outputs: Signals
    mode_numbers: np.ndarray
    rigid: np.ndarray
    cutoff_hz: float
    residualized: bool

    def with_(self, **changes) -> ModalModel:
        """Return a copy with the given fields replaced."""
        return replace(self, **changes)

    @property
    def n_modes(self) -> int:
        """Number of modal coordinates (rigid rotations included)."""
        return int(self.omega.size)

    @property
    def frequencies_hz(self) -> np.ndarray:
        """ω / 2π [Hz]."""
        return self.omega / (2.0 * np.pi)

    @property
    def M(self) -> np.ndarray:
        """Modal mass matrix (identity)."""
        return np.eye(self.n_modes)

    @property
    def C(self) -> np.ndarray:
        """Modal damping matrix diag(2ξω) [1/s]."""
        return np.diag(2.0 * self.zeta * self.omega)

    @property
    def K(self) -> np.ndarray:
        """Modal stiffness matrix diag(ω²) [1/s²]."""
        return np.diag(self.omega**2)

    def static_response(self, inputs: str | Sequence[str] = "actuator_force",
                        outputs: str | Sequence[str] = "actuator_displacement") -> np.ndarray:
        """Static gain −C_q K⁻¹ B + D over the elastic modes (the sign convention of y = C_q q: +C_q K⁻¹ B).

        Only defined for inputs that do no work on the rigid rotations (the actuator force pairs).

        Raises
        ------
        ConfigError
            If an input drives a rigid mode (e.g. ``attitude_torque``: the static response is unbounded).
        """
        cols, rows = self.inputs.rows(inputs), self.outputs.rows(outputs)
        b = self.B[:, cols]
        _require_no_rigid_work(b, self.rigid, inputs)
        el = ~self.rigid
        gain = self.C_q[np.ix_(rows, el)] @ (b[el] / self.omega[el, None] ** 2)
        return gain + self.D[np.ix_(rows, cols)]

    def frequency_response(self, frequencies_hz, inputs: str | Sequence[str] = "actuator_force",
                           outputs: str | Sequence[str] = "actuator_displacement") -> np.ndarray:
        r"""H(jΩ) = C_q [ω² − Ω² + 2jξωΩ]⁻¹ B + D at each frequency; shape (n_f, n_out, n_in) [m/N …]."""
        f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
        cols, rows = self.inputs.rows(inputs), self.outputs.rows(outputs)
        w = 2.0 * np.pi * f[:, None]
        denom = self.omega**2 - w**2 + 2j * self.zeta * self.omega * w
        c, b = self.C_q[rows], self.B[:, cols]
        return np.einsum("om,fm,mi->foi", c, 1.0 / denom, b) + self.D[np.ix_(rows, cols)]


#: Largest relative work of an accepted input on the rigid rotations: the shapes of a Nastran OP2 are single
#: precision (2⁻²⁴ ≈ 6e-8), so self-equilibrated force pairs read from one do a little more than that; an
#: attitude torque does work of order one.
_RIGID_WORK_TOL = 1e-6


def _require_no_rigid_work(b: np.ndarray, rigid: np.ndarray, inputs) -> None:
    if not rigid.any():
        return
    scale = max(np.abs(b).max(), np.finfo(float).tiny)
    if np.abs(b[rigid]).max() > _RIGID_WORK_TOL * scale:
        raise ConfigError(f"inputs {inputs!r} do work on the rigid rotations: their static response is unbounded; "
                          "ask for the actuator_force inputs")


def model_grids(fe, bus_grid: int | None, los_grids: Sequence[int] | None) -> tuple[int | None, tuple[int, ...]]:
    """The bus grid and line-of-sight grids: the arguments, else ``fe.metadata['bus_grid'|'los_grids']``.

    Raises
    ------
    ConfigError
        If a grid is not in the model.
    """
    if bus_grid is None and fe.metadata.get("bus_grid"):
        bus_grid = int(fe.metadata["bus_grid"])
    if los_grids is None:
        text = fe.metadata.get("los_grids", "")
        los_grids = tuple(int(v) for v in text.replace(",", " ").split())
    los_grids = tuple(int(g) for g in los_grids)
    for what, ids in (("bus_grid", () if bus_grid is None else (bus_grid,)), ("los_grids", los_grids)):
        missing = [g for g in ids if g not in set(fe.grid_ids.tolist())]
        if missing:
            raise ConfigError(f"{what}: grids {missing} are not in model {fe.name!r}")
    return bus_grid, los_grids


def _rigid_fields(fe, about) -> np.ndarray:
    """(6, n_g, 6) geometric rigid fields: translations along x, y, z then rotations about ``about``.

    Components that no FE mode moves (SPC'd or AUTOSPC'd DOFs, e.g. shell drilling rotations, and grids
    outside the structure) stay at rest.
    """
    r = fe.grid_xyz - np.asarray(about, float)
    fields = np.zeros((6, fe.grid_ids.size, 6))
    for k in range(3):
        fields[k, :, k] = 1.0
        e = np.eye(3)[k]
        fields[3 + k, :, :3] = np.cross(e, r)
        fields[3 + k, :, 3 + k] = 1.0
    if fe.modes is not None:
        fields[:, ~np.any(fe.modes.grid_shapes != 0.0, axis=0)] = 0.0
    return fields


def find_rigid_modes(fe, tol: float) -> np.ndarray:
    """Indices of FE modes whose shapes are rigid-body fields, to relative residual ``tol`` on the grid
    translations (rotations of shell grids without drilling stiffness are not reliable in the solver's output)."""
    shapes = fe.modes.grid_shapes[:, :, :3]
    basis = _rigid_fields(fe, fe.grid_xyz.mean(axis=0))[:, :, :3].reshape(6, -1).T
    q, _ = np.linalg.qr(basis)
    flat = shapes.reshape(shapes.shape[0], -1).T
    resid = np.linalg.norm(flat - q @ (q.T @ flat), axis=0) / np.maximum(np.linalg.norm(flat, axis=0), 1e-300)
    return np.flatnonzero(resid < tol)


def rigid_mass_properties(fe, rigid_idx: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass [kg], c.g. [m] and inertia about the c.g. [kg·m²] from six mass-normalised FE rigid modes.

    Φ_r = R A (least squares on the translations of the geometric fields R about the origin) gives
    RᵀMR = (A Aᵀ)⁻¹, whose translation–rotation block is −m S(c).
    """
    basis = _rigid_fields(fe, np.zeros(3))[:, :, :3].reshape(6, -1).T
    flat = fe.modes.grid_shapes[rigid_idx][:, :, :3].reshape(rigid_idx.size, -1).T
    a = np.linalg.lstsq(basis, flat, rcond=None)[0]
    mrr = np.linalg.inv(a @ a.T)
    mass = float(np.trace(mrr[:3, :3]) / 3.0)
    cg = np.array([mrr[1, 5], mrr[2, 3], mrr[0, 4]]) / mass
    sc = np.array([[0, -cg[2], cg[1]], [cg[2], 0, -cg[0]], [-cg[1], cg[0], 0]])
    inertia = mrr[3:, 3:] + mass * sc @ sc  # parallel axes: J_c = J_0 + m S(c)²
    return mass, cg, 0.5 * (inertia + inertia.T)


def _actuator_rows(fe, grid_shapes: np.ndarray, spoint_shapes: np.ndarray | None) -> np.ndarray:
    """X: actuator rows of the shapes, from the SPOINT shapes when present, else from the two grids."""
    act = fe.actuators
    if spoint_shapes is not None and spoint_shapes.size and np.abs(spoint_shapes).max() > 0.0:
        return spoint_shapes[:, fe.spoint_index(act.spoint_ids)]
    mirror, body = fe.grid_index(act.mirror_grid_ids), fe.grid_index(act.body_grid_ids)
    rel = grid_shapes[:, mirror, :3] - grid_shapes[:, body, :3]
    return np.einsum("mak,ak->ma", rel, act.axes)


def _rotation_modes(fe, rigid_idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact mass-normalised rotation modes about the c.g.: grid shapes (3, n_g, 6), actuator rows, J_c^{-1/2}."""
    if fe.mass is not None:
        cg, inertia = np.asarray(fe.mass.center_of_mass, float), np.asarray(fe.mass.inertia, float)
    else:
        _, cg, inertia = rigid_mass_properties(fe, rigid_idx)
    values, vectors = np.linalg.eigh(0.5 * (inertia + inertia.T))
    if values.min() <= 0.0:
        raise NastranImportError(f"model {fe.name!r}: inertia about the c.g. is not positive definite "
                                 f"(principal moments {values.tolist()} kg m^2)")
    j_inv_half = vectors @ np.diag(values**-0.5) @ vectors.T
    fields = _rigid_fields(fe, cg)[3:]
    shapes = np.einsum("kgc,kj->jgc", fields, j_inv_half)
    return shapes, _actuator_rows(fe, shapes, None), j_inv_half


def select_modes(fe, *, cutoff_hz: float = DEFAULT_CUTOFF_HZ, rigid_tol: float = 1e-4) -> ModeSelection:
    """Choose the modes of the modal model: exact rigid rotations plus FE elastic modes up to ``cutoff_hz``.

    Parameters
    ----------
    fe : FEModel
        With mass-normalised ``modes`` and an ``actuators`` map.
    cutoff_hz : float
        Highest elastic frequency kept [Hz] (study §3: twice the 500 Hz controller band).
    rigid_tol : float
        Relative residual below which a mode counts as a rigid-body field.

    Raises
    ------
    NastranImportError
        If the modes are missing or not mass-normalised, or the model has neither 0 nor 6 rigid modes.
    """
    if fe.modes is None or fe.actuators is None:
        raise NastranImportError(f"model {fe.name!r} needs modes (SOL 103) and an actuator map for a modal model")
    if fe.modes.normalization != "mass":
        raise NastranImportError(f"model {fe.name!r}: modes are normalised {fe.modes.normalization!r}, "
                                 "the modal model needs mass normalisation (EIGRL NORM=MASS, the default)")
    if not cutoff_hz > 0.0:
        raise ConfigError(f"cutoff_hz = {cutoff_hz!r} Hz; give a positive frequency (default 1000 Hz)")
    rigid_idx = find_rigid_modes(fe, rigid_tol)
    if rigid_idx.size not in (0, 6):
        raise NastranImportError(f"model {fe.name!r}: {rigid_idx.size} rigid-body modes found (modes "
                                 f"{(rigid_idx + 1).tolist()}); a free-floating model has 6, a supported one 0")
    elastic = np.setdiff1d(np.arange(fe.modes.count), rigid_idx)
    w2 = fe.modes.eigenvalues[elastic]
    if np.any(w2 <= 0.0):
        bad = (elastic[w2 <= 0.0] + 1).tolist()
        raise NastranImportError(f"model {fe.name!r}: elastic modes {bad} have ω² <= 0 (singular DOFs?)")
    freq = np.sqrt(w2) / (2.0 * np.pi)
    kept, truncated = elastic[freq <= cutoff_hz], elastic[freq > cutoff_hz]
    solved_to = float(fe.metadata.get("cutoff_hz", 0.0) or 0.0) if fe.metadata.get("cutoff_reached") == "True" else 0.0
    if freq.size and freq.max() < cutoff_hz and solved_to < cutoff_hz:  # not when the solver covered the band
        logger.warning("model %r: highest FE mode %.1f Hz is below the %.1f Hz cutoff; ask the solver for more "
                       "modes (the residual then covers the rest statically)", fe.name, freq.max(), cutoff_hz)
    shapes = fe.modes.grid_shapes[kept]
    act = _actuator_rows(fe, shapes, fe.modes.spoint_shapes[kept])
    n_rot, rot_map = 0, np.zeros((3, 3))
    if rigid_idx.size:
        rot_shapes, rot_act, rot_map = _rotation_modes(fe, rigid_idx)
        shapes, act, n_rot = np.concatenate([rot_shapes, shapes]), np.concatenate([rot_act, act]), 3
    logger.info("modal model of %r: %d rigid rotations + %d elastic modes up to %.1f Hz, %d truncated",
                fe.name, n_rot, kept.size, cutoff_hz, truncated.size)
    return ModeSelection(
        eigenvalues=np.r_[np.zeros(n_rot), fe.modes.eigenvalues[kept]],
        grid_shapes=shapes, actuator_shapes=act,
        mode_numbers=np.r_[np.zeros(n_rot, dtype=np.int64), kept + 1].astype(np.int64),
        rigid=np.r_[np.ones(n_rot, bool), np.zeros(kept.size, bool)],
        truncated=fe.modes.eigenvalues[truncated], rotation_map=rot_map,
    )


def _damping(selection: ModeSelection, damping: float, overrides: Mapping[int, float] | None) -> np.ndarray:
    if not 0.0 <= damping < 1.0:
        raise ConfigError(f"damping = {damping!r}; give a modal damping ratio in [0, 1) (study §3: 0.005)")
    zeta = np.full(selection.eigenvalues.size, float(damping))
    for number, value in (overrides or {}).items():
        hits = np.flatnonzero(selection.mode_numbers == int(number))
        if int(number) <= 0 or not hits.size:
            raise ConfigError(f"damping_overrides: FE mode {number} is not kept (kept: 1-based numbers "
                              f"{selection.mode_numbers[~selection.rigid][:5].tolist()} …)")
        if not 0.0 <= value < 1.0:
            raise ConfigError(f"damping_overrides[{number}] = {value!r}; give a ratio in [0, 1)")
        zeta[hits] = value
    return zeta


def modal_model(fe, *, cutoff_hz: float = DEFAULT_CUTOFF_HZ, damping: float = DEFAULT_DAMPING,
                damping_overrides: Mapping[int, float] | None = None, residualize: bool = True,
                bus_grid: int | None = None, los_grids: Sequence[int] | None = None) -> ModalModel:
    """Build the modal model of study §3–4 from an FE model.

    Parameters
    ----------
    fe : FEModel
        Mass-normalised modes, actuator map, and (for ``residualize``) influence functions at every SPOINT.
    cutoff_hz : float
        Highest elastic mode kept [Hz]; default 1000 Hz (twice the 500 Hz controller band, §3).
    damping : float
        Modal damping ratio ξ of every mode (study §3: 0.005).
    damping_overrides : mapping of int to float, optional
        ξ per 1-based FE mode number.
    residualize : bool
        Add the static contribution of the truncated modes to the actuator outputs, eq. (26)/(40).
    bus_grid : int, optional
        A grid of the bus, default ``fe.metadata['bus_grid']``: the ``attitude`` outputs are the rotations of
        its component's grids as a rigid patch about the attitude axes, and ``attitude_torque`` acts on the
        same patch (:mod:`.attitude`). Without one, a free-floating model's attitude is the mean-axis rigid
        rotation θ = Aᵀ J_c^{-1/2} q_rot and the torque drives the rigid rotations only (a rigid-body attitude
        model); a supported model then has no attitude groups.
    los_grids : sequence of int, optional
        Grids of the ``los_points`` outputs (6 each); default ``fe.metadata['los_grids']``.

    Returns
    -------
    ModalModel

    Examples
    --------
    >>> from activemirror.fem_import.reduction.examples import toy_satellite
    >>> toy = toy_satellite(3)
    >>> model = modal_model(toy.fe, cutoff_hz=500.0)
    >>> bool(abs(model.static_response() - toy.flexibility).max() < 1e-12)
    True
    """
    sel = select_modes(fe, cutoff_hz=cutoff_hz)
    bus_grid, los_grids = model_grids(fe, bus_grid, los_grids)
    x = sel.actuator_shapes.T  # (n_a, n_m)
    if bus_grid is not None:
        still = fe.grid_ids[~np.any(fe.modes.grid_shapes != 0.0, axis=(0, 2))]  # held grids: zero in every mode
        patch = attitude_patch(fe, bus_grid, model_inertia(fe, sel), exclude=still)
        bus = patch.gain @ sel.grid_shapes[:, fe.grid_index(patch.grid_ids), :].reshape(x.shape[1], -1).T
    elif sel.rigid.any():
        logger.info("model %r: no bus grid; attitude = mean-axis rigid rotation", fe.name)
        bus = np.zeros((3, x.shape[1]))
        bus[:, sel.rigid] = attitude_axes(model_inertia(fe, sel))[1].T @ sel.rotation_map
    else:
        bus = np.zeros((0, x.shape[1]))
    los = sel.grid_shapes[:, fe.grid_index(los_grids), :].reshape(x.shape[1], -1).T if los_grids else \
        np.zeros((0, x.shape[1]))
    inputs = Signals(("actuator_force", "attitude_torque"), (x.shape[0], bus.shape[0]))
    outputs = Signals(("actuator_displacement", "attitude", "los_points"), (x.shape[0], bus.shape[0], los.shape[0]))
    D = np.zeros((outputs.total, inputs.total))
    if residualize:
        D[outputs.slice("actuator_displacement"), inputs.slice("actuator_force")] = residual_flexibility(fe, sel)
    return ModalModel(
        omega=np.sqrt(sel.eigenvalues), zeta=_damping(sel, damping, damping_overrides),
        B=np.hstack([x.T, bus.T]), C_q=np.vstack([x, bus, los]), D=D, inputs=inputs, outputs=outputs,
        mode_numbers=sel.mode_numbers, rigid=sel.rigid, cutoff_hz=float(cutoff_hz), residualized=residualize,
    )


def model_inertia(fe, selection: ModeSelection) -> np.ndarray:
    """Inertia about the c.g. [kg·m²] that sets the attitude axes: ``fe.mass``, else the one of the kept rigid
    rotations (``J_c = rotation_map⁻²``), else the identity (a supported model without mass properties: the
    basic axes)."""
    if fe.mass is not None:
        return np.asarray(fe.mass.inertia, float)
    if selection.rigid.any():
        j_inv_half = np.linalg.inv(selection.rotation_map)
        return j_inv_half @ j_inv_half
    return np.eye(3)


def residual_flexibility(fe, selection: ModeSelection) -> np.ndarray:
    """D = K̄⁻¹ − X_l [ω_l²]⁻¹ X_lᵀ at the actuators [m/N], eq. (23)/(26), with K̄⁻¹ symmetrised.

    Raises
    ------
    NastranImportError
        If the model has no influence functions at every actuator SPOINT.
    """
    flex = fe.actuator_flexibility()
    asym = np.abs(flex - flex.T).max() / max(np.abs(flex).max(), np.finfo(float).tiny)
    if asym > 1e-6:
        logger.warning("model %r: K̄⁻¹ asymmetric by %.2e (relative); using its symmetric part", fe.name, asym)
    flex = 0.5 * (flex + flex.T)
    el = ~selection.rigid
    x = selection.actuator_shapes[el].T
    return flex - (x / selection.eigenvalues[el]) @ x.T
