"""Fixtures of the reduction tests: the toy satellite (exact K, M, all modes, K̄⁻¹ by a direct solve)."""

import numpy as np
import pytest

from activemirror.fem_import.reduction.examples import toy_satellite


@pytest.fixture(scope="session")
def toy():
    """5 × 5 mirror and back-plane grillages, 9 actuators, spike, bus: 60 grids, 360 DOFs, free-floating."""
    return toy_satellite()


@pytest.fixture(scope="session")
def round_off(toy):
    """Round-off bound of comparisons that involve the toy's eigensolution: ε·(f_max/f_1)², ε = 2.2e-16.

    The spread of the toy's elastic frequencies (13.9 Hz … 43.6 kHz) squared is the condition number of its
    stiffness over the elastic subspace; backward-stable solvers lose that many digits (≈ 2e-9 here).
    """
    f = toy.fe.modes.frequencies_hz[6:]
    return float(np.finfo(float).eps * (f.max() / f.min()) ** 2)
