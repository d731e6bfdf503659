r"""Name the modes of the linearized system by where their strain energy is.

For a mode shape φ (ODE2 coordinates of ``mbs.ComputeODE2Eigenvalues``) the strain energy of every element is
evaluated at the configuration q₀ + εφ from the exact element outputs: ½ζᵀK_ffζ of each flexible body, the
actuator paths ½Σkδ², and each joint ½xᵀKx (x = local displacement and rotation). The mode is named after
the element with the largest share, e.g. ``"joint:hinge-3"`` for a petal hinge mode or ``"body:spike"`` for
a spike bending mode; rigid-body modes (no strain energy) are named ``"rigid"``. The joints' relative
motion in each mode comes from the same exact outputs (:func:`joint_mode_shapes`), and the damped modes of
:math:`M\ddot q + C\dot q + Kq = 0` with their complex eigenvectors from :func:`damped_mode_shapes`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from activemirror.exudyn_model.joint_motion import joint_motion

__all__ = ["strain_energy_shares", "name_modes", "joint_mode_shapes", "DampedModes", "damped_mode_shapes"]

_EPS = 1e-6


def _element_energies(plant) -> np.ndarray:
    exu, mbs, sy, st = plant.exu, plant.mbs, plant.system, plant.structure
    q = np.asarray(mbs.systemData.GetODE2Coordinates())
    out = exu.OutputVariableType
    e = []
    for b, data in zip(sy.bodies, st.bodies, strict=True):
        if b.flexible:
            z = q[b.modal_coords]
            e.append(0.5 * z @ data.stiffness_reduced @ z)
    acts = st.actuators
    total = 0.0 if sy.paths is None else sy.paths.potential_energy(sy.q_total())
    for i, o in enumerate(sy.actuator_objects):
        if acts.formulation == "body":
            d = np.asarray(mbs.GetObjectOutput(o, out.DisplacementLocal))
            k = np.array([acts.k_transverse, acts.k_transverse, acts.k_axial])
        else:
            d = np.asarray(mbs.GetObjectOutput(o, out.Displacement))
            k = np.where(np.abs(acts.axis[i]) > 0.5, acts.k_axial, acts.k_transverse)
        total += 0.5 * np.sum(k * d * d)
    e.append(total)
    compiled = None if sy.joints is None else sy.joints.coordinates(sy.q_total())
    for k, (o, j) in enumerate(zip(sy.joint_objects, st.joints, strict=True)):
        if j.rigid:             # a constraint stores no energy
            e.append(0.0)
            continue
        x = compiled[k] if o is None else np.r_[mbs.GetObjectOutput(o, out.DisplacementLocal),
                                                mbs.GetObjectOutput(o, out.Rotation)]
        e.append(0.5 * x @ j.stiffness @ x)
    return np.array(e)


def strain_energy_shares(plant, vectors: np.ndarray) -> tuple[list[str], np.ndarray]:
    """Element names and (n_modes, n_elements) strain-energy shares of the mode shapes ``vectors`` (columns).

    Rows of modes without strain energy (rigid-body modes) are zero. The plant's state is restored.
    """
    mbs = plant.mbs
    sd = mbs.systemData
    current = plant.exu.ConfigurationType.Current
    q0 = np.array(sd.GetODE2Coordinates(configuration=current))
    names = [f"body:{b.name}" for b, h in zip(plant.structure.bodies, plant.system.bodies, strict=True) if h.flexible]
    names += ["actuators"] + [f"joint:{j.name}" for j in plant.structure.joints]
    shares = np.zeros((vectors.shape[1], len(names)))
    try:
        for k in range(vectors.shape[1]):
            phi = vectors[:q0.size, k]
            sd.SetODE2Coordinates(q0 + _EPS * phi / max(np.abs(phi).max(), 1e-300), configuration=current)
            e = _element_energies(plant)
            total = e.sum()
            if total > 0:
                shares[k] = e / total
    finally:
        sd.SetODE2Coordinates(q0, configuration=current)
    return names, shares


def name_modes(plant, vectors: np.ndarray, frequencies_hz: np.ndarray, rigid_below_hz: float = 0.05) -> list[str]:
    """A name per mode: ``"rigid"`` below ``rigid_below_hz`` [Hz], else the element with most strain energy."""
    names, shares = strain_energy_shares(plant, vectors)
    return ["rigid" if f < rigid_below_hz or not s.any() else names[int(np.argmax(s))]
            for f, s in zip(frequencies_hz, shares, strict=True)]


def joint_mode_shapes(plant, vectors: np.ndarray) -> np.ndarray:
    """(n_modes, n_joints, 6) relative motion of every joint (:func:`~.joint_motion.joint_motion`: u [m], θ
    [rad] in the joint frame) per unit mode shape ``vectors`` (columns, ODE2 coordinates), by the exact outputs
    at q₀ + εφ (first order in ε). The plant's state is restored."""
    mbs, sy = plant.mbs, plant.system
    sd = mbs.systemData
    current = plant.exu.ConfigurationType.Current
    q0 = np.array(sd.GetODE2Coordinates(configuration=current))
    base = joint_motion(sy, sy.q_total())
    out = np.zeros((vectors.shape[1], base.shape[0], 6))
    try:
        for k in range(vectors.shape[1]):
            phi = vectors[:q0.size, k]
            scale = max(np.abs(phi).max(), 1e-300)
            sd.SetODE2Coordinates(q0 + _EPS * phi / scale, configuration=current)
            out[k] = (joint_motion(sy, sy.q_total()) - base) * scale / _EPS
    finally:
        sd.SetODE2Coordinates(q0, configuration=current)
    return out


