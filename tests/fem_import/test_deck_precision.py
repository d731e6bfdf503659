"""Decks written for MYSTRAN keep every digit of the user's values.

Reference: a spring chain with values an 8-character field rounds (k = 3.3333333333e-2 N/m, MPC coefficients
1.23456789e-3 and −0.9991996797): unit load on the actuator SPOINT S = a z₁ − b z₂ + c z₃ (MPC, either the SPOINT or
a grid dependent) gives by virtual work S = a²/k₁ + b²/k₂ + c²/k₃ (hand formula). Small fields would move it by
about 2e-6 (k₁ → .0333333, a → .0012346); MYSTRAN's single-precision OP2 holds it to about 1e-7.
"""

from __future__ import annotations

import numpy as np
import pytest

from activemirror.fem_import._pynastran import new_bdf, read_bdf
from activemirror.fem_import.deck import deck_text
from activemirror.fem_import.mystran import run_mystran
from activemirror.fem_import.op2 import read_op2_static

A, B, C = 1.23456789e-3, 0.9991996797, -0.333333333333
K1, K2, K3 = 3.3333333333e-2, 7.7777777777e-3, 1.1111111111e-2
MASS = 1.23456789e-5


def _chain(spoint_dependent: bool):
    bulk = new_bdf()
    bulk.add_grid(1, [0.0, 0.0, 0.0])
    for i, k in enumerate((K1, K2, K3)):
        bulk.add_grid(11 + i, [1.0 + i, 0.0, 0.0])
        bulk.add_celas2(101 + i, k, [11 + i, 1], c1=3, c2=3)
        bulk.add_conm2(201 + i, 11 + i, MASS)
    bulk.add_spc1(1, "123456", [1])
    bulk.add_spc1(1, "12456", [11, 12, 13])
    bulk.add_spoint([901])
    if spoint_dependent:
        bulk.add_mpc(2, [901, 11, 12, 13], [0, 3, 3, 3], [-1.0, A, -B, C])
    else:
        bulk.add_mpc(2, [12, 11, 901, 13], [3, 3, 0, 3], [-B, A, -1.0, C])
    return bulk


def _deck(bulk) -> str:
    return deck_text(bulk, sol=101, case_control=["SPC = 1", "MPC = 2", "DISP(PLOT) = ALL", "SUBCASE 1",
                                                  "  LOAD = 5"], extra_bulk=["SLOAD,5,901,1.0"])


@pytest.mark.parametrize("spoint_dependent", [True, False])
def test_written_deck_reads_back_with_every_digit(tmp_path, spoint_dependent):
    path = tmp_path / "chain.bdf"
    path.write_text(_deck(_chain(spoint_dependent)))
    back = read_bdf(str(path), xref=False)
    assert [back.elements[101 + i].k for i in range(3)] == [K1, K2, K3]
    assert [back.masses[201 + i].mass for i in range(3)] == [MASS] * 3
    coefficients = dict(zip(back.mpcs[2][0].nodes, back.mpcs[2][0].coefficients, strict=True))
    assert (coefficients[11], coefficients[12], coefficients[13]) == (A, -B, C)


def test_exact_cards_stay_in_small_field():
    bulk = _chain(True)
    bulk.add_celas2(104, 2.5, [11, 12], c1=3, c2=3)
    text = _deck(bulk)
    assert "CELAS2       104     2.5      11       3      12       3" in text.splitlines()
    assert any(line.startswith("CELAS2*              101") for line in text.splitlines())


@pytest.mark.mystran
@pytest.mark.parametrize("spoint_dependent", [True, False])
def test_mystran_reads_the_large_fields(spoint_dependent):
    run = run_mystran(_deck(_chain(spoint_dependent)), name=f"precision_chain_{int(spoint_dependent)}")
    result = read_op2_static(run.op2)
    s = result.displacements[0, list(result.point_ids).index(901), 0]
    hand = A**2 / K1 + B**2 / K2 + C**2 / K3  # virtual work, module docstring
    assert s == pytest.approx(hand, rel=3e-7)
    eight = 0.0012346**2 / 0.0333333 + 0.9992**2 / 0.0077778 + 0.3333333**2 / 0.0111111  # what small fields give
    assert abs(eight / hand - 1.0) > 1e-6
    assert np.isfinite(s)
