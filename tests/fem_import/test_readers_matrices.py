"""OP4 (Nastran ASCII/binary and MYSTRAN OUTPUT4) and DMIG readers.

References: the binary/ASCII twins and the small named test matrices of ``shared/validation/nastran-examples/
matrices`` (README: "binary and ASCII copies of the same matrix"; pyNastran's op4 tests ``mat_b_dn`` binary
dense, ``mat_t_dn`` ASCII dense, ``mat_b_s1`` binary sparse of the same matrices), the DMIG terms as printed in
``dmig.pch``, and, for the MYSTRAN reader, files written here from known arrays with the record layout of
docs/design/mystran.md §2.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
import scipy.sparse as sp

from activemirror.fem_import.dmig import read_dmig
from activemirror.fem_import.op4 import read_mystran_output4, read_op4


def dense(matrix) -> np.ndarray:
    return matrix.toarray() if sp.issparse(matrix) else np.asarray(matrix)


def fortran_record(payload: bytes) -> bytes:
    n = struct.pack("<i", len(payload))
    return n + payload + n


def write_output4(path, matrices: dict[str, tuple[int, np.ndarray]]) -> None:
    """Write dense float64 matrices as MYSTRAN does (docs/design/mystran.md §2): header, one record per column, trailer."""
    out = b""
    for name, (form, a) in matrices.items():
        nrow, ncol = a.shape
        out += fortran_record(struct.pack("<4i", ncol, nrow, form, 2) + name.ljust(8).encode())
        for j in range(ncol):
            out += fortran_record(struct.pack("<3i", j + 1, 1, 2 * nrow) + a[:, j].astype("<f8").tobytes())
        out += fortran_record(struct.pack("<3i", ncol + 1, 1, 2) + bytes(16))
    path.write_bytes(out)


KNOWN = {
    "KGG": (1, np.array([[1000.0, -1000.0, 0.0], [-1000.0, 1250.0, -250.0], [0.0, -250.0, 250.0]])),
    "LTM": (2, np.arange(1.0, 13.0).reshape(3, 4) * np.array([1.0, -2.5e-7, 3.0e8, 0.0])),
    "EIGEN_VA": (2, np.array([[39.47841760435743], [157.91367041742973]])),
}


def test_mystran_output4_known_arrays(tmp_path):
    path = tmp_path / "model.OU1"
    write_output4(path, KNOWN)
    mats = read_mystran_output4(path)
    assert list(mats) == list(KNOWN)
    for name, (form, a) in KNOWN.items():
        assert mats[name].form == form
        assert mats[name].row_labels is None
        np.testing.assert_array_equal(mats[name].matrix, a)


@pytest.mark.parametrize("filename", ["model.OU3", "model.op4"])
def test_read_op4_dispatches_mystran_files(tmp_path, filename):
    """``.OUi`` goes straight to the own reader; under another name pyNastran fails and the fallback reads it."""
    path = tmp_path / filename
    write_output4(path, KNOWN)
    mats = read_op4(path)
    np.testing.assert_array_equal(mats["LTM"].matrix, KNOWN["LTM"][1])


def test_binary_kgg_equals_ascii_twin(validation_dir):
    binary = read_op4(validation_dir / "matrices/testplate_kgg.op4")["KGG"]
    ascii_ = read_op4(validation_dir / "matrices/testplate_kgg_ascii.op4")["KGG"]
    assert binary.matrix.shape == (726, 726)  # README: 121 grids x 6
    assert binary.form == ascii_.form == 6
    # The ASCII twin is printed as 1P,5E16.9 (10 significant digits): equal to half a unit in the 10th digit.
    np.testing.assert_allclose(dense(ascii_.matrix), dense(binary.matrix), rtol=5e-10, atol=0.0)
    np.testing.assert_array_equal(dense(ascii_.matrix) != 0, dense(binary.matrix) != 0)


@pytest.mark.parametrize("other", ["mat_t_dn.op4", "mat_b_s1.op4"])
def test_pynastran_test_matrices_agree_across_formats(validation_dir, other):
    ref = read_op4(validation_dir / "matrices/mat_b_dn.op4")
    mats = read_op4(validation_dir / "matrices" / other)
    assert set(mats) <= set(ref)
    for name, m in mats.items():
        np.testing.assert_allclose(dense(m.matrix), dense(ref[name].matrix), rtol=1e-6, err_msg=name)


def test_binary_test_matrices_hold_the_ascii_text_values(validation_dir):
    """mat_t_dn.op4 text: EYE10 = 1.0 on the diagonal (10 x 10, form 6); EYE5CD = -1.0 + 1.0i on the diagonal
    (5 x 5, type 4); NULL 3 x 3 has no stored column."""
    mats = read_op4(validation_dir / "matrices/mat_b_dn.op4")
    np.testing.assert_array_equal(dense(mats["EYE10"].matrix), np.eye(10))
    np.testing.assert_array_equal(dense(mats["EYE5CD"].matrix), (-1.0 + 1.0j) * np.eye(5))
    np.testing.assert_array_equal(dense(mats["NULL"].matrix), np.zeros((3, 3)))


def test_own_reader_equals_pynastran_on_nastran_binary_dense(validation_dir):
    """The OUTPUT4 layout is Nastran's non-sparse binary OP4: two independent readers agree on mat_b_dn."""
    path = validation_dir / "matrices/mat_b_dn.op4"
    ref = read_op4(path)
    own = read_mystran_output4(path)
    assert list(own) == list(ref)
    for name, m in own.items():
        np.testing.assert_array_equal(m.matrix, dense(ref[name].matrix), err_msg=name)


