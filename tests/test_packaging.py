"""The package installs as ``activemirror.<stage>`` and lives beside python-control's ``control``."""

import importlib
import subprocess
import sys

import pytest


def test_pipeline_stages_are_subpackages_of_activemirror():
    for stage in ("fem_import", "exudyn_model", "control", "identification", "studies"):
        module = importlib.import_module(f"activemirror.{stage}")
        assert module.__name__ == f"activemirror.{stage}"


def test_python_control_installed_beside_it_is_a_different_package(tmp_path):
    # python-control is in the dev extra for exactly this check (pyproject.toml). Run where a user would:
    # outside the source tree (inside it, the folder control/ on sys.path[0] would shadow any package).
    pytest.importorskip("control", reason="python-control not installed (pip install control)")
    code = (
        "import control, activemirror.control as ours, activemirror.fem_import\n"
        "assert control is not ours and hasattr(control, 'TransferFunction'), control.__file__\n"
        "assert ours.__name__ == 'activemirror.control'\n"
        "import importlib; assert importlib.import_module('control') is control\n"
        "print(control.__file__)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "site-packages" in proc.stdout


def test_every_source_package_is_listed_for_installation():
    """A wheel (not an editable install) holds only the packages pyproject.toml lists."""
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    config = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    listed = set(config["packages"])
    found = set()
    for package, folder in config["package-dir"].items():
        for init in (root / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(root / folder).parts
            found.add(".".join([package, *rel]))
    assert found - listed == set(), f"add to [tool.setuptools] packages: {sorted(found - listed)}"
