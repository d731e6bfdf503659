"""The README's Python quickstart runs as written, and docs/quickstart.md shows the same code.

The block builds the coarse reference model (MYSTRAN, cached by deck hash), runs one 1 µm step on the modal
engine with the Table 2 controller and prints the settled error; the test executes it in a temporary folder
and checks the printed line against the ±200 nm requirement of study §11.
"""

import contextlib
import io
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^```python\n(.*?)^```", re.MULTILINE | re.DOTALL)


def python_blocks(path: Path) -> list[str]:
    """The fenced ``python`` code blocks of a Markdown file, in order."""
    return FENCE.findall(path.read_text(encoding="utf-8"))


def test_readme_has_one_quickstart_of_about_fifteen_lines():
    blocks = python_blocks(ROOT / "README.md")
    assert len(blocks) == 1
    code_lines = [line for line in blocks[0].splitlines() if line.strip() and not line.startswith("#")]
    assert len(code_lines) <= 25


def test_docs_quickstart_shows_the_readme_block():
    assert python_blocks(ROOT / "README.md")[0] in python_blocks(ROOT / "docs" / "quickstart.md")


@pytest.mark.mystran
def test_readme_quickstart_runs(tmp_path, monkeypatch, mystran_exe):
    code = python_blocks(ROOT / "README.md")[0]
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {"__name__": "__readme__"})
    match = re.fullmatch(r"settled error (\d+) nm \(requirement: 200 nm\)\n", out.getvalue())
    assert match, out.getvalue()
    assert int(match.group(1)) < 200
    assert (tmp_path / "model-coarse" / "femodel.h5").is_file()
