r"""Flexible floating-frame-of-reference bodies from 6-DOF finite-element data (shared/notes/exudyn.md §2).

Exudyn's ``ObjectFFRFreducedOrder`` knows three translations per mesh node. A shell or beam model has six,
and the body keeps their exact content through the recipe of the notes (§2.1): the mode basis Ψ₆ (6N × m,
rows T1 T2 T3 R1 R2 R3 node by node) gives the exact reduced matrices

.. math:: M_{ff} = \Psi_6^T M_6 \Psi_6, \quad K_{ff} = \Psi_6^T K_6 \Psi_6,

and the exact rigid and linear inertia terms :math:`m = \Phi_6^T M_6 \Phi_6`,
:math:`\chi = \Phi_6^T M_6 x_6 / m`, :math:`J = X_6^T M_6 X_6` (rotary inertia included),
:math:`\Phi_6^T M_6 \Psi_6`, :math:`X_6^T M_6 \Psi_6`, with Φ₆ the identity on translation rows, X₆ = [S(x_i); −I]
and x₆ the node coordinates. Only the four quadratic-in-deformation terms come from lumped translational
masses (second order in the modal coordinates ζ). The translation rows of Ψ₆ are Exudyn's ``modeBasis``.

Rotations and offsets are recovered through massless *virtual nodes* (§2.3): a point x_j + d rigidly attached
to node j moves with the rows :math:`\Psi' = \Psi_{6,t,j} - S(d)\,\Psi_{6,r,j}`. A symmetric triad of six
virtual nodes at ±ε along the body axes gives a rigid marker whose rotation is the node's 6-DOF rotation.

Two sources of a body: :func:`body_from_component` (a Craig–Bampton
:class:`~activemirror.fem_import.reduction.ComponentModel`) and :func:`free_free_body` (K₆, M₆ and the
free-free normal modes, rigid-body modes removed). Modal damping ξ per mode (§3) becomes
:math:`D_{ff} = M_{ff}\Phi\,\mathrm{diag}(2\xi\omega)\,\Phi^T M_{ff}` with the body's own fixed-frame modes
(K_ff Φ = M_ff Φ Ω², ΦᵀM_ffΦ = I), so it is exactly diagonal for normal modes.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from activemirror.errors import ConfigError

__all__ = ["FlexibleBody", "RigidBodyData", "body_from_component", "free_free_body", "attachment_body", "hybrid_body",
           "point_load",
           "modal_damping_matrix", "skew", "virtual_rows", "TRIAD_EPSILON_M"]

logger = logging.getLogger(__name__)

#: Half-size ε [m] of the six-node virtual triads of rigid markers (§2.3: ε = 0.01 m verified).
TRIAD_EPSILON_M = 0.01
_DENSE_LIMIT = 1500


def skew(v) -> np.ndarray:
    """Skew matrix S(v) with S(v) w = v × w; for (k, 3) input a (k, 3, 3) stack."""
    v = np.asarray(v, dtype=float)
    s = np.zeros(v.shape[:-1] + (3, 3))
    s[..., 0, 1], s[..., 0, 2], s[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    s[..., 1, 0], s[..., 2, 0], s[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return s


@dataclass(frozen=True)
class FlexibleBody:
    """One flexible body with everything ``ObjectFFRFreducedOrder`` needs (SI units).

    Attributes
    ----------
    name : str
    positions : (N, 3) float64
        Node coordinates in the body frame [m].
    basis : (6N, m) float64
        Ψ₆ without rigid-body motion: T1 T2 T3 R1 R2 R3 of every node per unit modal coordinate.
    mass_reduced, stiffness_reduced, damping_reduced : (m, m) float64
        Ψ₆ᵀM₆Ψ₆ [kg …], Ψ₆ᵀK₆Ψ₆ [N/m …] and the modal damping matrix [N·s/m …].
    total_mass : float
        [kg]
    chi_u : (3,) float64
        Centre of mass in the body frame [m].
    inertia_local : (3, 3) float64
        Inertia about the body-frame origin, rotary inertia included [kg·m²].
    m_phit_psi, m_xref_tilde_psi : (3, m) float64
        Φ₆ᵀM₆Ψ₆ [kg] and X₆ᵀM₆Ψ₆ [kg·m].
    lumped_mass : (3N,) float64
        Lumped translational masses for the quadratic terms [kg].
    origin : (3,) float64
        Body-frame origin in the global (basic) frame [m].
    rotation : (3, 3) float64
        Body-frame orientation in the global frame (columns = body axes).
    grid_ids : (N,) int64
        FE grid id of each node (−1 where unknown).
    """

    name: str
    positions: np.ndarray
    basis: np.ndarray
    mass_reduced: np.ndarray
    stiffness_reduced: np.ndarray
    damping_reduced: np.ndarray
    total_mass: float
    chi_u: np.ndarray
    inertia_local: np.ndarray
    m_phit_psi: np.ndarray
    m_xref_tilde_psi: np.ndarray
    lumped_mass: np.ndarray
    origin: np.ndarray
    rotation: np.ndarray
    grid_ids: np.ndarray

    def __post_init__(self):
        n, m = self.positions.shape[0], self.mass_reduced.shape[0]
        if self.basis.shape != (6 * n, m):
            raise ConfigError(f"body {self.name!r}: basis is {self.basis.shape}, expected (6N, m) = ({6 * n}, {m})")
        for what in ("stiffness_reduced", "damping_reduced"):
            if getattr(self, what).shape != (m, m):
                raise ConfigError(f"body {self.name!r}: {what} must be ({m}, {m})")

    @property
    def n_nodes(self) -> int:
        """Number of FE nodes N."""
        return int(self.positions.shape[0])

    @property
    def n_modes(self) -> int:
        """Number of modal coordinates m."""
        return int(self.mass_reduced.shape[0])

    def node_index(self, grid_id: int) -> int:
        """Local node index of FE grid ``grid_id``."""
        hit = np.flatnonzero(self.grid_ids == grid_id)
        if hit.size != 1:
            raise ConfigError(f"grid {grid_id} is not a node of body {self.name!r}")
        return int(hit[0])

    def translation_rows(self, nodes) -> np.ndarray:
        """(3k, m): Ψ₆ translation rows of the given nodes."""
        nodes = np.atleast_1d(np.asarray(nodes, dtype=np.int64))
        return self.basis[(6 * nodes[:, None] + np.arange(3)).ravel()]

    def rotation_rows(self, nodes) -> np.ndarray:
        """(3k, m): Ψ₆ rotation rows of the given nodes."""
        nodes = np.atleast_1d(np.asarray(nodes, dtype=np.int64))
        return self.basis[(6 * nodes[:, None] + np.arange(3, 6)).ravel()]

    def frequencies_hz(self) -> np.ndarray:
        """Eigenfrequencies of the body with its frame held (K_ff, M_ff) [Hz], ascending."""
        w2 = sla.eigh(self.stiffness_reduced, self.mass_reduced, eigvals_only=True)
        return np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)

    def with_modal_damping(self, zeta) -> FlexibleBody:
        """Copy with modal damping ratio ``zeta`` (scalar or (m,)) on the body's own modes [-]."""
        return replace(self, damping_reduced=modal_damping_matrix(self.mass_reduced, self.stiffness_reduced, zeta))

    def placed(self, origin, rotation=None) -> FlexibleBody:
        """Copy with another body-frame origin [m] and orientation in the global frame."""
        rot = np.eye(3) if rotation is None else np.asarray(rotation, float)
        return replace(self, origin=np.asarray(origin, float), rotation=rot)


