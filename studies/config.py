"""Study configuration: YAML parsed once into frozen dataclasses, strictly.

Unknown keys, wrong types and out-of-range values are rejected with the key path, the unit and the allowed
range, e.g. ``history.amplitude_m = 0.002: must be <= 0.0005 [m]``. Every field states its unit in its
metadata; the YAML file uses the same names::

    name: step_response
    model: {preset: coarse}
    controller: {control_hz: 4000, attitude: true}
    history: {kind: step, amplitude_m: 1.0e-6, steps: 2}
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from activemirror.errors import ConfigError

__all__ = ["ModelConfig", "ReductionConfig", "ControllerConfig", "HistoryConfig", "OutputConfig", "StudyConfig",
           "load_study", "study_from_dict", "replace_path"]


def spec(default, unit: str = "-", *, lo=None, hi=None, choices=None, doc: str = ""):
    """A dataclass field with its unit and allowed range."""
    return field(default=default, metadata={"unit": unit, "lo": lo, "hi": hi, "choices": choices, "doc": doc})


@dataclass(frozen=True)
class ModelConfig:
    """Which structural model: the reference satellite preset, or a saved ``femodel.h5``."""

    preset: str = spec("coarse", choices=("coarse", "standard", "fine"))
    hinge: str = spec("baseline", choices=("baseline", "stiffened"))
    petal_hinge_hz: float | None = spec(None, "Hz", lo=0.5, hi=200.0)
    path: str | None = spec(None, doc="femodel.h5 of a user's model instead of the reference preset")


@dataclass(frozen=True)
class ReductionConfig:
    """Modal model (study §3–4)."""

    cutoff_hz: float = spec(1000.0, "Hz", lo=1.0, hi=1e5)
    damping: float = spec(0.005, "-", lo=0.0, hi=0.5)
    residualize: bool = spec(True)


@dataclass(frozen=True)
class ControllerConfig:
    """Mirror controller (a Table 2 column) and attitude loop (Table 1)."""

    control_hz: int = spec(4000, "Hz", choices=(4000, 2800, 1600))
    attitude: bool = spec(True, doc="attitude loop on")
    noise: bool = spec(True, doc="sensor and actuator Gaussian noise")
    quantization: bool = spec(True, doc="16-bit A/D and D/A")
    delay_fraction: float = spec(0.5, "sample", lo=0.0, hi=0.99)
    extrapolation: bool = spec(True, doc="parabolic delay compensation, eq. (63)")
    dynamic_feedforward: bool = spec(True)
    substeps: int = spec(1, "-", lo=1, hi=20)
    stiffness: str = spec("true", doc="'true' (K̄ from the FE model) or the path of an identified stiffness.h5")
    seed: int = spec(0, "-", lo=0)


@dataclass(frozen=True)
class HistoryConfig:
    """Commanded history (study §11)."""

    kind: str = spec("step", choices=("step", "random", "rigid", "rigid_plus_deformation", "chess_square",
                                      "mode_shapes"))
    amplitude_m: float = spec(1e-6, "m", lo=1e-9, hi=5e-4)
    steps: int = spec(2, "-", lo=1, hi=100000)
    step_s: float = spec(0.5, "s", lo=1e-3, hi=3600.0)
    seed: int = spec(0, "-", lo=0)
    group: int = spec(1, "-", lo=0, doc="mirror of the chess-square pattern (0 = central, 1..6 = petals)")
    cell_m: float = spec(0.25, "m", lo=1e-3, hi=10.0)
    tip_tilt: bool = spec(False)
    attitude_rad: tuple = spec((0.0, 0.0, 0.0), "rad")


@dataclass(frozen=True)
class OutputConfig:
    """What is stored."""

    decimate: int = spec(4, "samples", lo=1, hi=10000)


@dataclass(frozen=True)
class StudyConfig:
    """One simulation study."""

    name: str = spec("study")
    model: ModelConfig = field(default_factory=ModelConfig)
    reduction: ReductionConfig = field(default_factory=ReductionConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    history: HistoryConfig = field(default_factory=HistoryConfig)
    output: OutputConfig = field(default_factory=OutputConfig)


def _type_name(tp) -> str:
    return getattr(tp, "__name__", str(tp))


def _coerce(value, tp, path: str, meta: dict):
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _coerce(value, args[0], path, meta)
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, path)
    unit = f" [{meta.get('unit')}]" if meta.get("unit", "-") != "-" else ""
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path} = {value!r}: expected true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path} = {value!r}: expected an integer{unit}")
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{path} = {value!r}: expected a number{unit}")
        value = float(value)
    elif tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path} = {value!r}: expected text")
    elif tp is tuple:
        if not isinstance(value, list | tuple) or len(value) != 3 or not all(isinstance(v, int | float) for v in value):
            raise ConfigError(f"{path} = {value!r}: expected three numbers{unit}")
        return tuple(float(v) for v in value)
    choices, lo, hi = meta.get("choices"), meta.get("lo"), meta.get("hi")
    if choices is not None and value not in choices:
        raise ConfigError(f"{path} = {value!r}: allowed values are {list(choices)}")
    if lo is not None and value < lo:
        raise ConfigError(f"{path} = {value!r}: must be >= {lo}{unit}")
    if hi is not None and value > hi:
        raise ConfigError(f"{path} = {value!r}: must be <= {hi}{unit}")
    return value


def _build(cls, data, path: str):
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path or 'study'}: expected a mapping of keys to values, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{path}." if path else ""
        raise ConfigError(f"unknown key {where}{unknown[0]}; allowed keys{' of ' + path if path else ''}: "
                          f"{sorted(fields)}")
    hints = typing.get_type_hints(cls)
    values = {}
    for name, value in data.items():
        values[name] = _coerce(value, hints[name], f"{path}.{name}" if path else name, dict(fields[name].metadata))
    return cls(**values)


def study_from_dict(data, *, source: str = "<dict>") -> StudyConfig:
    """Validate a parsed study mapping; errors name ``source`` and the key path."""
    try:
        return _build(StudyConfig, data, "")
    except ConfigError as err:
        raise ConfigError(f"{source}: {err}") from None


def load_study(path: str | Path) -> StudyConfig:
    """Read and validate a study YAML file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: study file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML ({err})") from err
    return study_from_dict(data, source=str(path))


def replace_path(config, dotted: str, value, _prefix: str = ""):
    """A copy of ``config`` with the field at ``dotted`` (e.g. ``"history.amplitude_m"``) replaced, validated."""
    full = _prefix + dotted
    head, _, rest = dotted.partition(".")
    names = {f.name: f for f in dataclasses.fields(config)}
    if head not in names:
        raise ConfigError(f"unknown parameter path {full!r}: {head!r} is not one of {sorted(names)}")
    if rest:
        inner = getattr(config, head)
        if not dataclasses.is_dataclass(inner):
            raise ConfigError(f"unknown parameter path {full!r}: {head!r} has no sub-keys")
        return dataclasses.replace(config, **{head: replace_path(inner, rest, value, f"{_prefix}{head}.")})
    hint = typing.get_type_hints(type(config))[head]
    return dataclasses.replace(config, **{head: _coerce(value, hint, full, dict(names[head].metadata))})
