"""Actuators and supports declared in the component map, for decks written without actuator SPOINTs.

``actuators_added`` lists groups of force actuators; each becomes a SPOINT and the MPC of study §2,
S = n · (u_mirror − u_reaction), written as ``−1·S + Σ n_k u_mirror,k − Σ n_k u_reaction,k = 0`` with the
coefficients in each grid's CD frame (the SPOINT dependent). ``grids`` are the actuated (mirror) grids, ids or
``[first, last]`` / ``[first, last, step]`` ranges (the deck's grids among those ids); ``direction`` is a basic
vector (scaled to unit length) or ``normal`` (the mean unit normal of the shells at the grid, in their
connectivity order); ``reacts_on`` is one grid, one grid per actuated grid, or ``ground``: then the reaction
grid is the nearest grid the map's ``supports`` clamp (all of 123456), so that S = n · u_mirror exactly and the
support takes the reaction. SPOINT ids start at ``spoints_from`` (default: the next multiple of 1000 above
every grid and SPOINT id, plus one). ``supports`` (``{grids: …, dofs: 123}``) adds an SPC set.

:func:`parse_additions` checks the keys and values, :func:`resolve_additions` the ids against the deck, and
:func:`add_to_bulk` writes the cards (MPCADD/SPCADD combine them with the deck's own requests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from activemirror.errors import NastranImportError

__all__ = ["ACTUATORS_KEY", "SUPPORTS_KEY", "ActuatorGroup", "Support", "MapAdditions", "ResolvedAdditions",
           "parse_additions", "resolve_additions", "add_to_bulk", "shell_normals"]

#: Component-map key of the actuators the map adds.
ACTUATORS_KEY = "actuators_added"
#: Component-map key of the single-point constraints the map adds.
SUPPORTS_KEY = "supports"

_ACTUATOR_KEYS = ("grids", "direction", "reacts_on", "spoints_from")
_SUPPORT_KEYS = ("grids", "dofs")
_SHELLS = ("CQUAD4", "CQUAD8", "CQUADR", "CTRIA3", "CTRIA6", "CTRIAR")


@dataclass(frozen=True)
class ActuatorGroup:
    """One entry of ``actuators_added`` as written (ids and ranges not yet checked against the deck).

    Attributes
    ----------
    where : str
        ``FILE: actuators_added[i]``, for messages.
    grids : tuple of int, ranges : tuple of (first, last, step)
    direction : (3,) float or None
        Unit axis in basic; None for ``normal``.
    reacts_on : str or tuple of int
        ``"ground"`` or one grid id, or one per actuated grid.
    spoints_from : int or None
    """

    where: str
    grids: tuple[int, ...]
    ranges: tuple[tuple[int, int, int], ...]
    direction: tuple[float, float, float] | None
    reacts_on: str | tuple[int, ...]
    spoints_from: int | None


@dataclass(frozen=True)
class Support:
    """One entry of ``supports``: grid ids and ranges held in the components ``dofs`` (e.g. ``"123"``)."""

    where: str
    grids: tuple[int, ...]
    ranges: tuple[tuple[int, int, int], ...]
    dofs: str


@dataclass(frozen=True)
class MapAdditions:
    """The ``actuators_added`` and ``supports`` of a component map."""

    actuators: tuple[ActuatorGroup, ...] = ()
    supports: tuple[Support, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.actuators or self.supports)


@dataclass(frozen=True)
class ResolvedAdditions:
    """What the map adds to one deck.

    Attributes
    ----------
    spoint_ids, mirror_grid_ids, reaction_grid_ids : (n_a,) int64
    axes : (n_a, 3) float64
        Unit axes in basic: S = axes · (u_mirror − u_reaction).
    support : tuple of (grid, dofs)
    mpc_id, spc_id : int
        Set ids of the added MPCs and SPC1s (0 when none).
    """

    spoint_ids: np.ndarray
    mirror_grid_ids: np.ndarray
    reaction_grid_ids: np.ndarray
    axes: np.ndarray
    support: tuple[tuple[int, str], ...]
    mpc_id: int = 0
    spc_id: int = 0

    def as_dict(self) -> dict:
        """Plain lists, for the model folder's record of what was added."""
        return {ACTUATORS_KEY: [{"spoint": int(s), "grid": int(m), "reacts_on": int(r),
                                 "direction": [float(v) for v in a]}
                                for s, m, r, a in zip(self.spoint_ids, self.mirror_grid_ids, self.reaction_grid_ids,
                                                      self.axes, strict=True)],
                SUPPORTS_KEY: [{"grid": g, "dofs": d} for g, d in self.support]}


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _ids(value, where: str) -> tuple[tuple[int, ...], tuple[tuple[int, int, int], ...]]:
    """Single ids and ``(first, last, step)`` ranges of an id list."""
    singles, ranges = [], []
    items = value if isinstance(value, list) else [value]
    if not items:
        raise NastranImportError(f"{where}: empty; give grid ids or [first, last] ranges")
    for item in items:
        if _is_int(item) and item > 0:
            singles.append(int(item))
        elif isinstance(item, list) and len(item) in (2, 3) and all(_is_int(v) for v in item):
            lo, hi, step = (*item, 1) if len(item) == 2 else item
            if hi < lo or step < 1 or lo < 1:
                raise NastranImportError(f"{where}: range {item} must be [first, last] or [first, last, step] with "
                                         "0 < first <= last and step >= 1")
            ranges.append((int(lo), int(hi), int(step)))
        else:
            raise NastranImportError(f"{where}: {item!r} is neither a grid id nor a range [first, last(, step)]")
    return tuple(singles), tuple(ranges)


