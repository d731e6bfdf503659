"""The Exudyn plants of a model folder for ``activemirror run --plant exudyn|guyan`` and the main job.

* ``exudyn``: the Exudyn FFRF system, one ``ObjectFFRFreducedOrder`` body per Craig–Bampton component: of a
  reference model folder (``activemirror model build``: hinges and interfaces as joints, the 186 stinger paths,
  :func:`~activemirror.exudyn_model.from_fe.structure_from_reference`), or of any model folder with a component
  map and its A-set ``matrices.npz`` (joints from the map's connector components, actuator paths from the
  SPOINT MPCs, supported bodies held: :func:`~activemirror.exudyn_model.from_map.structure_from_model`);
* ``guyan``: the Guyan path (study §5, eq. (41)–(47)) of any model folder with an actuator map and its A-set
  ``matrices.npz`` — condensed on the actuator DOFs, the bus rotations and the line-of-sight grids
  (:func:`~activemirror.fem_import.reduction.guyan_model`), integrated by Exudyn (``GuyanPlant``).

Both are :class:`~activemirror.plant.Plant` objects that :func:`~.runner.run_closed_loop` drives like the
modal engine. The reduced data are cached under ``$ACTIVEMIRROR_CACHE/plants/`` per model (deck hash, component
map), settings and source of the building code; the model folder is only read. ``structure.*`` what-ifs
become a ``Structure -> Structure`` (:func:`structure_change_of`). The Guyan path's integrator step h is the
largest that makes the control period and the computational delay (§7) whole numbers of steps; the FFRF
system's is chosen among those steps by a measured accuracy check (:mod:`~activemirror.exudyn_model.step_choice`).
"""

from __future__ import annotations

import hashlib
import logging
import pickle
import tempfile
from pathlib import Path

import numpy as np

from activemirror.atomic import atomic_write
from activemirror.errors import ConfigError
from activemirror.exudyn_model import GUYAN_SETTINGS, ExudynPlant, GuyanPlant, SolverSettings
from activemirror.exudyn_model.damping import SYSTEM_DAMPING_CUTOFF_HZ, system_damping
from activemirror.exudyn_model.from_fe import structure_from_reference
from activemirror.exudyn_model.from_map import MODEL_CUTOFF_HZ, structure_from_model
from activemirror.exudyn_model.interface import MODEL_INTERFACE
from activemirror.exudyn_model.step_choice import CONVERGED_NEWTON_TOLERANCE, choose_step, steps_for
from activemirror.fem_import.model import FEMODEL_FILE, load_femodel
from activemirror.fem_import.mystran import cache_root
from activemirror.fem_import.reduction.guyan import guyan_model
from activemirror.fem_import.reduction.joint_rows import joint_rows
from activemirror.fem_import.reduction.matrices import MATRICES_FILE, load_matrices
from activemirror.fem_import.reduction.modal import DEFAULT_CUTOFF_HZ, modal_model, model_grids
from activemirror.fem_import.reduction.nastran import deck_matrices
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.setup.config import ControllerConfig, model_folder
from activemirror.studies.setup.hinges import (
    PETAL_HINGES,
    HingeChange,
    HingePoint,
    JointChange,
    StructureChanges,
)

__all__ = ["FFRF_CUTOFF_HZ", "PLANT_KINDS", "plant_from_model", "modal_joint_rows", "exudyn_plant", "integrator_step", "reduced_structure", "reduced_guyan",
           "is_reference_folder", "MODEL_NEWTON_TOLERANCE",
           "model_dir_of", "cache_folder", "plant_data_key", "study_model_dir", "study_plant", "structure_change_of"]

logger = logging.getLogger(__name__)

