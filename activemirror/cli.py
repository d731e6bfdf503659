"""The ``activemirror`` command line.

Each pipeline package contributes its subcommands through a ``register(subparsers)`` function in its own
``cli`` module (listed in :data:`COMMAND_MODULES`); this module only assembles them, sets up logging and turns
activemirror's errors into one clear message and a non-zero exit status.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from activemirror import __version__, guards, interrupt
from activemirror.errors import ActiveMirrorError

logger = logging.getLogger(__name__)

#: Modules whose ``register(subparsers)`` adds subcommands, in the order shown by ``--help``.
COMMAND_MODULES = (
    "activemirror.fem_import.cli",
    "activemirror.fem_import.reduction.cli",
    "activemirror.studies.identify.cli",
    "activemirror.studies.cli",
    "activemirror.studies.whatif.cli",
)

EXIT_ERROR = 2


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="activemirror",
        description="Design and verify the control of active mirrors on flexible telescope structures. "
        "All quantities are SI (m, kg, s, N, rad, Hz).",
    )
    parser.add_argument("--version", action="version", version=f"activemirror {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="also progress messages (log level INFO); -vv also debug messages")
    parser.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors (the default)")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name != name:
                raise
            continue
        module.register(subparsers)
    return parser


def _configure_logging(verbose: int, quiet: bool) -> None:
    level = logging.WARNING if quiet or verbose == 0 else (logging.DEBUG if verbose > 1 else logging.INFO)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    if verbose < 2:
        for noisy in ("pyNastran", "matplotlib", "h5py", "distributed"):
            logging.getLogger(noisy).setLevel(logging.WARNING)
        # a reading error of pyNastran is raised as activemirror's error, which quotes it on one line
        if _below_error not in logging.getLogger("pyNastran").filters:
            logging.getLogger("pyNastran").addFilter(_below_error)


def _below_error(record: logging.LogRecord) -> bool:
    return record.levelno < logging.ERROR


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the process exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_ERROR
    _configure_logging(args.verbose, args.quiet)
    try:
        with interrupt.handled():
            guards.check_values({k: v for k, v in vars(args).items() if k != "func"})
            status = int(args.func(args) or 0)
        signum = interrupt.received()  # a signal whose error Python swallowed still ends the run as interrupted
        if signum is None:
            return status
        raise interrupt.Interrupted(signum)
    except ActiveMirrorError as err:
        logger.debug("traceback", exc_info=True)
        sys.stderr.write(f"activemirror {args.command}: error: {err}\n")
        return EXIT_ERROR
    except OSError as err:  # a file the command could not read or write: one line, the traceback at -vv
        logger.debug("traceback", exc_info=True)
        where = f"{err.filename}: " if err.filename else ""
        sys.stderr.write(f"activemirror {args.command}: error: {where}{err.strerror or err}\n")
        return EXIT_ERROR
    except KeyboardInterrupt as err:
        logger.debug("traceback", exc_info=True)
        sys.stderr.write(f"activemirror {args.command}: interrupted ({err or 'SIGINT'})\n")
        return interrupt.exit_status(err)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
