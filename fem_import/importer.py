"""One import step: a user's Nastran deck (or their OP2s) to a complete model folder.

:func:`import_deck` writes into ``out_dir``

* ``matrices.npz``: MYSTRAN's A-set K and M (one SOL 101 run that prints them, with the grid point weight
  table), the pencil of the modes;
* ``femodel.h5``: the modes up to a frequency or the lowest N, by Sturm-checked shift-invert slices on the A-set
  (:func:`~activemirror.fem_import.reference.eigen_scipy.sliced_eigsh`, the reference build's route), recovered to
  every grid and SPOINT (:mod:`.recovery`); the influence functions of a unit load on every SPOINT (MYSTRAN
  SOL 101, study eq. (22)/(39)); the mass properties (GPWG);
* ``components.yaml`` (the component map, when given) and ``mystran/`` (the decks, F06 and OP2 of the runs);
  actuators and supports the map adds (:mod:`.map_actuators`) are written into the deck first
  (``mystran/NAME_with_map.bdf``) and listed in ``map_additions.yaml``.

A free-free model (rigid-body modes among the solved ones) is held for SOL 101 by a statically determinate
support: the translational DOFs, away from constraint equations, on which the rigid-body modes are best
conditioned (pivoted QR). Self-equilibrated actuator loads then meet zero reactions, which is checked (the
rigid-body residual), and every static solution must pass MYSTRAN's EPSILON check. :func:`import_op2` builds the
same folder from a deck and the user's own Nastran OP2s.
"""

from __future__ import annotations

import hashlib
import logging
import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import yaml

from activemirror.atomic import atomic_write_text
from activemirror.errors import ConfigError, NastranImportError, SolverRunError
from activemirror.fem_import.actuators import (
    actuators_from_mpcs,
    read_component_map,
    spoint_shapes_from_grids,
)
from activemirror.fem_import.deck import deck_text
from activemirror.fem_import.map_actuators import ResolvedAdditions, add_to_bulk, resolve_additions
from activemirror.fem_import.model import FEMODEL_FILE, FEModel, Modes, save_femodel
from activemirror.fem_import.mystran import check_conditioning, mystran_identity, run_mystran
from activemirror.fem_import.op2 import read_op2_gpwg, read_op2_modes, read_op2_spc_forces, read_op2_static
from activemirror.fem_import.recovery import g_set_recovery, recover
from activemirror.fem_import.reduction.craig_bampton import dense_modes
from activemirror.fem_import.reduction.matrices import MATRICES_FILE, save_matrices
from activemirror.fem_import.reduction.nastran import (
    a_set_matrices,
    case_requests,
    rbe2_elements,
    rbe2_links,
    read_deck,
)
from activemirror.fem_import.reference.eigen_scipy import ScipyEigenError, sliced_eigsh, sturm_count
from activemirror.fem_import.results import POINT_GRID
from activemirror.fem_import.solve import (
    check_mass,
    grid_frames,
    influence_deck_text,
    influence_from_result,
    mass_properties_from_gpwg,
    model_geometry,
    modes_from_result,
    read_bulk,
)

__all__ = ["COMPONENTS_YAML", "ADDITIONS_YAML", "SOLVER_FOLDER", "deck_with_map_additions", "solve_modes", "DEFAULT_CUTOFF_HZ", "RIGID_TOL", "REACTION_TOL", "ImportFacts",
           "import_deck", "import_op2", "rigid_mode_count", "determinate_support", "a_set_modes",
           "singular_free_basis", "SINGULAR_RATIO"]

logger = logging.getLogger(__name__)

#: File name of the component map inside a model folder.
COMPONENTS_YAML = "components.yaml"
#: Record of the actuators and supports the component map added, inside a model folder.
ADDITIONS_YAML = "map_additions.yaml"
#: Folder of the solver's decks, F06 and OP2 inside a model folder.
SOLVER_FOLDER = "mystran"
#: Modes up to this frequency [Hz] unless told otherwise (the study's modal cut-off, §3).
DEFAULT_CUTOFF_HZ = 1000.0
#: A mode is a rigid-body mode when a rigid motion fits its grid translations to this relative residual.
RIGID_TOL = 1.0e-6
#: Largest reaction [N] at an automatic support under a unit actuator load (zero for self-equilibrated loads).
REACTION_TOL = 1.0e-6
#: A-sets up to this size are solved densely (ARPACK needs more DOFs than roots).
_DENSE_MAX = 120