@dataclass(frozen=True)
class DampedModes:
    r"""Damped modes of :math:`M\ddot q + C\dot q + Kq = 0` (:func:`damped_mode_shapes`), ascending in frequency.

    Attributes
    ----------
    frequencies_hz : (n_m,) float64
        Undamped frequencies |λ|/2π [Hz].
    damping_ratios : (n_m,) float64
        −Re λ/|λ| [-].
    eigenvalues : (n_m,) complex128
        λ with Im λ > 0 [rad/s] (the conjugates are the other half of each pair).
    shapes : (n, n_m) complex128
        Eigenvectors φ in the coordinates of M, C, K (through the constraints' null space N: φ = N φ_N with
        (λ² NᵀMN + λ NᵀCN + NᵀKN) φ_N = 0), each of unit Euclidean norm, largest component real and positive.
    """

    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    eigenvalues: np.ndarray
    shapes: np.ndarray


def damped_mode_shapes(mass, stiffness, damping, constraint_jacobian, f_min_hz: float = 1e-3) -> DampedModes:
    """The damped modes of :func:`~.plant.damped_modes` with their eigenvectors (the same pencil: constraints
    projected out through the null space of ``constraint_jacobian``, the first-order companion form, roots
    below ``f_min_hz`` [Hz] and overdamped real roots left out), scaled as Fan, Lin and Van Dooren (2004) so
    that each pair's backward error stays near round-off. Dense."""
    g = np.asarray(constraint_jacobian)
    basis = sla.null_space(g) if g.shape[0] else np.eye(np.shape(mass)[0])
    mn, kn, cn = (basis.T @ np.asarray(x) @ basis for x in (mass, stiffness, damping))
    n = mn.shape[0]
    # Fan–Lin–Van Dooren scaling λ = γμ, so that the companion form is balanced (backward error near ε)
    nm, nk, nc = (max(np.linalg.norm(x, 2), np.finfo(float).tiny) for x in (mn, kn, cn))
    gamma = np.sqrt(nk / nm)
    delta = 2.0 / (nk + nc * gamma)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-delta * kn, -gamma * delta * cn]])
    b = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), gamma**2 * delta * mn]])
    mu, vec = sla.eig(a, b)
    lam = gamma * mu
    keep = np.isfinite(lam) & (lam.imag > 0) & (np.abs(lam) > 2 * np.pi * f_min_hz)
    lam, vec = lam[keep], vec[:n, keep]
    order = np.argsort(np.abs(lam))
    lam, shapes = lam[order], basis @ vec[:, order]
    shapes /= np.linalg.norm(shapes, axis=0)
    big = shapes[np.argmax(np.abs(shapes), axis=0), np.arange(shapes.shape[1])]
    shapes *= np.conj(big) / np.abs(big)
    w = np.abs(lam)
    return DampedModes(w / (2 * np.pi), -lam.real / w, lam, shapes)
