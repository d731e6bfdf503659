"""Shared pytest fixtures."""

import shutil
from pathlib import Path

import pytest

#: Real Nastran validation data, beside the repository in a clean clone (``../shared``).
VALIDATION_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "validation" / "nastran-examples"


@pytest.fixture(scope="session")
def validation_dir() -> Path:
    """``../shared/validation/nastran-examples`` (README there lists sources and Nastran values); skip if absent."""
    if not VALIDATION_DIR.is_dir():
        pytest.skip(
            f"Nastran validation data not found at {VALIDATION_DIR} (clone the shared folder beside the repo)"
        )
    return VALIDATION_DIR


@pytest.fixture(scope="session")
def mystran_exe():
    """Path of the MYSTRAN executable (activemirror.fem_import.mystran.find_mystran); skip if there is none."""
    from activemirror.errors import SolverNotFoundError
    from activemirror.fem_import.mystran import find_mystran

    try:
        return find_mystran()
    except SolverNotFoundError as err:
        pytest.skip(f"MYSTRAN not available: {err}")


@pytest.fixture(scope="session")
def coarse_model(tmp_path_factory, mystran_exe):
    """A function of a folder: a copy there of the coarse baseline reference model (``build_reference_model("coarse",
    hinge="baseline", figures=False)``, built once per test run; MYSTRAN results cached by deck hash), returning
    the path of its ``femodel.h5``. Each caller gets its own copy: runs write their caches into the model folder.
    ``build_reference_model`` on the copy finds it up to date."""
    from activemirror.fem_import.model import FEMODEL_FILE
    from activemirror.fem_import.reference.build import build_reference_model

    source = tmp_path_factory.mktemp("coarse_reference") / "model-coarse"
    build_reference_model("coarse", hinge="baseline", out_dir=source, figures=False)

    def copy(folder) -> Path:
        shutil.copytree(source, folder, dirs_exist_ok=True)
        return Path(folder) / FEMODEL_FILE

    return copy


#: Fixed-interface cut-off of the coarse reference components in the tests [Hz]: 7× the 30th elastic FE mode
#: (21.9 Hz), so the assembled components reproduce the first 30 FE modes within 1 % (tests/reduction).
COARSE_CB_CUTOFF_HZ = 150.0


@pytest.fixture(scope="session")
def coarse_cb_folder(tmp_path_factory, mystran_exe):
    """The folder of the coarse baseline reference model of :func:`coarse_cb_components` (read only)."""
    from activemirror.fem_import.reference.build import build_reference_model

    out = tmp_path_factory.mktemp("cb_coarse")
    build_reference_model("coarse", hinge="baseline", out_dir=out, figures=False)
    return out


@pytest.fixture(scope="session")
def coarse_cb_components(coarse_cb_folder):
    """``(fe, prep, split, comps)``: the coarse baseline reference model's Craig–Bampton components, built once
    per test run for the reduction and the Exudyn reference tests (MYSTRAN results cached by deck hash)."""
    from activemirror.fem_import.model import load_femodel
    from activemirror.fem_import.reduction.craig_bampton import component_models, split_components
    from activemirror.fem_import.reduction.nastran import deck_matrices
    from activemirror.fem_import.reference.components import prepare_craig_bampton

    out = coarse_cb_folder
    fe = load_femodel(out / "femodel.h5")
    mats = deck_matrices(out / "deck" / "reference_modes.bdf", out)
    prep = prepare_craig_bampton(out, fe, mats)
    split = split_components(prep.fe, prep.matrices)
    comps = component_models(prep.fe, prep.matrices, cutoff_hz=COARSE_CB_CUTOFF_HZ, split=split)
    return fe, prep, split, comps
