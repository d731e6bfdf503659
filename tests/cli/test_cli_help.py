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


def test_modes_json_of_plate_py_gives_the_nx_frequencies(validation_dir, capsys):
    import json

    assert main(["modes", str(validation_dir / "plate_py" / "plate_py.op2"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    f = info["frequencies_hz"]
    assert all(x < 0.005 for x in f[:6])  # six rigid-body modes
    # NX Nastran values, validation README: 6333.01, 7495.46, 16238.46, 17161.51 Hz
    assert [round(x, 1) for x in f[6:10]] == [6333.0, 7495.5, 16238.5, 17161.5]
    assert info["normalization"] in ("mass", "max", "unknown") and info["source"].endswith("plate_py.op2")


def test_modes_of_an_op2_with_eigenvalues_only_uses_lama(validation_dir, capsys):
    import json

    assert main(["modes", str(validation_dir / "good_sine" / "good_sine.op2"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    # NX SOL 111 LAMA, validation README: 0 (x6), 10.4189, 20.8357, 63.2536, 126.4067, 176.3268 Hz
    assert [float(f"{x:.6g}") for x in info["frequencies_hz"][6:11]] == [10.4189, 20.8357, 63.2536, 126.407, 176.327]
    assert info["normalization"] == "mass"
