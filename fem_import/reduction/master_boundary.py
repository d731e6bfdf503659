r"""Craig–Bampton model of a one-body structure: the Guyan masters as its boundary.

A user's Nastran model often is one component (no connectors between bodies), so
:func:`~activemirror.fem_import.reduction.craig_bampton.split_components` finds no interface. The interface of
such a body is where the model is loaded and read: the Guyan masters of study §5
(:func:`~activemirror.fem_import.reduction.guyan.master_set`: the actuator DOFs along each actuator axis, the
bus rotations, the line-of-sight grids, plus one DOF per mechanism of the slaves). With the masters d as the
boundary and the slaves s as the interior, the Craig–Bampton basis is

.. math:: \Psi = \begin{bmatrix}I & 0\\ -K_{ss}^{-1}K_{sd} & \Phi_s\end{bmatrix}, \qquad
          K_{ss}\Phi_s = M_{ss}\Phi_s\Lambda_s \ (\text{up to a cutoff}),

i.e. the Guyan condensation T of eq. (44)–(45) plus the fixed-interface modes that Guyan leaves out; the
reduced matrices are ΨᵀKΨ and ΨᵀMΨ. Since the actuator force pairs act on masters only, the static
flexibility at the actuators is exact (K̄⁻¹), and the frequencies are Rayleigh–Ritz upper bounds of the full
model's that fall monotonically as the cutoff rises (nested bases).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from activemirror.fem_import.reduction.craig_bampton import AssembledModel, fixed_interface_modes
from activemirror.fem_import.reduction.guyan import MasterSelection, MasterSet, guyan_reduce, master_set
from activemirror.fem_import.reduction.matrices import FEMatrices

__all__ = ["master_boundary_model"]

logger = logging.getLogger(__name__)


def master_boundary_model(fe, matrices: FEMatrices, *, cutoff_hz: float, masters: MasterSelection | None = None,
                          bus_grid: int | None = None,
                          los_grids: Sequence[int] | None = None) -> tuple[AssembledModel, MasterSet, np.ndarray]:
    """The one-body Craig–Bampton model with the Guyan masters as boundary (module docstring).

    Parameters
    ----------
    fe : FEModel
        Geometry and actuator map.
    matrices : FEMatrices
        K and M of the whole structure (one body).
    cutoff_hz : float
        Keep the fixed-interface modes (masters held) up to this frequency [Hz].
    masters : MasterSelection, optional
        The boundary; default :class:`MasterSelection()`, the Guyan model's masters.
    bus_grid, los_grids : optional
        As in :func:`~activemirror.fem_import.reduction.guyan.guyan_model`.

    Returns
    -------
    model : AssembledModel
        One body: coordinates = the masters, then the fixed-interface modal coordinates.
    masters : MasterSet
    fixed_interface_hz : (n_f,) float64
        Frequencies of the fixed-interface modes kept [Hz].
    """
    selection = MasterSelection() if masters is None else masters
    ms = master_set(fe, matrices, selection, bus_grid=bus_grid, los_grids=los_grids)
    _, _, T = guyan_reduce(ms.K, ms.M, ms.rows, mechanism_tol=selection.mechanism_tol, labels=ms.labels)
    slaves = np.setdiff1d(np.arange(ms.K.shape[0]), ms.rows)
    w2, phi = fixed_interface_modes(ms.K[slaves][:, slaves], ms.M[slaves][:, slaves], cutoff_hz, None)
    basis = np.zeros((ms.K.shape[0], ms.rows.size + w2.size))
    basis[:, :ms.rows.size] = T
    basis[slaves, ms.rows.size:] = phi
    k_red, m_red = basis.T @ (ms.K @ basis), basis.T @ (ms.M @ basis)
    # rigid motion: the masters at their rigid values, the modal coordinates zero (T carries it exactly)
    rigid = np.vstack([ms.rigid[ms.rows], np.zeros((w2.size, ms.rigid.shape[1]))])
    logger.info("one-body Craig-Bampton model of %r: %d boundary masters + %d fixed-interface modes up to %g Hz",
                fe.name, ms.rows.size, w2.size, cutoff_hz)
    model = AssembledModel(K=sp.csr_matrix(0.5 * (k_red + k_red.T)), M=sp.csr_matrix(0.5 * (m_red + m_red.T)),
                           actuator_map=np.asarray(ms.actuator_map @ basis), rigid_modes=rigid,
                           n_per_component=(basis.shape[1],))
    return model, ms, np.sqrt(w2) / (2 * np.pi)
