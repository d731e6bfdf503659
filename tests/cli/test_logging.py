"""Logging: the library is silent unless the application configures logging; the command line shows warnings
by default, INFO with ``-v`` and DEBUG with ``-vv`` (docs/cli.md).

Each case runs in a fresh interpreter, because pytest's own log capture installs handlers on the root logger
and would hide what a plain program sees.
"""

import subprocess
import sys

import pytest

#: A cheap library call that logs a warning: a sensor noise below half the quantization step.
WARNING_CALL = ("from activemirror.identification.static_response import NoiseModel\n"
                "NoiseModel(1e-12, 0.0, lsb_p_m=1e-8)\n")


def run_python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


def test_importing_and_calling_the_library_prints_nothing():
    proc = run_python("import activemirror\n" + WARNING_CALL)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "" and proc.stdout == ""


def test_without_the_null_handler_the_same_call_would_print():
    """The check above is not vacuous: Python's last-resort handler prints the warning when no handler is set."""
    proc = run_python("import logging, activemirror\nlogging.getLogger('activemirror').handlers.clear()\n"
                      + WARNING_CALL)
    assert "below lsb/2" in proc.stderr


def test_an_application_that_configures_logging_sees_the_messages():
    proc = run_python("import logging\nlogging.basicConfig(level=logging.WARNING)\n" + WARNING_CALL)
    assert "WARNING:activemirror.identification.static_response:NoiseModel" in proc.stderr


@pytest.mark.parametrize("flags, shown", [
    ([], {"WARNING"}),
    (["-q"], {"WARNING"}),
    (["-v"], {"WARNING", "INFO"}),
    (["-vv"], {"WARNING", "INFO", "DEBUG"}),
])
def test_command_line_levels(flags, shown):
    code = ("import logging, sys\nfrom activemirror.cli import _configure_logging, build_parser\n"
            f"args = build_parser().parse_args({flags!r} + ['cache', 'info'])\n"
            "_configure_logging(args.verbose, args.quiet)\n"
            "log = logging.getLogger('activemirror.studies')\n"
            "log.debug('d'); log.info('i'); log.warning('w')\n")
    proc = run_python(code)
    assert proc.returncode == 0, proc.stderr
    levels = {line.split()[0] for line in proc.stderr.splitlines() if line.endswith(("d", "i", "w"))}
    assert levels == shown, proc.stderr