def _direction(value, where: str):
    if value == "normal":
        return None
    if not (isinstance(value, list) and len(value) == 3 and all(isinstance(v, int | float) and not isinstance(v, bool)
                                                                 for v in value)):
        raise NastranImportError(f"{where}.direction: {value!r}; give a basic vector [x, y, z] or 'normal'")
    n = np.asarray(value, dtype=float)
    norm = float(np.linalg.norm(n))
    if not math.isfinite(norm) or norm == 0.0:
        raise NastranImportError(f"{where}.direction: {value!r} has no length; give a non-zero vector [x, y, z]")
    return tuple(float(v) for v in n / norm)


def _entry(spec, where: str, keys: tuple[str, ...], required: tuple[str, ...]) -> dict:
    if not isinstance(spec, dict):
        raise NastranImportError(f"{where}: expected a mapping with keys among {', '.join(keys)}, got {spec!r}")
    unknown = sorted(set(spec) - set(keys))
    if unknown:
        raise NastranImportError(f"{where}: unknown key {unknown[0]!r}; the keys are {', '.join(keys)}")
    missing = [k for k in required if k not in spec]
    if missing:
        raise NastranImportError(f"{where}: give {missing[0]!r}")
    return spec


def parse_additions(data: dict, source: str) -> MapAdditions:
    """The ``actuators_added`` and ``supports`` lists of the parsed component map (module docstring)."""
    groups, supports = [], []
    for key in (ACTUATORS_KEY, SUPPORTS_KEY):
        if key in data and not isinstance(data[key], list):
            raise NastranImportError(f"{source}: {key} must be a list of mappings (- {{grids: …}}), got "
                                     f"{data[key]!r}")
    for i, spec in enumerate(data.get(ACTUATORS_KEY, [])):
        where = f"{source}: {ACTUATORS_KEY}[{i}]"
        spec = _entry(spec, where, _ACTUATOR_KEYS, ("grids", "direction", "reacts_on"))
        singles, ranges = _ids(spec["grids"], where + ".grids")
        react = spec["reacts_on"]
        if react != "ground":
            if isinstance(react, list) and react and all(_is_int(v) and v > 0 for v in react):
                react = tuple(int(v) for v in react)
            elif _is_int(react) and react > 0:
                react = (int(react),)
            else:
                raise NastranImportError(f"{where}.reacts_on: {react!r}; give 'ground', a grid id, or a list of "
                                         "grid ids, one per actuated grid")
        start = spec.get("spoints_from")
        if start is not None and not (_is_int(start) and 0 < start < 100_000_000):
            raise NastranImportError(f"{where}.spoints_from: {start!r}; give a positive SPOINT id below 100000000")
        groups.append(ActuatorGroup(where, singles, ranges, _direction(spec["direction"], where), react, start))
    for i, spec in enumerate(data.get(SUPPORTS_KEY, [])):
        where = f"{source}: {SUPPORTS_KEY}[{i}]"
        spec = _entry(spec, where, _SUPPORT_KEYS, _SUPPORT_KEYS)
        singles, ranges = _ids(spec["grids"], where + ".grids")
        dofs = str(spec["dofs"])
        if not dofs or any(c not in "123456" for c in dofs) or len(set(dofs)) != len(dofs):
            raise NastranImportError(f"{where}.dofs: {spec['dofs']!r}; give the held components as digits 1-6, "
                                     "e.g. 123 (translations) or 123456 (clamped)")
        supports.append(Support(where, singles, ranges, "".join(sorted(dofs))))
    return MapAdditions(tuple(groups), tuple(supports))