#: Fixed-interface modes kept per FFRF body [Hz] (exudyn_model tests: the first 30 elastic modes of the coarse
#: reference within 1.5e-3 of MYSTRAN at 150 Hz).
FFRF_CUTOFF_HZ = 150.0
#: Modal damping ratio of the FFRF bodies and of the Guyan path at its reference frequency (study §3).
DEFAULT_ZETA = 0.005
#: Modules whose source enters the cache key (a change there rebuilds the cached reductions).
_KEY_MODULES = ("exudyn_model/from_fe.py", "exudyn_model/from_map.py", "exudyn_model/bodies.py",
                "exudyn_model/bases.py", "exudyn_model/structure.py", "exudyn_model/interface.py",
                "fem_import/reduction/craig_bampton.py", "fem_import/reduction/component_prep.py",
                "fem_import/reduction/matrices.py", "fem_import/reduction/guyan.py",
                "fem_import/reference/components.py", "fem_import/reduction/attitude.py", "fem_import/model.py")
#: Newton setting of the FFRF plant of a user's model: the converged modified-Newton iteration. One iteration
#: per step on the Jacobian at rest is kept for the reference models, whose studies and tests check it; on a
#: user's model it can diverge (a rigid rotation, or modes the Jacobian at rest does not hold), so it is opt-in
#: there (``SolverSettings(newton_tolerance=None)``).
MODEL_NEWTON_TOLERANCE = CONVERGED_NEWTON_TOLERANCE


def cache_folder() -> Path:
    """``$ACTIVEMIRROR_CACHE/plants`` (default ``~/.cache/activemirror/plants``)."""
    return cache_root() / "plants"


def model_dir_of(fe_path_or_dir) -> Path:
    """The model folder of a ``femodel.h5`` path or of a folder holding one."""
    p = Path(fe_path_or_dir)
    return p.parent if p.suffix == ".h5" else p


def plant_data_key() -> str:
    """Hash of the source of the code that builds the cached reduced plant data (changes when it changes)."""
    return _source_hash()


def _source_hash() -> str:
    root = Path(__file__).resolve().parents[2]  # the folder holding exudyn_model/ and fem_import/
    h = hashlib.sha256()
    for rel in _KEY_MODULES:
        f = root / rel
        h.update(f.read_bytes() if f.is_file() else rel.encode())
    return h.hexdigest()[:12]


def _model_key(fe) -> str:
    """Hash of what besides the deck defines the reduced plant data: the component map and the actuators."""
    h = hashlib.sha256()
    for a in (fe.grid_component, np.array(fe.component_names, dtype="S")):
        h.update(np.ascontiguousarray(a).tobytes())
    if fe.actuators is not None:
        for a in (fe.actuators.spoint_ids, fe.actuators.mirror_grid_ids, fe.actuators.body_grid_ids,
                  fe.actuators.axes):
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:8]


def _cache_path(kind: str, fe, **settings) -> Path:
    tag = "-".join(f"{k}{v:g}" if isinstance(v, float) else f"{k}{v}" for k, v in sorted(settings.items()))
    return cache_folder() / f"{kind}-{fe.deck_hash[:16]}-{_model_key(fe)}-{tag}-{_source_hash()}.pkl"


def is_reference_folder(model_dir) -> bool:
    """Whether ``model_dir`` was written by ``activemirror model build`` (components.h5 and the modal deck)."""
    model_dir = Path(model_dir)
    return (model_dir / "components.h5").is_file() and (model_dir / "deck" / "reference_modes.bdf").is_file()


def _require_map(fe, model_dir: Path) -> None:
    """The FFRF plant of a user's model needs its component map, actuators and A-set ``matrices.npz``."""
    if fe.actuators is None:
        raise ConfigError(f"{model_dir / 'femodel.h5'}: model {fe.name!r} has no actuator map (SPOINTs defined by "
                          "MPCs); the Exudyn plants drive the actuators")
    named = np.unique(fe.grid_component[fe.grid_component >= 0])
    if named.size < 1 or np.all(fe.grid_component < 0):
        raise ConfigError(f"{model_dir / 'femodel.h5'}: model {fe.name!r} has no component map; the FFRF plant "
                          "needs one (`activemirror import DECK --components MAP.yaml`), or use --plant modal or guyan")
    if not (model_dir / MATRICES_FILE).is_file():
        raise ConfigError(f"{model_dir}: no {MATRICES_FILE} (the A-set K and M) for the FFRF plant; "
                          "`activemirror import` writes it into the model folder")


