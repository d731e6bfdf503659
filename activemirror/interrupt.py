"""Interrupted runs: SIGINT and SIGTERM stop a long loop at its next sample, never in the middle of a write.

Inside :func:`deferred` a SIGINT or SIGTERM is only recorded; the loop calls :func:`poll` at each sample (or
block of samples), which raises :class:`Interrupted` there, so what is finished can be written before the
error travels up. Outside, the signal raises :class:`Interrupted` at once (SIGTERM included, which would else
kill the process without cleanup). A second signal while one is pending raises at once, wherever the program
is. The command line maps :class:`Interrupted` to the exit status 128 + signal number (130, 143), and ends a
command that :func:`received` a signal as interrupted even when Python swallowed the error.
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["Interrupted", "deferred", "handled", "poll", "pending", "received", "exit_status", "SIGNALS"]

#: The signals handled.
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal (a KeyboardInterrupt, so ``except Exception`` does not swallow it)."""

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(f"stopped by {signal.Signals(self.signum).name}")


class _State:
    """What the handlers share: the signal waiting to be raised and how many :func:`deferred` blocks are open."""

    pending: int | None = None
    received: int | None = None
    depth = 0
    previous: dict = {}


def _handler(signum, frame) -> None:  # noqa: ARG001 - the signal module's signature
    _State.received = signum
    if _State.depth > 0 and _State.pending is None:
        _State.pending = signum
        return
    _State.pending = None
    raise Interrupted(signum)


def received() -> int | None:
    """The last signal handled since :func:`handled` began, raised or not (a raise that landed in a finaliser is
    swallowed by Python: the command line still ends as interrupted)."""
    return _State.received


def pending() -> int | None:
    """The signal received inside :func:`deferred` and not yet raised, else None."""
    return _State.pending


def poll() -> None:
    """Raise :class:`Interrupted` if a signal came since the last call (inside :func:`deferred`)."""
    signum = _State.pending
    if signum is not None:
        _State.pending = None
        raise Interrupted(signum)


@contextlib.contextmanager
def deferred():
    """Within the block a SIGINT or SIGTERM waits for :func:`poll` (or the end of the block), which raises it.

    Installs the handlers for the block when called in the main thread (elsewhere signals do not arrive);
    blocks may nest.
    """
    main = threading.current_thread() is threading.main_thread()
    if main and _State.depth == 0:
        _State.previous = {s: signal.signal(s, _handler) for s in SIGNALS}
    _State.depth += 1
    try:
        yield
    finally:
        _State.depth -= 1
        if main and _State.depth == 0:
            for s, old in _State.previous.items():
                signal.signal(s, old)
            _State.previous = {}
    poll()


@contextlib.contextmanager
def handled():
    """SIGINT and SIGTERM raise :class:`Interrupted` within the block (the command line's whole run)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in SIGNALS}
    _State.received = None
    try:
        yield
    finally:
        for s, old in previous.items():
            signal.signal(s, old)


def exit_status(err: KeyboardInterrupt) -> int:
    """128 + the signal number of ``err`` (130 for a plain KeyboardInterrupt)."""
    return 128 + getattr(err, "signum", signal.SIGINT)