def _expand(where: str, singles, ranges, grid_set: set[int]) -> list[int]:
    missing = [g for g in singles if g not in grid_set]
    if missing:
        raise NastranImportError(f"{where}: grid {missing[0]} is not in the deck; name a GRID of the deck")
    out = list(singles)
    for lo, hi, step in ranges:
        hit = [g for g in range(lo, hi + 1, step) if g in grid_set]
        if not hit:
            raise NastranImportError(f"{where}: range [{lo}, {hi}, {step}] holds no grid of the deck")
        out += hit
    dup = sorted({g for g in out if out.count(g) > 1})
    if dup:
        raise NastranImportError(f"{where}: grid {dup[0]} is listed twice; list each grid once")
    return out


def shell_normals(bulk, grids, xyz: dict[int, np.ndarray], where: str) -> np.ndarray:
    """Mean unit normal [basic] of the shell elements at each grid, from their corner grids in connectivity
    order (an actuator axis ``normal``)."""
    normals: dict[int, list[np.ndarray]] = {}
    for elem in bulk.elements.values():
        if elem.type not in _SHELLS:
            continue
        corners = [int(n) for n in elem.node_ids[: 4 if elem.type.startswith("CQUAD") else 3]]
        p = [xyz[n] for n in corners]
        n = np.cross(p[2] - p[0], p[3] - p[1]) if len(p) == 4 else np.cross(p[1] - p[0], p[2] - p[0])
        if np.linalg.norm(n) > 0:
            for g in corners:
                normals.setdefault(g, []).append(n / np.linalg.norm(n))
    out = np.empty((len(grids), 3))
    for k, g in enumerate(grids):
        if g not in normals:
            raise NastranImportError(f"{where}.direction: normal at grid {g}, but no shell element uses it; give "
                                     "the direction as a vector [x, y, z]")
        mean = np.mean(normals[g], axis=0)
        if np.linalg.norm(mean) < 1e-6:
            raise NastranImportError(f"{where}.direction: the shell normals at grid {g} cancel (opposite element "
                                     "orientations); give the direction as a vector [x, y, z]")
        out[k] = mean / np.linalg.norm(mean)
    return out


def _held(supports: list[tuple[int, str]]) -> dict[int, set[str]]:
    held: dict[int, set[str]] = {}
    for g, dofs in supports:
        held.setdefault(g, set()).update(dofs)
    return held


def _held_along(local: np.ndarray, dofs: set[str]) -> bool:
    """Whether the held components ``dofs`` of a grid cover every CD component of the axis ``local``."""
    return all(abs(local[k]) < 1e-12 or str(k + 1) in dofs for k in range(3))


