r"""Craig–Bampton component models for the Exudyn FFRF bodies, and their assembly.

Splitting the global matrices (:func:`split_components`). Every grid belongs to one component
(:attr:`FEModel.grid_component`); stiffness between grids of different components comes from two-node
connectors (actuator springs, hinges, interface bushes). For each such pair of grids i, j the coupling block
K_ij is in the global K, and the connector's own diagonal block follows from rigid-body equilibrium of the
element, :math:`K^e_{ii}G_i + K_{ij}G_j = 0` with :math:`G = [[I, -S(x)], [0, I]]`:

.. math:: K^e_{ii} = -K_{ij}\,G_jG_i^{-1} = -K_{ij}\begin{bmatrix}I & S(x_i - x_j)\\0 & I\end{bmatrix}.

This holds for every rigid-body-invariant two-node element (CBUSH, CBAR, CROD, coincident CELAS) and is
checked on the rigid-body fields (else :class:`NastranImportError`); mass may not couple components.

Reduction (:func:`craig_bampton_reduce`): boundary b = all six DOFs of every grid touched by a connector,
interior i; with :math:`\Psi_{ib} = -K_{ii}^{-1}K_{ib}` and fixed-interface modes
:math:`K_{ii}\Phi = M_{ii}\Phi\Lambda` up to a cutoff, :math:`\Psi = \begin{bmatrix}I & 0\\ \Psi_{ib} & \Phi\end{bmatrix}`
and the reduced matrices are ΨᵀKΨ, ΨᵀMΨ. Exudyn's ``ObjectFFRFreducedOrder`` (:func:`component_models`) leaves
the constraint modes of one frame grid out of its basis (``docs/design/fem_import.md``, "Craig–Bampton
bodies"). Preparing a deck's matrices for the split: :mod:`activemirror.fem_import.reduction.component_prep`.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import h5py
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from activemirror.errors import ConfigError, ModelFileError, NastranImportError
from activemirror.fem_import.reduction.linalg import free_rigid_modes
from activemirror.fem_import.reduction.matrices import (
    FEMatrices,
    actuator_output_map,
    cd_blocks,
    rigid_body_modes,
    skew,
    spoints_to_grid_dofs,
)

__all__ = ["ComponentSplit", "ComponentModel", "AssembledModel", "split_components", "craig_bampton_reduce",
           "basic_expansion", "frame_columns", "dense_modes",
           "component_models", "assemble_components", "save_components", "load_components", "with_rigid_dependents",
           "centre_of_mass", "fixed_interface_modes", "support_hz", "HELD_HZ"]

logger = logging.getLogger(__name__)

_DENSE_LIMIT = 400
#: Largest assembly whose modes are computed densely (all of them).
_DENSE_ASSEMBLY = 3000
_FORMAT = "activemirror.ComponentModels"
#: A component whose rigid-body translations reach this frequency on its own (K, M) is held by supports [Hz].
HELD_HZ = 0.1


@dataclass(frozen=True)
class ComponentSplit:
    """The global matrices split into components and connectors.

    Attributes
    ----------
    matrices : FEMatrices
        The global set the split refers to.
    names : tuple of str
    rows : tuple of (n_c,) int64
        Global DOF rows of each component.
    stiffness, mass : tuple of scipy.sparse.csr_matrix
        Component K (connector contributions removed) and M, in ``rows`` order.
    boundary : tuple of (n_b,) int64
        Local indices (into ``rows``) of each component's boundary DOFs.
    connector : scipy.sparse.csr_matrix
        Global K of the connectors alone.
    held : tuple of bool
        Whether each component is held by supports (:func:`support_hz` above :data:`HELD_HZ`: SPC'd DOFs or
        springs to ground next to its grids); empty: none is.
    """

    matrices: FEMatrices
    names: tuple[str, ...]
    rows: tuple[np.ndarray, ...]
    stiffness: tuple[sp.csr_matrix, ...]
    mass: tuple[sp.csr_matrix, ...]
    boundary: tuple[np.ndarray, ...]
    connector: sp.csr_matrix
    held: tuple[bool, ...] = ()

    def is_held(self, c: int) -> bool:
        """Whether component ``c`` is held by supports."""
        return bool(self.held[c]) if self.held else False


@dataclass(frozen=True)
class ComponentModel:
    """One Craig–Bampton body with the data Exudyn's ``ObjectFFRFreducedOrder`` needs.

    Attributes
    ----------
    name : str
    grid_ids : (N,) int64
        The grids of the matrix set in ascending order, then any RBE2-dependent grids (massless nodes,
        :func:`with_rigid_dependents`).
    positions : (N, 3) float64
        Node coordinates in the body frame [m] (basic minus ``origin``).
    origin : (3,) float64
        Body-frame origin in basic [m].
    boundary_dofs : (n_b, 2) int64
        ``(grid, component)`` of the boundary coordinates (the first n_b of q).
    fixed_interface_hz : (n_f,) float64
        Frequencies of the fixed-interface modes kept [Hz].
    basis : (6N, n_b + n_f) float64
        Ψ₆: every node's T1 T2 T3 R1 R2 R3 per unit q (rows node by node).
    stiffness : (n_q, n_q) float64
        ΨᵀKΨ [N/m …].
    mass : (n_q, n_q) float64
        ΨᵀMΨ [kg …].
    frame_grid : int
        Boundary grid the FFRF frame is attached to; −1 for a component held by supports (its frame does not
        move, every column is a mode).
    ffrf_columns : (n_q − 6,) int64
        Columns of q forming the FFRF mode basis (all but the frame grid's six; all of them when held).
    total_mass : float
        [kg]
    chi_u : (3,) float64
        Centre of mass in the body frame [m].
    inertia_local : (3, 3) float64
        Inertia about the body-frame origin incl. rotary inertia [kg·m²].
    m_phit_psi, m_xref_tilde_psi : (3, n_q − 6) float64
        Φ₆ᵀM₆Ψ₆ and X₆ᵀM₆Ψ₆ on the FFRF basis.
    lumped_mass : (3N,) float64
        Lumped translational masses (exudyn.md §2.1 step 1) [kg].
    """

    name: str
    grid_ids: np.ndarray
    positions: np.ndarray
    origin: np.ndarray
    boundary_dofs: np.ndarray
    fixed_interface_hz: np.ndarray
    basis: np.ndarray
    stiffness: np.ndarray
    mass: np.ndarray
    frame_grid: int
    ffrf_columns: np.ndarray
    total_mass: float
    chi_u: np.ndarray
    inertia_local: np.ndarray
    m_phit_psi: np.ndarray
    m_xref_tilde_psi: np.ndarray
    lumped_mass: np.ndarray

    @property
    def n_coordinates(self) -> int:
        """Craig–Bampton coordinates (boundary DOFs + fixed-interface modes)."""
        return int(self.stiffness.shape[0])

    @property
    def mode_basis_translational(self) -> np.ndarray:
        """(3N, n_q − 6): translation rows of the FFRF basis, Exudyn's ``modeBasis`` ([ux0, uy0, uz0, ux1 …])."""
        t = (np.arange(self.grid_ids.size)[:, None] * 6 + np.arange(3)).ravel()
        return self.basis[np.ix_(t, self.ffrf_columns)]

    @property
    def mode_basis_rotational(self) -> np.ndarray:
        """(3N, n_q − 6): rotation rows of the FFRF basis (for Exudyn virtual nodes, exudyn.md §2.3)."""
        r = (np.arange(self.grid_ids.size)[:, None] * 6 + np.arange(3, 6)).ravel()
        return self.basis[np.ix_(r, self.ffrf_columns)]

    @property
    def mass_matrix_reduced(self) -> np.ndarray:
        """Ψ₆ᵀM₆Ψ₆ on the FFRF basis."""
        return self.mass[np.ix_(self.ffrf_columns, self.ffrf_columns)]

    @property
    def stiffness_matrix_reduced(self) -> np.ndarray:
        """Ψ₆ᵀK₆Ψ₆ on the FFRF basis."""
        return self.stiffness[np.ix_(self.ffrf_columns, self.ffrf_columns)]


@dataclass(frozen=True)
class AssembledModel:
    """Components and connectors assembled on the Craig–Bampton coordinates.

    Attributes
    ----------
    K, M : (n, n) scipy.sparse.csr_matrix
        Block-diagonal component matrices plus the connector stiffness.
    actuator_map : (n_a, n) float64
        Actuator displacements per coordinate.
    rigid_modes : (n, k) float64
    n_per_component : tuple of int
    """

    K: sp.csr_matrix
    M: sp.csr_matrix
    actuator_map: np.ndarray
    rigid_modes: np.ndarray
    n_per_component: tuple[int, ...]

    @property
    def size(self) -> int:
        """Number of coordinates."""
        return int(self.K.shape[0])

    def modes(self, max_hz: float | None = None, n_modes: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """ω² (ascending) and mass-normalised modes: all of them (dense) up to :data:`_DENSE_ASSEMBLY` coordinates
        (twice that when modes up to ``max_hz`` are asked for: Lanczos would need most of them anyway), else the
        lowest ones by shift-invert Lanczos until ``max_hz`` is passed or ``n_modes`` are found."""
        if self.size <= _DENSE_ASSEMBLY or (max_hz is not None and n_modes is None
                                            and self.size <= 2 * _DENSE_ASSEMBLY):
            return dense_modes(self.K.toarray(), self.M.toarray())
        limit = np.inf if max_hz is None else (2 * np.pi * max_hz) ** 2
        k = min(n_modes or 60, self.size - 2)
        while True:
            w2, phi = spla.eigsh(self.K.tocsc(), k=k, M=self.M.tocsc(), sigma=-1.0, which="LM")
            if n_modes is not None or w2.max() > limit or k >= self.size - 2:
                break
            k = min(2 * k, self.size - 2)
        order = np.argsort(w2)
        return w2[order], phi[:, order]

    def eigenvalues(self, n_modes: int = 70) -> np.ndarray:
        """ω² [rad²/s²], ascending: all of them, or the lowest ``n_modes`` of a large assembly."""
        return self.modes(n_modes=n_modes)[0]

    def static_response(self) -> np.ndarray:
        """Actuator flexibility [m/N] of the assembly (mean axes; rigid modes held by RᵀMx = 0)."""
        U = self.actuator_map
        k = self.rigid_modes.shape[1]
        mr = sp.csr_matrix(self.M @ self.rigid_modes)
        big = sp.bmat([[self.K, mr], [mr.T, None]], format="csc") if k else self.K.tocsc()
        rhs = np.vstack([U.T, np.zeros((k, U.shape[0]))])
        return U @ spla.splu(big).solve(rhs)[: self.size]

    def frequency_response(self, frequencies_hz, damping: float = 0.005, actuators=None) -> np.ndarray:
        """Actuator FRF (n_f, n_a', n_a') [m/N]: modes up to twice the highest frequency with modal damping ξ, plus
        the static residual of the others (exact static limit, as eq. (26))."""
        f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
        w2, phi = self.modes(max_hz=2.0 * f.max())
        sel = slice(None) if actuators is None else np.asarray(actuators)
        # the rigid-body modes (the lowest ones; no relative actuator motion) and the modes above twice the
        # highest frequency leave the sum; the latter stay in the static residual
        n_rigid = self.rigid_modes.shape[1]
        keep = (np.arange(w2.size) >= n_rigid) & (w2 <= (2.0 * np.pi * 2.0 * f.max()) ** 2)
        w2, phi = np.maximum(w2[keep], 0.0), phi[:, keep]
        x = self.actuator_map[sel] @ phi
        residual = self.static_response()[np.ix_(np.arange(self.actuator_map.shape[0])[sel],
                                                 np.arange(self.actuator_map.shape[0])[sel])]
        residual = residual - (x / w2) @ x.T
        w = 2.0 * np.pi * f[:, None]
        h = np.einsum("am,fm,bm->fab", x, 1.0 / (w2 - w**2 + 2j * damping * np.sqrt(w2) * w), x)
        return h + residual


def support_hz(kc, mc, translations) -> float:
    """Highest frequency [Hz] of the rigid translations ``translations`` (n, 3) of a component on its own
    (K, M): about 0 for a free component (its K annihilates them exactly, whatever AUTOSPC did to its
    rotations), of the order of its elastic modes for one held by SPCs or springs to ground."""
    r = np.asarray(translations, float)
    e = r.T @ np.asarray(sp.csr_matrix(kc) @ r)
    mr = r.T @ np.asarray(sp.csr_matrix(mc) @ r)
    if not np.all(np.diag(mr) > 0):
        return 0.0
    w2 = sla.eigh(0.5 * (e + e.T), 0.5 * (mr + mr.T), eigvals_only=True)
    return float(np.sqrt(max(w2.max(), 0.0)) / (2 * np.pi))


def _component_rows(fe, matrices: FEMatrices) -> tuple[np.ndarray, tuple[str, ...]]:
    if np.any(matrices.dofs[:, 1] == 0):
        raise NastranImportError("Craig-Bampton split: the matrix set holds actuator SPOINTs with stiffness; "
                                 "export the G-set (the SPOINT MPCs not applied) or the set with the SPOINTs "
                                 "dependent, so that every DOF belongs to a grid")
    try:
        gi = fe.grid_index(matrices.dofs[:, 0])
    except KeyError as err:
        raise NastranImportError(f"Craig-Bampton split: the matrix set names points that are not grids of model "
                                 f"{fe.name!r}: {err.args[0]}") from err
    comp = fe.grid_component[gi]
    if np.any(comp < 0):
        bad = np.unique(matrices.dofs[comp < 0, 0])[:8].tolist()
        raise NastranImportError(f"Craig-Bampton split: grids {bad} belong to no component; list them under 'grids' "
                                 "of their body, or condense those only connectors use "
                                 "(component_prep.prepare_user_components)")
    return comp, fe.component_names


def _grid_block_rows(dofs: np.ndarray, grid: int, lookup: dict) -> np.ndarray:
    """Rows of the grid's six DOFs, −1 for a DOF not in the set (SPC'd/AUTOSPC'd: zero displacement, and being
    singular it carries no connector stiffness either, so treating it as zero is exact)."""
    return np.array([lookup.get((grid, c), -1) for c in range(1, 7)])


def split_components(fe, matrices: FEMatrices, *, check_tol: float = 1e-8, zero_tol: float = 1e-12) -> ComponentSplit:
    """Split global K and M into component matrices and two-node connectors (see the module notes).

    Boundary DOFs of a component are the DOFs a connector acts on (terms of a connector element below
    ``zero_tol`` × its largest are round-off and dropped), so a pinned attachment contributes its translations
    only.

    Raises
    ------
    NastranImportError
        If mass couples components, a connector grid lacks DOFs, or a component stiffness does not
        annihilate the rigid-body fields (a connector that is not a rigid-body-invariant two-node element).
    """
    mats = spoints_to_grid_dofs(matrices.without_null_dofs(), fe.actuators, fe.grid_ids, fe.grid_cd_rotation)
    comp, names = _component_rows(fe, mats)
    K, M = mats.stiffness.tocoo(), mats.mass.tocoo()
    coupled = (comp[M.row] != comp[M.col]) & (M.data != 0.0)
    if np.any(coupled):
        g = sorted({(int(mats.dofs[r, 0]), int(mats.dofs[c, 0])) for r, c in zip(M.row[coupled], M.col[coupled],
                                                                                   strict=True)})[:4]
        raise NastranImportError(f"Craig-Bampton split: the mass matrix couples components at grid pairs {g} "
                                 "(connectors must be massless springs); move the mass onto a grid of one component")
    cross = (comp[K.row] != comp[K.col]) & (K.data != 0.0)
    lookup = {(int(g), int(c)): r for r, (g, c) in enumerate(mats.dofs)}
    pairs = {tuple(sorted((int(mats.dofs[r, 0]), int(mats.dofs[c, 0])))) for r, c in zip(K.row[cross], K.col[cross],
                                                                                          strict=True)}
    k_csr = mats.stiffness.tocsr()
    conn_r, conn_c, conn_v, bad = [], [], [], []
    xyz = {int(g): x for g, x in zip(fe.grid_ids, fe.grid_xyz, strict=True)}
    rot = fe.grid_cd_rotation
    for gi, gj in sorted(pairs):
        ri, rj = _grid_block_rows(mats.dofs, gi, lookup), _grid_block_rows(mats.dofs, gj, lookup)
        kij = np.zeros((6, 6))
        pi, pj = ri >= 0, rj >= 0
        kij[np.ix_(pi, pj)] = k_csr[ri[pi]][:, rj[pj]].toarray()
        # rigid-body invariance in each grid's CD frame: Γ_ji = T_jᵀ [[I, S(x_i − x_j)], [0, I]] T_i
        t_i, t_j = cd_blocks(fe.grid_ids, rot, [gi, gj])
        gamma_ji, gamma_ij = np.eye(6), np.eye(6)
        gamma_ji[:3, 3:] = skew(xyz[gi] - xyz[gj])
        gamma_ij[:3, 3:] = skew(xyz[gj] - xyz[gi])
        gamma_ji, gamma_ij = t_j.T @ gamma_ji @ t_i, t_i.T @ gamma_ij @ t_j
        element = np.block([[-kij @ gamma_ji, kij], [kij.T, -kij.T @ gamma_ij]])
        element[np.abs(element) <= zero_tol * np.abs(element).max()] = 0.0  # round-off of released DOFs
        # a rigid-body-invariant two-node element has symmetric diagonal blocks −K_ij Γ_ji, −K_ijᵀ Γ_ij
        asym = np.abs(element - element.T).max() / np.abs(element).max()
        if asym > check_tol * _CONNECTOR_FACTOR:
            lacking = [(g, (np.flatnonzero(rows < 0) + 1).tolist()) for g, rows in ((gi, ri), (gj, rj))
                       if np.any(rows < 0)]
            bad.append((gi, gj, asym, lacking))
        idx = np.r_[ri, rj]
        ok = idx >= 0
        conn_r.append(np.repeat(idx[ok], ok.sum()))
        conn_c.append(np.tile(idx[ok], ok.sum()))
        conn_v.append(element[np.ix_(ok, ok)].ravel())
    if bad:
        raise NastranImportError(_connector_message(fe, bad))
    n = mats.size
    connector = sp.csr_matrix((np.concatenate(conn_v or [np.zeros(0)]), (np.concatenate(conn_r or [np.zeros(0, int)]),
                               np.concatenate(conn_c or [np.zeros(0, int)]))), shape=(n, n))
    connector.eliminate_zeros()
    k_comp = (k_csr - connector).tocsr()
    rigid = rigid_body_modes(mats.dofs, fe.grid_ids, fe.grid_xyz, about=fe.grid_xyz.mean(axis=0), grid_rotation=rot)
    conn_dofs = _whole_blocks(mats.dofs, np.unique(connector.tocoo().row), fe)
    rows, ks, ms, bnd, held_flags = [], [], [], [], []
    for c, name in enumerate(names):
        r = np.flatnonzero(comp == c)
        if not r.size:
            continue
        kc = k_comp[r][:, r].tocsr()
        # a connector that is not a rigid-body-invariant two-node element leaves a residual at its own grids;
        # a residual elsewhere is the model's own (MYSTRAN's AUTOSPC of a curved shell's drilling DOF that
        # still had a little stiffness) and stays in the component, as in the FE solution itself
        scale = max(abs(k_csr[r][:, r]).max() * np.abs(rigid[r]).max(), 1e-300)
        at_conn = np.isin(r, conn_dofs)
        field = np.abs(kc @ rigid[r]).max(axis=1) / scale
        resid = field[at_conn].max(initial=0.0)
        # held by supports: rigid translations stiff on their own (also where the supports lie next to connector
        # grids only, e.g. a truss whose clamped base is out of the set); a residual away from the connectors is
        # the supports' or the model's own, not a connector's
        supported = field.max(initial=0.0) > check_tol and support_hz(
            kc, mats.mass.tocsr()[r][:, r], np.asarray(rigid[r])[:, :3]) > HELD_HZ
        held = supported or field[~at_conn].max(initial=0.0) > check_tol
        if field.max(initial=0.0) > check_tol:
            logger.info("component %r: its own K leaves a rigid-body residual of %.1e at DOF %s (supports, or "
                        "MYSTRAN's AUTOSPC of curved-shell drilling DOFs; kept)", name, field.max(),
                        tuple(mats.dofs[r[np.argmax(field)]]))
        if not held and resid > check_tol * _CONNECTOR_FACTOR:
            k = int(np.argmax(np.where(at_conn, field, 0.0)))
            raise NastranImportError(
                f"component {name!r}: without its connectors its stiffness does not annihilate the rigid-body fields "
                f"at grid {int(mats.dofs[r[k], 0])} (relative residual {resid:.1e}): an element there joins it to "
                "another component but is not a two-node connector (a shell or multi-grid element across the "
                "boundary, or an RBE between components); put the element's grids in one component or mark its "
                "property 'connector: true'")
        rows.append(r)
        ks.append(kc)
        ms.append(mats.mass.tocsr()[r][:, r].tocsr())
        bnd.append(np.flatnonzero(np.isin(r, conn_dofs)))
        held_flags.append(bool(supported))
    used = tuple(names[c] for c in range(len(names)) if np.any(comp == c))
    logger.info("split %r into %d components and %d connector grid pairs", fe.name, len(used), len(pairs))
    return ComponentSplit(matrices=mats, names=used, rows=tuple(rows), stiffness=tuple(ks), mass=tuple(ms),
                          boundary=tuple(bnd), connector=connector, held=tuple(held_flags))


#: The connector checks of :func:`split_components` allow this multiple of ``check_tol``: printed A-set matrices
#: (about 12 digits) and curved-shell drilling DOFs that MYSTRAN's AUTOSPC left with a little stiffness.
_CONNECTOR_FACTOR = 1e4


def _connector_message(fe, bad) -> str:
    """The error for connector grid pairs whose coupling is no rigid-body-invariant two-node element."""
    gi, gj, asym, lacking = max(bad, key=lambda b: b[2])
    idx = fe.grid_index([gi, gj])
    pairs = [(int(a), int(b)) for a, b, _, _ in sorted(bad, key=lambda b: -b[2])[:6]]
    if lacking:
        grid, comps = lacking[0]
        return (f"Craig-Bampton split: grid {grid} lacks DOFs {comps} (CD frame) in the matrix set, SPC'd or "
                f"AUTOSPC'd, while the connector between grids {gi} and {gj} acts on them (asymmetry {asym:.1e}); "
                "AUTOSPC removes a shell's drilling rotation only where the grid's CD frame has the shell normal as "
                "an axis. Give the connector grids such a CD frame (or CD = 0 on flat shells in the xy plane), or "
                f"constrain the drilling rotation yourself. Grid pairs: {pairs}")
    names = [fe.component_names[c] if c >= 0 else "no component" for c in fe.grid_component[idx]]
    apart = float(np.linalg.norm(fe.grid_xyz[idx[0]] - fe.grid_xyz[idx[1]]))
    frames = not np.allclose(fe.grid_cd_rotation[idx[0]], fe.grid_cd_rotation[idx[1]], atol=1e-9)
    cause = ("a scalar spring (CELAS) between grids whose CD frames differ, so its two ends act along different "
             "directions" if frames and apart < 1e-9 else
             f"a scalar spring (CELAS) or another element that is not rigid-body invariant between grids "
             f"{apart:.4g} m apart")
    return (f"Craig-Bampton split: the coupling between grids {gi} ({names[0]}) and {gj} ({names[1]}) is not a "
            f"two-node connector that moves rigidly with its grids (asymmetry {asym:.1e}); likely {cause}. "
            f"Grid pairs: {pairs}. Join components by CBUSH (CID 0 or element axes), CBAR, CROD, or CELAS between "
            "coincident grids with the same CD frame")


def _whole_blocks(dofs: np.ndarray, rows: np.ndarray, fe) -> np.ndarray:
    """``rows`` completed to whole translation and rotation triples at grids whose CD frame is not basic.

    A connector that turns two rotations of a grid in basic (a bush offset from it, without rotational
    stiffness) turns all three of its CD components in a rotated frame; taking the whole triple there keeps the
    boundary from depending on how the frame cuts the plane of those two. Grids in basic keep the DOFs the
    connector acts on.
    """
    framed = np.abs(fe.grid_cd_rotation - np.eye(3)).max(axis=(1, 2)) > 1e-12
    block = np.where(dofs[:, 1] <= 3, 0, 1)
    grid_framed = np.zeros(dofs.shape[0], dtype=bool)
    grid_rows = dofs[:, 1] > 0
    grid_framed[grid_rows] = framed[fe.grid_index(dofs[grid_rows, 0])]
    touched = {(int(g), int(k)) for g, k, f in zip(dofs[rows, 0], block[rows], grid_framed[rows], strict=True) if f}
    whole = np.array([(int(g), int(k)) in touched for g, k in zip(dofs[:, 0], block, strict=True)], dtype=bool)
    out = np.zeros(dofs.shape[0], dtype=bool)
    out[rows] = True
    return np.flatnonzero(out | whole)


def fixed_interface_modes(kii, mii, cutoff_hz: float | None, n_modes: int | None):
    """Fixed-interface ω² [rad²/s²] and mass-normalised modes, up to ``cutoff_hz`` [Hz] and/or ``n_modes``.

    Used for the Craig–Bampton components and for the single-component model whose boundary is the Guyan
    master set (:mod:`activemirror.fem_import.reduction.master_boundary`).

    Solved as M φ = μ K φ, μ = 1/ω², largest μ first: K_ii is positive definite (the interface is held) while
    M_ii may be only semi-definite (shell rotations without rotary inertia: infinite frequencies, μ = 0).
    Dense (LAPACK, only the eigenvalues above 1/ω²_cutoff) up to :data:`_DENSE_LIMIT` DOFs, else Lanczos
    with K_ii⁻¹ by sparse LU.
    """
    n = kii.shape[0]
    if n == 0:
        return np.zeros(0), np.zeros((0, 0))
    limit = np.inf if cutoff_hz is None else (2 * np.pi * cutoff_hz) ** 2
    want = n if n_modes is None else min(n_modes, n)
    if want == 0:
        return np.zeros(0), np.zeros((n, 0))
    if n <= _DENSE_LIMIT:
        md, kd = mii.toarray(), kii.toarray()
        if n_modes is None:
            mu, phi = sla.eigh(md, kd, subset_by_value=(1.0 / limit, np.inf))
        else:
            mu, phi = sla.eigh(md, kd, subset_by_index=(n - want, n - 1))
    else:
        lu = spla.splu(kii.tocsc())
        kinv = spla.LinearOperator(kii.shape, matvec=lu.solve, dtype=float)
        top = max(int(np.count_nonzero(mii.diagonal())) - 2, 1)
        k = min(max(want if n_modes is not None else 20, 1), top)
        while True:
            mu, phi = spla.eigsh(mii.tocsc(), k=k, M=kii.tocsc(), Minv=kinv, which="LA")
            if np.min(mu) * limit < 1.0 or k >= top or n_modes is not None:
                break
            k = min(2 * k, top)
    pos = mu > 0.0
    mu, phi = mu[pos], phi[:, pos]
    order = np.argsort(-mu)
    mu, phi = mu[order], phi[:, order]
    w2 = 1.0 / mu
    phi = phi / np.sqrt(mu)  # φᵀKφ = 1 → φᵀMφ = 1
    keep = (w2 <= limit) & (np.arange(w2.size) < want)
    return w2[keep], phi[:, keep]


def craig_bampton_reduce(K, M, dofs: np.ndarray, boundary: np.ndarray, *, grid_ids, grid_xyz,
                  cutoff_hz: float | None = None, n_modes: int | None = None, name: str = "component",
                  origin=(0.0, 0.0, 0.0), frame_grid: int | None = None, grid_rotation=None,
                  held: bool = False) -> ComponentModel:
    """Craig–Bampton model of one component from its own 6-DOF K and M.

    Parameters
    ----------
    K, M : (n, n) sparse
        Component matrices (no connectors; free-floating, or held by supports with ``held``).
    dofs : (n, 2) int64
        ``(grid, component)`` labels.
    boundary : (n_b,) int
        Local indices of the boundary DOFs (all six of each boundary grid).
    grid_ids, grid_xyz : model geometry (ascending ids, basic coordinates [m])
    grid_rotation : (n_g, 3, 3), optional
        T of each grid's CD frame, the frame of its DOFs (basic when omitted); the basis rows are in basic.
    cutoff_hz, n_modes : optional
        Keep fixed-interface modes up to this frequency [Hz] and/or this many.
    origin : (3,) [m]
        Body-frame origin in basic.
    frame_grid : int, optional
        Boundary grid carrying the FFRF frame; default the first boundary grid.
    held : bool
        The component is held by supports (SPC'd DOFs are simply absent from ``K``, ``M``: it is clamped there):
        no FFRF frame, every column is a mode, and it may have no boundary at all (fixed-interface modes only).
    """
    if cutoff_hz is None and n_modes is None:
        raise ConfigError(f"component {name!r}: give cutoff_hz or n_modes for the fixed-interface modes")
    K, M = sp.csr_matrix(K), sp.csr_matrix(M)
    boundary = np.asarray(boundary, dtype=np.int64)
    interior = np.setdiff1d(np.arange(K.shape[0]), boundary)
    if not boundary.size and not held:
        raise ConfigError(f"component {name!r} has no boundary DOFs and no support; a Craig-Bampton body needs an "
                          "interface")
    kii, kib = K[interior][:, interior].tocsc(), K[interior][:, boundary].toarray()
    psi_ib = -spla.splu(kii).solve(kib) if interior.size else np.zeros((0, boundary.size))
    w2, phi = fixed_interface_modes(kii, M[interior][:, interior], cutoff_hz, n_modes)
    basis = np.zeros((K.shape[0], boundary.size + w2.size))
    basis[boundary, :boundary.size] = np.eye(boundary.size)
    basis[np.ix_(interior, np.arange(boundary.size))] = psi_ib
    basis[np.ix_(interior, boundary.size + np.arange(w2.size))] = phi
    k_red, m_red = basis.T @ (K @ basis), basis.T @ (M @ basis)
    return _component(name, K, M, dofs, boundary, basis, 0.5 * (k_red + k_red.T), 0.5 * (m_red + m_red.T),
                      np.sqrt(w2) / (2 * np.pi), grid_ids, grid_xyz, np.asarray(origin, float), frame_grid,
                      grid_rotation, held)


def basic_expansion(dofs: np.ndarray, grid_ids: np.ndarray, grid_rotation=None) -> tuple[np.ndarray, sp.csr_matrix]:
    """Node ids and E (6N × n) giving every node's basic T1…R3 (rows node by node) from the DOFs ``dofs``
    (each in its grid's CD frame, u_basic = T u_cd). Eᵀ E = I: Eᵀ takes basic node rows back to the DOFs."""
    nodes = np.unique(dofs[:, 0])
    t6 = cd_blocks(grid_ids, grid_rotation, dofs[:, 0])  # (n, 6, 6) of each DOF's grid
    col = dofs[:, 1] - 1
    base = np.searchsorted(nodes, dofs[:, 0]) * 6
    rows = (base[:, None] + np.arange(6)).ravel()
    vals = t6[np.arange(dofs.shape[0]), :, col].ravel()
    cols = np.repeat(np.arange(dofs.shape[0]), 6)
    keep = vals != 0.0
    return nodes, sp.csr_matrix((vals[keep], (rows[keep], cols[keep])), shape=(6 * nodes.size, dofs.shape[0]))


def centre_of_mass(m_phi: np.ndarray, big_x: np.ndarray, total: float) -> np.ndarray:
    """Centre of mass χ [m] from the exact first moment: (M₆Φ₆)ᵀX₆ = m S(χ) (the translation–rotation block of
    the rigid-body mass, −RᵀMR[T, R]). Unlike Φ₆ᵀM₆x₆/m it holds when M₆ couples translations and rotations
    (masses moved rigidly onto a grid at an offset: RBE2 elimination, condensed grids)."""
    s = m_phi.T @ big_x
    s = 0.5 * (s - s.T)
    return np.array([s[2, 1], s[0, 2], s[1, 0]]) / total


def dense_modes(K: np.ndarray, M: np.ndarray, shift: float = 1.0, rtol: float = 1e-14) -> tuple[np.ndarray, np.ndarray]:
    """Finite ω² (ascending) and mass-normalised modes of a dense pencil, as M φ = μ (K + sM) φ, ω² = 1/μ − s;
    the directions with μ below ``rtol`` of the largest (massless) are left out, and so are those that neither
    K nor M touches (K + sM singular: they carry no energy).

    The dense counterpart of the shift-invert Lanczos at σ = −s: K + sM is positive definite for a free
    structure, while M of a Craig–Bampton assembly is so ill-conditioned (rotational boundary DOFs with
    constraint-mode masses many orders below the largest) that a Cholesky of M gives wrong eigenvalues.
    """
    a, b = 0.5 * (M + M.T), 0.5 * (K + K.T) + shift * M
    try:
        mu, vec = sla.eigh(a, b)
    except np.linalg.LinAlgError:  # directions with neither stiffness nor mass (unconstrained drilling DOFs)
        e, q = np.linalg.eigh(b)
        keep = e > 1e-12 * np.abs(e).max()
        if (e[~keep] < -1e-9 * np.abs(e).max()).any():
            raise
        scaled = q[:, keep] / np.sqrt(e[keep])
        mu, y = np.linalg.eigh(scaled.T @ a @ scaled)
        vec = scaled @ y
    keep = mu > rtol * mu.max()
    mu, vec = mu[keep], vec[:, keep]
    order = np.argsort(-mu)
    mu, vec = mu[order], vec[:, order]
    return 1.0 / mu - shift, vec / np.sqrt(mu)


def frame_columns(name, bdofs, frame_grid, grid_ids, grid_xyz, origin, grid_rotation=None) -> np.ndarray:
    """Six boundary columns that carry the FFRF frame.

    The six DOFs of ``frame_grid`` (default: the first boundary grid with the most boundary DOFs). If that
    grid has fewer than six (a pinned attachment: translations only), DOFs of the grids farthest from it are
    added while they raise the rank of the rigid-body fields at the chosen DOFs to six (a 3-2-1 choice); the
    frame is then attached to those six DOFs.
    """
    grids = bdofs[:, 0]
    counts = {int(g): int(np.sum(grids == g)) for g in np.unique(grids)}
    if frame_grid is not None:
        cols = np.flatnonzero(grids == int(frame_grid))
        if cols.size != 6:
            raise ConfigError(f"component {name!r}: frame grid {frame_grid} is not a boundary grid with six DOFs")
        return cols
    first = max(dict.fromkeys(int(g) for g in grids), key=lambda g: counts[g])  # first of the largest
    chosen = list(np.flatnonzero(grids == first))
    if len(chosen) >= 6:
        return np.asarray(chosen[:6])
    rigid = rigid_body_modes(bdofs, grid_ids, grid_xyz, about=origin, grid_rotation=grid_rotation)
    xyz = grid_xyz[np.searchsorted(grid_ids, grids)]
    dist = np.linalg.norm(xyz - xyz[chosen[0]], axis=1)
    scale = np.abs(rigid).max()
    rank = np.linalg.matrix_rank(rigid[chosen], tol=1e-8 * scale)
    for c in np.argsort(-dist, kind="stable"):
        if rank == 6:
            break
        if c in chosen:
            continue
        trial = np.linalg.matrix_rank(rigid[chosen + [c]], tol=1e-8 * scale)
        if trial > rank:
            chosen.append(int(c))
            rank = trial
    if rank < 6:
        raise ConfigError(f"component {name!r}: its boundary DOFs do not fix the rigid-body motion (the FFRF frame "
                          "needs six independent boundary DOFs)")
    return np.sort(np.asarray(chosen))


def _component(name, K, M, dofs, boundary, basis, k_red, m_red, hz, grid_ids, grid_xyz, origin, frame_grid,
               grid_rotation=None, held=False):
    nodes, expand = basic_expansion(dofs, grid_ids, grid_rotation)
    n6 = 6 * nodes.size
    m6 = expand @ M @ expand.T
    psi6 = expand @ basis
    x = grid_xyz[np.searchsorted(grid_ids, nodes)] - origin
    bdofs = dofs[boundary]
    if held:        # clamped by its supports: the frame does not move
        frame_cols, frame_grid = np.zeros(0, dtype=np.int64), -1
    else:
        frame_cols = frame_columns(name, bdofs, frame_grid, grid_ids, grid_xyz, origin, grid_rotation)
        frame_grid = int(nodes[np.bincount(np.searchsorted(nodes, bdofs[frame_cols, 0])).argmax()])
    ffrf = np.setdiff1d(np.arange(basis.shape[1]), frame_cols)
    phi6 = np.zeros((n6, 3))
    t_rows = (np.arange(nodes.size)[:, None] * 6 + np.arange(3)).ravel()
    phi6[t_rows] = np.tile(np.eye(3), (nodes.size, 1))
    big_x = np.zeros((n6, 3))
    big_x[t_rows] = skew(x).reshape(-1, 3)
    r_rows = t_rows + 3
    big_x[r_rows] = np.tile(-np.eye(3), (nodes.size, 1))
    mphi = m6 @ phi6
    mtt = phi6.T @ mphi
    total = float(mtt[0, 0])
    lumped = mphi[t_rows, np.tile(np.arange(3), nodes.size)]
    psi_f = psi6[:, ffrf]
    return ComponentModel(
        name=name, grid_ids=nodes, positions=x, origin=origin, boundary_dofs=bdofs, fixed_interface_hz=hz,
        basis=psi6, stiffness=k_red, mass=m_red, frame_grid=frame_grid, ffrf_columns=ffrf, total_mass=total,
        chi_u=centre_of_mass(mphi, big_x, total), inertia_local=big_x.T @ (m6 @ big_x),
        m_phit_psi=mphi.T @ psi_f, m_xref_tilde_psi=big_x.T @ (m6 @ psi_f), lumped_mass=np.asarray(lumped).ravel(),
    )


def with_rigid_dependents(comp: ComponentModel, rigid_links, grid_ids, grid_xyz) -> ComponentModel:
    """``comp`` with the RBE2-dependent grids of its grids appended as massless nodes (after the set's grids,
    which stay in ascending order): rows Ψ_dep = [[I, −S(x_dep − x_ind)], [0, I]] Ψ_ind of their independent
    grid (e.g. the line-of-sight triangle on the secondary mirror's grid, study §10)."""
    if rigid_links is None or not np.size(rigid_links):
        return comp
    links = np.asarray(rigid_links, dtype=np.int64)
    links = links[np.isin(links[:, 1], comp.grid_ids) & ~np.isin(links[:, 0], comp.grid_ids)]
    if not links.size:
        return comp
    ind = np.searchsorted(comp.grid_ids, links[:, 1])
    x_dep = grid_xyz[np.searchsorted(grid_ids, links[:, 0])] - comp.origin
    rows = []
    for k in range(links.shape[0]):
        t = np.eye(6)
        t[:3, 3:] = -skew(x_dep[k] - comp.positions[ind[k]])
        rows.append(t @ comp.basis[6 * ind[k]:6 * ind[k] + 6])
    return dataclasses.replace(comp, grid_ids=np.r_[comp.grid_ids, links[:, 0]],
                               positions=np.vstack([comp.positions, x_dep]), basis=np.vstack([comp.basis, *rows]),
                               lumped_mass=np.r_[comp.lumped_mass, np.zeros(3 * links.shape[0])])


def component_models(fe, matrices: FEMatrices, *, cutoff_hz: float | None = 2000.0, n_modes: int | None = None,
                     split: ComponentSplit | None = None) -> tuple[ComponentModel, ...]:
    """Craig–Bampton models of every component of ``fe`` (boundary = every connector grid; a component held by
    supports is clamped there: :attr:`ComponentSplit.held`)."""
    split = split or split_components(fe, matrices)
    out = []
    for c, (name, rows, kc, mc, bnd) in enumerate(zip(split.names, split.rows, split.stiffness, split.mass,
                                                      split.boundary, strict=True)):
        comp = craig_bampton_reduce(kc, mc, split.matrices.dofs[rows], bnd, grid_ids=fe.grid_ids,
                                    grid_xyz=fe.grid_xyz, cutoff_hz=cutoff_hz, n_modes=n_modes, name=name,
                                    grid_rotation=fe.grid_cd_rotation, held=split.is_held(c))
        out.append(with_rigid_dependents(comp, split.matrices.rigid_links, fe.grid_ids, fe.grid_xyz))
        logger.info("component %r: %d boundary DOFs, %d fixed-interface modes", name, bnd.size,
                    out[-1].fixed_interface_hz.size)
    return tuple(out)


def assemble_components(fe, split: ComponentSplit, components: Sequence[ComponentModel], *,
                        actuator_map=None) -> AssembledModel:
    """Assemble the components and the connectors on the Craig–Bampton coordinates.

    Connectors act on boundary DOFs, which are physical coordinates of the components, so they enter
    unchanged: K = blockdiag(ΨᵀKΨ) + PᵀK_conn P. ``actuator_map`` (n_a × n on ``split.matrices``) replaces the
    output formed from ``fe.actuators`` (e.g. the ``actuator_map`` of
    :class:`~activemirror.fem_import.reduction.component_prep.PreparedComponents`).
    """
    if len(components) != len(split.rows):
        raise ConfigError(f"{len(components)} component models for {len(split.rows)} components")
    n_red = sum(c.n_coordinates for c in components)
    P_rows, P_cols, start = [], [], 0
    recover = []
    if actuator_map is None:
        U = actuator_output_map(split.matrices.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                                rigid_links=split.matrices.rigid_links, grid_rotation=fe.grid_cd_rotation).tocsc()
    else:
        U = sp.csc_matrix(actuator_map)
        if U.shape[1] != split.matrices.size:
            raise ConfigError(f"actuator_map has {U.shape[1]} columns for {split.matrices.size} DOFs")
    u_red = np.zeros((U.shape[0], n_red))
    for comp, rows, bnd in zip(components, split.rows, split.boundary, strict=True):
        P_rows.append(rows[bnd])
        P_cols.append(start + np.arange(bnd.size))
        # the component's DOFs from its basic node rows (the matrix-set grids come first in comp.basis)
        nodes, expand = basic_expansion(split.matrices.dofs[rows], fe.grid_ids, fe.grid_cd_rotation)
        local = expand.T @ comp.basis[: 6 * nodes.size]
        u_red[:, start:start + comp.n_coordinates] = U[:, rows] @ local
        recover.append(local)
        start += comp.n_coordinates
    P = sp.csr_matrix((np.ones(sum(r.size for r in P_rows)), (np.concatenate(P_rows), np.concatenate(P_cols))),
                      shape=(split.matrices.size, n_red))
    K = (sp.block_diag([c.stiffness for c in components], format="csr") + P.T @ split.connector @ P).tocsr()
    M = sp.block_diag([c.mass for c in components], format="csr")
    rigid = rigid_body_modes(split.matrices.dofs, fe.grid_ids, fe.grid_xyz, about=fe.grid_xyz.mean(axis=0),
                             grid_rotation=fe.grid_cd_rotation)
    # rigid motion = boundary DOFs at their rigid values, modal coordinates zero; those the supports leave free
    K = (0.5 * (K + K.T)).tocsr()
    rigid_red = free_rigid_modes(K, np.asarray(P.T @ rigid))
    return AssembledModel(K=K, M=M, actuator_map=u_red, rigid_modes=np.asarray(rigid_red),
                          n_per_component=tuple(c.n_coordinates for c in components))


def save_components(components: Sequence[ComponentModel], path: str | os.PathLike) -> Path:
    """Write component models to one HDF5 file (a group per component)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as h5:
        h5.attrs["format"] = _FORMAT
        for i, comp in enumerate(components):
            g = h5.create_group(f"{i:03d}")
            for f in fields(comp):
                value = getattr(comp, f.name)
                if isinstance(value, np.ndarray):
                    g.create_dataset(f.name, data=value, compression="gzip" if value.size > 4096 else None)
                else:
                    g.attrs[f.name] = value
    return path


def load_components(path: str | os.PathLike) -> tuple[ComponentModel, ...]:
    """Read the file written by :func:`save_components`.

    Raises
    ------
    ModelFileError
        If the file is missing or not a component-model file.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{path}: no such component-model file")
    with h5py.File(path, "r") as h5:
        if h5.attrs.get("format") != _FORMAT:
            raise ModelFileError(f"{path}: not an activemirror component-model file (format {_FORMAT!r})")
        out = []
        for key in sorted(h5):
            g = h5[key]
            values = {f.name: (g[f.name][()] if f.name in g else g.attrs[f.name]) for f in fields(ComponentModel)}
            values["name"] = str(values["name"])
            values["frame_grid"] = int(values["frame_grid"])
            values["total_mass"] = float(values["total_mass"])
            out.append(ComponentModel(**values))
    return tuple(out)
