"""Bad input: one test per case, each a NastranImportError (a ValueError) naming the file and what to do."""

from __future__ import annotations

import shutil
import struct

import pytest

from activemirror.errors import NastranImportError
from activemirror.fem_import.dmig import read_dmig
from activemirror.fem_import.f06 import read_f06_eigenvalues
from activemirror.fem_import.op2 import mass_normalized, read_op2_gpwg, read_op2_modes, read_op2_static
from activemirror.fem_import.op4 import read_mystran_output4, read_op4


@pytest.mark.parametrize(
    ("reader", "suffix"),
    [(read_op2_modes, "op2"), (read_op2_static, "op2"), (read_op4, "op4"), (read_f06_eigenvalues, "f06"),
     (read_dmig, "pch"), (read_mystran_output4, "OU1")],
)  # fmt: skip
def test_missing_file(tmp_path, reader, suffix):
    path = tmp_path / f"absent.{suffix}"
    with pytest.raises(NastranImportError, match="not found") as info:
        reader(path)
    assert str(path) in str(info.value) and "check the path" in str(info.value)


def test_truncated_op2(validation_dir, tmp_path):
    data = (validation_dir / "plate_py/plate_py.op2").read_bytes()
    path = tmp_path / "plate_py.op2"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(NastranImportError) as info:
        read_op2_modes(path)
    msg = str(info.value)
    assert str(path) in msg and "in table OUGV1" in msg and "truncated" in msg and "rerun" in msg
    assert info.value.__cause__ is not None


def test_not_an_op2(tmp_path):
    path = tmp_path / "notes.op2"
    path.write_text("this is a text file\n" * 20)
    with pytest.raises(NastranImportError, match="not an OP2") as info:
        read_op2_modes(path)
    assert str(path) in str(info.value)


def test_truncated_output4(tmp_path):
    header = struct.pack("<4i", 3, 3, 1, 2) + b"KGG     "
    column = struct.pack("<3i", 1, 1, 6) + struct.pack("<3d", 1.0, 2.0, 3.0)
    record = struct.pack("<i", len(column)) + column + struct.pack("<i", len(column))
    path = tmp_path / "model.OU1"
    path.write_bytes(struct.pack("<i", 24) + header + struct.pack("<i", 24) + record[:-10])
    with pytest.raises(NastranImportError) as info:
        read_op4(path)
    msg = str(info.value)
    assert (
        str(path) in msg
        and "record 2 (column of KGG)" in msg
        and "truncated" in msg
        and "rerun MYSTRAN" in msg
    )


def test_garbled_output4_markers(tmp_path):
    header = struct.pack("<4i", 1, 1, 1, 2) + b"KGG     "
    path = tmp_path / "model.OU1"
    path.write_bytes(struct.pack("<i", 24) + header + struct.pack("<i", 28))
    with pytest.raises(NastranImportError, match=r"record 1 \(matrix header\).*markers 24 and 28 differ"):
        read_mystran_output4(path)


def test_modes_asked_of_op2_with_lama_but_no_eigenvectors(validation_dir):
    """good_sine.op2 (SOL 111) holds LAMA and frequency-response displacements, no eigenvectors."""
    with pytest.raises(
        NastranImportError, match=r"good_sine\.op2 holds eigenvalues \(LAMA\) but no eigenvector"
    ) as info:
        read_op2_modes(validation_dir / "good_sine/good_sine.op2")
    assert "DISP(PLOT)" in str(info.value)


def test_modes_asked_of_static_op2(validation_dir):
    """static_solid_shell_bar_kelm.op2 is a SOL 101 run with DMAP matrices only."""
    with pytest.raises(NastranImportError, match="holds no eigenvectors.*not the OP2 of a normal-modes run"):
        read_op2_modes(validation_dir / "sol_101_elements/static_solid_shell_bar_kelm.op2")


def test_static_asked_of_frequency_response_op2(validation_dir):
    with pytest.raises(NastranImportError, match=r"analysis code\(s\) \[5\].*SOL 101"):
        read_op2_static(validation_dir / "good_sine/good_sine.op2")


def test_gpwg_asked_of_op2_without_it(validation_dir):
    with pytest.raises(NastranImportError, match="no grid point weight table.*PARAM,GRDPNT"):
        read_op2_gpwg(validation_dir / "plate_py/plate_py.op2")


def test_f06_without_eigenvalue_table(tmp_path):
    path = tmp_path / "static.f06"
    path.write_text(
        "1    STATICS                                   PAGE 1\n\n  D I S P L A C E M E N T   V E C T O R\n"
    )
    with pytest.raises(
        NastranImportError, match=r"no REAL EIGENVALUES table in F06 file .*static\.f06.*SOL 103"
    ):
        read_f06_eigenvalues(path)


def test_f06_of_a_failed_run(tmp_path):
    path = tmp_path / "failed.f06"
    path.write_text(
        " *** USER FATAL MESSAGE 9050 (SEKRRS)\n     RUN TERMINATED DUE TO EXCESSIVE PIVOT RATIOS\n"
    )
    with pytest.raises(
        NastranImportError, match="reported a fatal error.*USER FATAL MESSAGE 9050.*fix the deck"
    ):
        read_f06_eigenvalues(path)


def test_mass_normalisation_without_generalized_mass(validation_dir):
    modes = read_op2_modes(validation_dir / "plate_py/plate_py.op2")
    with pytest.raises(NastranImportError, match="plate_py.op2: cannot mass-normalise.*EIGRL NORM=MASS"):
        mass_normalized(modes)


def test_dmig_file_without_dmig(validation_dir, tmp_path):
    path = tmp_path / "bulk.pch"
    path.write_text("GRID           1              0.      0.      0.\n")
    with pytest.raises(NastranImportError, match=r"bulk\.pch holds no DMIG cards"):
        read_dmig(path)


def test_op4_that_no_reader_understands(validation_dir, tmp_path):
    path = tmp_path / "kgg.op4"
    shutil.copy(validation_dir / "matrices/testplate_kgg.op4", path)
    path.write_bytes(path.read_bytes()[:5000])
    with pytest.raises(
        NastranImportError, match=r"cannot read OP4 file .*kgg\.op4: pyNastran failed .* and so did"
    ):
        read_op4(path)
