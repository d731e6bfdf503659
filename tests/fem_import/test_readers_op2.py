"""OP2 modal reader on OP2 files written here from known arrays (pyNastran's writer, docs/design/nastran-io.md §7).

The arrays are the reference: points out of order, an SPOINT and an EPOINT, MYSTRAN-style ``mode_cycles``
holding ω [rad/s], OUGV1 (CD frame) and BOUGV1 (basic), with and without an F06 beside the OP2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from activemirror.errors import NastranImportError
from activemirror.fem_import.op2 import MAX_NORM_TOL, mass_normalized, read_op2_eigenvalues, read_op2_modes
from activemirror.fem_import.results import POINT_GRID, POINT_SPOINT

# GRID 10, SPOINT 5, GRID 3, EPOINT 7 (type 3): unsorted on purpose.
NODE_GRIDTYPE = np.array([[10, 1], [5, 2], [3, 1], [7, 3]], dtype=np.int32)
OMEGA = np.array([10.0, 20.0])  # rad/s


def shapes_known(rng=None) -> np.ndarray:
    rng = rng or np.random.default_rng(20261213)
    return rng.uniform(-0.9, 0.9, size=(2, 4, 6)).astype(np.float32)


def write_modes_op2(path, data: np.ndarray, table: str = "OUGV1") -> None:
    from pyNastran.op2.op2 import OP2
    from pyNastran.op2.tables.oug.oug_eigenvectors import RealEigenvectorArray

    from activemirror.fem_import._pynastran import pynastran_log

    ev = RealEigenvectorArray.add_modal_case(
        table, NODE_GRIDTYPE, data, isubcase=1, modes=np.arange(1, 3), eigenvalues=OMEGA**2,
        mode_cycles=OMEGA, is_sort1=True, is_msc=True, title="KNOWN MODES",
    )  # fmt: skip
    ev.table_code = ev.data_code["table_code"] = 7
    ev.tCode = ev.data_code["tCode"] = 7000 + ev.data_code["tCode"] % 1000
    op2 = OP2(log=pynastran_log())
    op2.set_mode("msc")
    op2.eigenvectors[1] = ev
    op2.write_op2(str(path), post=-1, endian=b"<", nastran_format="msc")


def write_f06(path, eigenvalues, generalized_mass) -> None:
    """An F06 eigenvalue table in MYSTRAN's layout (a blank line after the heading)."""
    lines = [
        "                                            R E A L   E I G E N V A L U E S",
        "    MODE  EXTRACTION      EIGENVALUE           RADIANS              CYCLES            GENERALIZED         GENERALIZED",
        "   NUMBER   ORDER                                                                        MASS              STIFFNESS",
        "",
    ]
    for k, (lam, m) in enumerate(zip(eigenvalues, generalized_mass, strict=True), start=1):
        w = math.sqrt(abs(lam))
        lines.append(f"{k:9d}{k:8d}{lam:20.6E}{w:20.6E}{w / 2 / math.pi:20.6E}{m:20.6E}{lam * m:20.6E}")
    path.write_text("\n".join(lines + ["", ""]))


@pytest.mark.parametrize(("table", "frame"), [("OUGV1", "cd"), ("BOUGV1", "basic")])
def test_points_sorted_spoint_kept_epoint_dropped(tmp_path, table, frame):
    data = shapes_known()
    path = tmp_path / "known.op2"
    write_modes_op2(path, data, table)
    modes = read_op2_modes(path)
    np.testing.assert_array_equal(modes.point_ids, [3, 5, 10])
    np.testing.assert_array_equal(modes.point_types, [POINT_GRID, POINT_SPOINT, POINT_GRID])
    assert modes.frame == frame
    assert modes.shapes.dtype == np.float64
    np.testing.assert_array_equal(modes.shapes[:, 0], data[:, 2])  # GRID 3
    np.testing.assert_array_equal(modes.shapes[:, 2], data[:, 0])  # GRID 10
    np.testing.assert_array_equal(modes.shapes[:, 1, 0], data[:, 1, 0])  # SPOINT 5: column 0 only
    np.testing.assert_array_equal(modes.shapes[:, 1, 1:], 0.0)