def _cached(path: Path, build):
    """Load ``path`` (pickle) or ``build()`` and write it atomically."""
    if path.is_file():
        try:
            with path.open("rb") as f:
                logger.info("reduced plant data reused from %s", path)
                return pickle.load(f)
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError) as err:
            logger.warning("cached plant data %s unreadable (%s); rebuilding", path, err)
    data = build()
    atomic_write(path, lambda tmp: tmp.write_bytes(pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL)))
    return data


def _require_reference(model_dir: Path) -> None:
    need = [model_dir / "femodel.h5", model_dir / "components.h5", model_dir / "deck" / "reference_modes.bdf"]
    missing = [str(p) for p in need if not p.is_file()]
    if missing:
        raise ConfigError(f"the Exudyn plants need a reference model folder written by `activemirror model build`; "
                          f"missing {missing} (a user's femodel.h5 has no component map: use --plant modal)")


def _require_guyan(fe, model_dir: Path) -> None:
    """The Guyan path needs the model's actuator map and its A-set K, M (``matrices.npz`` or the reference deck)."""
    if fe.actuators is None:
        raise ConfigError(f"{model_dir / 'femodel.h5'}: model {fe.name!r} has no actuator map; the Guyan path "
                          "condenses on the actuator DOFs (import the deck with its components map)")
    if not (model_dir / MATRICES_FILE).is_file() and not (model_dir / "deck" / "reference_modes.bdf").is_file():
        raise ConfigError(f"{model_dir}: no {MATRICES_FILE} (the A-set K and M) for the Guyan path; "
                          f"`activemirror import` writes it into the model folder")


def _matrices(model_dir: Path, work: Path):
    """A-set K, M of the modal deck: ``model_dir/matrices.npz`` or MYSTRAN's printout (cached by deck hash)."""
    saved = model_dir / MATRICES_FILE
    if saved.is_file():
        return load_matrices(saved)
    work.mkdir(parents=True, exist_ok=True)
    return deck_matrices(model_dir / "deck" / "reference_modes.bdf", work)


def reduced_structure(fe, model_dir, *, cutoff_hz: float | None = None, zeta: float = DEFAULT_ZETA,
                      stiffened_hinges: bool = False):
    """The FFRF :class:`~activemirror.exudyn_model.Structure` of the model in ``model_dir``, body-fixed actuator
    axes, cached (module docstring). ``cutoff_hz``: fixed-interface modes per body [Hz] (default
    :data:`FFRF_CUTOFF_HZ` on a reference model, and :data:`~activemirror.exudyn_model.from_map.MODEL_CUTOFF_HZ`
    on a user's model); the bodies are then interface-reduced (a user's with
    :data:`~activemirror.exudyn_model.interface.MODEL_INTERFACE`, each only where that makes it smaller).
    ``stiffened_hinges``: on a reference model, bases that also hold the modes of the structure with its petal
    hinges stiffened (the structure of a what-if that changes its connectors; more modal coordinates)."""
    model_dir = Path(model_dir)
    if not is_reference_folder(model_dir):
        return _model_structure(fe, model_dir, cutoff_hz=MODEL_CUTOFF_HZ if cutoff_hz is None else cutoff_hz,
                                zeta=zeta)
    cutoff_hz = FFRF_CUTOFF_HZ if cutoff_hz is None else cutoff_hz
    _require_reference(model_dir)
    path = _cache_path("ffrf", fe, cutoff=float(cutoff_hz), zeta=float(zeta), stiffened=bool(stiffened_hinges))

    def build():
        with tempfile.TemporaryDirectory(prefix="activemirror-ffrf-") as tmp:
            mats = _matrices(model_dir, Path(tmp))
            return structure_from_reference(model_dir, matrices=mats, cutoff_hz=cutoff_hz, zeta=zeta, work_dir=tmp,
                                            stiffened_hinges=stiffened_hinges)

    st = _cached(path, build)
    return st.with_(actuators=st.actuators.with_(formulation="body"))


