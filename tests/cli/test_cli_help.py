"""Every subcommand has a --help; errors are one line naming the problem, never a traceback."""

import subprocess
import sys

import pytest

from activemirror.cli import build_parser, main


def _subcommands(parser):
    actions = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    return actions[0].choices if actions else {}


def _all_subcommand_paths(parser, prefix=()):
    for name, sub in _subcommands(parser).items():
        yield (*prefix, name)
        yield from _all_subcommand_paths(sub, (*prefix, name))


def test_every_subcommand_has_help(capsys):
    paths = list(_all_subcommand_paths(build_parser()))
    assert ("modes",) in paths and ("solve",) in paths
    for path in paths:
        with pytest.raises(SystemExit) as exc:
            main([*path, "--help"])
        assert exc.value.code == 0
        out = capsys.readouterr().out
        assert "usage: activemirror" in out and "--help" in out


def test_console_script_reports_a_missing_file_in_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "activemirror.cli", "modes", str(tmp_path / "none.op2")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "none.op2" in proc.stderr and "not found" in proc.stderr
