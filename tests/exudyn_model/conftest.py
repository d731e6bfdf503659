"""Shared synthetic models of the Exudyn tests: the reductions' toy satellite split into Craig–Bampton bodies."""

import numpy as np
import pytest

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
