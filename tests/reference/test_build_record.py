"""The build record (build.json) and FEModel metadata state how the eigen-solution ran and where it ends.

Coarse preset, both eigen-solvers: the MYSTRAN route's one slice (one worker) is checked against the MYSTRAN
run it describes; the scipy route's slices against their Sturm counts and the matrices file it leaves.
"""

import json
import math

import numpy as np
import pytest

from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.matrices import load_matrices
from activemirror.fem_import.reference.build import MATRICES_FILE, build_reference_model
from activemirror.fem_import.reference.info import model_info

pytestmark = pytest.mark.mystran


@pytest.fixture(scope="module")
def coarse(tmp_path_factory, mystran_exe):
    out = tmp_path_factory.mktemp("coarse_record")
    build_reference_model("coarse", out_dir=out, figures=False, eigen_solver="mystran")
    return out


@pytest.fixture(scope="module")
def coarse_scipy(tmp_path_factory, mystran_exe):
    out = tmp_path_factory.mktemp("coarse_record_scipy")
    build_reference_model("coarse", out_dir=out, figures=False)
    return out


def test_build_record_states_workers_rounds_and_slice_times(coarse):
    record = json.loads((coarse / "build.json").read_text())
    assert record["eigen_solver"] == record["inputs"]["eigen_solver"] == "mystran"
    assert record["inputs"]["workers"] == record["eigen_workers"] == 1
    assert record["eigen_slices"] == record["eigen_rounds"] == len(record["slices"]) == 1
    (sl,) = record["slices"]
    assert sl["round"] == 0 and sl["sigma_rad2_s2"] == -1.0
    # MYSTRAN's own CPU time of a single-threaded run cannot exceed its wall time (plus the 3-digit rounding)
    assert 0.0 < sl["cpu_s"] <= sl["wall_s"] * 1.01 + 0.05
    assert record["modal_cpu_s"] == pytest.approx(sl["cpu_s"])
    assert record["modal_round_cpu_s"] == pytest.approx(sl["cpu_s"])  # one round of one slice
    assert record["quiet_machine_estimate_s"] == pytest.approx(
        record["modal_round_cpu_s"] + record["static_cpu_s"] + record["python_cpu_s"])
    assert not (coarse / MATRICES_FILE).exists()


def test_cutoff_actually_reached_is_stated(coarse):
    """The coarse preset's 150 roots end far below 1000 Hz: the record, the metadata and `model info` all say
    the modes are complete only up to the highest one kept."""
    record = json.loads((coarse / "build.json").read_text())
    assert record["cutoff_reached"] is False
    assert record["complete_to_hz"] == record["highest_kept_hz"] == record["highest_computed_hz"]
    assert record["complete_to_hz"] < record["cutoff_hz"]
    fe = load_femodel(coarse / "femodel.h5")
    assert float(fe.metadata["complete_to_hz"]) == pytest.approx(record["complete_to_hz"])
    assert fe.metadata["eigen_workers"] == "1" and fe.metadata["eigen_rounds"] == "1"
    assert math.isclose(float(fe.metadata["slice_cpu_s"]), record["slices"][0]["cpu_s"], rel_tol=1e-2)
    info = model_info(coarse)
    assert info["highest_kept_hz"] == pytest.approx(record["highest_kept_hz"])
    assert info["cutoff_reached"] is False


def test_scipy_record_slices_and_sturm_counts(coarse_scipy):
    """scipy route: the record names the solver, each slice's Sturm count equals the number of kept modes
    below its shift (the coarse budget of 150 roots binds below its shifts' windows only at the top), and the
    Sturm points are ascending."""
    record = json.loads((coarse_scipy / "build.json").read_text())
    assert record["eigen_solver"] == record["inputs"]["eigen_solver"] == "scipy"
    assert record["inputs"]["build_version"] == "5"
    fe = load_femodel(coarse_scipy / "femodel.h5")
    assert fe.metadata["eigen_solver"] == "scipy"
    lam = fe.modes.eigenvalues
    for sl in record["slices"]:
        if sl["sigma_rad2_s2"] <= lam[-1]:
            assert np.count_nonzero(lam < sl["sigma_rad2_s2"]) == sl["sturm_count"]
    # the deflated restarts of each slice (ScipySlice.restarts) are recorded, with their total
    assert all(isinstance(sl["restarts"], int) and sl["restarts"] >= 0 for sl in record["slices"])
    assert record["eigen_restarts"] == sum(sl["restarts"] for sl in record["slices"])
    points = np.array(record["sturm_points"])
    assert np.all(np.diff(points[:, 0]) > 0) and np.all(np.diff(points[:, 1]) >= 0)
    assert record["complete_to_hz"] == record["highest_kept_hz"] < record["cutoff_hz"]
    assert record["quiet_machine_estimate_s"] == pytest.approx(
        record["modal_round_cpu_s"] + record["static_cpu_s"] + record["python_cpu_s"])


def test_scipy_build_leaves_the_a_set_matrices(coarse_scipy, tmp_path):
    """matrices.npz: the A-set K and M with the RBE2 links, symmetric, and the very matrices the reduction
    CLI's deck_matrices (the Craig–Bampton step's fallback) gets from the model's modal deck."""
    from activemirror.fem_import.reduction.nastran import deck_matrices

    mats = load_matrices(coarse_scipy / MATRICES_FILE)
    assert mats.set_name == "A" and mats.rigid_links is not None and mats.rigid_links.shape[1] == 2
    for mat in (mats.stiffness, mats.mass):
        assert abs(mat - mat.T).max() <= 1e-12 * abs(mat).max()
    ref = deck_matrices(coarse_scipy / "deck" / "reference_modes.bdf", tmp_path)
    np.testing.assert_array_equal(mats.dofs, ref.dofs)
    np.testing.assert_array_equal(mats.rigid_links, ref.rigid_links)
    assert (mats.stiffness != ref.stiffness).nnz == 0 and (mats.mass != ref.mass).nnz == 0


def test_a_failed_scipy_eigen_route_falls_back_to_mystran_slices(coarse, tmp_path, monkeypatch):
    # the standard stiffened-hinge model once stopped the scipy route ("slices … disagree in their overlap": the
    # near-double petal roots); the build must then give the MYSTRAN route's modes, and say so
    from activemirror.fem_import.reference import build
    from activemirror.fem_import.reference.eigen_scipy import ScipyEigenError

    def failing(*args, **kwargs):
        raise ScipyEigenError("slices at σ = -1 and 2.7e4 rad²/s² disagree in their overlap (test)")

    monkeypatch.setattr(build, "scipy_modes", failing)
    build_reference_model("coarse", out_dir=tmp_path, figures=False)
    record = json.loads((tmp_path / "build.json").read_text())
    assert record["inputs"]["eigen_solver"] == "scipy" and record["eigen_solver"] == "mystran"
    assert "disagree in their overlap" in record["eigen_fallback"]
    assert (tmp_path / MATRICES_FILE).is_file(), "the A-set matrices of this deck are kept for Craig–Bampton"
    # same modes as the build that asked for the MYSTRAN route itself
    got, want = load_femodel(tmp_path / "femodel.h5"), load_femodel(coarse / "femodel.h5")
    np.testing.assert_array_equal(got.modes.eigenvalues, want.modes.eigenvalues)
    assert got.metadata["eigen_solver"] == "mystran"
