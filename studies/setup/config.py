"""Study configuration: YAML parsed once into frozen dataclasses, strictly.

Unknown keys, wrong types and out-of-range values are rejected with the key path, the unit and the allowed
range (``history.amplitude_m = 0.002: must be <= 0.0005 [m]``); every field states its unit in its metadata::

    name: step_response
    model: {preset: coarse}
    controller: {control_hz: 4000, attitude: true}
    history: {kind: step, amplitude_m: 1.0e-6, steps: 2}

Aliases (:data:`ALIASES`): ``feedforward.stiffness`` is another name of ``controller.stiffness`` (the K̄_I of
eq. (56)/(57)), in a file, in ``variants`` and in sweep paths.  ``structure`` holds connector what-ifs of the
Exudyn FFRF plant, no new FE run (:class:`StructureConfig`); they need the plant ``exudyn``, that of the file or
of ``--plant`` (:func:`check_study`), while ``model.petal_hinge_hz`` rebuilds the reference model's hinges.
Paths (:data:`PATH_KEYS`) are relative to the study file's folder; ``model.preset``, ``hinge`` and
``petal_hinge_hz`` beside ``model.path`` are errors.  ``controller.control_hz``: 100–50000 Hz, the Table 2
columns as given, others by their trend (:func:`activemirror.control.presets.mirror_preset`).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

from activemirror.errors import ConfigError
from activemirror.yaml_input import load_yaml, short_repr

__all__ = ["ModelConfig", "ReductionConfig", "ControllerConfig", "TuningConfig", "HistoryConfig", "OutputConfig", "StructureConfig",
           "JointConfig",
           "StudyConfig", "Check", "StudyFile", "PLANTS", "load_study", "load_study_file", "study_file_from_dict",
           "study_from_dict", "replace_path", "apply_overrides", "parameter_paths", "check_study",
           "check_from_dict", "ALIASES", "model_folder", "PATH_KEYS", "resolve_paths"]

#: Structure models a study can run on (study §3 modal engine; Exudyn FFRF system; Exudyn Guyan path).
PLANTS = ("modal", "exudyn", "guyan")

#: Study parameters that name files, relative to the study file's folder (``controller.stiffness``: unless "true").
PATH_KEYS = ("model.path", "controller.stiffness")
#: Keys of the modal engine's reduction, which the Exudyn plants do not use (``reduction.damping`` they do).
MODAL_ONLY_KEYS = ("reduction.cutoff_hz", "reduction.residualize")
#: History keys of one kind of history only (key → the kinds that use it).
HISTORY_KIND_KEYS = {"history.group": ("chess_square",), "history.cell_m": ("chess_square",),
                     "history.tip_tilt": ("rigid",), "history.deformation_fraction": ("rigid_plus_deformation",)}
#: Keys of the reference model that do not apply to a user's model (``model.path``).
REFERENCE_MODEL_KEYS = ("preset", "hinge", "petal_hinge_hz")

#: Other names of study parameters (dotted path → canonical dotted path), accepted wherever a path is.
ALIASES = {"feedforward.stiffness": "controller.stiffness"}


def spec(default, unit: str = "-", *, lo=None, hi=None, choices=None, doc: str = "", mapping_of: str | None = None):
    """A dataclass field with its unit and allowed range (``mapping_of``: a mapping of names to that dataclass,
    stored as a tuple of ``(name, value)`` pairs)."""
    return field(default=default, metadata={"unit": unit, "lo": lo, "hi": hi, "choices": choices, "doc": doc,
                                            "mapping_of": mapping_of})


@dataclass(frozen=True)
class ModelConfig:
    """Which structural model: the reference satellite preset, or a saved ``femodel.h5``."""

    preset: str = spec("coarse", choices=("coarse", "standard", "fine"))
    hinge: str = spec("baseline", choices=("baseline", "stiffened"))
    petal_hinge_hz: float | None = spec(None, "Hz", lo=0.5, hi=200.0)
    path: str | None = spec(None, doc="a user's model folder (or its femodel.h5) instead of the reference preset; "
                            "relative to the study file's folder")


def model_folder(cfg, out_dir: Path) -> Path:
    """Folder of a reference model under ``out_dir``: ``model-<preset>[-<hinge>|-<f>hz]``."""
    tag = cfg.preset + ("" if cfg.petal_hinge_hz is None and cfg.hinge == "baseline" else
                        f"-{cfg.hinge if cfg.petal_hinge_hz is None else f'{cfg.petal_hinge_hz:g}hz'}")
    return Path(out_dir) / f"model-{tag}"


@dataclass(frozen=True)
class ReductionConfig:
    """Modal model (study §3–4)."""

    cutoff_hz: float = spec(1000.0, "Hz", lo=1.0, hi=1e5)
    damping: float = spec(0.005, "-", lo=0.0, hi=0.5)
    residualize: bool = spec(True)


@dataclass(frozen=True)
class TuningConfig:
    """The gain search of ``controller.gains: auto`` (:mod:`activemirror.studies.engine.tuning`, study §7): a
    Ziegler–Nichols start from the ultimate gain of the proportional loop, searched in
    [``kp_min_n_per_m``, ``kp_max_n_per_m``] (or the preset gains when better: ``start``), then ``samples``
    seeded Monte Carlo candidates, each one run of the study's history (``steps`` command steps of it) on the
    modal engine."""

    samples: int = spec(20, "-", lo=0, hi=10000, doc="Monte Carlo candidates after the Ziegler–Nichols start")
    sigma: float = spec(0.5, "-", lo=0.01, hi=3.0, doc="initial spread of the log-normal steps on K_P and K_Da")
    seed: int = spec(2007, "-", lo=0, doc="seed of the candidate generator")
    kp_min_n_per_m: float = spec(1e-3, "N/m", lo=1e-12, hi=1e12,
                                 doc="lower end of the ultimate-gain search (the proportional loop must be "
                                 "stable there)")
    kp_max_n_per_m: float = spec(1e6, "N/m", lo=1e-12, hi=1e12, doc="upper end of the ultimate-gain search")
    rel_tol: float = spec(1e-2, "-", lo=1e-8, hi=0.5, doc="relative tolerance of the ultimate gain")
    stability_cutoff_hz: float | None = spec(None, "Hz", lo=1.0, hi=1e7,
                                             doc="modes above it enter the eigenvalue checks of the search as "
                                             "static flexibility only (a smaller problem); default: every mode")
    steps: int | None = spec(None, "-", lo=1, hi=100000,
                             doc="command steps of each candidate's run (default: the study history's)")
    start: str = spec("better", choices=("better", "ziegler-nichols"),
                      doc="where the Monte Carlo starts: 'better', the lower J of the Ziegler–Nichols start and the "
                      "preset gains (when stable), or 'ziegler-nichols' (§7)")

    def __post_init__(self):
        if not self.kp_min_n_per_m < self.kp_max_n_per_m:
            raise ConfigError(f"controller.tuning.kp_min_n_per_m = {self.kp_min_n_per_m!r} must be below "
                              f"controller.tuning.kp_max_n_per_m = {self.kp_max_n_per_m!r} [N/m]")


@dataclass(frozen=True)
class ControllerConfig:
    """Mirror controller (a Table 2 column) and attitude loop (Table 1)."""

    control_hz: int = spec(4000, "Hz", lo=100, hi=50000,
                           doc="mirror control frequency: a Table 2 column (4000, 2800, 1600) or any other "
                           "(gains and filters by the columns' trend, control.presets.mirror_preset)")
    attitude: bool | None = spec(None, doc="attitude loop on; default: on when the model floats freely (its FE "
                                 "modes hold the three rigid rotations) and the plant measures an attitude, off for "
                                 "a supported model")
    noise: bool = spec(True, doc="sensor and actuator Gaussian noise")
    quantization: bool = spec(True, doc="16-bit A/D and D/A")
    saturation: bool = spec(True, doc="clip actuator forces at 0.2 N (Table 3); false: a D/A of the same "
                            "resolution over ±51.2 N, as the study's §11 runs whose forces go beyond 0.2 N")
    delay_fraction: float = spec(0.5, "sample", lo=0.0, hi=0.99)
    extrapolation: bool = spec(True, doc="parabolic delay compensation, eq. (63)")
    dynamic_feedforward: bool = spec(True)
    substeps: int = spec(1, "-", lo=1, hi=20)
    static_feedforward: str = spec("incremental", choices=("incremental", "absolute", "off"),
                                   doc="static feedforward: 'incremental' eq. (57), from the force and position "
                                   "averaged at the settled end of the previous (sub-)step (the study's); "
                                   "'absolute' eq. (56), K̄_I p_req alone; 'off'")
    shaping_hz: float | None = spec(None, "Hz", lo=0.01, hi=1000.0,
                                    doc="frequency of the command and feedforward-force shaping (the profile lasts "
                                    "1/f); default: half the command step, the study's rule (§7: 4 Hz for 0.5 s "
                                    "steps, so 2 Hz for 1 s steps)")
    stiffness: str = spec("true", doc="'true' (K̄ from the FE model) or the path of an identified stiffness.h5 "
                          "(alias feedforward.stiffness)")
    seed: int = spec(0, "-", lo=0)
    gains: str = spec("preset", choices=("preset", "auto"),
                      doc="PD² gains: 'preset' (the Table 2 column at control_hz, or the columns' trend) or 'auto' "
                      "(chosen for the run's model before the run by controller.tuning, kept in the model folder)")
    tuning: TuningConfig = field(default_factory=TuningConfig)


@dataclass(frozen=True)
class HistoryConfig:
    """Commanded history (study §11)."""

    kind: str = spec("step", choices=("step", "random", "rigid", "rigid_plus_deformation", "chess_square",
                                      "mode_shapes"))
    amplitude_m: float = spec(1e-6, "m", lo=1e-9, hi=5e-4)
    steps: int = spec(2, "-", lo=1, hi=100000)
    step_s: float = spec(0.5, "s", lo=1e-3, hi=3600.0)
    seed: int = spec(0, "-", lo=0)
    group: int = spec(1, "-", lo=0, doc="actuator group (mirror) of the chess-square pattern: the model's actuator "
                      "group index (reference model: 0 = central, 1..6 = petals)")
    cell_m: float = spec(0.25, "m", lo=1e-3, hi=10.0)
    tip_tilt: bool = spec(False)
    deformation_fraction: float = spec(0.1, "-", lo=0.01, hi=0.99,
                                       doc="share of the amplitude given to the deformation (rigid_plus_deformation)")
    attitude_rad: tuple = spec((0.0, 0.0, 0.0), "rad")


@dataclass(frozen=True)
class OutputConfig:
    """What is stored."""

    decimate: int = spec(4, "samples", lo=1, hi=10000)
    wavelength_m: float = spec(1064e-9, "m", lo=1e-8, hi=1e-3,
                               doc="wavelength of the Strehl ratio of the mirror-surface metrics (1064 nm: Nd:YAG)")
    surface_vtu: bool = spec(False, doc="also write the settled mirror surface of every step as VTU files for ParaView")


@dataclass(frozen=True)
class JointConfig:
    r"""A what-if of one named joint of the FFRF structure (``structure.joints.NAME``), no new FE run.

    ``stiffness_hz`` sets the joint's rotational stiffness about its softest axis from the single-DOF estimate
    of the rigid bodies on either side, :math:`k = (2\pi F)^2 J`; ``stiffness_scale`` multiplies the joint's
    whole stiffness instead; ``damping_ratio`` adds the rotational damper :math:`c = 2\zeta\sqrt{kJ}` about
    that axis (:mod:`~activemirror.studies.setup.hinges`).
    """

    stiffness_hz: float | None = spec(None, "Hz", lo=0.01, hi=1e4,
                                      doc="single-DOF frequency F about the joint's softest axis, k = (2πF)²J")
    stiffness_scale: float | None = spec(None, "-", lo=1e-6, hi=1e6, doc="factor on the joint's whole stiffness")
    damping_ratio: float = spec(0.0, "-", lo=0.0, hi=2.0,
                                doc="single-DOF damping ratio ζ of a rotational damper about that axis, c = 2ζ√(kJ)")

    def __post_init__(self):
        if self.stiffness_hz is not None and self.stiffness_scale is not None:
            raise ConfigError(f"stiffness_hz = {self.stiffness_hz!r} and stiffness_scale = {self.stiffness_scale!r} "
                              "both set the joint stiffness; give one")

    @property
    def changed(self) -> bool:
        """Whether this what-if changes anything."""
        return self.stiffness_hz is not None or self.stiffness_scale is not None or self.damping_ratio != 0.0


@dataclass(frozen=True)
class StructureConfig:
    r"""Structural what-ifs on the Exudyn FFRF plant as connector parameters, no new FE run.

    The petal hinges are set from the single-DOF estimate of a rigid petal on its hinge line, with the petal
    inertia J the deck books (``components.h5``): :math:`k = (2\pi F)^2 J` and :math:`c = 2\zeta\sqrt{kJ}`
    (:mod:`~activemirror.studies.whatif.hinge_whatif`). They apply to ``plant: exudyn`` only; on the modal engine
    ``model.petal_hinge_hz`` rebuilds the FE model with a hinge of that single-DOF frequency instead.
    """

    hinge_hz: float | None = spec(None, "Hz", lo=0.5, hi=200.0,
                                  doc="single-DOF petal-hinge frequency F, k = (2πF)²J (null: the model's hinges); "
                                  "plant exudyn only")
    hinge_damping_ratio: float = spec(0.0, "-", lo=0.0, hi=2.0,
                                      doc="single-DOF damping ratio ζ of a rotational hinge damper, c = 2ζ√(kJ) "
                                      "(0: none); plant exudyn only")

    joints: tuple = spec((), mapping_of="JointConfig",
                         doc="named joints of the FFRF structure (a connector component of the model's map, or "
                         "petal_hinges of the reference model) -> {stiffness_hz | stiffness_scale, damping_ratio}; "
                         "plant exudyn only")

    @property
    def changed(self) -> bool:
        """Whether any what-if is set (the defaults leave the model's structure as it is)."""
        return self.hinge_hz is not None or self.hinge_damping_ratio != 0.0 or any(j.changed for _, j in self.joints)

    def joint(self, name: str) -> JointConfig | None:
        """The what-if of joint ``name``, or None."""
        return dict(self.joints).get(name)


@dataclass(frozen=True)
class StudyConfig:
    """One simulation study."""

    name: str = spec("study")
    plant: str = spec("modal", choices=PLANTS, doc="structure model; `--plant` on the command line overrides it")
    model: ModelConfig = field(default_factory=ModelConfig)
    reduction: ReductionConfig = field(default_factory=ReductionConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    history: HistoryConfig = field(default_factory=HistoryConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    structure: StructureConfig = field(default_factory=StructureConfig)


def check_study(config: StudyConfig, plant: str | None = None, *, source: str = "") -> StudyConfig:
    """``config`` if its sections agree with each other and with ``plant`` (default ``config.plant``).

    Raises
    ------
    ConfigError
        If a ``structure`` what-if is set for a plant other than ``exudyn`` (the modal engine and the Guyan path
        have no connectors), a changed ``reduction.cutoff_hz`` or ``residualize`` for a plant other than
        ``modal``, ``model.petal_hinge_hz`` or ``model.hinge: stiffened`` beside ``model.path``, or
        ``structure.hinge_hz`` together with a hinge the FE model was built with, or a ``controller.tuning``
        setting without ``controller.gains: auto``.
    """
    plant = plant or config.plant
    s, m = config.structure, config.model
    where = f"{source}: " if source else ""
    c = config.controller
    tuned = [f.name for f in dataclasses.fields(TuningConfig)
             if getattr(c.tuning, f.name) != getattr(TuningConfig(), f.name)]
    if c.gains != "auto" and tuned:
        raise ConfigError(f"{where}controller.tuning.{tuned[0]} = {getattr(c.tuning, tuned[0])!r} applies to "
                          f"controller.gains: auto only (controller.gains = {c.gains!r} runs the preset gains): "
                          "set controller.gains: auto, or remove it")
    changed_joints = [name for name, j in s.joints if j.changed]
    key = (f"structure.hinge_hz = {s.hinge_hz!r}" if s.hinge_hz is not None
           else f"structure.hinge_damping_ratio = {s.hinge_damping_ratio!r}" if s.hinge_damping_ratio != 0.0
           else f"structure.joints.{changed_joints[0]}" if changed_joints else "structure")
    if s.changed and plant != "exudyn":
        instead = ("the modal engine and the Guyan path have no joint connectors" if changed_joints and
                   s.hinge_hz is None and s.hinge_damping_ratio == 0.0 else
                   "the Guyan path has no hinge connectors" if plant == "guyan" else
                   "on the modal engine model.petal_hinge_hz rebuilds the FE model with that hinge")
        raise ConfigError(f"{where}{key}: a connector change of the Exudyn FFRF plant, allowed with plant 'exudyn' "
                          f"only, not {plant!r} ({instead})")
    changed = [k for k in MODAL_ONLY_KEYS if getattr(config.reduction, k.split(".")[1])
               != getattr(ReductionConfig(), k.split(".")[1])]
    if plant != "modal" and changed:
        value = getattr(config.reduction, changed[0].split(".")[1])
        raise ConfigError(f"{where}{changed[0]} = {value!r} applies to the modal engine only, not the {plant!r} "
                          "plant (its reduction is its own): remove it, or run the plant 'modal'")
    if m.path is not None and (m.petal_hinge_hz is not None or m.hinge != "baseline"):
        key_m = (f"model.petal_hinge_hz = {m.petal_hinge_hz!r}" if m.petal_hinge_hz is not None
                 else f"model.hinge = {m.hinge!r}")
        raise ConfigError(f"{where}{key_m} does not apply beside model.path = {m.path!r}: it rebuilds the reference "
                          "model's petal hinges, a user's model is used as it is; remove it (a joint what-if of the "
                          "model: structure.joints.NAME with plant exudyn)")
    if s.hinge_hz is not None and (m.petal_hinge_hz is not None or m.hinge != "baseline"):
        built = (f"model.petal_hinge_hz = {m.petal_hinge_hz!r}" if m.petal_hinge_hz is not None
                 else f"model.hinge = {m.hinge!r}")
        raise ConfigError(f"{where}{key} and {built} both set the petal hinge stiffness (connectors of the Exudyn "
                          "plant vs the FE model rebuilt); give one")
    return config


def _as_text_hint(value) -> str:
    """A hint for text that reads as a number: YAML takes ``1e-6`` (no decimal point) as a string."""
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return ""
        mantissa, e, exponent = value.strip().lower().partition("e")
        if e and "." not in mantissa:
            return f" (YAML reads {value} as text: write {mantissa}.0e{exponent})"
    return ""


def _type_name(tp) -> str:
    return getattr(tp, "__name__", str(tp))


def _named_mapping(value, cls, path: str) -> tuple:
    """``(name, cls instance)`` pairs of a mapping of names to ``cls`` mappings (``spec(mapping_of=...)``)."""
    if value is None:
        return ()
    if isinstance(value, list | tuple) and all(isinstance(v, list | tuple) and len(v) == 2 for v in value):
        value = dict(value)              # the pairs as stored, or as dataclasses.asdict writes them
    if not isinstance(value, dict):
        raise ConfigError(f"{path} = {value!r}: expected a mapping of names to {{{', '.join(_field_names(cls))}}}")
    out = []
    for name, entry in value.items():
        try:
            out.append((str(name), entry if isinstance(entry, cls) else _build(cls, entry, f"{path}.{name}")))
        except ConfigError as err:
            raise ConfigError(str(err) if path in str(err) else f"{path}.{name}: {err}") from None
    return tuple(out)


def _field_names(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def _coerce(value, tp, path: str, meta: dict):
    if meta.get("mapping_of"):
        return _named_mapping(value, globals()[meta["mapping_of"]], path)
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
            raise ConfigError(f"{path} = {short_repr(value)}: expected true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path} = {short_repr(value)}: expected an integer{unit}")
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{path} = {short_repr(value)}: expected a number{unit}{_as_text_hint(value)}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{path} = {value!r}: expected a finite number{unit}")
    elif tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path} = {short_repr(value)}: expected text")
    elif tp is tuple:
        if (not isinstance(value, list | tuple) or len(value) != 3
                or not all(isinstance(v, int | float) and math.isfinite(v) for v in value)):
            raise ConfigError(f"{path} = {short_repr(value)}: expected three finite numbers{unit}")
        return tuple(float(v) for v in value)
    choices, lo, hi = meta.get("choices"), meta.get("lo"), meta.get("hi")
    if choices is not None and value not in choices:
        raise ConfigError(f"{path} = {short_repr(value)}: allowed values are {list(choices)}")
    if lo is not None and value < lo:
        raise ConfigError(f"{path} = {value!r}: must be >= {lo}{unit}")
    if hi is not None and value > hi:
        raise ConfigError(f"{path} = {value!r}: must be <= {hi}{unit}")
    return value


def _build(cls, data, path: str):
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path or 'study'}: expected a mapping of keys to values, got {short_repr(data)}")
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


def _resolve_aliases(data):
    """``data`` with the :data:`ALIASES` keys (nested mappings) moved to their canonical place."""
    if not isinstance(data, dict):
        return data
    data = dict(data)
    for alias, canonical in ALIASES.items():
        (a_head, a_key), (c_head, c_key) = alias.split("."), canonical.split(".")
        if a_head not in data:
            continue
        block = data.pop(a_head)
        if not isinstance(block, dict) or set(block) - {a_key}:
            got = sorted(set(block) - {a_key}) if isinstance(block, dict) else block
            raise ConfigError(f"{a_head}: only {alias} (an alias of {canonical}) is allowed here, got {got!r}")
        if a_key not in block:
            continue
        target = data.get(c_head)
        if target is not None and not isinstance(target, dict):
            raise ConfigError(f"{c_head}: expected a mapping of keys to values, got {target!r}")
        target = dict(target or {})
        if c_key in target and target[c_key] != block[a_key]:
            raise ConfigError(f"{alias} = {block[a_key]!r} and {canonical} = {target[c_key]!r} name the same "
                              f"parameter; give one of them")
        target[c_key] = block[a_key]
        data[c_head] = target
    return data


def study_from_dict(data, *, source: str = "<dict>") -> StudyConfig:
    """Validate a parsed study mapping; errors name ``source`` and the key path (:data:`ALIASES` accepted)."""
    try:
        config = _build(StudyConfig, _resolve_aliases(data), "")
    except ConfigError as err:
        raise ConfigError(f"{source}: {err}") from None
    name = config.name
    if not (0 < len(name) <= 100 and name[0] not in ".-" and all(c.isalnum() or c in "._-" for c in name)):
        raise ConfigError(f"{source}: name = {short_repr(name)}: it names the result files, so 1 to 100 letters, "
                          "digits, '.', '-' and '_', not starting with '.' or '-'")
    return config


def _read_yaml(path: Path, what: str = "study"):
    return load_yaml(path, what)


def load_study(path: str | Path) -> StudyConfig:
    """Read and validate a study YAML file with a single case (no ``variants``)."""
    path = Path(path)
    study = load_study_file(path)
    if len(study.variants) > 1 or study.variants[0][0]:
        raise ConfigError(f"{path}: has variants {[v for v, _ in study.variants]}; read it with load_study_file")
    return study.base


def replace_path(config, dotted: str, value, _prefix: str = ""):
    """A copy of ``config`` with the field at ``dotted`` (e.g. ``"history.amplitude_m"``) replaced, validated.

    An alias of :data:`ALIASES` (e.g. ``"feedforward.stiffness"``) replaces its canonical field.
    """
    if not _prefix:
        dotted = ALIASES.get(dotted, dotted)
    full = _prefix + dotted
    head, _, rest = dotted.partition(".")
    names = {f.name: f for f in dataclasses.fields(config)}
    if head not in names:
        raise ConfigError(f"unknown parameter path {full!r}: {head!r} is not one of {sorted(names)}")
    if rest and names[head].metadata.get("mapping_of"):  # e.g. structure.joints.NAME.stiffness_hz
        cls = globals()[names[head].metadata["mapping_of"]]
        entry, _, key = rest.partition(".")
        pairs = dict(getattr(config, head))
        if key:
            pairs[entry] = replace_path(pairs.get(entry, cls()), key, value, f"{_prefix}{head}.{entry}.")
        else:
            pairs.update(_named_mapping({entry: value}, cls, f"{_prefix}{head}"))
        return dataclasses.replace(config, **{head: tuple(pairs.items())})
    if rest:
        inner = getattr(config, head)
        if not dataclasses.is_dataclass(inner):
            raise ConfigError(f"unknown parameter path {full!r}: {head!r} has no sub-keys")
        return dataclasses.replace(config, **{head: replace_path(inner, rest, value, f"{_prefix}{head}.")})
    hint = typing.get_type_hints(type(config))[head]
    return dataclasses.replace(config, **{head: _coerce(value, hint, full, dict(names[head].metadata))})


# ------------------------------------------------------------------------------------ study files with variants
#: Top-level keys of a study file besides the :class:`StudyConfig` fields.
STUDY_FILE_KEYS = ("title", "reference", "variants", "checks", "quick")
_CHECK_KEYS = ("claim", "source", "metric", "variant", "max", "min", "between", "is", "relation", "other",
               "tolerance")
_RELATIONS = ("<", ">", "~")


@dataclass(frozen=True)
class Check:
    """One statement of the study compared with a run's metric.

    Exactly one test: ``max`` (value <= max), ``min`` (value >= min), ``between`` (lo <= value <= hi), ``is``
    (a boolean metric equals it), or ``relation`` (``<``, ``>``, or ``~`` within ``tolerance``) against
    ``other`` = {metric, variant} of the same campaign study.
    """

    claim: str
    metric: str
    source: str = ""
    variant: str = ""
    max: float | None = None
    min: float | None = None
    between: tuple | None = None
    is_: bool | None = None
    relation: str | None = None
    other_metric: str | None = None
    other_variant: str | None = None
    tolerance: float = 0.0


@dataclass(frozen=True)
class StudyFile:
    """A study file: the base study, its named variants (each a full :class:`StudyConfig`) and the study's
    statements to compare with (:class:`Check`).

    ``variants`` is a tuple of ``(variant name, config)``; a file without variants has one entry named ``""``.
    ``quick`` holds the dotted overrides of the short test mode (``--quick``).
    """

    base: StudyConfig
    variants: tuple
    checks: tuple = ()
    title: str = ""
    reference: str = ""
    quick: tuple = ()

    def variant(self, name: str) -> StudyConfig:
        """The configuration of variant ``name``."""
        for v, cfg in self.variants:
            if v == name:
                return cfg
        raise ConfigError(f"study {self.base.name!r} has no variant {name!r}; variants: {[v for v, _ in self.variants]}")


def parameter_paths(cls=StudyConfig, prefix: str = "") -> list[str]:
    """Every dotted parameter path of ``cls`` (e.g. ``history.amplitude_m``)."""
    out = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            out += parameter_paths(hints[f.name], f"{prefix}{f.name}.")
        else:
            out.append(prefix + f.name)
    return out


def apply_overrides(config: StudyConfig, overrides, *, source: str = "") -> StudyConfig:
    """``config`` with every ``dotted.path: value`` of ``overrides`` (a mapping) applied and validated."""
    if overrides is None:
        return config
    if not isinstance(overrides, dict):
        raise ConfigError(f"{source}: expected a mapping of dotted parameter paths to values, got {overrides!r}")
    for path, value in overrides.items():
        try:
            config = replace_path(config, str(path), value)
        except ConfigError as err:
            raise ConfigError(f"{source}: {err}" if source else str(err)) from None
    return config


def check_from_dict(data, where: str) -> Check:
    """One :class:`Check` from its parsed mapping (an entry of a study file's ``checks``), validated; errors name
    ``where`` (e.g. ``"sim09.yaml: checks[0]"``) and the key.

    Raises
    ------
    ConfigError
        For an unknown key, a missing ``claim``/``metric``, not exactly one test (``max``, ``min``, ``between``,
        ``is``, ``relation``) or a value of the wrong type.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping with claim, metric and one test, got {data!r}")
    unknown = sorted(set(data) - set(_CHECK_KEYS))
    if unknown:
        raise ConfigError(f"unknown key {where}.{unknown[0]}; allowed keys: {list(_CHECK_KEYS)}")
    for key in ("claim", "metric"):
        if not isinstance(data.get(key), str):
            raise ConfigError(f"{where}.{key}: required text")
    tests = [k for k in ("max", "min", "between", "is", "relation") if k in data]
    if len(tests) != 1:
        raise ConfigError(f"{where}: exactly one of max, min, between, is, relation is needed, got {tests}")
    between = data.get("between")
    if between is not None and (not isinstance(between, list) or len(between) != 2 or between[0] > between[1]):
        raise ConfigError(f"{where}.between = {between!r}: expected [low, high] with low <= high")
    other = data.get("other") or {}
    if "relation" in data:
        if data["relation"] not in _RELATIONS:
            raise ConfigError(f"{where}.relation = {data['relation']!r}: allowed values are {list(_RELATIONS)}")
        if not isinstance(other, dict) or not (set(other) <= {"metric", "variant"}) or not other:
            raise ConfigError(f"{where}.other: expected {{metric: NAME, variant: NAME}} (either may be omitted)")
    for key in ("max", "min", "tolerance"):
        if key in data and (isinstance(data[key], bool) or not isinstance(data[key], int | float)):
            raise ConfigError(f"{where}.{key} = {data[key]!r}: expected a number")
    if "is" in data and not isinstance(data["is"], bool):
        raise ConfigError(f"{where}.is = {data['is']!r}: expected true or false")
    return Check(claim=data["claim"], metric=data["metric"], source=str(data.get("source", "")),
                 variant=str(data.get("variant") or ""),
                 max=None if "max" not in data else float(data["max"]),
                 min=None if "min" not in data else float(data["min"]),
                 between=None if between is None else (float(between[0]), float(between[1])),
                 is_=data.get("is"), relation=data.get("relation"),
                 other_metric=other.get("metric", data["metric"]) if "relation" in data else None,
                 other_variant=str(other.get("variant") or data.get("variant") or "") if "relation" in data else None,
                 tolerance=float(data.get("tolerance", 0.0)))



def resolve_paths(config: StudyConfig, base_dir) -> StudyConfig:
    """``config`` with the relative paths of :data:`PATH_KEYS` taken relative to ``base_dir`` (None: as they are)."""
    if base_dir is None:
        return config
    for dotted in PATH_KEYS:
        head, key = dotted.split(".")
        value = getattr(getattr(config, head), key)
        if value is None or (dotted == "controller.stiffness" and value.lower() == "true"):
            continue
        path = Path(value).expanduser()
        if not path.is_absolute():
            config = replace_path(config, dotted, str(Path(base_dir) / path))
    return config


def _given_keys(data, variant: str) -> list[str]:
    """The dotted keys a study file gives explicitly for ``variant`` ("" = the base): its section mappings, then
    the variant's overrides (aliases as written)."""
    keys = [f"{head}.{k}" for head, block in data.items() if isinstance(block, dict) and head != "variants"
            for k in block]
    raw = data.get("variants") if isinstance(data.get("variants"), dict) else {}
    overrides = raw.get(variant) if variant else None
    if isinstance(overrides, dict):
        keys += [str(k) for k in overrides]
    return keys


def _keys_that_do_not_apply(data, variants, source: str, plant: str | None) -> None:
    """Raise for a key given in the file that its case ignores: a reference-model key
    (:data:`REFERENCE_MODEL_KEYS`) beside ``model.path``, a history key of another kind
    (:data:`HISTORY_KIND_KEYS`), a modal-engine key (:data:`MODAL_ONLY_KEYS`) on another plant (``plant``, else
    the case's plant key)."""
    for vname, cfg in variants:
        given = _given_keys(data, vname)
        where = f"{source}: variants.{vname}" if vname else source
        wrong = [k for k in given if k in {f"model.{r}" for r in REFERENCE_MODEL_KEYS}]
        if cfg.model.path is not None and wrong:
            raise ConfigError(f"{where}: {wrong[0]} does not apply beside model.path = {cfg.model.path!r} (a user's "
                              f"model is used as it is; {', '.join(REFERENCE_MODEL_KEYS)} choose the reference "
                              "model): remove it")
        wrong = [k for k in given if k in HISTORY_KIND_KEYS and cfg.history.kind not in HISTORY_KIND_KEYS[k]]
        if wrong:
            raise ConfigError(f"{where}: {wrong[0]} applies to history.kind {' or '.join(HISTORY_KIND_KEYS[wrong[0]])} "
                              f"only, not {cfg.history.kind!r}: remove it")
        used = plant or cfg.plant
        wrong = [k for k in given if k in MODAL_ONLY_KEYS]
        if used != "modal" and wrong:
            raise ConfigError(f"{where}: {wrong[0]} applies to the modal engine only, not the {used!r} plant (its "
                              "reduction is its own): remove it, or run the plant 'modal'")


def study_file_from_dict(data, *, source: str = "<dict>", base_dir=None, plant: str | None = None) -> StudyFile:
    """Validate a parsed study file: :class:`StudyConfig` keys plus ``title``, ``reference``, ``variants``
    (name → {dotted.path: value}), ``checks`` (list of :class:`Check` mappings) and ``quick`` (dotted overrides).

    Relative paths (:data:`PATH_KEYS`) are taken relative to ``base_dir`` (the study file's folder; None: as
    given); ``plant`` (the command line's ``--plant``) replaces the file's plant key in :func:`check_study`.
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping of keys to values, got {data!r}")
    extra = {k: data[k] for k in STUDY_FILE_KEYS if k in data}
    base = resolve_paths(study_from_dict({k: v for k, v in data.items() if k not in STUDY_FILE_KEYS}, source=source),
                         base_dir)
    raw = extra.get("variants")
    if raw is None:
        variants = (("", base),)
    else:
        if not isinstance(raw, dict) or not raw:
            raise ConfigError(f"{source}: variants: expected a mapping of variant names to overrides")
        variants = []
        for vname, overrides in raw.items():
            if not isinstance(vname, str) or not vname.replace("_", "").isalnum():
                raise ConfigError(f"{source}: variants.{vname}: names are letters, digits and _ only")
            cfg = resolve_paths(apply_overrides(base, overrides or {}, source=f"{source}: variants.{vname}"), base_dir)
            variants.append((vname, dataclasses.replace(cfg, name=f"{base.name}_{vname}")))
        variants = tuple(variants)
    _keys_that_do_not_apply(data, variants, source, plant)
    for vname, cfg in variants:
        check_study(cfg, plant, source=f"{source}: variants.{vname}" if vname else source)
    names = {v for v, _ in variants}
    raw_checks = extra.get("checks") or []
    if not isinstance(raw_checks, list):
        raise ConfigError(f"{source}: checks: expected a list")
    checks = tuple(check_from_dict(c, f"checks[{i}]") for i, c in enumerate(raw_checks))
    for i, c in enumerate(checks):
        for v in (c.variant, c.other_variant):
            if v and v not in names:
                raise ConfigError(f"{source}: checks[{i}] names variant {v!r}; variants are {sorted(names)}")
    quick = extra.get("quick") or {}
    apply_overrides(base, quick, source=f"{source}: quick")
    for key in ("title", "reference"):
        if key in extra and not isinstance(extra[key], str):
            raise ConfigError(f"{source}: {key}: expected text")
    return StudyFile(base=base, variants=variants, checks=checks, title=extra.get("title", ""),
                     reference=extra.get("reference", ""), quick=tuple(quick.items()))


def load_study_file(path: str | Path, *, plant: str | None = None) -> StudyFile:
    """Read and validate a study file (one case, or variants and checks); relative paths in it are relative to its
    folder, and ``plant`` (the command line's ``--plant``) replaces its plant key in the checks."""
    path = Path(path)
    data = _read_yaml(path)
    if not isinstance(data, dict) or not data:
        raise ConfigError(f"{path}: {'empty study file' if data is None else 'expected a mapping of keys to values'}"
                          "; a study names at least its model, e.g. model: {preset: coarse} or "
                          "model: {path: femodel.h5}")
    if not isinstance(data.get("model"), dict):
        raise ConfigError(f"{path}: model = {short_repr(data.get('model'))}: every study file names its model, e.g. "
                          "model: {preset: coarse} or model: {path: femodel.h5}")
    return study_file_from_dict(data, source=str(path), base_dir=path.parent, plant=plant)
