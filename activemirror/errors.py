"""The exception hierarchy of activemirror.

Every error subclasses a built-in exception as well as :class:`ActiveMirrorError`, so callers can catch either
``ValueError`` (bad input) or ``RuntimeError`` (a computation that failed), or everything from this package at once.
Messages name the file, card, key or value that is wrong and say what would be right.
"""

__all__ = [
    "ActiveMirrorError",
    "NastranImportError",
    "UnsupportedCardError",
    "ModelFileError",
    "SolverNotFoundError",
    "SolverRunError",
    "ConfigError",
    "UnstableLoopError",
    "IdentificationError",
]


class ActiveMirrorError(Exception):
    """Base class of all activemirror errors."""


class NastranImportError(ActiveMirrorError, ValueError):
    """A Nastran input or result file cannot be read or is inconsistent."""


class UnsupportedCardError(NastranImportError):
    """A bulk-data card that MYSTRAN does not support (or supports wrongly) was about to be written."""


class ModelFileError(ActiveMirrorError, ValueError):
    """A saved activemirror model file (HDF5) is missing, corrupt or of another schema version."""


class SolverRunError(ActiveMirrorError, RuntimeError):
    """MYSTRAN did not finish normally; the message quotes the offending lines and names the kept run folder."""


class SolverNotFoundError(SolverRunError):
    """No MYSTRAN executable could be found."""


class ConfigError(ActiveMirrorError, ValueError):
    """A study or sweep configuration value is unknown, missing or out of range."""


class UnstableLoopError(ActiveMirrorError, RuntimeError):
    """A closed-loop simulation diverged."""


class IdentificationError(ActiveMirrorError, ValueError):
    """Identification data are insufficient or rank deficient."""
