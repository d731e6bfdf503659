"""activemirror.atomic: a result file is either the old one or the complete new one (brief: "results are written
atomically; a long run that fails keeps what it finished")."""

import doctest

import pytest

import activemirror.atomic as atomic
from activemirror.atomic import atomic_write, atomic_write_text


def test_docstring_example_runs():
    result = doctest.testmod(atomic)
    assert result.failed == 0 and result.attempted >= 2


def test_a_failing_writer_keeps_the_previous_file_and_leaves_no_temporary(tmp_path):
    target = atomic_write_text(tmp_path / "summary.md", "finished rows\n")

    def half_then_fail(tmp):
        tmp.write_text("half a ro")
        raise RuntimeError("killed while writing")

    with pytest.raises(RuntimeError, match="killed while writing"):
        atomic_write(target, half_then_fail)
    assert target.read_text() == "finished rows\n"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.md"]


def test_replaces_the_content_and_creates_missing_folders(tmp_path):
    target = tmp_path / "a" / "b" / "points.json"
    atomic_write_text(target, "[1]")
    atomic_write_text(target, "[1, 2]")
    assert target.read_text() == "[1, 2]"
    assert sorted(p.name for p in target.parent.iterdir()) == ["points.json"]
