r"""System-level interface reduction of the flexible bodies of a :class:`~.structure.Structure`.

Craig–Bampton bodies keep constraint modes for every actuator and joint grid, most never excited
independently, and the FFRF cost grows with the square of the modes per body (``docs/design/exudyn.md`` §1).
Each body's basis Ψ_b (modal coordinates ζ_b) is replaced by a few combinations ζ_b = T_b η_b, chosen from the
*assembled* structure linearized at rest (:func:`~.structure.linearized_matrices`), in the coordinates it moves in
(:func:`motion_basis`: held bodies' frames fixed, the null space of the rigid joints):

1. **Static (attachment) shapes**: the responses to a unit force pair on each actuator, so that the reduced
   assembly keeps :math:`\bar K^{-1} = C_y K^{-1} C_y^T` at the actuators (study eq. (26)) to the tolerance.
2. **System modes** up to ``max_hz``, their static-shape content removed (Rayleigh–Ritz keeps the frequencies);
   with joints a what-if may stiffen, also those of the structure with them stiffened (:func:`stiffened`).
3. **Joint reaction shapes** :math:`K_{ff}^{-1}G_b^T` of the rigid joints' rows G_b, so that they keep their rank.

Per body each set is compressed by an SVD in the strain-energy norm :math:`\|K_{ff}^{1/2}\zeta\|` (relative to
the largest actuator compliance for the statics, to the mode's strain energy for the modes, and optionally its
kinetic energy too: dropping a share s² raises that frequency by about s²/2). The basis is K- and M-diagonalized
(massless combinations of unit stiffness); every FFRF term is linear in the basis (:class:`~.bodies.FlexibleBody`),
so the reduced body is exact on its subspace (damping T_bᵀ D T_b). Rationale: ``docs/design/exudyn.md`` §9.7.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from activemirror.errors import ConfigError
from activemirror.exudyn_model.bodies import FlexibleBody
from activemirror.exudyn_model.structure import (
    Structure,
    _node_rows,
    held_coordinates,
    linearized_matrices,
    rigid_joint_rows,
)
from activemirror.fem_import.reduction.craig_bampton import dense_modes

__all__ = ["InterfaceReduction", "DEFAULT_INTERFACE", "MODEL_INTERFACE", "STIFFENED_SCALES", "reduce_interfaces",
           "reduce_body", "stiffened", "actuator_pair_loads", "motion_basis"]

logger = logging.getLogger(__name__)

#: Structures up to this many coordinates get their system modes from the dense pencil (every mode, no Lanczos
#: start vector: the same bases in every run).
DENSE_SIZE = 1000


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
        Relative strain-energy amplitude below which a static shape direction of a body is dropped [-]; a
        dropped direction of amplitude s removes about s² of the largest actuator compliance from
        :math:`\bar K^{-1}` (:data:`DEFAULT_INTERFACE` uses 3e-3).
    mode_tol : float
        Strain-energy amplitude (share of a system mode's strain energy, square root) below which a mode
        shape direction of a body is dropped [-].
    kinetic : bool
        Also keep the mode shape directions whose kinetic energy ω²ζᵀM_ffζ reaches ``mode_tol``² of the mode's
        (a body part that moves much and strains little: a wing turning on a soft hinge about a frame that
        its boundary grids do not fix); the dropped share of a mode's whole energy is then at most 2 ``mode_tol``².
    stiffened_hz : float
        With joints that a what-if may stiffen (``reduce_interfaces(stiffened_joints=...)``), also the system
        modes up to this frequency of the structure with those joints' rotation stiffness times each of
        :data:`STIFFENED_SCALES` [Hz] (0: none), so that the bases hold the stiffened joints' modes too (the
        petal-hinge band of a stiffer-hinge what-if, which the modes at the model's own hinges do not span).
    """

    max_hz: float = 40.0
    static_tol: float = 1.0e-3
    mode_tol: float = 5.0e-2
    kinetic: bool = False
    stiffened_hz: float = 25.0

    def __post_init__(self):
        if not self.max_hz > 0:
            raise ConfigError(f"interface reduction: max_hz = {self.max_hz!r} Hz must be > 0")
        if not self.stiffened_hz >= 0:
            raise ConfigError(f"interface reduction: stiffened_hz = {self.stiffened_hz!r} Hz must be >= 0")
        for name in ("static_tol", "mode_tol"):
            v = getattr(self, name)
            if not 0 < v < 1:
                raise ConfigError(f"interface reduction: {name} = {v!r} must be in (0, 1)")