def resolve_additions(additions: MapAdditions, bulk, grid_rotation: dict[int, np.ndarray],
                      actuators=None) -> ResolvedAdditions:
    """The SPOINTs, grids and axes the map adds to ``bulk`` (a pyNastran BDF), every id checked.

    ``grid_rotation``: T with u_basic = T u_cd per grid; ``actuators``: the deck's own
    :class:`~.model.ActuatorMap` (SPOINT MPCs), which an added actuator must not repeat (same grids, parallel
    axis).
    """
    grid_set = {int(g) for g in bulk.nodes}
    xyz = {int(g): np.asarray(node.get_position(), dtype=float) for g, node in bulk.nodes.items()}
    support: list[tuple[int, str]] = []
    for sup in additions.supports:
        support += [(g, sup.dofs) for g in _expand(sup.where + ".grids", sup.grids, sup.ranges, grid_set)]
    held = _held(support)
    ground = sorted(g for g, d in held.items() if set("123456") <= d)
    taken = grid_set | {int(s) for s in bulk.spoints}
    start = (max(taken, default=0) // 1000 + 1) * 1000 + 1
    sp_ids, mirror, reaction, axes = [], [], [], []
    seen: dict[tuple[int, int], tuple[str, np.ndarray]] = {}
    if actuators is not None:
        for m, b, a in zip(actuators.mirror_grid_ids, actuators.body_grid_ids, actuators.axes, strict=True):
            seen[int(m), int(b)] = ("an actuator SPOINT-MPC of the deck", np.asarray(a, float))
    for grp in additions.actuators:
        grids = _expand(grp.where + ".grids", grp.grids, grp.ranges, grid_set)
        if grp.reacts_on == "ground":
            if not ground:
                raise NastranImportError(f"{grp.where}.reacts_on: ground, but the map's {SUPPORTS_KEY} clamp no grid "
                                         "(all of 123456) to take the reaction; add one (- {grids: [...], dofs: "
                                         "123456}) or name the reaction grid (reacts_on: GRID)")
            pts = np.array([xyz[g] for g in ground])
            react = [ground[int(np.argmin(np.linalg.norm(pts - xyz[g], axis=1)))] for g in grids]
        else:
            react = list(grp.reacts_on) * (len(grids) if len(grp.reacts_on) == 1 else 1)
            if len(react) != len(grids):
                raise NastranImportError(f"{grp.where}.reacts_on: {len(grp.reacts_on)} grids for {len(grids)} "
                                         "actuated grids; give one grid, or one per actuated grid, or 'ground'")
            bad = [r for r in react if r not in grid_set]
            if bad:
                raise NastranImportError(f"{grp.where}.reacts_on: grid {bad[0]} is not in the deck; name a GRID of "
                                         "the deck or write 'ground'")
        n = (np.tile(grp.direction, (len(grids), 1)) if grp.direction is not None
             else shell_normals(bulk, grids, xyz, grp.where))
        first = grp.spoints_from if grp.spoints_from is not None else max([start, *[s + 1 for s in sp_ids]])
        ids = list(range(first, first + len(grids)))
        clash = sorted((set(ids) & taken) | (set(ids) & set(sp_ids)))
        if clash:
            raise NastranImportError(f"{grp.where}.spoints_from: SPOINT {clash[0]} is already an id of the deck or "
                                     f"of another added actuator; start above {max([*taken, *sp_ids])}")
        for g, r, a in zip(grids, react, n, strict=True):
            if g == r:
                raise NastranImportError(f"{grp.where}: grid {g} reacts on itself; name another grid or 'ground'")
            if all(_held_along(grid_rotation[x].T @ a, held.get(x, set())) for x in (g, r)):
                raise NastranImportError(f"{grp.where}: the supports hold grids {g} and {r} along the whole axis "
                                         f"{np.round(a, 6).tolist()}, so the actuator cannot move; leave grid {g} "
                                         "free")
            for key, axis_b in ((g, r), (r, g)):
                prev = seen.get((key, axis_b))
                if prev is not None and abs(abs(float(prev[1] @ a)) - 1.0) < 1e-9:
                    raise NastranImportError(f"{grp.where}: grid {g} against grid {r} along "
                                             f"{np.round(a, 6).tolist()} repeats {prev[0]}; list each actuator once")
            seen[g, r] = (f"{grp.where} (grid {g})", a)
        sp_ids += ids
        mirror += grids
        reaction += react
        axes += [a for a in n]
    return ResolvedAdditions(np.array(sp_ids, dtype=np.int64), np.array(mirror, dtype=np.int64),
                             np.array(reaction, dtype=np.int64), np.array(axes, dtype=float).reshape(-1, 3),
                             tuple(support))


def add_to_bulk(bulk, resolved: ResolvedAdditions, grid_rotation: dict[int, np.ndarray], requests: list[str]):
    """Add the SPOINTs, MPCs and SPC1s of ``resolved`` to ``bulk``; return (resolved with its set ids, the
    Case Control requests that put them in force together with the deck's own ``requests``)."""
    own = {line.split("=")[0].strip(): int(line.split("=")[1]) for line in requests}
    out = {k: f"{k} = {v}" for k, v in own.items()}
    mpc_id = spc_id = 0
    if resolved.spoint_ids.size:
        mpc_id = max([*bulk.mpcs, *bulk.mpcadds], default=0) + 1
        bulk.add_spoint([int(s) for s in resolved.spoint_ids])
        for s, m, r, a in zip(resolved.spoint_ids, resolved.mirror_grid_ids, resolved.reaction_grid_ids,
                              resolved.axes, strict=True):
            nodes, comps, coefs = [int(s)], [0], [-1.0]
            for grid, sign in ((int(m), 1.0), (int(r), -1.0)):
                local = grid_rotation[grid].T @ a  # n · u_basic = (Tᵀ n) · u_cd
                for k in range(3):
                    if abs(local[k]) > 1e-15:
                        nodes.append(grid)
                        comps.append(k + 1)
                        coefs.append(sign * float(local[k]))
            bulk.add_mpc(mpc_id, nodes, comps, coefs)
        out["MPC"] = f"MPC = {mpc_id}"
        if "MPC" in own:
            bulk.add_mpcadd(mpc_id + 1, [own["MPC"], mpc_id])
            out["MPC"] = f"MPC = {mpc_id + 1}"
    if resolved.support:
        spc_id = max([*bulk.spcs, *bulk.spcadds], default=0) + 1
        by_dofs: dict[str, list[int]] = {}
        for g, d in resolved.support:
            by_dofs.setdefault(d, []).append(g)
        for d, grids in sorted(by_dofs.items()):
            bulk.add_spc1(spc_id, d, sorted(set(grids)))
        out["SPC"] = f"SPC = {spc_id}"
        if "SPC" in own:
            bulk.add_spcadd(spc_id + 1, [own["SPC"], spc_id])
            out["SPC"] = f"SPC = {spc_id + 1}"
    done = ResolvedAdditions(resolved.spoint_ids, resolved.mirror_grid_ids, resolved.reaction_grid_ids,
                             resolved.axes, resolved.support, mpc_id, spc_id)
    return done, [out[k] for k in ("SPC", "MPC") if k in out]
