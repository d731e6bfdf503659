"""Reference satellite built on MYSTRAN (coarse preset): the acceptance checks of the model.

The default build solves the modes with scipy's Sturm-checked shift-invert slices on MYSTRAN's assembled A-set
K and M (``eigen_solver="scipy"``; MYSTRAN SOL 103 only as its fallback) and the influence functions with
MYSTRAN SOL 101.

Every reference value is independent of the solver: the single-DOF hinge estimate, the closed-form piston
frequency of a mirror on its axial bearings, the exact piston eigenvector of the actuator flexibility
(1/(2 k_axial)), Maxwell reciprocity, and the masses booked while the deck was written.
"""

import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest

from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reference.build import build_reference_model
from activemirror.fem_import.reference.components import load_components, rigid_properties
from activemirror.fem_import.reference.info import model_info

pytestmark = pytest.mark.mystran


@pytest.fixture(scope="module")
def baseline(tmp_path_factory, mystran_exe):
    out = tmp_path_factory.mktemp("coarse_baseline")
    build_reference_model("coarse", hinge="baseline", out_dir=out)
    return out


@pytest.fixture(scope="module")
def baseline_info(baseline):
    return model_info(baseline)


def test_rigid_body_modes_and_no_spurious_eigenvalues(baseline):
    """Free-free: exactly six modes below 0.05 Hz, none negative beyond round-off and none near the
    Lanczos shift σ = −1 rad²/s² (the signature of singular massless DOFs, docs/design/mystran.md §1)."""
    modes = load_femodel(baseline / "femodel.h5").modes
    f = modes.frequencies_hz
    assert int(np.sum(f < 0.05)) == 6
    assert f[6] > 0.05
    assert modes.eigenvalues.min() > -((2 * math.pi * 0.05) ** 2)
    assert not np.any(np.abs(modes.eigenvalues + 1.0) < 0.5)


def test_petal_hinge_modes_baseline(baseline_info):
    """Study §2: first petal modes at 6 Hz; the hinge stiffness is the single-DOF estimate k = (2πf)²J."""
    assert baseline_info["petal_hinge_hz"] == pytest.approx(6.0, abs=1.0)


def test_petal_hinge_modes_stiffened(tmp_path_factory, mystran_exe):
    """Study §11: the stiffened hinges lift the first petal modes to at least 20 Hz."""
    out = tmp_path_factory.mktemp("coarse_stiffened")
    build_reference_model("coarse", hinge="stiffened", out_dir=out, figures=False)
    assert model_info(out)["petal_hinge_hz"] >= 20.0


def test_spike_bending(baseline_info):
    """Study §11: first spike bending about 20 Hz (within ±4 Hz)."""
    assert baseline_info["spike_bending_hz"] == pytest.approx(20.0, abs=4.0)


def test_central_mirror_piston_closed_form(baseline):
    """The central mirror's piston against its back-plane is held only by the 2·36 bearings of 1 N/m:
    ω² = K (1/m + 1/(M − m)) (two-body closed form, m = mirror + stingers, M = satellite). Axisymmetry
    decouples it from tip/tilt; the rest of the satellite is rigid at 0.56 Hz (its first elastic mode is
    the solar panels' at 1.7 Hz, so the recoil mass is quasi-static within (0.56/1.7)² ≈ 0.1)."""
    model = load_femodel(baseline / "femodel.h5")
    comp = load_components(baseline / "components.h5")
    act = comp["actuators"]
    central = act["group"] == 0
    stinger_grids = np.concatenate([act["stinger"][central], act["stinger"][central] - 1])
    mass = comp["grid_mass"]
    ids = comp["grid_ids"]
    m = comp["components"]["central_mirror"]["mass"] + mass[np.searchsorted(ids, stinger_grids)].sum()
    total = model.mass.mass
    k = 2 * 36 * 1.0
    expected = math.sqrt(k * (1 / m + 1 / (total - m))) / (2 * math.pi)
    f = model.modes.frequencies_hz
    sel = (f > 0.05) & (f < 1.0)
    closest = f[sel][np.argmin(np.abs(f[sel] - expected))]
    assert closest == pytest.approx(expected, rel=0.01)


