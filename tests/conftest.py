"""Shared pytest fixtures."""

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
