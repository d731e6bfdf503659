r"""Flexible floating-frame-of-reference bodies from 6-DOF finite-element data (``docs/design/exudyn.md`` §2).

Exudyn's ``ObjectFFRFreducedOrder`` knows three translations per mesh node; a shell or beam model has six.
The mode basis Ψ₆ (6N × m, rows T1 T2 T3 R1 R2 R3 node by node) gives the exact reduced matrices
:math:`M_{ff} = \Psi_6^T M_6 \Psi_6`, :math:`K_{ff} = \Psi_6^T K_6 \Psi_6` and the exact rigid and linear
inertia terms :math:`m = \Phi_6^T M_6 \Phi_6`, :math:`\chi = \Phi_6^T M_6 x_6 / m`, :math:`J = X_6^T M_6 X_6`,
:math:`\Phi_6^T M_6 \Psi_6`, :math:`X_6^T M_6 \Psi_6` (Φ₆ the identity on translation rows, X₆ = [S(x_i); −I],
x₆ the node coordinates). Only the four quadratic-in-deformation terms come from lumped translational
masses. The translation rows of Ψ₆ are Exudyn's ``modeBasis``.

Rotations and offsets come through massless *virtual nodes* (§2.3): a point x_j + d rigidly attached to
node j moves with the rows :math:`\Psi' = \Psi_{6,t,j} - S(d)\,\Psi_{6,r,j}`.

Sources of a body: :func:`body_from_component` (a Craig–Bampton
:class:`~activemirror.fem_import.reduction.ComponentModel`) and the bases of :mod:`.bases`. Modal damping ξ
per mode (§3) becomes :math:`D_{ff} = M_{ff}\Phi\,\mathrm{diag}(2\xi\omega)\,\Phi^T M_{ff}` with the body's own
fixed-frame modes. Also here: the rotation of a body frame from its coordinates (:func:`frame_rotation`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla

from activemirror.errors import ConfigError

__all__ = ["FlexibleBody", "RigidBodyData", "body_from_component", "modal_damping_matrix", "skew", "virtual_rows",
           "triad_offsets", "TRIAD_EPSILON_M", "frame_rotation", "rotation_from_euler_parameters"]

logger = logging.getLogger(__name__)

#: Half-size ε [m] of the six-node virtual triads of rigid markers (§2.3: ε = 0.01 m verified).
TRIAD_EPSILON_M = 0.01
_DENSE_LIMIT = 1500


def rotation_from_euler_parameters(ep: np.ndarray) -> np.ndarray:
    """Rotation matrix of unit Euler parameters (e0, e1, e2, e3) (normalised here)."""
    e0, e1, e2, e3 = np.asarray(ep, float).tolist()        # Python floats: called per control sample
    n = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
    e0, e1, e2, e3 = e0 / n, e1 / n, e2 / n, e3 / n
    return np.array([
        [e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3, 2 * (e1 * e2 - e0 * e3), 2 * (e1 * e3 + e0 * e2)],
        [2 * (e1 * e2 + e0 * e3), e0 * e0 - e1 * e1 + e2 * e2 - e3 * e3, 2 * (e2 * e3 - e0 * e1)],
        [2 * (e1 * e3 - e0 * e2), 2 * (e2 * e3 + e0 * e1), e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3],
    ])


def frame_rotation(p: np.ndarray) -> np.ndarray:
    """Rotation matrix of a body frame from its rotation coordinates: Euler parameters (4 values) or
    Tait–Bryan xyz angles (3 values, A = AxAyAz)."""
    if p.size == 4:
        return rotation_from_euler_parameters(p)
    cx, cy, cz = np.cos(p)
    sx, sy, sz = np.sin(p)
    ax = np.array([[1.0, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ay = np.array([[cy, 0, sy], [0, 1.0, 0], [-sy, 0, cy]])
    az = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1.0]])
    return ax @ ay @ az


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
    """Φ₆ (6N×3), X₆ (6N×3) and x₆ (6N) of the recipe (``docs/design/exudyn.md`` §2.1)."""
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


def _centre_of_mass(m_phi: np.ndarray, big_x: np.ndarray, total: float) -> np.ndarray:
    """χ [m] from (M₆Φ₆)ᵀX₆ = m S(χ), exact also when M₆ couples translations and rotations (offset masses)."""
    s = m_phi.T @ big_x
    s = 0.5 * (s - s.T)
    return np.array([s[2, 1], s[0, 2], s[1, 0]]) / total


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
        chi_u=_centre_of_mass(mphi, big_x, total), inertia_local=big_x.T @ np.asarray(M6 @ big_x),
        m_phit_psi=mphi.T @ basis, m_xref_tilde_psi=big_x.T @ np.asarray(M6 @ basis), lumped_mass=np.asarray(lumped),
        origin=np.asarray(origin, float), rotation=np.eye(3) if rotation is None else np.asarray(rotation, float),
        grid_ids=np.full(n, -1, dtype=np.int64) if grid_ids is None else np.asarray(grid_ids, dtype=np.int64),
    )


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

    Returns (3k, m): :math:`\Psi' = \Psi_{6,t} - S(d)\,\Psi_{6,r}` per offset d (``docs/design/exudyn.md`` §2.3).
    """
    d = np.atleast_2d(np.asarray(offsets, float))
    pt = body.translation_rows([node])
    pr = body.rotation_rows([node])
    return np.concatenate([pt - skew(di) @ pr for di in d], axis=0)


def triad_offsets(epsilon: float = TRIAD_EPSILON_M) -> np.ndarray:
    """(6, 3): the symmetric triad ±ε along x, y, z of a single-node rigid marker (``docs/design/exudyn.md`` §2.3)."""
    e = np.eye(3) * epsilon
    return np.concatenate([e, -e])