@dataclass(frozen=True)
class ImportFacts:
    """What an import did, for the command line and ``femodel.h5``'s metadata.

    Attributes
    ----------
    model_file : Path
    n_modes : int
    complete_to_hz : float
        Every mode up to this frequency is in the model (Sturm-checked).
    n_rigid : int
        Rigid-body modes among them.
    support : tuple of (grid, component)
        DOFs of the automatic support of the influence solution (empty for a supported model).
    epsilon : float
        Largest |EPSILON| of the static solution (nan without SPOINTs).
    reaction_n : float
        Largest reaction [N] at the automatic support (0 without one).
    """

    model_file: Path
    n_modes: int
    complete_to_hz: float
    n_rigid: int
    support: tuple[tuple[int, int], ...]
    epsilon: float
    reaction_n: float


def _hz(lam) -> np.ndarray:
    return np.sqrt(np.abs(lam)) / (2.0 * math.pi)


def _dense_modes(k, m, cutoff_hz: float | None, n_modes: int | None):
    """All finite eigenpairs of a small pencil from the shifted pencil (K + M) φ = (λ + 1) M φ; Sturm-checked.
    (``m`` is scaled by the caller so that the unit shift is well conditioned.)"""
    lam, v = dense_modes(k.toarray(), m.toarray(), rtol=1e-12)  # massless directions left out
    below = lam.size if cutoff_hz is None else int(np.count_nonzero(lam <= (2 * math.pi * cutoff_hz) ** 2))
    n = below if n_modes is None else min(n_modes, below)
    top = 0.5 * (lam[n - 1] + lam[n]) if 0 < n < lam.size else (lam[-1] + 1.0) * 1.5 if n else lam[0] - 1.0
    if sturm_count(k, m, top) != n:
        raise SolverRunError(f"dense eigen-solution: {n} roots below {_hz(top):.6g} Hz, the Sturm count says "
                             f"{sturm_count(k, m, top)}")
    end = (2 * math.pi * cutoff_hz) ** 2 if cutoff_hz is not None and n == below else lam[n - 1]
    return lam[:n], v[:, :n].T, float(end)


def _mass_scale(stiffness, mass, lam_top: float) -> float:
    """s for the pencil (K, s M): the solvers' first shift σ₀ = −1 becomes −s rad²/s², which keeps K − σ₀ M
    well conditioned in any unit system (s M at least 1e-8 of K) and small against the band (1e-6 λ_top)."""
    nk, nm = float(abs(stiffness).sum(axis=0).max()), float(abs(mass).sum(axis=0).max())
    return max(1e-6 * lam_top, 1e-8 * nk / nm if nm > 0 else 1.0)


