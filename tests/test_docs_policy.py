"""The text policy of docs/contributing.md, checked mechanically.

* every library module has a docstring of at most :data:`MAX_DOCSTRING_LINES` lines;
* no comment, string or docstring of a ``.py`` file, no ``.md`` or ``.yaml`` file, and no ``--help`` text
  refers to issue numbers, work sessions, helper names, commit hashes, machine load or timings, scratch paths
  or the notes outside the repository (:data:`FORBIDDEN`);
* the README stays short, every relative link of the README and docs/ resolves, every docs page is linked from
  an index, and every validation page names the script that writes it.

Run ``python tests/test_docs_policy.py`` to list every violation at once.
"""

from __future__ import annotations

import argparse
import ast
import io
import re
import sys
import tokenize
from pathlib import Path

import pytest

from activemirror.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
#: source folders of the installed packages
SOURCE_FOLDERS = ("activemirror", "fem_import", "exudyn_model", "control", "identification", "studies")
#: folders whose text is checked, besides the README
TEXT_FOLDERS = (*SOURCE_FOLDERS, "tests", "benchmarks", "docs")
TEXT_SUFFIXES = (".py", ".md", ".yaml", ".yml")
MAX_DOCSTRING_LINES = 20
MAX_README_LINES = 120

#: name -> pattern of text that has no place in the project's code, help texts or docs
FORBIDDEN = {
    "issue number": re.compile(r"\bissues?[ -]?#?\d", re.IGNORECASE),
    "work session": re.compile(r"\bsessions?\b", re.IGNORECASE),
    "scratch path": re.compile(r"/tmp/"),
    "machine load": re.compile(r"\b(?:at |machine )?load ~?\d", re.IGNORECASE),
    "helper name": re.compile(r"(?<![\w.\-/])h\d{1,2}\b"),
    "commit hash": re.compile(r"(?<![\w.])(?=[0-9a-f]*\d)(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}(?![\w-])"),
    "machine timing": re.compile(
        r"\d[\d.]*\s*(?:[-–]\s*\d[\d.]*\s*)?[x×]\s+(?:slower|faster)\s+than\s+real[- ]time"
        r"|\d[\d.]*\s*(?:s|min|ms)\s+(?:of\s+)?CPU\b|\d[\d.]*\s+CPU\s+(?:s|seconds|minutes)\b"
        r"|\bon\s+this\s+\d+-core\s+machine\b",
        re.IGNORECASE),
    "notes outside the repository": re.compile(r"shared/notes"),
}
#: whole string literals that are vocabulary, not prose: pytest's fixture scope, a dictionary key for HDF5 files
VOCABULARY = {"session", "h5"}

LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def library_modules() -> list[Path]:
    """Every ``.py`` file of the installed packages."""
    return sorted(p for folder in SOURCE_FOLDERS for p in (ROOT / folder).rglob("*.py")
                  if "__pycache__" not in p.parts)


def text_files() -> list[Path]:
    """Every checked text file: the README and the ``.py``, ``.md`` and ``.yaml`` files of :data:`TEXT_FOLDERS`."""
    files = [ROOT / "README.md"]
    for folder in TEXT_FOLDERS:
        files += [p for p in (ROOT / folder).rglob("*") if p.suffix in TEXT_SUFFIXES and p.is_file()
                  and "__pycache__" not in p.parts]
    return sorted(set(files) - {Path(__file__).resolve()})


def python_text(source: str) -> list[tuple[int, str]]:
    """``(line, text)`` of every comment and string literal of Python ``source`` (code itself is not prose)."""
    pieces = []
    kinds = {tokenize.COMMENT, tokenize.STRING, getattr(tokenize, "FSTRING_MIDDLE", tokenize.STRING)}
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type in kinds and tok.string.strip("\"'") not in VOCABULARY:
            pieces.append((tok.start[0], tok.string))
    return pieces


def forbidden_in(text: str, first_line: int = 1) -> list[tuple[int, str, str]]:
    """``(line, rule, match)`` for every :data:`FORBIDDEN` pattern found in ``text``."""
    found = []
    for rule, pattern in FORBIDDEN.items():
        for m in pattern.finditer(text):
            found.append((first_line + text.count("\n", 0, m.start()), rule, m.group(0)))
    return found


def file_violations(path: Path) -> list[str]:
    """The policy violations of one text file, as ``path:line: rule: 'match'``."""
    source = path.read_text(encoding="utf-8")
    pieces = python_text(source) if path.suffix == ".py" else [(1, source)]
    rel = path.relative_to(ROOT)
    return [f"{rel}:{line}: {rule}: {match!r}" for first, text in pieces
            for line, rule, match in forbidden_in(text, first)]


def docstring_violations(path: Path) -> list[str]:
    """A missing module docstring, or one longer than :data:`MAX_DOCSTRING_LINES`."""
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")), clean=True)
    rel = path.relative_to(ROOT)
    if not doc:
        return [f"{rel}: no module docstring"]
    n = len(doc.strip().splitlines())
    return [f"{rel}: module docstring has {n} lines (at most {MAX_DOCSTRING_LINES})"] if n > MAX_DOCSTRING_LINES else []