#: Factors on the rotation stiffness of the joints a what-if may stiffen, one stiffened structure each, whose system
#: modes enter the bases (:attr:`InterfaceReduction.stiffened_hz`): 30 (on the reference models about a 30 Hz
#: single-DOF petal hinge) and 1000 (the hinges nearly rigid, the stiff end of a hinge what-if).
STIFFENED_SCALES = (30.0, 1.0e3)

#: The default interface reduction of :func:`~.from_fe.structure_from_reference` and of :func:`reduce_interfaces`.
#: Its static tolerance drops the static directions of strain-energy amplitude between 1e-3 and 3e-3 of the largest
#: actuator compliance's (on the standard reference model 9 per petal back-plane, 19 on the central back-plane and
#: 4 on the bus; the mirrors keep all of theirs, the smallest at 5.5e-3): about a quarter fewer FFRF mass-matrix
#: terms per step, while the reduced structure keeps :math:`\bar K^{-1}` within 1e-5 of its largest entry
#: (``tests/exudyn_model/test_reference_model.py``).
DEFAULT_INTERFACE = InterfaceReduction(static_tol=3.0e-3)
#: The default interface reduction of a user's model in a study (system modes up to twice the 500 Hz controller
#: band, study §3, as the bodies' fixed-interface cutoff :data:`~.from_map.MODEL_CUTOFF_HZ`).
MODEL_INTERFACE = InterfaceReduction(max_hz=1000.0, mode_tol=2.0e-2, kinetic=True)


def actuator_pair_loads(structure: Structure, blocks) -> np.ndarray:
    """(n, n_a) generalized forces of a unit axial force pair per actuator (+ on the mirror node, − on the
    reaction node, as the SPOINT MPC loads them and the plant's paths do) on the linearized coordinates of
    :func:`~.structure.linearized_matrices`."""
    acts = structure.actuators
    n = blocks[-1].stop
    out = np.zeros((n, acts.n))
    for i in range(acts.n):
        mb, mn = int(acts.mirror_body[i]), int(acts.mirror_node[i])
        bb, bn = int(acts.base_body[i]), int(acts.base_node[i])
        e = np.asarray(acts.axis[i], float)
        t_m, _ = _node_rows(structure.bodies[mb], mn)
        t_b, _ = _node_rows(structure.bodies[bb], bn)
        out[blocks[mb], i] += t_m.T @ e
        out[blocks[bb], i] -= t_b.T @ e
    return out


def motion_basis(structure: Structure, blocks, *, hold_bus: bool = False) -> np.ndarray:
    """(n, r) orthonormal basis of the coordinates of :func:`~.structure.linearized_matrices` that the structure
    moves in: the frames of the held bodies (:func:`~.structure.held_coordinates`) and, with ``hold_bus``, the
    bus frame removed, and the null space of the rigid joints (:func:`~.structure.rigid_joint_rows`), computed
    on the coordinates those joints touch only."""
    n = blocks[-1].stop
    held = held_coordinates(structure, blocks)
    if hold_bus:
        held = np.union1d(held, np.arange(blocks[structure.bus].start, blocks[structure.bus].start + 6))
    free = np.setdiff1d(np.arange(n), held)
    g = rigid_joint_rows(structure, blocks)[:, free]
    touched = np.flatnonzero(np.abs(g).max(axis=0, initial=0.0) > 0)
    if not touched.size:
        return np.eye(n)[:, free]
    rest = np.setdiff1d(np.arange(free.size), touched)
    null = sla.null_space(g[:, touched], rcond=1e-10)
    basis = np.zeros((n, rest.size + null.shape[1]))
    basis[free[rest], np.arange(rest.size)] = 1.0
    basis[free[touched], rest.size:] = null
    return basis


