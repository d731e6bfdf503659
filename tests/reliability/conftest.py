"""Fixtures of the reliability suite: the command line run in-process or as a child process, the one-line
error check, and the coarse reference model built once per test run (MYSTRAN results cached by deck hash)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _one_line(err: str, *needles: str) -> str:
    """The single non-empty line of ``err``; fails on a traceback, more lines, or a needle missing from it."""
    assert "Traceback" not in err and "Exception ignored" not in err, err[-3000:]
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err[-3000:]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert len(lines[0]) < 600, lines[0]
    return lines[0]


@pytest.fixture(scope="session")
def one_line():
    """``one_line(stderr, *needles)``: the error is one line naming every needle, with no traceback."""
    return _one_line


@pytest.fixture
def cli(capsys):
    """``cli(*argv) -> (status, stdout, stderr)``: ``activemirror`` in this process."""
    from activemirror.cli import main

    def run(*argv):
        capsys.readouterr()
        status = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return status, out, err

    return run


@pytest.fixture(scope="session")
def child():
    """``child(*argv, cwd=...) -> subprocess.Popen`` of ``python -m activemirror.cli`` (stdout/stderr piped)."""

    def start(*argv, cwd=None):
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        return subprocess.Popen([sys.executable, "-m", "activemirror.cli", *map(str, argv)], cwd=cwd or REPO,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)

    return start


@pytest.fixture(scope="session")
def coarse_femodel(tmp_path_factory, coarse_model) -> Path:
    """``femodel.h5`` of the coarse baseline reference model, built once for the suite."""

    out = tmp_path_factory.mktemp("reliability_model") / "model-coarse"
    return coarse_model(out)
