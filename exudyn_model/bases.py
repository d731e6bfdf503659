r"""Mode bases of flexible bodies from a component's own 6-DOF K₆, M₆ (interface reduction).

* :func:`free_free_body` — the first free-free elastic normal modes (``docs/design/exudyn.md`` §3);
* :func:`attachment_body` — free-free modes plus inertia-relief attachment modes of the connector loads;
* :func:`hybrid_body` — Craig–Bampton at the joint grids plus attachment modes of the actuator loads: the
  interface reduction of a Craig–Bampton boundary that holds many actuator grids.

All return a :class:`~.bodies.FlexibleBody` with the exact reduced matrices and inertia terms of §2.1.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from activemirror.errors import ConfigError
from activemirror.exudyn_model.bodies import _DENSE_LIMIT, FlexibleBody, _body, _rigid_fields

__all__ = ["free_free_body", "attachment_body", "hybrid_body", "point_load"]

logger = logging.getLogger(__name__)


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
        # inverted pencil M φ = μ (K + σM) φ, μ = 1/(ω² + σ): K + σM is definite where M is only
        # semi-definite (massless RBE2-dependent grids, whose DOFs then carry no mode: μ = 0)
        sigma = _pencil_shift(kd, md)
        mu, phi = sla.eigh(md, kd + sigma * md, subset_by_index=[n6 - min(want, n6), n6 - 1])
        w2, phi = 1.0 / mu[::-1] - sigma, phi[:, ::-1]
        phi = phi / np.sqrt(np.einsum("ij,ij->j", phi, md @ phi))[None, :]
    else:
        w2, phi = spla.eigsh(sp.csc_matrix(K6), k=want, M=sp.csc_matrix(M6), sigma=-1.0, which="LM")
        order = np.argsort(w2)
        w2, phi = w2[order], phi[:, order]
    n_rigid = int(np.sum(w2 < rigid_tol * abs(w2[-1])))
    if n_rigid != 6:
        raise ConfigError(f"body {name!r} has {n_rigid} rigid-body modes (eigenvalues {w2[:8]}); "
                          "a free-floating body needs exactly 6 (remove supports, check mechanisms)")
    return w2[6:want], phi[:, 6:want]


def _pencil_shift(k: np.ndarray, m: np.ndarray) -> float:
    """Shift σ [s⁻²] of the inverted pencil, of the order of the lowest elastic ω² (scale of diag K / diag M)."""
    dm = np.diag(m)
    ratio = np.diag(k)[dm > 0] / dm[dm > 0]
    return float(1e-6 * np.median(ratio)) if ratio.size else 1.0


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
        if i.size <= _DENSE_LIMIT:   # inverted pencil M φ = μ K φ: M may be semi-definite (massless grids)
            md = mii.toarray()
            mu, phi = sla.eigh(md, kii.toarray(), subset_by_index=[i.size - k, i.size - 1])
            w2, phi = 1.0 / mu[::-1], phi[:, ::-1]
            phi = phi / np.sqrt(np.einsum("ij,ij->j", phi, md @ phi))[None, :]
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