def _solve_semidefinite(k: np.ndarray, f: np.ndarray) -> np.ndarray:
    """K⁺ f for a symmetric positive semi-definite K (directions with neither stiffness nor load: a segment's
    frame turning about its normal) by Cholesky, else on the range of K."""
    try:
        return sla.cho_solve(sla.cho_factor(k), f)
    except np.linalg.LinAlgError:
        e, q = np.linalg.eigh(0.5 * (k + k.T))
        keep = e > 1e-12 * np.abs(e).max()
        return q[:, keep] @ ((q[:, keep].T @ f) / e[keep, None])


def _constrained(structure) -> bool:
    """Whether the structure has held bodies or rigid joints (the general, dense path of this module)."""
    return bool(structure.ground) or any(j.rigid for j in structure.joints)


def _static_responses(structure, k, blocks) -> np.ndarray:
    """(n, n_a) static responses to the actuator force pairs: the held frames fixed (or, on a free structure,
    the bus frame: the loads are self-equilibrated), in the null space of the rigid joints."""
    f = actuator_pair_loads(structure, blocks)
    if _constrained(structure):
        basis = motion_basis(structure, blocks, hold_bus=not structure.ground)
        return basis @ _solve_semidefinite(basis.T @ k @ basis, basis.T @ f)
    bus = np.arange(blocks[structure.bus].start, blocks[structure.bus].start + 6)
    free = np.setdiff1d(np.arange(k.shape[0]), bus)
    x = np.zeros_like(f)
    x[free] = spla.splu(sp.csc_matrix(k[np.ix_(free, free)])).solve(f[free])
    return x