def test_eigenvalues_from_header_not_mode_cycles(tmp_path):
    """``mode_cycles`` written as ω (MYSTRAN's habit, docs/design/mystran.md §2): frequencies must be ω/2π."""
    path = tmp_path / "known.op2"
    write_modes_op2(path, shapes_known())
    modes = read_op2_modes(path)
    np.testing.assert_allclose(modes.eigenvalues, OMEGA**2, rtol=1e-6)
    np.testing.assert_allclose(modes.frequencies_hz, OMEGA / (2 * np.pi), rtol=1e-6)
    table = read_op2_eigenvalues(path)
    np.testing.assert_allclose(table.cycles, OMEGA / (2 * np.pi), rtol=1e-6)


def test_no_lama_no_f06_gives_unknown_normalization(tmp_path):
    path = tmp_path / "known.op2"
    write_modes_op2(path, shapes_known())
    modes = read_op2_modes(path)
    assert modes.generalized_mass is None
    assert modes.normalization == "unknown"


def test_f06_beside_gives_generalized_mass(tmp_path):
    path = tmp_path / "model.OP2"
    write_modes_op2(path, shapes_known())
    write_f06(tmp_path / "model.F06", OMEGA**2, [1.0, 1.0])
    modes = read_op2_modes(path)
    np.testing.assert_array_equal(modes.generalized_mass, [1.0, 1.0])
    assert modes.normalization == "mass"


def test_f06_beside_of_another_run_is_ignored(tmp_path):
    path = tmp_path / "model.op2"
    write_modes_op2(path, shapes_known())
    write_f06(tmp_path / "model.f06", 4.0 * OMEGA**2, [1.0, 1.0])
    assert read_op2_modes(path).generalized_mass is None


def test_max_normalised_shapes_flagged_and_rescaled(tmp_path):
    data = shapes_known()
    data[0, 2, 4] = -1.0  # mode 1: largest |component| = 1 (GRID 3, R2)
    data[1, 0, 1] = 1.0  # mode 2: GRID 10, T2
    path = tmp_path / "model.op2"
    write_modes_op2(path, data)
    write_f06(tmp_path / "model.f06", OMEGA**2, [0.25, 4.0])
    modes = read_op2_modes(path)
    assert modes.normalization == "max"
    peaks = np.abs(modes.shapes).reshape(2, -1).max(axis=1)
    np.testing.assert_allclose(peaks, 1.0, atol=MAX_NORM_TOL)
    unit = mass_normalized(modes)
    assert unit.normalization == "mass"
    np.testing.assert_allclose(unit.shapes[0], modes.shapes[0] / 0.5, rtol=1e-12)
    np.testing.assert_allclose(unit.shapes[1], modes.shapes[1] / 2.0, rtol=1e-12)


def test_unknown_subcase_is_a_clear_error(tmp_path):
    path = tmp_path / "known.op2"
    write_modes_op2(path, shapes_known())
    with pytest.raises(NastranImportError, match=r"no modes for subcase 7; it has subcases \[1\]"):
        read_op2_modes(path, subcase=7)


def test_nx_tuple_keys_select_by_subcase(tmp_path):
    """NX OP2s key eigenvectors by tuples such as (1, 2, 1, 0, 0, '', '') (docs/design/nastran-io.md §3): selection uses
    the object's subcase, not the key."""
    from pyNastran.op2.op2 import read_op2

    from activemirror.fem_import._pynastran import pynastran_log
    from activemirror.fem_import.op2 import _select_eigenvectors

    path = tmp_path / "known.op2"
    write_modes_op2(path, shapes_known())
    op2 = read_op2(str(path), log=pynastran_log(), build_dataframe=False)
    op2.eigenvectors = {(1, 2, 1, 0, 0, "", ""): op2.eigenvectors[1]}
    assert _select_eigenvectors(op2, path, None).isubcase == 1
    assert _select_eigenvectors(op2, path, 1).isubcase == 1
