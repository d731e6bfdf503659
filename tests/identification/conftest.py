"""Shared test data of the identification tests: a known truth to identify."""

import numpy as np
import pytest
from threadpoolctl import threadpool_limits


@pytest.fixture(autouse=True)
def _one_blas_thread():
    """One BLAS thread: the problems here are small, and BLAS threads competing for a few cores turn
    microsecond triangular solves into milliseconds."""
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def _random_spd(rng: np.random.Generator, n: int, lo: float = 1e3, hi: float = 1e4) -> np.ndarray:
    """Q diag(λ) Qᵀ with λ uniform in [lo, hi] N/m: diagonal ~ (lo + hi)/2, couplings ~ ±(hi - lo)/√(2n)."""
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return (q * rng.uniform(lo, hi, n)) @ q.T


@pytest.fixture
def random_spd():
    """The SPD stiffness builder ``random_spd(rng, n, lo=1e3, hi=1e4)`` [N/m]."""
    return _random_spd


@pytest.fixture
def truth():
    """n_act = 30: an SPD K̄ with eigenvalues in [1e3, 1e4] N/m and F₀ in ±10 mN (seed 20261213)."""
    rng = np.random.default_rng(20261213)
    return _random_spd(rng, 30), rng.uniform(-1e-2, 1e-2, 30)


def _piston_model(rng: np.random.Generator, n_groups: int = 3, per_group: int = 5, k_bearing: float = 1.0):
    """Mirrors whose elastic stiffness has the piston r_g in its null space, plus k_b I bearings [N/m].

    So K̄ r_g = k_b r_g exactly: the nearly free piston of the reference model (1 N/m bearings).
    """
    n = n_groups * per_group
    k = np.zeros((n, n))
    for g in range(n_groups):
        sl = slice(g * per_group, (g + 1) * per_group)
        q, _ = np.linalg.qr(np.c_[np.ones(per_group), rng.standard_normal((per_group, per_group - 1))])
        lam = np.r_[0.0, rng.uniform(2e3, 1e4, per_group - 1)]
        k[sl, sl] = (q * lam) @ q.T + k_bearing * np.eye(per_group)
    return k, np.repeat(np.arange(n_groups), per_group)


@pytest.fixture
def piston_model():
    """``(K̄, groups)`` of 3 mirrors × 5 actuators with a 1 N/m piston per mirror (seed 7)."""
    return _piston_model(np.random.default_rng(7))


@pytest.fixture(scope="session")
def coarse_stiffened_dir(tmp_path_factory):
    """Folder of the coarse reference model with the stiffened petal hinges (MYSTRAN, cached by deck hash).

    §11 asks for petal modes of at least 20 Hz for a satisfactory controller; the closed-loop identification
    tests use this variant (module docstrings say what the baseline 6 Hz hinges do instead).
    """
    from activemirror.fem_import.reference import build_reference_model

    path = build_reference_model("coarse", hinge="stiffened", out_dir=tmp_path_factory.mktemp("coarse_stiffened"),
                                 figures=False)
    return path.parent


@pytest.fixture(scope="session")
def coarse_baseline_dir(tmp_path_factory):
    """Folder of the coarse reference model with the baseline 6 Hz petal hinges (study §2; MYSTRAN, cached)."""
    from activemirror.fem_import.reference import build_reference_model

    path = build_reference_model("coarse", hinge="baseline", out_dir=tmp_path_factory.mktemp("coarse_baseline"),
                                 figures=False)
    return path.parent