def _system_modes(m, k, max_hz: float, basis: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """ω [rad/s] and elastic free-floating modes of (K, M) up to ``max_hz``, each scaled to unit strain energy
    (φᵀKφ = 1).

    Shift-invert Lanczos about σ = −1 s⁻² (K − σM is definite; M may be only semi-definite: massless
    grids), with more modes requested until one lies above ``max_hz`` (the dense pencil where Lanczos does not
    converge). With ``basis`` (:func:`motion_basis`:
    held frames, rigid joints) the modes of (BᵀKB, BᵀMB), all of them by the dense pencil of
    :func:`~activemirror.fem_import.reduction.craig_bampton.dense_modes` (massless directions follow statically,
    directions with neither stiffness nor mass drop out), back on the coordinates.
    """
    w2_max = (2 * np.pi * max_hz) ** 2
    if basis is not None:
        w2, phi = dense_modes(basis.T @ k @ basis, basis.T @ m @ basis)
        phi = basis @ phi
    else:
        ks, ms = sp.csc_matrix(k), sp.csc_matrix(m)
        n_want = 120
        while True:
            n_want = min(n_want, k.shape[0] - 2)
            try:
                w2, phi = spla.eigsh(ks, k=n_want, M=ms, sigma=-1.0, which="LM")
            except (spla.ArpackError, RuntimeError):   # a direction with neither stiffness nor mass
                return _system_modes(m, k, max_hz, np.eye(k.shape[0]))
            if w2.max() > w2_max or n_want >= k.shape[0] - 2:
                break
            n_want *= 2
    keep = (w2 > (2 * np.pi * 1e-2) ** 2) & (w2 <= w2_max)   # the six rigid-body modes have no deformation
    phi = phi[:, keep]
    return np.sqrt(w2[keep]), phi / np.sqrt(np.einsum("ij,ij->j", phi, k @ phi))


def _compress(x: np.ndarray, weight: np.ndarray, tol: float, scale: float) -> np.ndarray:
    """Columns spanning x (m, c) in the norm of ``weight`` (Cholesky factor) down to ``tol`` × ``scale``."""
    if x.shape[1] == 0:
        return x
    u, s, _ = np.linalg.svd(weight.T @ x, full_matrices=False)
    keep = s > tol * scale
    return sla.solve_triangular(weight.T, u[:, keep], lower=False)


def _independent(x: np.ndarray, weight: np.ndarray, tol: float = 1e-8) -> np.ndarray:
    """Columns spanning x in the norm of ``weight`` (Cholesky factor), down to ``tol`` of its largest direction."""
    if x.shape[1] == 0:
        return x
    u, s, _ = np.linalg.svd(weight.T @ x, full_matrices=False)
    return sla.solve_triangular(weight.T, u[:, s > tol * s.max()], lower=False)


def _factor(a: np.ndarray) -> np.ndarray:
    """Cholesky factor of ``a``; where ``a`` is only semi-definite (a mass without the rotations no mass follows,
    a stiffness with a round-off negative direction), of ``a`` with its eigenvalues raised to at least 1e-9 of
    the largest, a definite norm that equals ``a``'s to that share."""
    try:
        return sla.cholesky(a, lower=True)
    except np.linalg.LinAlgError:
        e, v = np.linalg.eigh(0.5 * (a + a.T))
        e = np.maximum(e, 1e-9 * np.abs(e).max())
        return sla.cholesky((v * e) @ v.T, lower=True)


def _diagonalize(t: np.ndarray, mff: np.ndarray, kff: np.ndarray, lk: np.ndarray) -> np.ndarray:
    """``t`` combined to columns that diagonalize K_ff and M_ff: M-orthonormal where M_ff is definite on them,
    else (massless combinations, whose modal mass is zero) of the median M-orthonormal column's energy in the
    norm ``lk`` (Cholesky factor); combinations with neither mass nor stiffness (a drilling rotation that no DOF
    of the set carries) are left out."""
    mt = t.T @ mff @ t
    kt = t.T @ kff @ t
    try:
        _, q = sla.eigh(0.5 * (kt + kt.T), 0.5 * (mt + mt.T))
        return t @ q
    except np.linalg.LinAlgError:
        pass
    t = _independent(t, lk)          # in the definite norm first: the columns may be dependent to round-off
    mt, kt = t.T @ mff @ t, t.T @ kff @ t
    kn = (lk.T @ t).T @ (lk.T @ t)
    mu, q = sla.eigh(0.5 * (mt + mt.T), 0.5 * (kn + kn.T))      # M q = μ K q, qᵀKq = 1
    massive = mu > 1e-12 * mu.max()
    stiff = np.einsum("ij,ij->j", q, kt @ q) > 1e-9
    keep = massive | stiff
    # massive columns of unit modal mass (stiffness ω² = 1/μ); massless ones of the median massive column's
    # stiffness, so that the matrices keep one scale
    scale = np.where(massive, 1.0 / np.sqrt(np.maximum(mu, 1e-300)), 1.0 / np.sqrt(np.median(mu[massive])))
    order = np.argsort(-mu)
    order = order[keep[order]]
    return (t @ q * scale)[:, order]


def _energy_range(kff: np.ndarray, mff: np.ndarray) -> np.ndarray | None:
    """Orthonormal columns spanning the directions that K_ff or M_ff touches (each scaled to its largest), or
    None where that is every direction."""
    h = kff / max(np.abs(kff).max(), 1e-300) + mff / max(np.abs(mff).max(), 1e-300)
    e, v = np.linalg.eigh(0.5 * (h + h.T))
    keep = e > 1e-12 * e.max()
    return None if keep.all() else v[:, keep]


def _body_basis(mff: np.ndarray, kff: np.ndarray, statics: np.ndarray, modes: np.ndarray,
                settings: InterfaceReduction, static_scale: float, joint_rows: np.ndarray | None = None,
                omega=None) -> np.ndarray:
    """T_b (m, r): M_ff-orthonormal, K_ff-diagonal combinations of a body's modal coordinates (its M_ff, K_ff); with
    ``joint_rows`` (c, m), the rows of the rigid joints on them, also the body's static shapes under those joints'
    reaction loads, K_ff⁻¹Gᵀ, so that the joints keep their rank (Gᵀ in the range of T_b's constraint rows).
    ``omega``: the modes' circular frequencies [rad/s] (for :attr:`InterfaceReduction.kinetic`). Directions
    with neither stiffness nor mass (a drilling rotation that no DOF of the set carries) hold no energy and are
    left out first."""
    rng = _energy_range(kff, mff)
    if rng is not None:
        rows = None if joint_rows is None else joint_rows @ rng
        return rng @ _body_basis(rng.T @ mff @ rng, rng.T @ kff @ rng, rng.T @ statics, rng.T @ modes, settings,
                                 static_scale, rows, omega)
    w2 = np.linalg.eigvalsh(kff)
    # strain-energy norm; a body with a zero-stiffness direction (its frame grid does not fix it) gets a
    # small mass shift there so that the norm stays definite
    shift = max(1e-9 * abs(w2).max(), 0.0) if w2.min() <= 1e-9 * abs(w2).max() else 0.0
    k_norm = kff + shift * mff
    lk = _factor(k_norm)
    lm = _factor(mff)
    a = _compress(statics, lk, settings.static_tol, static_scale)
    if a.shape[1]:   # M-orthonormal static part; the mode shapes without it
        qa, _ = np.linalg.qr(lm.T @ a)
        a = sla.solve_triangular(lm.T, qa, lower=False)
        modes = modes - a @ (a.T @ (lm @ (lm.T @ modes)))
    z = _compress(modes, lk, settings.mode_tol, 1.0)
    if settings.kinetic and modes.shape[1]:     # ω φ in the mass norm: φ has unit strain energy, ω²φᵀMφ = 1
        z = np.hstack([z, _compress(modes * omega, lm, settings.mode_tol, 1.0)])
        z = _independent(z, lk)
    t = np.hstack([a, z])
    if joint_rows is not None and joint_rows.shape[0]:
        r = sla.cho_solve((lk, True), joint_rows.T)                 # reaction shapes K⁻¹Gᵀ
        if t.shape[1]:                                                # their part outside span(t), K-orthogonal
            qt, _ = np.linalg.qr(lk.T @ t)
            r = r - sla.solve_triangular(lk.T, qt @ (qt.T @ (lk.T @ r)), lower=False)
        u, sv, _ = np.linalg.svd(lk.T @ r, full_matrices=False)
        ref = np.linalg.norm(lk.T @ sla.cho_solve((lk, True), joint_rows.T), axis=0).max(initial=0.0)
        keep = sv > 1e-8 * max(ref, 1e-300)
        t = np.hstack([t, sla.solve_triangular(lk.T, u[:, keep], lower=False)])
    if t.shape[1] == 0:
        return t
    return _diagonalize(t, mff, kff, lk)


def reduce_body(body: FlexibleBody, t: np.ndarray) -> FlexibleBody:
    """The body on the modal coordinates ζ = T η (every FFRF term is linear in the basis)."""
    m = t.T @ body.mass_reduced @ t
    k = t.T @ body.stiffness_reduced @ t
    d = t.T @ body.damping_reduced @ t
    return replace(body, basis=body.basis @ t, mass_reduced=0.5 * (m + m.T), stiffness_reduced=0.5 * (k + k.T),
                   damping_reduced=0.5 * (d + d.T), m_phit_psi=body.m_phit_psi @ t,
                   m_xref_tilde_psi=body.m_xref_tilde_psi @ t)


#: A massless column of a reduced body gets this share of the mass that would put its root at the body's highest
#: frequency: a root 1000 times higher, far above any integrator step, and a definite mass matrix for Exudyn.
MASSLESS_MASS_SHARE = 1.0e-6


def _with_massless_mass(body: FlexibleBody) -> FlexibleBody:
    """``body`` (K- and M-diagonal basis) with each massless column given :data:`MASSLESS_MASS_SHARE` of the mass
    that would put its root at the body's highest one. Its mass matrix is then definite: a mass at round-off
    (the combinations of rotations without rotary inertia) makes Exudyn's initial accelerations and its
    one-iteration Newton steps blow up, where the Craig–Bampton bodies' exactly zero rows do not."""
    m, k = np.diag(body.mass_reduced), np.diag(body.stiffness_reduced)
    massive = m > 1e-12 * max(m.max(initial=0.0), 1e-300)
    if massive.all() or not massive.any():
        return body
    w2_max = float(np.max(k[massive] / m[massive]))
    mass = body.mass_reduced.copy()
    idx = np.flatnonzero(~massive)
    mass[idx, idx] += MASSLESS_MASS_SHARE * np.maximum(k[idx], 0.0) / w2_max
    return replace(body, mass_reduced=mass)


def stiffened(structure: Structure, joints, scale: float) -> Structure:
    """Copy of ``structure`` with the rotation stiffness [N·m/rad] of the joints named ``joints`` times ``scale``.

    Raises
    ------
    ConfigError
        If a name is not a joint of ``structure``.
    """
    by_name = {j.name: j for j in structure.joints}
    for name in joints:
        if name not in by_name:
            raise ConfigError(f"interface reduction: no joint {name!r} in structure {structure.name!r} to stiffen")
        k = np.array(by_name[name].stiffness, float)
        k[3:, 3:] *= scale
        structure = structure.with_joint(name, stiffness=k)
    return structure


def reduce_interfaces(structure: Structure, settings: InterfaceReduction | None = None, *,
                      keep_larger: bool = True, stiffened_joints=()) -> Structure:
    """Copy of ``structure`` with every flexible body reduced to its system-level static and modal shapes.

    Parameters
    ----------
    structure : Structure
        Typically the Craig–Bampton bodies of :func:`~.from_fe.structure_from_components`.
    settings : InterfaceReduction, optional
        Default :data:`DEFAULT_INTERFACE`.
    keep_larger : bool
        Reduce every flexible body even where its new basis is not smaller; False keeps such a body as it is.
    stiffened_joints : sequence of str
        Joints a what-if may stiffen (e.g. the petal hinges): the bases also hold the system modes of the
        structure with them stiffened (:attr:`InterfaceReduction.stiffened_hz`, :data:`STIFFENED_SCALES`); more
        modal coordinates, for the plants of such what-ifs.

    Returns
    -------
    Structure
        Same joints, actuators and body frames; fewer modal coordinates (module docstring).
    """
    settings = settings or DEFAULT_INTERFACE
    m, k, blocks = linearized_matrices(structure)
    x = _static_responses(structure, k, blocks)
    dense = _constrained(structure) or k.shape[0] <= DENSE_SIZE
    omega, phi = _system_modes(m, k, settings.max_hz, motion_basis(structure, blocks) if dense else None)
    for scale in STIFFENED_SCALES if len(stiffened_joints) and settings.stiffened_hz > 0 else ():
        stiff = stiffened(structure, stiffened_joints, scale)
        m_s, k_s, _ = linearized_matrices(stiff)
        omega_s, phi_s = _system_modes(m_s, k_s, settings.stiffened_hz,
                                       motion_basis(stiff, blocks) if dense else None)
        omega, phi = np.concatenate([omega, omega_s]), np.hstack([phi, phi_s])
    compliance = np.einsum("ij,ij->j", x, actuator_pair_loads(structure, blocks))
    static_scale = float(np.sqrt(np.max(compliance)))
    g = rigid_joint_rows(structure, blocks)
    bodies = []
    for b, body in enumerate(structure.bodies):
        if not isinstance(body, FlexibleBody) or body.n_modes == 0:
            bodies.append(body)
            continue
        rows = slice(blocks[b].start + 6, blocks[b].stop)
        gb = g[:, rows]
        gb = gb[np.abs(gb).max(axis=1, initial=0.0) > 0]
        t = _body_basis(body.mass_reduced, body.stiffness_reduced, x[rows], phi[rows], settings, static_scale, gb,
                        omega)
        if keep_larger is False and t.shape[1] >= body.n_modes:
            bodies.append(body)
            logger.info("body %r: %d modal coordinates kept (the reduction would have %d)", body.name,
                        body.n_modes, t.shape[1])
            continue
        bodies.append(_with_massless_mass(reduce_body(body, t)))
        logger.info("body %r: %d -> %d modal coordinates", body.name, body.n_modes, t.shape[1])
    logger.info("interface reduction of %r: %d -> %d coordinates (frames and modal coordinates)", structure.name,
                k.shape[0], sum(6 + b.n_modes for b in bodies))
    return structure.with_(bodies=tuple(bodies))
