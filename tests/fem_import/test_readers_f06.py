"""F06 eigenvalue-table parser on text laid out as MSC/NX and MYSTRAN print it (the numbers are the reference).

Layouts copied from ``beam_modes.f06`` (Simcenter: heading, two column-title lines, rows, page break with a
``1`` in column 1) and from a MYSTRAN 18 F06 (blank line after the titles, ``*`` after negative eigenvalues).
"""

from __future__ import annotations

import numpy as np

from activemirror.fem_import.f06 import read_f06_eigenvalue_tables, read_f06_eigenvalues

HEADING = "                                              R E A L   E I G E N V A L U E S"
TITLES = [
    "   MODE    EXTRACTION      EIGENVALUE            RADIANS             CYCLES            GENERALIZED         GENERALIZED",
    "    NO.       ORDER                                                                       MASS              STIFFNESS",
]
PAGE = "1    SIMPLE BEAM EXAMPLE                                      SEPTEMBER   3, 2021  SIMCENTER NASTRAN  PAGE    13"


def row(mode: int, eigenvalue: float, mark: str = "") -> str:
    w = np.sqrt(abs(eigenvalue))
    return (f"{mode:9d}{mode:10d}{eigenvalue:20.6E}{mark}{w:19.6E}{w / 2 / np.pi:19.6E}"
            f"{1.0:19.6E}{eigenvalue:19.6E}")  # fmt: skip


def test_mystran_negative_eigenvalues_with_asterisk(tmp_path):
    path = tmp_path / "model.F06"
    lines = [HEADING, *TITLES, "", row(1, -4.582899e-10, "*"), row(2, 1.021928e02), ""]
    path.write_text("\n".join(lines))
    table = read_f06_eigenvalues(path)
    np.testing.assert_array_equal(table.modes, [1, 2])
    np.testing.assert_array_equal(table.eigenvalues, [-4.582899e-10, 1.021928e02])
    np.testing.assert_allclose(table.cycles[1], np.sqrt(1.021928e02) / 2 / np.pi, rtol=1e-6)


def test_table_continued_over_a_page_break_is_joined(tmp_path):
    path = tmp_path / "long.f06"
    lines = [HEADING, *TITLES, row(1, 10.0), row(2, 20.0), PAGE, "", HEADING, *TITLES, row(3, 30.0), ""]
    path.write_text("\n".join(lines))
    tables = read_f06_eigenvalue_tables(path)
    assert len(tables) == 1
    np.testing.assert_array_equal(tables[0].modes, [1, 2, 3])
    np.testing.assert_array_equal(tables[0].eigenvalues, [10.0, 20.0, 30.0])


def test_two_subcases_give_two_tables_and_the_first_is_default(tmp_path):
    path = tmp_path / "two.f06"
    lines = [HEADING, *TITLES, row(1, 10.0), row(2, 20.0), "", HEADING, *TITLES, row(1, 40.0), ""]
    path.write_text("\n".join(lines))
    tables = read_f06_eigenvalue_tables(path)
    assert [t.modes.tolist() for t in tables] == [[1, 2], [1]]
    np.testing.assert_array_equal(read_f06_eigenvalues(path).eigenvalues, [10.0, 20.0])
    assert "table 2" in tables[1].source


def test_rows_without_generalized_mass(tmp_path):
    path = tmp_path / "short.f06"
    path.write_text(
        "\n".join([HEADING, *TITLES, "        1         1   3.947842E+01   6.283185E+00   1.000000E+00", ""])
    )
    table = read_f06_eigenvalues(path)
    assert table.cycles[0] == 1.0
    assert np.isnan(table.generalized_mass[0]) and np.isnan(table.generalized_stiffness[0])
