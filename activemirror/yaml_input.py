"""Input files (YAML) read with limits: strict UTF-8, bounded nesting and alias expansion, no duplicate keys.

:func:`load_yaml` is the one way a study, sweep or component file is read. A file that is not UTF-8 text is
named with the byte offset of the first bad byte; a mapping that gives the same key twice, nesting deeper than
:data:`MAX_DEPTH` or aliases that would expand to more than :data:`MAX_NODES` nodes (an alias bomb) are errors
with the file and line; ``.nan`` and ``.inf`` are rejected by key path (``history.step_s``), since no input of
activemirror is meant to be non-finite. Each error is one line (the error class chosen by the caller).
"""

from __future__ import annotations

import math
from pathlib import Path

import yaml

from activemirror.errors import ActiveMirrorError, ConfigError

__all__ = ["load_yaml", "parse_yaml", "short_repr", "MAX_DEPTH", "MAX_NODES", "MAX_BYTES"]

#: Deepest nesting of mappings and lists accepted (a study file needs three levels).
MAX_DEPTH = 64
#: Most nodes a document may expand to, aliases counted at their full size (an alias bomb is rejected early).
MAX_NODES = 200_000
#: Largest input file read [bytes].
MAX_BYTES = 16 * 1024 * 1024


def short_repr(value, limit: int = 80) -> str:
    """``repr(value)`` cut to about ``limit`` characters (bad values in messages stay one short line).

    >>> short_repr(list(range(100)), 20)
    '[0, 1, 2, 3, 4, 5, … (100 items)'
    """
    if isinstance(value, list | tuple | dict) and len(value) > limit:  # no repr of a huge container
        head = list(value.items() if isinstance(value, dict) else value)[:limit]
        text = repr(type(value)(head))
    else:
        text = repr(value)
    if len(text) <= limit:
        return text
    size = f" ({len(value)} items)" if isinstance(value, list | tuple | dict) else ""
    return text[: limit - 1] + "…" + size


class _LimitedLoader(yaml.SafeLoader):
    """The safe loader with depth and expansion limits and duplicate keys rejected."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._sizes: dict[int, int] = {}

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            node = super().compose_node(parent, index)
            if not isinstance(node, yaml.ScalarNode) and id(node) not in self._sizes:
                mark = node.start_mark
                raise _InputError(f"line {mark.line + 1}: an alias inside the value it names (a recursive alias)")
            self._count(node)
            return node
        self._depth += 1
        if self._depth > MAX_DEPTH:
            mark = self.peek_event().start_mark
            raise _InputError(f"line {mark.line + 1}: nested deeper than {MAX_DEPTH} levels of mappings or lists")
        try:
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        self._count(node)
        return node

    def _count(self, node) -> None:
        if isinstance(node, yaml.ScalarNode):
            return
        known = self._sizes.get(id(node))
        if known is None:
            items = node.value if isinstance(node, yaml.SequenceNode) else [n for pair in node.value for n in pair]
            known = 1 + sum(self._sizes.get(id(child), 1) for child in items)
            self._sizes[id(node)] = known
        if known > MAX_NODES:
            mark = node.start_mark
            raise _InputError(f"line {mark.line + 1}: expands to more than {MAX_NODES} values (aliases of aliases?); "
                              "write the values out or use fewer aliases")

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            try:
                first = seen.get(key)
                seen.setdefault(key, line)
            except TypeError:
                continue  # an unhashable key: the constructor reports it
            if first is not None:
                raise _InputError(f"line {line}: key {short_repr(key)} given twice (first on line {first}); keep one")
        return super().construct_mapping(node, deep=deep)


class _InputError(Exception):
    """A limit of the loader, before the file name is known."""


def _finite(value, path: str):
    """Raise _InputError at the first NaN or infinite float under ``value``, naming its key path."""
    if isinstance(value, float) and not math.isfinite(value):
        raise _InputError(f"{path or 'value'} = {value!r}: must be a finite number")
    if isinstance(value, dict):
        for k, v in value.items():
            _finite(v, f"{path}.{k}" if path else str(k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _finite(v, f"{path}[{i}]")


def _one_line(err: yaml.YAMLError) -> str:
    mark = getattr(err, "problem_mark", None)
    problem = getattr(err, "problem", None) or str(err).splitlines()[0]
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    context = getattr(err, "context", None)
    return f"{where}{problem}" + (f" ({context})" if context else "")


def parse_yaml(text: str, source: str = "<text>", *, error: type[ActiveMirrorError] = ConfigError,
               finite: bool = True):
    """Parse YAML ``text`` with the limits of the module docstring; errors are ``error`` naming ``source``."""
    try:
        data = yaml.load(text, Loader=_LimitedLoader)  # noqa: S506 - a SafeLoader subclass
        if finite:
            _finite(data, "")
    except _InputError as err:
        raise error(f"{source}: {err}") from None
    except yaml.YAMLError as err:
        raise error(f"{source}: not valid YAML: {_one_line(err)}") from None
    except RecursionError:
        raise error(f"{source}: nested too deeply to read (at most {MAX_DEPTH} levels)") from None
    return data


def load_yaml(path: str | Path, what: str = "input", *, error: type[ActiveMirrorError] = ConfigError,
              finite: bool = True):
    """Read the YAML file ``path`` (strict UTF-8, limits of the module docstring) and return its data.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file is, for the messages ("study", "sweep", "component").
    error : type
        The exception raised (e.g. :class:`~activemirror.errors.ConfigError`).
    finite : bool
        Reject NaN and infinite numbers by key path.

    Raises
    ------
    error
        If the file is missing, is not a readable file, is larger than :data:`MAX_BYTES`, is not UTF-8 text
        (message: the byte offset and line), or breaks a limit of the module docstring.
    """
    path = Path(path)
    if not path.exists():
        raise error(f"{path}: {what} file not found")
    if not path.is_file():
        raise error(f"{path}: is not a file; give the {what} file (YAML)")
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise error(f"{path}: {size} bytes, larger than the {MAX_BYTES} bytes a {what} file may have")
        raw = path.read_bytes()
    except OSError as err:
        raise error(f"{path}: cannot read the {what} file ({err.strerror or err})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw.count(b"\n", 0, err.start) + 1
        raise error(f"{path}: not UTF-8 text: byte 0x{raw[err.start]:02x} at byte offset {err.start} (line {line}); "
                    f"save the {what} file as UTF-8") from None
    return parse_yaml(text.removeprefix("\ufeff"), str(path), error=error, finite=finite)