def help_texts() -> dict[str, str]:
    """``--help`` of ``activemirror`` and of every subcommand, by command path."""
    texts = {}

    def walk(parser: argparse.ArgumentParser, path: str) -> None:
        texts[path] = parser.format_help()
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, f"{path} {name}")

    walk(build_parser(), "activemirror")
    return texts


def markdown_files() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def link_targets(path: Path) -> list[tuple[str, Path]]:
    """``(link, resolved path)`` of every relative link of a Markdown file (anchors dropped)."""
    targets = []
    for link in LINK.findall(path.read_text(encoding="utf-8")):
        if re.match(r"[a-z]+:", link) or link.startswith("#"):
            continue
        targets.append((link, (path.parent / link.split("#")[0]).resolve()))
    return targets


def link_violations() -> list[str]:
    return [f"{md.relative_to(ROOT)}: link {link!r} does not resolve" for md in markdown_files()
            for link, target in link_targets(md) if not target.exists()]


def index_violations() -> list[str]:
    """docs pages that neither docs/index.md nor docs/validation/index.md links to."""
    indexes = [ROOT / "docs" / "index.md", ROOT / "docs" / "validation" / "index.md"]
    linked = {target for index in indexes if index.is_file() for _, target in link_targets(index)}
    pages = [p.resolve() for p in (ROOT / "docs").rglob("*.md") if p.resolve() not in indexes]
    return [f"{p.relative_to(ROOT)}: not linked from docs/index.md or docs/validation/index.md"
            for p in sorted(pages) if p not in linked]


def validation_page_violations() -> list[str]:
    """Validation pages that do not name their existing ``benchmarks/validate_<topic>.py``."""
    bad = []
    for page in sorted((ROOT / "docs" / "validation").glob("*.md")):
        if page.name == "index.md":
            continue
        script = f"benchmarks/validate_{page.stem.replace('-', '_')}.py"
        if script not in page.read_text(encoding="utf-8") or not (ROOT / script).is_file():
            bad.append(f"{page.relative_to(ROOT)}: must be written by {script} and name it")
    return bad


def test_every_library_module_has_a_short_docstring():
    bad = [v for path in library_modules() for v in docstring_violations(path)]
    assert not bad, "\n".join(bad)


def test_no_forbidden_text_in_code_comments_docs_and_yaml():
    bad = [v for path in text_files() for v in file_violations(path)]
    assert not bad, f"{len(bad)} violations:\n" + "\n".join(bad)


def test_no_forbidden_text_in_help_texts():
    bad = [f"{cmd}: {rule}: {match!r}" for cmd, text in help_texts().items()
           for _, rule, match in forbidden_in(text)]
    assert not bad, "\n".join(bad)


def test_readme_is_short():
    n = len((ROOT / "README.md").read_text(encoding="utf-8").splitlines())
    assert n <= MAX_README_LINES, f"README.md has {n} lines (at most {MAX_README_LINES}); move detail to docs/"


def test_relative_links_resolve():
    bad = link_violations()
    assert not bad, "\n".join(bad)


def test_every_docs_page_is_linked_from_an_index():
    bad = index_violations()
    assert not bad, "\n".join(bad)


def test_validation_pages_name_the_script_that_writes_them():
    bad = validation_page_violations()
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("text, rule", [
    ("measured at load ~7 on two cores", "machine load"),
    ("see issue 4 §3", "issue number"),
    ("as in the previous session", "work session"),
    ("probes in /tmp/h5", "scratch path"),
    ("checked by h5 (5b01497)", "helper name"),
    ("since 80029ce", "commit hash"),
    ("runs ~40-55x slower than real time", "machine timing"),
    ("costs 450 CPU s per simulated second", "machine timing"),
])
def test_the_patterns_catch_what_they_are_for(text, rule):
    assert rule in {r for _, r, _ in forbidden_in(text)}


@pytest.mark.parametrize("text", [
    "femodel.h5 and stiffness.h5 via h5py",
    "8.801022e-03 and 7.245685e04",
    'LOAD = 1 in the Case Control; a unit load on every SPOINT',
    "sha256 d68bea539102f9292d544d3d5650b04d3788672fc9ac7076c761d8852ea75368",
    "CPU time per simulated second of the FFRF system",
])
def test_the_patterns_leave_ordinary_text_alone(text):
    assert not forbidden_in(text)


def test_pytest_scope_is_not_prose():
    assert not python_text('@pytest.fixture(scope="session")\ndef f():\n    pass\n')


if __name__ == "__main__":
    problems = ([v for p in library_modules() for v in docstring_violations(p)]
                + [v for p in text_files() for v in file_violations(p)]
                + [f"{cmd}: {rule}: {match!r}" for cmd, text in help_texts().items()
                   for _, rule, match in forbidden_in(text)]
                + link_violations() + index_violations() + validation_page_violations())
    sys.stdout.write("\n".join(problems) + ("\n" if problems else "no violations\n"))
    sys.exit(1 if problems else 0)