def test_extseout_op4(validation_dir):
    """README: se_test_n11.op4 holds KAA, MAA 105x105 (13 boundary grids x 6 + 27 modal), PA, MUG1."""
    mats = read_op4(validation_dir / "matrices/se_test_n11.op4")
    for name in ("KAA", "MAA"):
        k = dense(mats[name].matrix)
        assert k.shape == (105, 105)
        assert mats[name].form == 6
    assert {"PA", "MUG1"} <= set(mats)
    assert mats["PA"].matrix.shape == (105, 1)


def test_dmig_symmetric_terms_from_the_punch_text(validation_dir):
    """dmig.pch: KAAX is IFO 6 with 15 columns; its first terms read (101,1)(101,1) = 155.6,
    (102,1)(101,1) = -155.6, (102,1)(102,1) = 381.5, (105,1)(102,1) = -225.9."""
    kaax = read_dmig(validation_dir / "matrices/dmig.pch")["KAAX"]
    assert kaax.form == 6
    assert kaax.matrix.shape == (15, 15)
    np.testing.assert_array_equal(kaax.matrix, kaax.matrix.T)
    rows = [tuple(r) for r in kaax.row_labels]
    assert rows == sorted(rows)
    k = {(r, c): kaax.matrix[rows.index(r), rows.index(c)] for r in rows[:3] for c in rows[:3]}
    assert k[(101, 1), (101, 1)] == 155.6
    assert k[(102, 1), (101, 1)] == k[(101, 1), (102, 1)] == -155.6
    assert k[(102, 1), (102, 1)] == 381.5
    assert kaax.matrix[rows.index((105, 1)), rows.index((102, 1))] == -225.9


def test_dmig_rectangular_rows_sorted(validation_dir):
    """dmig.pch: RVA (IFO 9) column 1 = -3.162277660 at (301,1), +3.162277660 at (302,1); column 2 the same at
    (101,1), (102,1). The punch lists 301/302 first; rows come back in (id, component) order."""
    rva = read_dmig(validation_dir / "matrices/dmig.pch")["RVA"]
    assert rva.form == 9
    np.testing.assert_array_equal(rva.row_labels, [[101, 1], [102, 1], [301, 1], [302, 1]])
    np.testing.assert_array_equal(rva.col_labels, [[1, 0], [2, 0]])
    v = 3.162277660
    np.testing.assert_array_equal(rva.matrix, [[0.0, -v], [0.0, v], [-v, 0.0], [v, 0.0]])


def test_dmig_sparse_punch(validation_dir):
    """README: dmig_sparse.pch holds KAAX 36x36 and PAX."""
    mats = read_dmig(validation_dir / "matrices/dmig_sparse.pch")
    assert set(mats) == {"KAAX", "PAX"}
    kaax = mats["KAAX"]
    assert kaax.matrix.shape == (36, 36)
    assert kaax.matrix.dtype == np.float64
    np.testing.assert_array_equal(kaax.matrix, kaax.matrix.T)


def test_dmig_inside_a_complete_deck_equals_the_punch(validation_dir, tmp_path):
    punch = validation_dir / "matrices/dmig.pch"
    deck = tmp_path / "deck.bdf"
    deck.write_text("SOL 103\nCEND\nBEGIN BULK\n" + punch.read_text() + "ENDDATA\n")
    ref, mats = read_dmig(punch), read_dmig(deck)
    assert list(mats) == list(ref)
    for name, m in mats.items():
        np.testing.assert_array_equal(m.matrix, ref[name].matrix)
        np.testing.assert_array_equal(m.row_labels, ref[name].row_labels)
