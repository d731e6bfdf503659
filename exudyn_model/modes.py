"""Name the modes of the linearized system by where their strain energy is.

For a mode shape φ (ODE2 coordinates of ``mbs.ComputeODE2Eigenvalues``) the strain energy of every element is
evaluated at the configuration q₀ + εφ from the exact element outputs: ½ζᵀK_ffζ of each flexible body, the
actuator paths ½Σkδ², and each joint ½xᵀKx (x = local displacement and rotation). The mode is named after
the element with the largest share, e.g. ``"joint:hinge-3"`` for a petal hinge mode or ``"body:spike"`` for
a spike bending mode; rigid-body modes (no strain energy) are named ``"rigid"``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["strain_energy_shares", "name_modes"]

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
