"""A user's NX deck runs unedited: thermal materials and NX output PARAMs are left out with a warning.

Reference: the deck that ``test_readers_mystran.test_plate_py_mass_normalised_with_mystran_mgg`` writes after
removing MAT4 and the NX PARAMs by hand (and checks against the NX frequencies of plate_py's README). Leaving
them out automatically must give the same deck text, and the user's model must be left untouched.
"""

from __future__ import annotations

import logging

import pytest

from activemirror.errors import UnsupportedCardError
from activemirror.fem_import._pynastran import pynastran_log, read_bdf
from activemirror.fem_import.deck import IGNORED_PARAMS, deck_text

CASE = ["METHOD = 1"]


def _plate(validation_dir):
    return read_bdf(str(validation_dir / "plate_py/plate_py.dat"), log=pynastran_log())


def test_thermal_material_and_nx_params_are_left_out_with_a_warning(validation_dir, caplog):
    bulk = _plate(validation_dir)
    assert "MAT4" in {m.type for m in bulk.thermal_materials.values()} and "POST" in bulk.params
    with caplog.at_level(logging.WARNING, logger="activemirror.fem_import.deck"):
        text = deck_text(bulk, sol=103, case_control=CASE)
    by_hand = _plate(validation_dir)
    by_hand.thermal_materials.clear()
    for name in IGNORED_PARAMS:
        by_hand.params.pop(name, None)
    assert text == deck_text(by_hand, sol=103, case_control=CASE)
    assert not any(line.startswith(("MAT4", "PARAM   POST", "PARAM,POST")) for line in text.splitlines())
    assert "MAT4 1 left out" in caplog.text and "PARAM,POST left out" in caplog.text
    assert "MAT4" in {m.type for m in bulk.thermal_materials.values()} and "POST" in bulk.params  # not modified


def test_a_card_mystran_cannot_solve_is_still_refused(validation_dir):
    bulk = _plate(validation_dir)
    bulk.add_cbeam(9001, 1, [1, 2], [0.0, 0.0, 1.0], None)
    with pytest.raises(UnsupportedCardError, match="CBEAM.*CBAR"):
        deck_text(bulk, sol=103, case_control=CASE)