def _model_structure(fe, model_dir: Path, *, cutoff_hz: float, zeta: float):
    """The FFRF structure of a user's model folder (component map, actuators, ``matrices.npz``), cached."""
    _require_map(fe, model_dir)
    path = _cache_path("ffrf-map", fe, cutoff=float(cutoff_hz), zeta=float(zeta))

    def build():
        _, los = model_grids(fe, None, None)
        return structure_from_model(fe, load_matrices(model_dir / MATRICES_FILE), cutoff_hz=cutoff_hz, zeta=zeta,
                                    los_grids=los, interface=MODEL_INTERFACE)

    return _cached(path, build)


def reduced_guyan(fe, model_dir, *, damping: float = DEFAULT_ZETA):
    """The :class:`~activemirror.fem_import.reduction.GuyanModel` of any model folder with an actuator map and
    its A-set ``matrices.npz`` (default masters: actuator DOFs, bus rotations, line-of-sight grids;
    stiffness-proportional damping ``damping`` at 500 Hz), cached (module docstring)."""
    model_dir = Path(model_dir)
    _require_guyan(fe, model_dir)
    path = _cache_path("guyan", fe, damping=float(damping))

    def build():
        bus, los = model_grids(fe, None, None)
        with tempfile.TemporaryDirectory(prefix="activemirror-guyan-") as tmp:
            mats = _matrices(model_dir, Path(tmp))
            return guyan_model(fe, mats, bus_grid=bus, los_grids=los, damping=damping)

    return _cached(path, build)


def integrator_step(control_dt_s: float, delay_fraction: float) -> float:
    """Largest integrator step h [s] with the control period and the delay whole multiples of h.

    Raises
    ------
    ConfigError
        If ``delay_fraction`` is not k/n of a sample for some n ≤ 20.
    """
    return steps_for(control_dt_s, delay_fraction)


def exudyn_plant(kind: str, fe, model_dir, *, control_dt_s: float, delay_fraction: float,
                 ffrf_cutoff_hz: float | None = None, zeta: float = DEFAULT_ZETA, structure_change=None,
                 damping_cutoff_hz: float | None = SYSTEM_DAMPING_CUTOFF_HZ):
    """The ``"exudyn"`` (FFRF) or ``"guyan"`` plant of the reference model in ``model_dir`` (module docstring).

    Parameters
    ----------
    kind : {"exudyn", "guyan"}
    fe : FEModel
        The model of ``model_dir/femodel.h5`` (already loaded).
    model_dir : path
        Its folder (read only).
    control_dt_s : float
        Mirror control period [s].
    delay_fraction : float
        Computational delay as a fraction of the sample (§7).
    ffrf_cutoff_hz : float, optional
        Fixed-interface modes per FFRF body [Hz] (default: :func:`reduced_structure`'s).
    zeta : float
        Damping ratio (FFRF: every elastic system mode below ``damping_cutoff_hz``; Guyan path at 500 Hz,
        stiffness-proportional).
    structure_change : callable, optional
        ``Structure -> Structure`` applied to the cached FFRF structure before the Exudyn system is built: a
        structural what-if as connector parameters (e.g. :func:`~.hinge_whatif.with_hinges`), no new FE run;
        the structure's bases then also hold its stiffened petal hinges' modes (:func:`reduced_structure`).
        Only for ``kind = "exudyn"``.
    damping_cutoff_hz : float or None
        FFRF: the system modal damping of :func:`~activemirror.exudyn_model.damping.system_damping` (ratio
        ``zeta`` on every elastic system mode below this frequency [Hz], of the structure after
        ``structure_change``, whose joint dampers are added on top); None: the bodies' own modal damping only.

    Raises
    ------
    ConfigError
        For another ``kind``, a folder that is not a built reference model, or a delay the integrator step
        cannot resolve.
    """
    h = integrator_step(control_dt_s, delay_fraction)
    if kind == "exudyn":
        st = reduced_structure(fe, model_dir, cutoff_hz=ffrf_cutoff_hz, zeta=zeta,
                               stiffened_hinges=structure_change is not None)
        if structure_change is not None:
            st = structure_change(st)
        if damping_cutoff_hz is not None:
            st = system_damping(st, zeta, cutoff_hz=damping_cutoff_hz)
        # step by the accuracy check; one Newton iteration per step only on a reference model, where it passes
        settings = choose_step(st, control_dt_s, delay_fraction, one_iteration=is_reference_folder(model_dir)).settings
        h = settings.step_s
        plant = ExudynPlant(st, settings)
        logger.info("Exudyn FFRF plant: %d bodies, %d modal coordinates, %d ODE2 coordinates, h = %.3g s",
                    len(st.bodies), sum(getattr(b, "n_modes", 0) for b in st.bodies),
                    plant.mbs.systemData.ODE2Size(), h)
    elif kind == "guyan":
        if structure_change is not None:
            raise ConfigError("a structure_change (connector what-if) needs the 'exudyn' (FFRF) plant; the Guyan "
                              "path has no connectors")
        gm = reduced_guyan(fe, model_dir, damping=zeta)
        plant = GuyanPlant.from_model(gm, GUYAN_SETTINGS.with_(step_s=h))
        logger.info("Exudyn Guyan plant: %d master DOFs, h = %.3g s", gm.n_dofs, h)
    else:
        raise ConfigError(f"plant {kind!r}: the Exudyn plants are 'exudyn' (FFRF) and 'guyan'")
    return plant