@dataclass(frozen=True)
class RigidBodyData:
    """A rigid body (the bus) with FE mass properties.

    Attributes
    ----------
    name : str
    total_mass : float
        [kg]
    chi_u : (3,) float64
        Centre of mass in the body frame [m].
    inertia_local : (3, 3) float64
        Inertia about the body-frame origin [kg·m²].
    origin : (3,) float64
        Body-frame origin in the global frame [m].
    rotation : (3, 3) float64
    positions : (N, 3) float64
        Named points of the body in its frame (interface grids, sensor grids) [m].
    grid_ids : (N,) int64
    """

    name: str
    total_mass: float
    chi_u: np.ndarray
    inertia_local: np.ndarray
    origin: np.ndarray
    rotation: np.ndarray
    positions: np.ndarray
    grid_ids: np.ndarray

    @property
    def n_nodes(self) -> int:
        """Number of named points."""
        return int(self.positions.shape[0])

    @property
    def n_modes(self) -> int:
        """Zero: a rigid body has no modal coordinates."""
        return 0

    def node_index(self, grid_id: int) -> int:
        """Local index of the point of grid ``grid_id``."""
        hit = np.flatnonzero(self.grid_ids == grid_id)
        if hit.size != 1:
            raise ConfigError(f"grid {grid_id} is not a point of rigid body {self.name!r}")
        return int(hit[0])


