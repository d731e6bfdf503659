"""Shared synthetic models of the Exudyn tests: the reductions' toy satellite split into Craig–Bampton bodies."""

import numpy as np
import pytest
import scipy.linalg as sla

from activemirror.exudyn_model.plant import linearized_system
from activemirror.fem_import.reduction import assemble_components, component_models, split_components
from activemirror.fem_import.reduction.examples import toy_satellite

#: Fixed-interface modes kept per component (small bodies, fast tests).
N_FIXED = 6


@pytest.fixture(scope="session")
def toy():
    """Toy satellite (5 × 5 mirror, 9 actuators, k_axial = 1000 N/m): exact K, M, modes and K̄⁻¹."""
    return toy_satellite(5)


@pytest.fixture(scope="session")
def toy_parts(toy):
    """(split, components, assembled CB model) of the toy."""
    split = split_components(toy.fe, toy.matrices)
    comps = component_models(toy.fe, toy.matrices, n_modes=N_FIXED)
    return split, comps, assemble_components(toy.fe, split, comps)


@pytest.fixture(scope="session")
def toy_parts_fine(toy):
    """As :func:`toy_parts` with fixed-interface modes up to 2 kHz (for the comparison with the full FE)."""
    split = split_components(toy.fe, toy.matrices)
    comps = component_models(toy.fe, toy.matrices, cutoff_hz=2000.0)
    return split, comps, assemble_components(toy.fe, split, comps)


@pytest.fixture(scope="session")
def mirror_mass(toy_parts) -> float:
    """Mass of the toy mirror [kg]."""
    return float(next(c.total_mass for c in toy_parts[1] if c.name == "mirror"))


@pytest.fixture(scope="session")
def rng():
    return np.random.default_rng(5)


@pytest.fixture(scope="session")
def kernel_statics():
    """A function of an ExudynPlant with one path group giving (C, B, K) in the null space N of its constraints:
    C = ∂s/∂q N by forward differences of the exact actuator measurement, B = Nᵀ × the compiled path kernel's
    loads of a unit force per actuator, K = Nᵀ K_sym N from Exudyn's stiffness Jacobian at rest; the FFRF
    statics are C K⁺ B."""

    def statics(plant):
        sy = plant.system
        _, k, g = linearized_system(plant.exu, plant.mbs, plant.stepper.simulation_settings)
        q0 = sy.q_total()
        s0 = sy.actuator_displacement(q0)
        c = np.zeros((s0.size, q0.size))
        for j in range(q0.size):
            dq = q0.copy()
            dq[j] += 1e-7
            c[:, j] = (sy.actuator_displacement(dq) - s0) / 1e-7
        b = np.zeros((q0.size, s0.size))
        (group,) = sy.paths.groups
        local = q0[group.ltg] - group.q_ref
        for i in range(s0.size):
            sy.paths.set_force(np.eye(s0.size)[i])
            b[group.ltg, i] = group.user_force(local, np.zeros(local.size))
        sy.paths.set_force(np.zeros(s0.size))
        n = sla.null_space(g) if g.shape[0] else np.eye(k.shape[0])
        return c @ n, n.T @ b, n.T @ (0.5 * (k + k.T)) @ n

    return statics