def a_set_modes(stiffness, mass, *, cutoff_hz: float | None = None, n_modes: int | None = None,
                workers: int = 1) -> tuple[np.ndarray, np.ndarray, float]:
    """Eigenvalues λ [rad²/s²], mass-normalised A-set vectors (n_modes, n_dof) and the Sturm-checked end λ.

    Modes up to ``cutoff_hz`` [Hz], or the lowest ``n_modes`` (with both: the lowest ``n_modes`` up to the
    cut-off). Shift-invert slices with Sturm counts (:func:`sliced_eigsh`) on the pencil (K, s M) of
    :func:`_mass_scale`, λ = s λ' and φ = √s φ'; A-sets of at most a hundred-odd DOFs densely, with the same
    Sturm check.
    """
    if cutoff_hz is None and n_modes is None:
        raise ConfigError("a_set_modes: give cutoff_hz or n_modes")
    n_dof = stiffness.shape[0]
    cutoff = cutoff_hz
    if n_modes is not None:
        finite = int(np.count_nonzero(abs(mass).sum(axis=1)))  # at most this many finite eigenvalues
        if n_modes > finite:
            logger.warning("%d modes asked for, but only %d DOFs carry mass: at most %d finite modes", n_modes,
                           finite, finite)
            n_modes = finite
        f = 1.0
        while sturm_count(stiffness, mass, (2 * math.pi * f) ** 2) < n_modes:
            f *= 4.0
            if f > 1e9:
                raise NastranImportError(f"fewer than {n_modes} modes below 1e9 Hz on the A-set of {n_dof} DOFs")
        cutoff = f if cutoff is None else min(cutoff, f)
    elif sturm_count(stiffness, mass, (2 * math.pi * cutoff) ** 2) == 0:
        raise NastranImportError(f"no mode up to {cutoff:g} Hz; raise --modes-up-to-hz or ask for the lowest N "
                                 "modes with --n N")
    scale = _mass_scale(stiffness, mass, (2 * math.pi * cutoff) ** 2)
    scaled = (mass * scale).tocsr()
    cut = cutoff / math.sqrt(scale)
    if n_dof <= _DENSE_MAX:
        lam, vec, end = _dense_modes(stiffness, scaled, cut, n_modes)
    else:
        per_slice = min(60, max(8, n_dof // 4))
        try:
            res = sliced_eigsh(stiffness, scaled, cutoff_hz=cut, max_roots=n_modes, workers=workers,
                               n_per_slice=per_slice)
        except ScipyEigenError as err:
            # a slice whose roots span many decades (rigid-body modes at the first shift) can stay inaccurate at
            # its far end; narrower slices keep every Sturm check
            logger.warning("%s; solving again with %d roots per slice", err, max(8, per_slice // 2))
            res = sliced_eigsh(stiffness, scaled, cutoff_hz=cut, max_roots=n_modes, workers=workers,
                               n_per_slice=max(8, per_slice // 2))
        keep = res.eigenvalues <= res.complete_to * (1 + 1e-12)
        lam, vec, end = res.eigenvalues[keep], res.vectors[keep], float(res.complete_to)
    return lam * scale, vec * math.sqrt(scale), end * scale


#: A massless direction of a grid's translation or rotation block with stiffness below this fraction of the
#: block's largest is singular (MYSTRAN's AUTOSPC ratio; it skips the grids of MPCs, whose shell drilling
#: rotations then reach the A-set with neither stiffness nor mass).
SINGULAR_RATIO = 1.0e-8


def singular_free_basis(stiffness, mass, dofs: np.ndarray) -> sp.csr_matrix:
    """A basis T (n_a × n_kept) of the A-set without its massless singular directions: the pencil
    ``(Tᵀ K T, Tᵀ M T)`` is regular and an A-set vector is ``T φ``.

    Per grid, the massless DOFs of its translations (1–3) and of its rotations (4–6) form a block of K; its
    eigen-directions with stiffness at most :data:`SINGULAR_RATIO` of the block's largest (or of a hundredth of
    the model's largest diagonal term of that kind, when the block has none) are left out.
    """
    k, m = sp.csr_matrix(stiffness), sp.csr_matrix(mass)
    massless = np.abs(m).sum(axis=1).A1 == 0.0
    diag = k.diagonal()
    cols: list[tuple[np.ndarray, np.ndarray]] = []
    handled = np.zeros(dofs.shape[0], dtype=bool)
    for kind in ((1, 2, 3), (4, 5, 6)):
        of_kind = np.isin(dofs[:, 1], kind)
        ref = float(np.abs(diag[of_kind]).max()) if of_kind.any() else 0.0
        order = np.flatnonzero(of_kind & massless)
        for grid in np.unique(dofs[order, 0]):
            idx = order[dofs[order, 0] == grid]
            w, q = np.linalg.eigh(k[idx][:, idx].toarray())
            keep = w > SINGULAR_RATIO * max(float(w.max()), 1e-2 * ref)
            handled[idx] = True
            if keep.any():
                cols.append((idx, q[:, keep]))
    plain = np.flatnonzero(~handled)
    rows, cs, vals, n = [plain], [np.arange(plain.size)], [np.ones(plain.size)], plain.size
    for idx, q in cols:
        r, c = np.meshgrid(idx, np.arange(q.shape[1]) + n, indexing="ij")
        rows.append(r.ravel())
        cs.append(c.ravel())
        vals.append(q.ravel())
        n += q.shape[1]
    dropped = dofs.shape[0] - n
    if dropped:
        logger.info("%d massless singular directions left out of the eigenproblem (shell drilling rotations at "
                    "grids MYSTRAN's AUTOSPC skips)", dropped)
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cs))), shape=(dofs.shape[0], n))


def rigid_mode_count(modes: Modes, grid_xyz: np.ndarray, *, tol: float = RIGID_TOL) -> int:
    """Number of leading modes whose grid translations a rigid motion t + θ × x fits to ``tol`` (relative);
    grids that do not move in any mode (held by SPCs) are left out of the fit."""
    moving = np.any(modes.grid_shapes[:, :, :3] != 0.0, axis=(0, 2))
    grid_xyz = grid_xyz[moving]
    modes = Modes(modes.eigenvalues, modes.grid_shapes[:, moving], modes.spoint_shapes, modes.normalization)
    x = grid_xyz - grid_xyz.mean(axis=0)
    basis = np.zeros((grid_xyz.shape[0], 3, 6))
    basis[:, :, :3] = np.eye(3)
    basis[:, 0, 4], basis[:, 0, 5] = x[:, 2], -x[:, 1]
    basis[:, 1, 3], basis[:, 1, 5] = -x[:, 2], x[:, 0]
    basis[:, 2, 3], basis[:, 2, 4] = x[:, 1], -x[:, 0]
    a = basis.reshape(-1, 6)
    q, _ = np.linalg.qr(a)
    count = 0
    for shape in modes.grid_shapes[:, :, :3]:
        u = shape.reshape(-1)
        norm = np.linalg.norm(u)
        if norm == 0.0 or np.linalg.norm(u - q @ (q.T @ u)) > tol * norm:
            break
        count += 1
    return count


def determinate_support(rigid_vectors: np.ndarray, dofs: np.ndarray, excluded: set[int]) -> list[tuple[int, int]]:
    """A statically determinate support: one translational A-set DOF per rigid-body mode, chosen by pivoted QR
    on the modes' rows (``rigid_vectors`` (n_r, n_a)), away from the grids in ``excluded``.

    Raises
    ------
    NastranImportError
        If no such set holds the rigid-body modes well (the smallest pivot below 1e-6 of the largest).
    """
    cand = np.flatnonzero((dofs[:, 1] >= 1) & (dofs[:, 1] <= 3) & ~np.isin(dofs[:, 0], list(excluded)))
    n_r = rigid_vectors.shape[0]
    if cand.size < n_r:
        raise NastranImportError(f"{n_r} rigid-body modes but only {cand.size} translational DOFs free of MPCs "
                                 "and rigid elements to support them on")
    _, r, piv = sla.qr(rigid_vectors[:, cand], mode="economic", pivoting=True)
    diag = np.abs(np.diag(r))
    if diag[n_r - 1] < 1e-6 * diag[0]:
        raise NastranImportError(f"no statically determinate support holds the {n_r} rigid-body modes (pivot "
                                 f"ratio {diag[n_r - 1] / diag[0]:.2g})")
    return sorted((int(dofs[cand[j], 0]), int(dofs[cand[j], 1])) for j in piv[:n_r])


def _mpc_sets(bulk) -> list[int]:
    """MPC set ids in force: the Case Control's ``MPC = n``, expanded through MPCADD."""
    request = next((line for line in case_requests(bulk) if line.startswith("MPC")), None)
    if request is None:
        return []
    todo, ids = [int(request.split("=")[1])], []
    while todo:
        sid = todo.pop()
        if sid in bulk.mpcadds:
            for card in bulk.mpcadds[sid]:
                todo += [int(s) for s in card.sets]
        else:
            ids.append(sid)
    return sorted(ids)


def _constrained_grids(bulk, mpc_ids) -> set[int]:
    """Grids named by an MPC in force or by a rigid element."""
    grids = {int(n) for sid in mpc_ids for card in bulk.mpcs.get(sid, []) for n in card.nodes}
    for elem in bulk.rigid_elements.values():
        grids.update(int(n) for n in elem.independent_nodes + elem.dependent_nodes)
    return grids - set(bulk.spoints)


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "_-" else "_" for c in name) or "model"


def _copy_run(run, dest: Path) -> None:
    dest.mkdir(parents=True, exist_ok=True)
    for path in (run.deck, run.f06, run.op2):
        if path is not None and path.is_file():
            shutil.copy2(path, dest / path.name)


def _a_set(deck: Path, name: str, timeout_s: float):
    """A-set K, M (with the RBE2 links and elements), the cross-referenced deck and the MYSTRAN run (GPWG in its OP2)."""
    bulk, extra = read_deck(deck)
    if "GRDPNT" not in bulk.params:
        bulk.add_param("GRDPNT", [0])
    cc = case_requests(bulk)
    mats = a_set_matrices(bulk, case_control=cc, extra_bulk=extra, name=f"{name}_kaa", timeout_s=timeout_s)
    # the same deck text as a_set_matrices wrote: a cache hit that names the run's files
    text = deck_text(bulk, sol=101, case_control=list(cc), extra_bulk=list(extra),
                     title="A-set stiffness and mass (printed)")
    run = run_mystran(text, name=f"{name}_kaa", timeout_s=timeout_s)
    links = rbe2_links(bulk)
    held = _held_grids(bulk)
    rigid = rbe2_elements(bulk)
    return mats.with_(rigid_links=links if links.size else None, held_grids=held if held.size else None,
                      rigid_elements=rigid if rigid.size else None), bulk, run


def _held_grids(bulk) -> np.ndarray:
    """Grids the SPC set in force (``SPC = n``, through SPCADD) holds in all six components."""
    request = next((line for line in case_requests(bulk) if line.startswith("SPC")), None)
    if request is None:
        return np.zeros(0, dtype=np.int64)
    todo, held = [int(request.split("=")[1])], {}
    while todo:
        sid = todo.pop()
        for card in bulk.spcadds.get(sid, []):
            todo += [int(s) for s in card.sets]
        for card in bulk.spcs.get(sid, []):
            comps = [card.components] * len(card.nodes) if card.type == "SPC1" else card.components
            for node, comp in zip(card.nodes, comps, strict=True):
                held.setdefault(int(node), set()).update(str(comp or ""))
    grids = set(bulk.nodes)
    return np.array(sorted(g for g, c in held.items() if g in grids and set("123456") <= c), dtype=np.int64)


def _regular_modes(mats, **kwargs):
    """(kept FEMatrices, λ, A-set vectors on its DOFs, end λ) of the pencil without its singular directions."""
    kept = mats.without_null_dofs()
    t = singular_free_basis(kept.stiffness, kept.mass, kept.dofs)
    lam, vectors, end = a_set_modes((t.T @ kept.stiffness @ t).tocsr(), (t.T @ kept.mass @ t).tocsr(), **kwargs)
    return kept, lam, (t @ vectors.T).T, end


def _modes(mats, bulk, geometry, *, cutoff_hz, n_modes, workers) -> tuple[Modes, float]:
    kept, lam, vectors, end = _regular_modes(mats, cutoff_hz=cutoff_hz, n_modes=n_modes, workers=workers)
    if lam.size and lam[0] < -(2 * math.pi * 0.05) ** 2:
        raise SolverRunError(f"negative eigenvalue {lam[0]:.4g} rad²/s² on the A-set: K is not positive "
                             "semi-definite")
    rec = g_set_recovery(bulk, kept.dofs, grid_ids=geometry["grid_ids"], grid_xyz=geometry["grid_xyz"],
                         grid_cd_rotation=geometry["grid_cd_rotation"], spoint_ids=geometry["spoint_ids"],
                         mpc_ids=_mpc_sets(bulk))
    grid_shapes, spoint_shapes = recover(rec, vectors)
    actuators = geometry["actuators"]
    if actuators is not None:  # actuator SPOINTs of no MPC in force: formed from the grids (ActuatorMap)
        cols = np.searchsorted(geometry["spoint_ids"], actuators.spoint_ids)
        unset = ~np.any(spoint_shapes[:, cols] != 0.0, axis=0)
        if unset.any():
            spoint_shapes[:, cols[unset]] = spoint_shapes_from_grids(grid_shapes, geometry["grid_ids"],
                                                                     actuators)[:, unset]
    return Modes(eigenvalues=lam, grid_shapes=grid_shapes, spoint_shapes=spoint_shapes, normalization="mass"), end


def _influence(bulk, geometry, modes, mats, deck: Path, name: str, timeout_s: float):
    """Influence functions (automatic support for a free-free model), with the EPSILON and reaction checks."""
    n_rigid = rigid_mode_count(modes, geometry["grid_xyz"])
    support: list[tuple[int, int]] = []
    if n_rigid:
        kept, _, vectors, _ = _regular_modes(mats, n_modes=n_rigid)
        support = determinate_support(vectors[:n_rigid], kept.dofs, _constrained_grids(bulk, _mpc_sets(bulk)))
        logger.info("%s: %d rigid-body modes; influence functions on the determinate support %s", deck, n_rigid,
                    support)
    spoints = geometry["spoint_ids"]
    text = influence_deck_text(bulk, spoints, support=support, spc_forces=bool(support))
    run = run_mystran(text, name=f"{name}_static", timeout_s=timeout_s)
    epsilon = check_conditioning(run, deck)
    reaction = 0.0
    if support:
        forces = read_op2_spc_forces(run.op2)
        grids = forces.point_ids[forces.point_types == POINT_GRID]
        values = forces.displacements[:, forces.point_types == POINT_GRID, :]
        rows = [(int(np.searchsorted(grids, g)), c - 1) for g, c in support]
        reaction = float(max(np.abs(values[:, r, c]).max() for r, c in rows))
        if reaction > REACTION_TOL:
            raise NastranImportError(
                f"{deck}: a unit actuator load needs a reaction of {reaction:.3g} N at the automatic support "
                f"{support} of the free-free model: the actuator loads are not self-equilibrated (an SPOINT that is "
                "not a relative displacement) or they drive a mechanism")
    influence = influence_from_result(read_op2_static(run.op2), geometry, spoints)
    return influence, run, n_rigid, tuple(support), epsilon, reaction


def deck_with_map_additions(deck: Path, cmap, dest: Path) -> tuple[Path, ResolvedAdditions]:
    """Write ``deck`` with the actuators and supports of the component map ``cmap`` to ``dest`` (every digit
    kept, :func:`.deck.deck_text`); return the written deck and what was added."""
    bulk, extra = read_deck(deck)
    ids, _, rot = grid_frames(bulk)
    rotation = {int(g): rot[k] for k, g in enumerate(ids)}
    own = actuators_from_mpcs(bulk, rotation)
    try:
        resolved = resolve_additions(cmap.additions, bulk, rotation, own)
    except NastranImportError as err:
        raise NastranImportError(f"{err} (deck {deck})") from err
    resolved, requests = add_to_bulk(bulk, resolved, rotation, case_requests(bulk))
    text = deck_text(bulk, sol=101, case_control=requests, extra_bulk=extra,
                     title=f"{deck.name} with the actuators and supports of {Path(cmap.source).name}")
    atomic_write_text(dest, text)
    logger.info("%s: %d actuators and %d supported grids added from %s -> %s", deck, resolved.spoint_ids.size,
                len(resolved.support), cmap.source, dest)
    return dest, resolved


def import_deck(deck: str | Path, *, out_dir: str | Path, components: str | Path | None = None,
                cutoff_hz: float | None = None, n_modes: int | None = None, timeout_s: float = 1800.0,
                workers: int = 1) -> ImportFacts:
    """Import a Nastran deck into a complete model folder (see the module docstring).

    Parameters
    ----------
    deck : the user's deck (its Executive and Case Control are replaced; SPC/MPC requests are kept)
    out_dir : the model folder
    components : component map YAML (:func:`.actuators.read_component_map`), copied into the folder
    cutoff_hz : modes up to this frequency [Hz] (default :data:`DEFAULT_CUTOFF_HZ` without ``n_modes``)
    n_modes : the lowest N modes instead (with ``cutoff_hz``: at most N up to it)
    timeout_s : MYSTRAN wall-clock limit per run [s]
    workers : eigen-slices solved at once (processes)
    """
    deck, out_dir = Path(deck), Path(out_dir)
    if n_modes is not None and n_modes < 1:
        raise ConfigError(f"--n {n_modes}: ask for at least one mode")
    if cutoff_hz is None and n_modes is None:
        cutoff_hz = DEFAULT_CUTOFF_HZ
    cmap = read_component_map(components) if components is not None else None
    name = _safe(deck.stem)
    source, added = deck, None
    if cmap is not None and cmap.additions:
        deck, added = deck_with_map_additions(deck, cmap, out_dir / SOLVER_FOLDER / f"{name}_with_map.bdf")
    mirror_of = None if added is None else dict(zip(added.spoint_ids.tolist(), added.mirror_grid_ids.tolist(),
                                                    strict=True))
    geometry = model_geometry(read_bulk(deck), components=cmap, mirror_of=mirror_of)
    mats, bulk, a_run = _a_set(deck, name, timeout_s)
    try:
        modes, end = _modes(mats, bulk, geometry, cutoff_hz=cutoff_hz, n_modes=n_modes, workers=workers)
    except NastranImportError as err:  # the recovery names the card, the deck is added here
        raise NastranImportError(f"{deck}: {err}") from err
    if modes.count == 0:
        raise NastranImportError(f"{deck}: no mode up to {cutoff_hz:g} Hz; raise --modes-up-to-hz or ask for the "
                                 "lowest N modes with --n N")
    influence, s_run, support, epsilon, reaction = None, None, (), math.nan, 0.0
    n_rigid = rigid_mode_count(modes, geometry["grid_xyz"])
    if geometry["spoint_ids"].size:
        influence, s_run, n_rigid, support, epsilon, reaction = _influence(bulk, geometry, modes, mats, deck, name,
                                                                           timeout_s)
    mass = mass_properties_from_gpwg(read_op2_gpwg(a_run.op2))
    out_dir.mkdir(parents=True, exist_ok=True)
    save_matrices(mats, out_dir / MATRICES_FILE)
    runs = [a_run] + ([s_run] if s_run is not None else [])
    for run in runs:
        _copy_run(run, out_dir / SOLVER_FOLDER)
    if components is not None:
        shutil.copyfile(components, out_dir / COMPONENTS_YAML)
    if added is not None:
        atomic_write_text(out_dir / ADDITIONS_YAML, yaml.safe_dump(added.as_dict(), sort_keys=False))
    complete_hz = float(_hz(end)) if cutoff_hz is None else min(float(_hz(end)), cutoff_hz)
    texts = [run.deck.read_text() for run in runs]
    meta = {"solver": "MYSTRAN", "solver_sha256": mystran_identity(), "eigen_solver": "scipy",
            # every mode up to complete_to_hz is in the model (Sturm-checked): the reduction reads it as solved
            "cutoff_hz": str(complete_hz), "cutoff_reached": "True", "n_modes_requested": str(n_modes),
            "complete_to_hz": str(complete_hz),
            "n_rigid_modes": str(n_rigid), "support": " ".join(f"{g}-{c}" for g, c in support),
            "epsilon": str(epsilon), "support_reaction_n": str(reaction),
            "components_file": COMPONENTS_YAML if components is not None else "",
            "map_additions_file": ADDITIONS_YAML if added is not None else "",
            "n_actuators_added": str(0 if added is None else added.spoint_ids.size)}
    model = FEModel(name=source.stem, source=str(source),
                    deck_hash=hashlib.sha256("\n".join(texts).encode()).hexdigest(),
                    metadata=meta, modes=modes, influence=influence, mass=mass, **geometry)
    path = save_femodel(model, out_dir / FEMODEL_FILE)
    return ImportFacts(model_file=path, n_modes=modes.count, complete_to_hz=complete_hz, n_rigid=n_rigid,
                       support=support, epsilon=epsilon, reaction_n=reaction)


def solve_modes(deck: str | Path, *, n_modes: int | None = None, cutoff_hz: float | None = None,
                components: str | Path | None = None, work_dir: str | Path | None = None,
                timeout_s: float = 1800.0, workers: int = 1) -> FEModel:
    """The modes and mass properties of a deck by the verified route of :func:`import_deck` (A-set K and M
    from MYSTRAN, Sturm-checked shift-invert on it), without influence functions: ``solve --sol 103``.

    ``components``: the component map (its added actuators and supports are written into a deck under
    ``work_dir/mystran/``, required then); ``n_modes`` / ``cutoff_hz`` as in :func:`import_deck`.
    """
    deck = Path(deck)
    cmap = read_component_map(components) if components is not None else None
    name = _safe(deck.stem)
    source, mirror_of = deck, None
    if cmap is not None and cmap.additions:
        if work_dir is None:
            raise ConfigError(f"{cmap.source}: the map adds actuators or supports; give a folder for the deck "
                              "with them (work_dir)")
        deck, added = deck_with_map_additions(deck, cmap, Path(work_dir) / SOLVER_FOLDER / f"{name}_with_map.bdf")
        mirror_of = dict(zip(added.spoint_ids.tolist(), added.mirror_grid_ids.tolist(), strict=True))
    user = read_bulk(deck)
    check_mass(user, source)
    geometry = model_geometry(user, components=cmap, mirror_of=mirror_of)
    mats, bulk, run = _a_set(deck, name, timeout_s)
    try:
        modes, end = _modes(mats, bulk, geometry, cutoff_hz=cutoff_hz, n_modes=n_modes, workers=workers)
    except NastranImportError as err:
        raise NastranImportError(f"{deck}: {err}") from err
    text = run.deck.read_text()
    meta = {"solver": "MYSTRAN", "solver_sha256": mystran_identity(), "sol": "103", "eigen_solver": "scipy",
            "complete_to_hz": str(float(_hz(end))), "run_folder": str(run.folder)}
    return FEModel(name=source.stem, source=str(source), deck_hash=hashlib.sha256(text.encode()).hexdigest(),
                   metadata=meta, modes=modes, mass=mass_properties_from_gpwg(read_op2_gpwg(run.op2)), **geometry)


def import_op2(deck: str | Path, *, out_dir: str | Path, modes_op2: str | Path,
               static_op2: str | Path | None = None, components: str | Path | None = None) -> ImportFacts:
    """A model folder from a deck and the user's own Nastran results (no solver run).

    ``modes_op2``: a SOL 103 OP2 with eigenvectors (and the grid point weight table when the run had
    ``PARAM,GRDPNT``); ``static_op2``: SOL 101 with one subcase per SPOINT, ascending, a unit load on each.
    Both are copied into ``out_dir/nastran/``.
    """
    deck, out_dir = Path(deck), Path(out_dir)
    cmap = read_component_map(components) if components is not None else None
    if cmap is not None and cmap.additions:
        raise ConfigError(f"{cmap.source}: actuators_added and supports change the model, but --op2 results are "
                          "those of the deck without them; import the deck without --op2 (MYSTRAN solves it with "
                          "them), or write the actuators into your deck and rerun your Nastran solution")
    geometry = model_geometry(read_bulk(deck), components=cmap)
    modes = modes_from_result(read_op2_modes(modes_op2), geometry)
    influence = None
    if static_op2 is not None:
        influence = influence_from_result(read_op2_static(static_op2), geometry, geometry["spoint_ids"])
    try:
        mass = mass_properties_from_gpwg(read_op2_gpwg(modes_op2))
    except NastranImportError:
        logger.warning("%s has no grid point weight table (PARAM,GRDPNT): the model has no mass properties",
                       modes_op2)
        mass = None
    dest = out_dir / "nastran"
    dest.mkdir(parents=True, exist_ok=True)
    for path in (modes_op2, static_op2):
        if path is not None:
            shutil.copy2(path, dest / Path(path).name)
    if components is not None:
        shutil.copyfile(components, out_dir / COMPONENTS_YAML)
    n_rigid = rigid_mode_count(modes, geometry["grid_xyz"])
    meta = {"solver": "user results", "modes_op2": Path(modes_op2).name,
            "static_op2": "" if static_op2 is None else Path(static_op2).name, "n_rigid_modes": str(n_rigid),
            "components_file": COMPONENTS_YAML if components is not None else ""}
    text = deck.read_text(errors="replace")
    model = FEModel(name=deck.stem, source=str(deck), deck_hash=hashlib.sha256(text.encode()).hexdigest(),
                    metadata=meta, modes=modes, influence=influence, mass=mass, **geometry)
    path = save_femodel(model, out_dir / FEMODEL_FILE)
    freqs = modes.frequencies_hz
    return ImportFacts(model_file=path, n_modes=modes.count, complete_to_hz=float(freqs[-1]) if freqs.size else 0.0,
                       n_rigid=n_rigid, support=(), epsilon=math.nan, reaction_n=0.0)