def modal_damping_matrix(mass, stiffness, zeta) -> np.ndarray:
    r"""Damping matrix with ratio ξ on every mode of (K, M): :math:`M\Phi\,\mathrm{diag}(2\xi\omega)\,\Phi^TM`.

    Parameters
    ----------
    mass, stiffness : (m, m) ndarray
        Positive definite M; K ≥ 0.
    zeta : float or (m,) array_like
        Damping ratios [-] (study §3: 0.005 typical).
    """
    m = mass.shape[0]
    z = np.broadcast_to(np.asarray(zeta, dtype=float), (m,))
    if np.any(z < 0):
        raise ConfigError(f"modal damping ratios must be >= 0, got min {z.min()}")
    if m == 0 or not np.any(z):
        return np.zeros((m, m))
    w2, phi = sla.eigh(stiffness, mass)
    mp = mass @ phi
    return (mp * (2.0 * z * np.sqrt(np.maximum(w2, 0.0)))) @ mp.T


def _rigid_fields(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Φ₆ (6N×3), X₆ (6N×3) and x₆ (6N) of the recipe (notes §2.1)."""
    n = positions.shape[0]
    t = (np.arange(n)[:, None] * 6 + np.arange(3)).ravel()
    phi6 = np.zeros((6 * n, 3))
    phi6[t] = np.tile(np.eye(3), (n, 1))
    big_x = np.zeros((6 * n, 3))
    big_x[t] = skew(positions).reshape(-1, 3)
    big_x[t + 3] = np.tile(-np.eye(3), (n, 1))
    x6 = np.zeros(6 * n)
    x6[t] = positions.ravel()
    return phi6, big_x, x6


def _body(name, M6, basis, k_red, m_red, positions, origin, rotation, grid_ids, zeta) -> FlexibleBody:
    phi6, big_x, x6 = _rigid_fields(positions)
    mphi = np.asarray(M6 @ phi6)
    mtt = phi6.T @ mphi
    total = float(mtt[0, 0])
    n = positions.shape[0]
    t = (np.arange(n)[:, None] * 6 + np.arange(3)).ravel()
    lumped = mphi[t, np.tile(np.arange(3), n)]
    m_red = 0.5 * (m_red + m_red.T)
    k_red = 0.5 * (k_red + k_red.T)
    return FlexibleBody(
        name=name, positions=positions, basis=basis, mass_reduced=m_red, stiffness_reduced=k_red,
        damping_reduced=modal_damping_matrix(m_red, k_red, zeta), total_mass=total,
        chi_u=(phi6.T @ np.asarray(M6 @ x6)) / total, inertia_local=big_x.T @ np.asarray(M6 @ big_x),
        m_phit_psi=mphi.T @ basis, m_xref_tilde_psi=big_x.T @ np.asarray(M6 @ basis), lumped_mass=np.asarray(lumped),
        origin=np.asarray(origin, float), rotation=np.eye(3) if rotation is None else np.asarray(rotation, float),
        grid_ids=np.full(n, -1, dtype=np.int64) if grid_ids is None else np.asarray(grid_ids, dtype=np.int64),
    )


def free_free_body(name: str, K6, M6, positions, n_modes: int, *, origin=(0.0, 0.0, 0.0), rotation=None,
                   grid_ids=None, zeta: float = 0.0, rigid_tol: float = 1e-6) -> FlexibleBody:
    """Body with the first ``n_modes`` free-free elastic normal modes of its own 6-DOF K₆, M₆.

    Parameters
    ----------
    name : str
    K6, M6 : (6N, 6N) array or sparse
        Free-floating component matrices, rows T1 T2 T3 R1 R2 R3 node by node (body-frame axes).
    positions : (N, 3)
        Node coordinates in the body frame [m].
    n_modes : int
        Elastic modes kept (the six rigid-body modes are removed; the frame carries that motion).
    origin, rotation : body frame in the global frame [m], (3, 3)
    grid_ids : (N,) optional
    zeta : float
        Modal damping ratio [-].
    rigid_tol : float
        Eigenvalues below ``rigid_tol`` × the largest kept one count as rigid-body modes [-].

    Raises
    ------
    ConfigError
        If the body does not have exactly six rigid-body modes (it must float freely).
    """
    positions = np.asarray(positions, dtype=float)
    n6 = 6 * positions.shape[0]
    if K6.shape != (n6, n6) or M6.shape != (n6, n6):
        raise ConfigError(f"body {name!r}: K6 and M6 must be ({n6}, {n6}) for {positions.shape[0]} nodes")
    w2, basis = _free_free_modes(K6, M6, n_modes, name, rigid_tol)
    k_red = basis.T @ (K6 @ basis)
    m_red = basis.T @ (M6 @ basis)
    logger.debug("body %r: %d free-free modes, %.4g … %.4g Hz", name, n_modes, np.sqrt(w2[0]) / 2 / np.pi,
                 np.sqrt(w2[-1]) / 2 / np.pi)
    return _body(name, M6, basis, np.asarray(k_red), np.asarray(m_red), positions, origin, rotation, grid_ids, zeta)


def _free_free_modes(K6, M6, n_modes: int, name: str, rigid_tol: float) -> tuple[np.ndarray, np.ndarray]:
    n6 = K6.shape[0]
    want = n_modes + 6
    if n6 <= _DENSE_LIMIT:
        kd = K6.toarray() if sp.issparse(K6) else np.asarray(K6, float)
        md = M6.toarray() if sp.issparse(M6) else np.asarray(M6, float)
        w2, phi = sla.eigh(kd, md, subset_by_index=[0, min(want, n6) - 1])
    else:
        w2, phi = spla.eigsh(sp.csc_matrix(K6), k=want, M=sp.csc_matrix(M6), sigma=-1.0, which="LM")
        order = np.argsort(w2)
        w2, phi = w2[order], phi[:, order]
    n_rigid = int(np.sum(w2 < rigid_tol * abs(w2[-1])))
    if n_rigid != 6:
        raise ConfigError(f"body {name!r} has {n_rigid} rigid-body modes (eigenvalues {w2[:8]}); "
                          "a free-floating body needs exactly 6 (remove supports, check mechanisms)")
    return w2[6:want], phi[:, 6:want]


def _load_matrix(n6: int, loads) -> np.ndarray:
    """(n6, n_load): unit load columns from (node, DOF 0…5) or (node, 6-vector [force; moment])."""
    f = np.zeros((n6, len(loads)))
    for c, (node, what) in enumerate(loads):
        if np.ndim(what) == 0:
            f[6 * int(node) + int(what), c] = 1.0
        else:
            f[6 * int(node):6 * int(node) + 6, c] = what
    return f


def point_load(direction, offset) -> np.ndarray:
    """6-vector [F; d × F] at a node of a unit force along ``direction`` acting at ``offset`` d from it."""
    f = np.asarray(direction, float)
    return np.r_[f, np.cross(np.asarray(offset, float), f)]


def attachment_body(name: str, K6, M6, positions, load_dofs, n_modes: int, *, origin=(0.0, 0.0, 0.0),
                    rotation=None, grid_ids=None, zeta: float = 0.0, rigid_tol: float = 1e-6) -> FlexibleBody:
    r"""Body with free-free modes plus inertia-relief attachment modes of its interface loads.

    An interface reduction of the Craig–Bampton boundary: instead of six constraint modes per boundary grid,
    one static mode per load direction that a connector actually applies (e.g. only the axial direction at
    a spherical, axially soft actuator end). For unit loads F on ``load_dofs`` the attachment modes solve

    .. math:: K\psi = (I - MR(R^TMR)^{-1}R^T)F, \qquad R^TM\psi = 0

    (R: the six rigid-body fields), so the body's static response to any combination of these loads is
    exact. The basis [Φ_elastic, ψ] is then re-diagonalized, K_ff and M_ff becoming diagonal.

    Parameters
    ----------
    load_dofs : sequence of (int, int) or (int, (6,) array)
        Each interface load: (node index, DOF 0…5 = T1 T2 T3 R1 R2 R3 in the body frame) or (node index,
        6-vector [force; moment], e.g. :func:`point_load`).
    n_modes : int
        Free-free elastic normal modes kept in addition.
    Other parameters as :func:`free_free_body`.
    """
    positions = np.asarray(positions, dtype=float)
    n6 = 6 * positions.shape[0]
    K6, M6 = sp.csr_matrix(K6), sp.csr_matrix(M6)
    n_modes = min(n_modes, n6 - 6)
    _, phi = _free_free_modes(K6, M6, n_modes, name, rigid_tol) if n_modes else (None, np.zeros((n6, 0)))
    phi6, big_x, _ = _rigid_fields(positions)
    rigid = np.hstack([phi6, -big_x])
    mr = np.asarray(M6 @ rigid)
    f = _load_matrix(n6, load_dofs)
    f -= mr @ np.linalg.solve(rigid.T @ mr, rigid.T @ f)
    aug = sp.bmat([[K6, sp.csr_matrix(mr)], [sp.csr_matrix(mr.T), None]]).tocsc()
    psi = spla.splu(aug).solve(np.vstack([f, np.zeros((6, f.shape[1]))]))[:n6]
    psi -= phi @ (phi.T @ np.asarray(M6 @ psi))         # residual part (φ mass-normalised)
    psi /= np.sqrt(np.einsum("ij,ij->j", psi, np.asarray(M6 @ psi)))[None, :]
    basis = np.hstack([phi, psi])
    mb = basis.T @ (M6 @ basis)
    s_m, v_m = np.linalg.eigh(0.5 * (mb + mb.T))
    independent = s_m > 1e-10 * s_m.max()          # drop linearly dependent attachment modes
    basis = basis @ (v_m[:, independent] / np.sqrt(s_m[independent]))
    kb = basis.T @ (K6 @ basis)
    w2, q = np.linalg.eigh(0.5 * (kb + kb.T))
    keep = w2 > 1e-12 * w2.max()                   # the basis is M-orthogonal to the rigid-body fields
    basis = basis @ q[:, keep]
    logger.debug("body %r: %d free-free + %d attachment modes -> %d coordinates", name, phi.shape[1], f.shape[1],
                 basis.shape[1])
    return _body(name, M6, basis, np.asarray(basis.T @ (K6 @ basis)), np.asarray(basis.T @ (M6 @ basis)), positions,
                 origin, rotation, grid_ids, zeta)


def hybrid_body(name: str, K6, M6, positions, joint_nodes, load_dofs, n_modes: int, *, origin=(0.0, 0.0, 0.0),
                rotation=None, grid_ids=None, zeta: float = 0.0) -> FlexibleBody:
    r"""Craig–Bampton body fixed at its joint grids, with attachment modes for its actuator loads.

    The interface reduction for a back-plane: its stiff joints (hinges, interfaces) keep the six
    constraint modes per joint grid of a Craig–Bampton model, :math:`\Psi_{ib} = -K_{ii}^{-1}K_{ib}`, with
    ``n_modes`` fixed-interface modes :math:`K_{ii}\Phi = M_{ii}\Phi\Omega^2`; its many actuator grids are
    *not* boundary but get one attachment mode per load direction, :math:`\psi = K_{ii}^{-1}f` (residual to Φ),
    which keeps the statics under those loads exact. The six constraint modes of the first joint grid are
    left out: the FFRF frame is attached to that grid. Without joint grids this is :func:`attachment_body`.

    Parameters
    ----------
    joint_nodes : sequence of int
        Node indices of the joint (boundary) grids.
    load_dofs : sequence of (int, int) or (int, (6,) array)
        Actuator loads on non-joint nodes, as in :func:`attachment_body`.
    n_modes : int
        Fixed-interface modes kept.
    """
    joint_nodes = [int(j) for j in joint_nodes]
    if not joint_nodes:
        return attachment_body(name, K6, M6, positions, load_dofs, n_modes, origin=origin, rotation=rotation,
                               grid_ids=grid_ids, zeta=zeta)
    positions = np.asarray(positions, dtype=float)
    n6 = 6 * positions.shape[0]
    K6, M6 = sp.csr_matrix(K6), sp.csr_matrix(M6)
    b = np.array([6 * j + k for j in joint_nodes for k in range(6)])
    i = np.setdiff1d(np.arange(n6), b)
    kii = K6[i][:, i].tocsc()
    mii = M6[i][:, i].tocsc()
    lu = spla.splu(kii)
    basis = np.zeros((n6, 0))
    cols = []
    psi_b = -lu.solve(K6[i][:, b].toarray())
    cb = np.zeros((n6, b.size))
    cb[b, np.arange(b.size)] = 1.0
    cb[i] = psi_b
    cols.append(cb[:, 6:])                          # frame attached to the first joint grid
    phi = np.zeros((i.size, 0))
    if n_modes:
        k = min(n_modes, i.size - 2)
        if i.size <= _DENSE_LIMIT:
            w2, phi = sla.eigh(kii.toarray(), mii.toarray(), subset_by_index=[0, k - 1])
        else:
            w2, phi = spla.eigsh(kii, k=k, M=mii, sigma=0.0, which="LM")
        full = np.zeros((n6, phi.shape[1]))
        full[i] = phi
        cols.append(full)
    if len(load_dofs):
        f = _load_matrix(n6, load_dofs)[i]
        psi = lu.solve(f)
        psi -= phi @ (phi.T @ (mii @ psi))
        psi /= np.sqrt(np.einsum("ij,ij->j", psi, mii @ psi))[None, :]
        full = np.zeros((n6, f.shape[1]))
        full[i] = psi
        cols.append(full)
    basis = np.hstack(cols)
    mb = basis.T @ (M6 @ basis)
    s_m, v_m = np.linalg.eigh(0.5 * (mb + mb.T))
    independent = s_m > 1e-12 * s_m.max()
    basis = basis @ (v_m[:, independent] / np.sqrt(s_m[independent]))
    kb = basis.T @ (K6 @ basis)
    _, q = np.linalg.eigh(0.5 * (kb + kb.T))
    basis = basis @ q
    return _body(name, M6, basis, np.asarray(basis.T @ (K6 @ basis)), np.asarray(basis.T @ (M6 @ basis)), positions,
                 origin, rotation, grid_ids, zeta)


def body_from_component(component, *, zeta: float = 0.0) -> FlexibleBody:
    """Body from a Craig–Bampton :class:`~activemirror.fem_import.reduction.ComponentModel`.

    The component's FFRF columns (all but the frame grid's six constraint modes) form the basis; its exact
    inertia terms are used as they are. The body frame is the component's origin with basic-frame axes.
    """
    cols = component.ffrf_columns
    basis = component.basis[:, cols]
    m_red = component.mass[np.ix_(cols, cols)]
    k_red = component.stiffness[np.ix_(cols, cols)]
    n = component.grid_ids.size
    return FlexibleBody(
        name=component.name, positions=np.asarray(component.positions, float), basis=basis,
        mass_reduced=0.5 * (m_red + m_red.T), stiffness_reduced=0.5 * (k_red + k_red.T),
        damping_reduced=modal_damping_matrix(m_red, k_red, zeta), total_mass=float(component.total_mass),
        chi_u=np.asarray(component.chi_u, float), inertia_local=np.asarray(component.inertia_local, float),
        m_phit_psi=np.asarray(component.m_phit_psi, float), m_xref_tilde_psi=np.asarray(component.m_xref_tilde_psi, float),
        lumped_mass=np.asarray(component.lumped_mass, float).reshape(3 * n),
        origin=np.asarray(component.origin, float), rotation=np.eye(3),
        grid_ids=np.asarray(component.grid_ids, dtype=np.int64),
    )


def virtual_rows(body: FlexibleBody, node: int, offsets) -> np.ndarray:
    r"""Mode rows of massless points rigidly attached to ``node`` at body-frame ``offsets`` (k, 3) [m].

    Returns (3k, m): :math:`\Psi' = \Psi_{6,t} - S(d)\,\Psi_{6,r}` per offset d (notes §2.3).
    """
    d = np.atleast_2d(np.asarray(offsets, float))
    pt = body.translation_rows([node])
    pr = body.rotation_rows([node])
    return np.concatenate([pt - skew(di) @ pr for di in d], axis=0)


def triad_offsets(epsilon: float = TRIAD_EPSILON_M) -> np.ndarray:
    """(6, 3): the symmetric triad ±ε along x, y, z of a single-node rigid marker (notes §2.3)."""
    e = np.eye(3) * epsilon
    return np.concatenate([e, -e])