#: The plants :func:`plant_from_model` builds.
PLANT_KINDS = ("modal", "guyan", "ffrf")


def plant_from_model(model_dir, kind: str, *, step_s: float | None = None, zeta: float = DEFAULT_ZETA,
                     cutoff_hz: float = DEFAULT_CUTOFF_HZ, structure_change=None, joints: bool = False,
                     solver: SolverSettings | None = None):
    """An open-loop :class:`~activemirror.plant.Plant` of the model folder ``model_dir``, at rest.

    Parameters
    ----------
    model_dir : path
        A folder with a ``femodel.h5``: a reference model (``activemirror model build``) or a user's model
        (``activemirror import``; the Guyan path needs its ``matrices.npz``, the FFRF plant also its component
        map). Only read; the reductions are cached (module docstring).
    kind : {"modal", "guyan", "ffrf"}
        The linear modal engine (exact over any interval), the Exudyn Guyan path or the Exudyn FFRF system.
    step_s : float, optional
        Integrator step h [s] of the Exudyn plants (default: :func:`integrator_step` of the default
        controller's period and delay, :class:`~.config.ControllerConfig`); every interval they advance must be
        a whole multiple of it. The modal engine has no integrator step and takes none.
    zeta : float
        Modal damping ratio (the modal engine's modes, the FFRF body modes, the Guyan path at 500 Hz).
    cutoff_hz : float
        Highest elastic FE mode of the modal engine [Hz].
    structure_change : callable, optional
        ``Structure -> Structure`` what-if of the FFRF plant (:func:`structure_change_of`); its bases then also
        hold the stiffened petal hinges' modes (:func:`reduced_structure`).
    joints : bool
        Measure the relative motion of the FFRF structure's joints
        (:attr:`~activemirror.plant.Measurement.joint_motion`, names in the plant's ``joint_names``): on the
        FFRF plant from its connectors, on the modal engine from the mode-shape rows of each joint's two grids
        (:func:`~activemirror.fem_import.reduction.joint_rows.joint_rows`). The Guyan path has no joints.
    solver : SolverSettings, optional
        Exudyn settings of the Guyan or FFRF plant, its step replaced by ``step_s``; default those of
        ``run --plant``: :data:`~activemirror.exudyn_model.GUYAN_SETTINGS`, and on the FFRF plant the converged
        modified-Newton iteration (:data:`MODEL_NEWTON_TOLERANCE` on a user's model); one iteration per step on
        the Jacobian at rest (``SolverSettings(newton_tolerance=None)``) is faster but suits small motions of
        models it is checked on only.

    Raises
    ------
    ConfigError
        For another ``kind``, a step on the modal engine or a non-positive one, a folder without a
        ``femodel.h5``, one the chosen plant cannot be built from, or ``joints`` on the Guyan path.
    """
    model_dir = Path(model_dir)
    if kind not in PLANT_KINDS:
        raise ConfigError(f"kind = {kind!r}; allowed: {list(PLANT_KINDS)}")
    if not (model_dir / FEMODEL_FILE).is_file():
        raise ConfigError(f"{model_dir}: no {FEMODEL_FILE} (build one with `activemirror model build` or "
                          "`activemirror import`)")
    if step_s is not None and not step_s > 0.0:
        raise ConfigError(f"step_s = {step_s!r} s; give a positive integrator step")
    fe = load_femodel(model_dir / FEMODEL_FILE)
    if kind == "modal":
        if step_s is not None or structure_change is not None:
            raise ConfigError("the modal engine is exact over any interval and has no connectors: give no step_s "
                              "and no structure_change for kind 'modal'")
        model = modal_model(fe, cutoff_hz=cutoff_hz, damping=zeta)
        if not joints:
            return ModalEngine(model)
        names, rows = modal_joint_rows(fe, reduced_structure(fe, model_dir, zeta=zeta), cutoff_hz=cutoff_hz)
        return ModalEngine(model, joint_rows=rows, joint_names=names)
    default = ControllerConfig()
    h = integrator_step(1.0 / default.control_hz, default.delay_fraction) if step_s is None else float(step_s)
    if kind == "guyan":
        if joints:
            raise ConfigError("joints: the Guyan path has no joints (its masters are the actuator, bus and "
                              "line-of-sight DOFs); measure them on the 'modal' or 'ffrf' plant")
        if structure_change is not None:
            raise ConfigError("a structure_change (connector what-if) needs the 'ffrf' plant; the Guyan path has "
                              "no connectors")
        return GuyanPlant.from_model(reduced_guyan(fe, model_dir, damping=zeta),
                                     (solver or GUYAN_SETTINGS).with_(step_s=h))
    st = reduced_structure(fe, model_dir, zeta=zeta, stiffened_hinges=structure_change is not None)
    if structure_change is not None:
        st = structure_change(st)
    st = system_damping(st, zeta, cutoff_hz=SYSTEM_DAMPING_CUTOFF_HZ)   # ζ on every system mode (exudyn_plant)
    if solver is not None:
        settings = solver.with_(step_s=h)
    else:
        settings = SolverSettings(step_s=h) if is_reference_folder(model_dir) else \
            SolverSettings(step_s=h, newton_tolerance=MODEL_NEWTON_TOLERANCE)
    return ExudynPlant(st, settings, measure_joints=joints)