def test_mirror_axial_modes_below_1hz(baseline_info):
    """Each of the seven mirrors has its axial piston below 1 Hz (held by the 1 N/m bearings only)."""
    assert len(baseline_info["mirror_axial_modes_hz"]) >= 7
    assert max(baseline_info["mirror_axial_modes_hz"]) < 1.0


def test_flexibility_symmetric_positive_definite(baseline):
    """K̄⁻¹ recomputed from the saved influence functions: Maxwell symmetry to 1e-6 relative, positive definite."""
    model = load_femodel(baseline / "femodel.h5")
    f = model.influence.spoint_displacements[:, np.searchsorted(model.spoint_ids, model.influence.load_spoint_ids)]
    assert np.max(np.abs(f - f.T)) / np.max(np.abs(f)) < 1e-6
    assert np.linalg.eigvalsh(0.5 * (f + f.T)).min() > 0


def test_flexibility_piston_eigenvector(baseline):
    """A unit force on every actuator of one mirror is balanced at each actuator by its two 1 N/m bearings,
    so the mirror moves rigidly by 1/(2·1 N/m) = 0.5 m and nothing else moves: F·1_k = 0.5·1_k exactly."""
    model = load_femodel(baseline / "femodel.h5")
    f = model.actuator_flexibility()
    group = model.actuators.group
    for k in range(7):
        ones = (group == k).astype(float)
        np.testing.assert_allclose(f @ ones, 0.5 * ones, atol=1e-6 * 0.5)  # OP2 single precision


def test_gpwg_matches_booked_masses(baseline):
    """MYSTRAN's grid-point weight generator (mass, centre of mass, inertia) equals the lumped masses and
    CONM2 inertias booked while the deck was written (single-precision OP2: 1e-6)."""
    model = load_femodel(baseline / "femodel.h5")
    comp = load_components(baseline / "components.h5")
    own = sum(c["inertia"] - rigid_properties(model.grid_xyz[np.isin(model.grid_ids, c["grid_ids"])],
                                               comp["grid_mass"][np.isin(comp["grid_ids"], c["grid_ids"])])[2]
              for c in comp["components"].values())
    mass, cg, inertia = rigid_properties(model.grid_xyz, comp["grid_mass"][np.searchsorted(comp["grid_ids"], model.grid_ids)], own)
    assert model.mass.mass == pytest.approx(mass, rel=1e-6)
    np.testing.assert_allclose(model.mass.center_of_mass, cg, atol=1e-5)
    np.testing.assert_allclose(model.mass.inertia, inertia, rtol=0, atol=1e-6 * np.abs(inertia).max())


def test_info_cli_json_and_table(baseline):
    """`activemirror model info DIR --json` prints the named facts; without --json the mass-budget table."""
    out = subprocess.run([sys.executable, "-m", "activemirror.cli", "model", "info", str(baseline), "--json"],
                         capture_output=True, text=True, check=True).stdout
    info = json.loads(out)
    for key in ("total_mass_kg", "center_of_mass_m", "principal_inertia_kgm2", "dof_modal_deck",
                "n_modes_le_1000hz", "first_frequencies", "petal_hinge_hz", "spike_bending_hz", "spoint_flexibility"):
        assert key in info
    assert len(info["first_frequencies"]) == 30
    table = subprocess.run([sys.executable, "-m", "activemirror.cli", "model", "info", str(baseline)],
                           capture_output=True, text=True, check=True).stdout
    assert "petal_backplane_6" in table and "GPWG total" in table


def test_rebuild_reuses_results(baseline):
    """Same inputs: the build returns from build.json without solving again."""
    start = time.perf_counter()
    build_reference_model("coarse", hinge="baseline", out_dir=baseline)
    assert time.perf_counter() - start < 10.0


def test_figures_and_vtu(baseline):
    """PNG figures and a VTU with mode shapes readable by meshio."""
    import meshio

    for name in ("actuator_map", "mesh_top", "mesh_3d", "petal_mode", "spike_mode"):
        assert (baseline / "figures" / f"{name}.png").stat().st_size > 10_000
    mesh = meshio.read(baseline / "vtk" / "reference_mesh.vtu")
    assert "mode_007" in mesh.point_data and mesh.points.shape[0] == load_femodel(baseline / "femodel.h5").grid_ids.size
