"""``activemirror import``, ``modes`` and ``model info`` on an imported model folder.

References: the spring model of ``test_solve`` (hand flexibility F = K_A⁻¹ + diag(1/k_b), hand frequencies of the
2 × 2 mirror pair and the two bodies √(k_b/m_b)), and the GPWG mass = the four CONM2 masses.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from activemirror.cli import main
from activemirror.fem_import.model import load_femodel

from .test_solve import MA, MB, SPRING_DECK, hand_flexibility, hand_frequencies_hz

pytestmark = pytest.mark.mystran


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("springs")
    deck = root / "springs.bdf"
    deck.write_text(SPRING_DECK)
    comps = root / "map.yaml"
    comps.write_text("components:\n  mirror: {grids: [11, 12]}\n  bodies: {grids: [21, 22]}\n"
                     "  ground: {grids: [1]}\n")
    out = root / "model"
    assert main(["import", str(deck), "--components", str(comps), "--n", "4", "--out", str(out)]) == 0
    return out


def test_import_writes_modes_influence_and_mass_in_one_folder(folder):
    model = load_femodel(folder / "femodel.h5")
    np.testing.assert_allclose(model.modes.frequencies_hz, hand_frequencies_hz(), rtol=1e-9)
    np.testing.assert_allclose(model.actuator_flexibility(), hand_flexibility(), rtol=1e-6)
    assert model.mass.mass == pytest.approx(2 * MA + 2 * MB, rel=1e-6)
    assert model.component_names == ("mirror", "bodies", "ground")
    assert (folder / "components.yaml").read_text().startswith("components:")
    assert (folder / "matrices.npz").is_file()
    assert sorted(p.suffix for p in (folder / "mystran").glob("springs_static.*")) == [".F06", ".OP2", ".dat"]


def test_modes_reads_the_model_folder(folder, capsys):
    assert main(["modes", str(folder), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(info["frequencies_hz"], hand_frequencies_hz(), rtol=1e-9)
    assert info["normalization"] == "mass"


def test_model_info_works_on_an_imported_folder(folder, capsys):
    assert main(["model", "info", str(folder), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["total_mass_kg"] == pytest.approx(2 * MA + 2 * MB, rel=1e-6)
    assert info["component_a_set_mass_kg"]["mirror"] == pytest.approx(2 * MA, rel=1e-12)
    assert info["n_modes"] == 4 and info["n_rigid_modes"] == 0
    assert info["spoint_flexibility"]["positive_definite"]
    assert info["spoint_flexibility"]["symmetry_error"] < 1e-6
    assert main(["model", "info", str(folder)]) == 0
    assert "K̄⁻¹ (2×2)" in capsys.readouterr().out


def test_import_option_errors_are_one_line(tmp_path, capsys):
    deck = tmp_path / "d.bdf"
    deck.write_text(SPRING_DECK)
    assert main(["import", str(deck), "--n", "0", "--out", str(tmp_path / "o")]) == 2
    assert "--n 0" in capsys.readouterr().err
    assert main(["import", str(deck), "--static-op2", "x.op2", "--out", str(tmp_path / "o")]) == 2
    assert "--static-op2 needs --op2" in capsys.readouterr().err


def test_import_from_the_users_nastran_op2(tmp_path, validation_dir, capsys):
    """plate_py: NX Nastran's own modes (the OP2's eigenvalues) become the folder's, the OP2 is copied."""
    from activemirror.fem_import.op2 import read_op2_modes

    deck, op2 = validation_dir / "plate_py" / "plate_py.dat", validation_dir / "plate_py" / "plate_py.op2"
    out = tmp_path / "plate"
    assert main(["import", str(deck), "--op2", str(op2), "--out", str(out)]) == 0
    assert "6 rigid-body" in capsys.readouterr().out
    model = load_femodel(out / "femodel.h5")
    np.testing.assert_array_equal(model.modes.eigenvalues, read_op2_modes(op2).eigenvalues)
    np.testing.assert_allclose(model.modes.frequencies_hz[6:10], [6333.01, 7495.46, 16238.46, 17161.51],
                               rtol=1e-6)  # NX Nastran's frequencies (validation README)
    assert (out / "nastran" / "plate_py.op2").is_file()
    assert main(["model", "info", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_rigid_modes"] == 6


@pytest.mark.parametrize("name", ["segmented-mirror", "hinged-bodies"])
def test_the_walk_through_on_the_shipped_decks(tmp_path, capsys, name):
    """docs/own-model.md: import with the shipped component map, then model info."""
    from pathlib import Path

    import yaml

    root = Path(__file__).resolve().parents[2] / "examples" / name
    out = tmp_path / name
    assert main(["import", str(root / "deck.bdf"), "--components", str(root / "components.yaml"),
                 "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["model", "info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    names = list(yaml.safe_load((root / "components.yaml").read_text())["components"])
    assert list(info["components"]) == names
    assert info["n_rigid_modes"] == (6 if name == "hinged-bodies" else 0)
    fl = info["spoint_flexibility"]
    assert fl["positive_definite"] and fl["symmetry_error"] < 1e-5  # Maxwell–Betti, single-precision OP2
    assert info["n_actuators"] == info["n_spoints"] and info["total_mass_kg"] > 0


def test_a_cut_off_below_every_mode_is_one_clear_error(tmp_path, capsys):
    deck = tmp_path / "springs.bdf"
    deck.write_text(SPRING_DECK)
    assert main(["import", str(deck), "--modes-up-to-hz", "0.01", "--out", str(tmp_path / "o")]) == 2
    assert "no mode up to 0.01 Hz" in capsys.readouterr().err
