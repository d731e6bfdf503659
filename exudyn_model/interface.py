r"""System-level interface reduction of the flexible bodies of a :class:`~.structure.Structure`.

Craig–Bampton bodies keep constraint modes for every actuator and joint grid, most never excited
independently, and the FFRF cost grows with the square of the modes per body (``docs/design/exudyn.md`` §1).
Each body's basis Ψ_b (modal coordinates ζ_b) is replaced by a few combinations ζ_b = T_b η_b, chosen from
the *assembled* structure linearized at rest (:func:`~.structure.linearized_matrices`):

1. **Static (attachment) shapes**: the assembly's responses to a unit force pair on each actuator (+e on the
   mirror node, −e on the coincident base point). With them the reduced assembly keeps the influence matrix
   :math:`\bar K^{-1} = C_y K^{-1} C_y^T` at the actuators (study eq. (26)) up to the truncation tolerance.
2. **System modes**: the ζ_b parts of the assembly's free-floating elastic modes up to ``max_hz``, their
   static-shape content removed; Rayleigh–Ritz keeps their frequencies up to the tolerance.

Per body each set is compressed by an SVD in the strain-energy norm :math:`\|K_{ff}^{1/2}\zeta\|` (relative to
the largest actuator compliance for the static shapes, to the mode's strain energy for the mode shapes:
dropping a share s² raises that frequency by about s²/2). The new basis is M-orthonormalized and
K-diagonalized; every FFRF term is linear in the basis (:class:`~.bodies.FlexibleBody`), so the reduced body
is exact on its subspace (the damping matrix becomes T_bᵀ D T_b). Rationale: ``docs/design/exudyn.md`` §9.7.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from activemirror.errors import ConfigError
from activemirror.exudyn_model.bodies import FlexibleBody, skew
from activemirror.exudyn_model.structure import Structure, _node_rows, linearized_matrices

__all__ = ["InterfaceReduction", "DEFAULT_INTERFACE", "reduce_interfaces", "reduce_body", "actuator_pair_loads"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class InterfaceReduction:
    """Settings of :func:`reduce_interfaces`.

    Attributes
    ----------
    max_hz : float
        System modes up to this frequency enter the bases [Hz] (the first 30 elastic modes of the reference
        models lie below 25 Hz). The defaults are the cheapest found on the coarse reference model that keep
        its first 30 elastic frequencies and its static actuator response close to the Craig–Bampton ones'
        (``tests/exudyn_model/test_interface_reduction.py`` checks both on the toy).
    static_tol : float
        Relative strain-energy amplitude below which a static shape direction of a body is dropped [-].
    mode_tol : float
        Strain-energy amplitude (share of a system mode's strain energy, square root) below which a mode
        shape direction of a body is dropped [-].
    """

    max_hz: float = 40.0
    static_tol: float = 1.0e-3
    mode_tol: float = 5.0e-2

    def __post_init__(self):
        if not self.max_hz > 0:
            raise ConfigError(f"interface reduction: max_hz = {self.max_hz!r} Hz must be > 0")
        for name in ("static_tol", "mode_tol"):
            v = getattr(self, name)
            if not 0 < v < 1:
                raise ConfigError(f"interface reduction: {name} = {v!r} must be in (0, 1)")


#: The default interface reduction of :func:`~.from_fe.structure_from_reference`.
DEFAULT_INTERFACE = InterfaceReduction()


def actuator_pair_loads(structure: Structure, blocks) -> np.ndarray:
    """(n, n_a) generalized forces of a unit axial force pair per actuator (+ on the mirror node, − on the
    base point coincident with it) on the linearized coordinates of :func:`~.structure.linearized_matrices`."""
    acts = structure.actuators
    n = blocks[-1].stop
    out = np.zeros((n, acts.n))
    for i in range(acts.n):
        mb, mn = int(acts.mirror_body[i]), int(acts.mirror_node[i])
        bb, bn = int(acts.base_body[i]), int(acts.base_node[i])
        p = structure.global_position(mb, mn)
        e = np.asarray(acts.axis[i], float)
        t_m, _ = _node_rows(structure.bodies[mb], mn)
        t_b, r_b = _node_rows(structure.bodies[bb], bn)
        arm = p - structure.global_position(bb, bn)
        out[blocks[mb], i] += t_m.T @ e
        out[blocks[bb], i] -= (t_b - skew(arm) @ r_b).T @ e
    return out


def _static_responses(structure, k, blocks) -> np.ndarray:
    """(n, n_a) static responses to the actuator force pairs, the bus frame held (self-equilibrated loads)."""
    f = actuator_pair_loads(structure, blocks)
    bus = np.arange(blocks[structure.bus].start, blocks[structure.bus].start + 6)
    free = np.setdiff1d(np.arange(k.shape[0]), bus)
    x = np.zeros_like(f)
    x[free] = spla.splu(sp.csc_matrix(k[np.ix_(free, free)])).solve(f[free])
    return x


def _system_modes(m, k, max_hz: float) -> np.ndarray:
    """Elastic free-floating modes of (K, M) up to ``max_hz``, each scaled to unit strain energy (φᵀKφ = 1).

    Shift-invert Lanczos about σ = −1 s⁻² (K − σM is definite; M may be only semi-definite: massless
    grids), with more modes requested until one lies above ``max_hz``.
    """
    w2_max = (2 * np.pi * max_hz) ** 2
    ks, ms = sp.csc_matrix(k), sp.csc_matrix(m)
    n_want = 120
    while True:
        n_want = min(n_want, k.shape[0] - 2)
        w2, phi = spla.eigsh(ks, k=n_want, M=ms, sigma=-1.0, which="LM")
        if w2.max() > w2_max or n_want >= k.shape[0] - 2:
            break
        n_want *= 2
    keep = (w2 > (2 * np.pi * 1e-2) ** 2) & (w2 <= w2_max)   # the six rigid-body modes have no deformation
    phi = phi[:, keep]
    return phi / np.sqrt(np.einsum("ij,ij->j", phi, k @ phi))


def _compress(x: np.ndarray, weight: np.ndarray, tol: float, scale: float) -> np.ndarray:
    """Columns spanning x (m, c) in the norm of ``weight`` (Cholesky factor) down to ``tol`` × ``scale``."""
    if x.shape[1] == 0:
        return x
    u, s, _ = np.linalg.svd(weight.T @ x, full_matrices=False)
    keep = s > tol * scale
    return sla.solve_triangular(weight.T, u[:, keep], lower=False)


def _body_basis(body: FlexibleBody, statics: np.ndarray, modes: np.ndarray, settings: InterfaceReduction,
                static_scale: float) -> np.ndarray:
    """T_b (m, r): M_ff-orthonormal, K_ff-diagonal combinations of the body's modal coordinates."""
    mff, kff = body.mass_reduced, body.stiffness_reduced
    lm = sla.cholesky(mff, lower=True)
    w2 = np.linalg.eigvalsh(kff)
    # strain-energy norm; a body with a zero-stiffness direction (its frame grid does not fix it) gets a
    # small mass shift there so that the norm stays definite
    shift = max(1e-9 * abs(w2).max(), 0.0) if w2.min() <= 1e-9 * abs(w2).max() else 0.0
    lk = sla.cholesky(kff + shift * mff, lower=True)
    a = _compress(statics, lk, settings.static_tol, static_scale)
    if a.shape[1]:   # M-orthonormal static part; the mode shapes without it
        qa, _ = np.linalg.qr(lm.T @ a)
        a = sla.solve_triangular(lm.T, qa, lower=False)
        modes = modes - a @ (a.T @ (mff @ modes))
    z = _compress(modes, lk, settings.mode_tol, 1.0)
    t = np.hstack([a, z])
    if t.shape[1] == 0:
        return t
    mt = t.T @ mff @ t
    kt = t.T @ kff @ t
    _, q = sla.eigh(0.5 * (kt + kt.T), 0.5 * (mt + mt.T))
    return t @ q


def reduce_body(body: FlexibleBody, t: np.ndarray) -> FlexibleBody:
    """The body on the modal coordinates ζ = T η (every FFRF term is linear in the basis)."""
    m = t.T @ body.mass_reduced @ t
    k = t.T @ body.stiffness_reduced @ t
    d = t.T @ body.damping_reduced @ t
    return replace(body, basis=body.basis @ t, mass_reduced=0.5 * (m + m.T), stiffness_reduced=0.5 * (k + k.T),
                   damping_reduced=0.5 * (d + d.T), m_phit_psi=body.m_phit_psi @ t,
                   m_xref_tilde_psi=body.m_xref_tilde_psi @ t)


def reduce_interfaces(structure: Structure, settings: InterfaceReduction | None = None) -> Structure:
    """Copy of ``structure`` with every flexible body reduced to its system-level static and modal shapes.

    Parameters
    ----------
    structure : Structure
        Typically the Craig–Bampton bodies of :func:`~.from_fe.structure_from_components`.
    settings : InterfaceReduction, optional

    Returns
    -------
    Structure
        Same joints, actuators and body frames; fewer modal coordinates (module docstring).
    """
    settings = settings or InterfaceReduction()
    m, k, blocks = linearized_matrices(structure)
    x = _static_responses(structure, k, blocks)
    phi = _system_modes(m, k, settings.max_hz)
    compliance = np.einsum("ij,ij->j", x, actuator_pair_loads(structure, blocks))
    static_scale = float(np.sqrt(np.max(compliance)))
    bodies = []
    for b, body in enumerate(structure.bodies):
        if not isinstance(body, FlexibleBody) or body.n_modes == 0:
            bodies.append(body)
            continue
        rows = slice(blocks[b].start + 6, blocks[b].stop)
        t = _body_basis(body, x[rows], phi[rows], settings, static_scale)
        bodies.append(reduce_body(body, t))
        logger.info("body %r: %d -> %d modal coordinates", body.name, body.n_modes, t.shape[1])
    return structure.with_(bodies=tuple(bodies))