def modal_joint_rows(fe, structure, *, cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> tuple[tuple[str, ...], np.ndarray]:
    """Names and (6·n_j, n_m) modal rows of the joints of an FFRF ``structure`` built from ``fe``: each joint's
    FE grids are the grids of its two nodes (:func:`~activemirror.fem_import.reduction.joint_rows.joint_rows`);
    joints whose nodes have no FE grid are left out."""
    keep = [j for j in structure.joints if structure.bodies[j.body_a].grid_ids[j.node_a] >= 0
            and structure.bodies[j.body_b].grid_ids[j.node_b] >= 0]
    ga = [int(structure.bodies[j.body_a].grid_ids[j.node_a]) for j in keep]
    gb = [int(structure.bodies[j.body_b].grid_ids[j.node_b]) for j in keep]
    rows = joint_rows(fe, ga, gb, np.array([j.point for j in keep]).reshape(-1, 3),
                      np.array([j.frame for j in keep]).reshape(-1, 3, 3), cutoff_hz=cutoff_hz)
    return tuple(j.name for j in keep), rows


def study_model_dir(model_cfg, base_dir) -> Path:
    """The folder of a study's model: that of ``model.path``, else ``base_dir`` itself when it holds a
    ``femodel.h5`` (a single-model folder), else ``base_dir/model-<preset>[-<hinge>]`` (:func:`.config.model_folder`)."""
    if model_cfg.path:
        return model_dir_of(model_cfg.path)
    base = Path(base_dir)
    return base if (base / "femodel.h5").is_file() else model_folder(model_cfg, base)


def structure_change_of(structure_cfg, model_dir):
    """The ``structure_change`` of a :class:`~.config.StructureConfig` for the model in ``model_dir``, or None when
    it sets nothing: the reference model's petal hinges (``hinge_hz``, ``hinge_damping_ratio`` or
    ``joints.petal_hinges``: a :class:`~.hinges.HingeChange`) and any named joint (``joints.NAME``: a
    :class:`~.hinges.JointChange`), applied in that order.

    Raises
    ------
    ConfigError
        For petal-hinge keys on a model that is not a reference model, or the petal hinges set twice.
    """
    if not structure_cfg.changed:
        return None
    # a folder with a femodel.h5 that `model build` did not write is a user's model (a folder not yet built
    # is the reference model of the study's preset)
    reference = is_reference_folder(model_dir) or not (Path(model_dir) / "femodel.h5").is_file()
    hinge = structure_cfg.hinge_hz is not None or structure_cfg.hinge_damping_ratio != 0.0
    petal = structure_cfg.joint(PETAL_HINGES)
    if (hinge or petal is not None) and not reference:
        key = "structure.hinge_hz" if structure_cfg.hinge_hz is not None else (
            "structure.hinge_damping_ratio" if hinge else f"structure.joints.{PETAL_HINGES}")
        raise ConfigError(f"{key}: the petal hinges are the reference model's; {model_dir} is a user's model "
                          "folder, whose joints are its connector components (structure.joints.NAME)")
    if hinge and petal is not None:
        raise ConfigError(f"structure.hinge_hz / hinge_damping_ratio and structure.joints.{PETAL_HINGES} both set "
                          "the petal hinges; give one")
    changes = []
    if hinge:
        changes.append(HingeChange(HingePoint(structure_cfg.hinge_hz, structure_cfg.hinge_damping_ratio),
                                   str(model_dir)))
    for name, joint in structure_cfg.joints:
        if not joint.changed:
            continue
        if name == PETAL_HINGES and reference:
            changes.append(HingeChange(HingePoint(joint.stiffness_hz, joint.damping_ratio, joint.stiffness_scale),
                                       str(model_dir)))
        else:
            changes.append(JointChange(name, joint.stiffness_hz, joint.stiffness_scale, joint.damping_ratio))
    return changes[0] if len(changes) == 1 else StructureChanges(tuple(changes))


def study_plant(kind: str, fe, config, base_dir, *, structure_change=None):
    """The ``"exudyn"`` or ``"guyan"`` plant of a :class:`~.config.StudyConfig` whose model lies under
    ``base_dir`` (:func:`study_model_dir`), for its controller's period and delay, with the reduction's damping.

    The connector what-ifs of ``config.structure`` (:func:`structure_change_of`) are applied, or an explicit
    ``structure_change`` (:func:`exudyn_plant`); giving both is a ConfigError.
    """
    c = config.controller
    model_dir = study_model_dir(config.model, base_dir)
    if config.structure.changed:
        if structure_change is not None:
            raise ConfigError("give the structural what-if either in the study (structure.*) or as "
                              "structure_change=, not both")
        structure_change = structure_change_of(config.structure, model_dir)
    return exudyn_plant(kind, fe, model_dir, control_dt_s=1.0 / c.control_hz,
                        delay_fraction=c.delay_fraction, zeta=config.reduction.damping,
                        structure_change=structure_change)
