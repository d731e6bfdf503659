"""Actuators and components of a user's Nastran model.

Actuators follow the reference study's convention (§2): each actuator is a SPOINT defined by an MPC as the
relative displacement of two grids along the actuator axis, S = n · (u_mirror − u_body), so an MPC ``−1·S + n_x·u_A,1 + n_y·u_A,2 + n_z·u_A,3 − n_x·u_B,1 − …  = 0`` (in any order, with either term
dependent) makes SPOINT ``S`` the actuator between grids ``A`` and ``B``; grid terms are read in each grid's CD
frame. The card alone cannot tell n·(u_A − u_B) from (−n)·(u_B − u_A): the mirror (stinger) grid is the one in a
component marked ``mirror: true``; without such a mark n is oriented with its largest component positive and
the grid on its positive side is the mirror grid.

Components come from a small YAML file mapping names to property ids and/or grid ids::

    components:
      central_mirror: {pids: [1]}
      petal_1:        {pids: [2], grids: [[5000, 5999]], mirror: true}
      actuators:      {pids: [10, 11], connector: true}

A grid belongs to the component whose elements use it, or that lists it under ``grids`` (which wins; a range
may span ids that are not grids); a ``connector: true`` component (springs, stingers joining two bodies) owns
its elements but claims no grids. The map may also add actuators and supports (:mod:`.map_actuators`).
Anything missing, listed twice or claimed twice is an error naming the ids.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from activemirror.errors import NastranImportError
from activemirror.fem_import.map_actuators import ACTUATORS_KEY, SUPPORTS_KEY, MapAdditions, parse_additions
from activemirror.fem_import.model import ActuatorMap
from activemirror.yaml_input import load_yaml

__all__ = [
    "ComponentMap",
    "read_component_map",
    "component_map_from_dict",
    "assign_components",
    "actuators_from_mpcs",
    "spoint_shapes_from_grids",
]

logger = logging.getLogger(__name__)

_AXIS_TOL = 1e-6


@dataclass(frozen=True)
class ComponentMap:
    """Names to property ids and grid ids, as read from the component YAML file.

    Attributes
    ----------
    names : tuple of str
    pids : tuple of frozenset of int
        Property ids per component.
    grids : tuple of frozenset of int
        Grid ids listed one by one per component (each must be a grid of the model).
    connector : tuple of bool
        Whether the component only joins others (claims no grids).
    source : str
    grid_ranges : tuple of tuple of (int, int)
        Inclusive ``[low, high]`` grid-id ranges per component; a range claims the model's grids inside it and
        may span ids that are not grids (it must hold at least one).
    mirror : tuple of bool
        Whether the component carries the mirror (stinger) side of its actuators.
    additions : MapAdditions
        The actuators and supports the map adds to the deck (:mod:`.map_actuators`).
    """

    names: tuple[str, ...]
    pids: tuple[frozenset, ...]
    grids: tuple[frozenset, ...]
    connector: tuple[bool, ...]
    source: str
    grid_ranges: tuple[tuple[tuple[int, int], ...], ...] = ()
    mirror: tuple[bool, ...] = ()
    additions: MapAdditions = MapAdditions()

    def listed_grids(self, grid_ids) -> tuple[frozenset, ...]:
        """Per component, the grids of ``grid_ids`` it lists (one by one or inside one of its ranges)."""
        ids = np.asarray(grid_ids, dtype=np.int64)
        ranges = self.grid_ranges or ((),) * len(self.names)
        out = []
        for single, spans in zip(self.grids, ranges, strict=True):
            inside = np.zeros(ids.size, dtype=bool)
            for lo, hi in spans:
                inside |= (ids >= lo) & (ids <= hi)
            out.append(frozenset(single) | frozenset(ids[inside].tolist()))
        return tuple(out)


def read_component_map(path: str | Path) -> ComponentMap:
    """Read the component YAML file (see the module docstring)."""
    path = Path(path)
    data = load_yaml(path, "component", error=NastranImportError)
    return component_map_from_dict(data, source=str(path))


def _id_set(value, where: str, *, ranges: list | None = None) -> frozenset:
    """Single ids of ``value``; its inclusive ranges expanded, or appended to ``ranges`` when given."""
    ids: set[int] = set()
    for item in value if isinstance(value, list) else [value]:
        if isinstance(item, list) and len(item) == 2 and all(isinstance(v, int) and not isinstance(v, bool)
                                                              for v in item):
            lo, hi = item
            if hi < lo:
                raise NastranImportError(f"{where}: range [{lo}, {hi}] is reversed; write [low, high]")
            if ranges is None:
                ids.update(range(lo, hi + 1))
            else:
                ranges.append((int(lo), int(hi)))
        elif isinstance(item, int) and not isinstance(item, bool):
            ids.add(item)
        else:
            raise NastranImportError(f"{where}: {item!r} is neither an id nor an inclusive range [low, high]")
    return frozenset(ids)


def component_map_from_dict(data, *, source: str = "<dict>") -> ComponentMap:
    """Validate the parsed YAML ``{"components": {name: {"pids": …, "grids": …, "connector": bool}}}`` (and the
    optional ``actuators_added`` and ``supports`` lists, :func:`.map_actuators.parse_additions`)."""
    if not isinstance(data, dict) or "components" not in data or not isinstance(data["components"], dict):
        raise NastranImportError(f"{source}: expected a top-level key 'components' mapping names to "
                                 "{pids: [...], grids: [...], connector: false}")
    unknown = sorted(set(data) - {"components", ACTUATORS_KEY, SUPPORTS_KEY})
    if unknown:
        raise NastranImportError(f"{source}: unknown top-level key {unknown[0]!r}; the keys are components, "
                                 f"{ACTUATORS_KEY} and {SUPPORTS_KEY}")
    additions = parse_additions(data, source)
    names, pids, grids, connector, ranges, mirror = [], [], [], [], [], []
    for name, spec in data["components"].items():
        where = f"{source}: components.{name}"
        if not isinstance(spec, dict) or not spec.keys() <= {"pids", "grids", "connector", "mirror"}:
            allowed = "pids, grids, connector, mirror"
            raise NastranImportError(f"{where}: expected a mapping with keys among {allowed}, got {spec!r}")
        if "pids" not in spec and "grids" not in spec:
            raise NastranImportError(f"{where}: give 'pids' or 'grids'")
        names.append(str(name))
        pids.append(_id_set(spec.get("pids", []), where + ".pids"))
        spans: list = []
        grids.append(_id_set(spec.get("grids", []), where + ".grids", ranges=spans))
        ranges.append(tuple(spans))
        connector.append(spec.get("connector", False))
        if not isinstance(connector[-1], bool):
            raise NastranImportError(f"{where}.connector: {connector[-1]!r}; write true or false")
        mirror.append(spec.get("mirror", False))
        if not isinstance(mirror[-1], bool):
            raise NastranImportError(f"{where}.mirror: {mirror[-1]!r}; write true or false")
        if connector[-1] and mirror[-1]:
            raise NastranImportError(f"{where}: a connector component holds no mirror grids; mark the body that "
                                     "carries the mirror side of the actuators 'mirror: true'")
        if connector[-1] and (grids[-1] or spans):
            raise NastranImportError(f"{where}: a connector component claims no grids; list its grids under the "
                                     "bodies they belong to, or leave 'grids' out")
    _check_disjoint(names, pids, "property id", source)
    _check_disjoint(names, grids, "grid id", source)
    _check_ranges(names, grids, ranges, source)
    return ComponentMap(tuple(names), tuple(pids), tuple(grids), tuple(connector), source, tuple(ranges),
                        tuple(mirror), additions)


def _check_ranges(names, grids, ranges, source) -> None:
    """No grid id may be claimed by the ranges or single ids of two components."""
    for i in range(len(names)):
        for j in range(len(names)):
            if i == j:
                continue
            for lo, hi in ranges[i]:
                hit = sorted(g for g in grids[j] if lo <= g <= hi)
                overlap = [(max(lo, a), min(hi, b)) for a, b in ranges[j] if max(lo, a) <= min(hi, b)] if j > i else []
                if hit or overlap:
                    lo_o, hi_o = overlap[0] if overlap else (0, 0)
                    what = (f"grid ids {hit[:10]}" if hit else f"grid ids {list(range(lo_o, hi_o + 1))}"
                            if hi_o - lo_o < 10 else f"grid ids {lo_o}…{hi_o}")
                    raise NastranImportError(f"{source}: {what} are listed in both {names[i]!r} and {names[j]!r}; "
                                             "keep each in one component")


def _check_disjoint(names, sets, what, source) -> None:
    for i in range(len(sets)):
        for j in range(i + 1, len(sets)):
            common = sets[i] & sets[j]
            if common:
                raise NastranImportError(f"{source}: {what}s {sorted(common)[:10]} are listed in both "
                                         f"{names[i]!r} and {names[j]!r}; keep each in one component")


def assign_components(cmap: ComponentMap, grid_ids: np.ndarray, elements: list[tuple[int, int, tuple[int, ...]]]):
    """Component index of every grid and element.

    Parameters
    ----------
    cmap : ComponentMap
    grid_ids : (n_g,) int
    elements : list of (element id, property id, grid ids)

    Returns
    -------
    grid_component : (n_g,) int64
        -1 for grids no component claims.
    element_component : dict of element id to int
    """
    grid_set = set(int(g) for g in grid_ids)
    model_pids = {pid for _, pid, _ in elements}
    ranges = cmap.grid_ranges or ((),) * len(cmap.names)
    for name, pids, grids, spans in zip(cmap.names, cmap.pids, cmap.grids, ranges, strict=True):
        if pids - model_pids:
            raise NastranImportError(f"{cmap.source}: component {name!r} lists property ids "
                                     f"{sorted(pids - model_pids)[:10]} that no element of the model uses")
        if grids - grid_set:
            raise NastranImportError(f"{cmap.source}: component {name!r} lists grid ids "
                                     f"{sorted(grids - grid_set)[:10]} that are not in the model")
        empty = [span for span in spans if not any(span[0] <= g <= span[1] for g in grid_set)]
        if empty:
            raise NastranImportError(f"{cmap.source}: component {name!r}: grid range {list(empty[0])} holds no grid "
                                     "of the model")
    pid_owner = {pid: c for c, pids in enumerate(cmap.pids) for pid in pids}
    unmapped = sorted(model_pids - pid_owner.keys())
    element_component = {eid: pid_owner.get(pid, -1) for eid, pid, _ in elements}
    explicit = {g: c for c, grids in enumerate(cmap.listed_grids(grid_ids)) for g in grids}
    claims: dict[int, set[int]] = {}
    for eid, _, nodes in elements:
        c = element_component[eid]
        if c >= 0 and not cmap.connector[c]:
            for g in nodes:
                claims.setdefault(int(g), set()).add(c)
    ambiguous = sorted(g for g, cs in claims.items() if len(cs) > 1 and g not in explicit)
    if ambiguous:
        g = ambiguous[0]
        owners = sorted(cmap.names[c] for c in claims[g])
        raise NastranImportError(
            f"{cmap.source}: grids {ambiguous[:10]} are used by elements of several components (grid {g}: "
            f"{owners}); list them under 'grids' of one component, or mark the joining component 'connector: true'")
    for eid, _, nodes in elements:  # an element of an unlisted property inside one component's listed grids
        owners = {explicit.get(int(g), -1) for g in nodes if g}
        if element_component[eid] < 0 and len(owners) == 1 and min(owners) >= 0:
            element_component[eid] = owners.pop()
    unmapped = sorted({pid for eid, pid, _ in elements if element_component[eid] < 0})
    if unmapped:
        logger.warning("%s: property ids %s belong to no component (their elements' grids lie in no single "
                       "component's 'grids')", cmap.source, unmapped[:20])
    index = {int(g): i for i, g in enumerate(grid_ids)}
    grid_component = np.full(len(grid_ids), -1, dtype=np.int64)
    for g, cs in claims.items():
        grid_component[index[g]] = next(iter(cs))
    for g, c in explicit.items():
        grid_component[index[g]] = c
    return grid_component, element_component


def actuators_from_mpcs(bulk, grid_rotation: dict[int, np.ndarray], group_of_grid=None,
                        group_names: tuple[str, ...] = ("mirror",), mirror_groups=(),
                        mirror_of: dict[int, int] | None = None) -> ActuatorMap | None:
    """Recognise the actuator SPOINTs of ``bulk`` from its MPCs.

    Parameters
    ----------
    bulk : pyNastran.bdf.bdf.BDF
    grid_rotation : dict of grid id to (3, 3)
        T with u_basic = T u_cd, to turn MPC components (in each grid's CD frame) into a basic axis.
    group_of_grid : callable, optional
        Group index of a mirror grid (e.g. its component); all 0 when omitted.
    group_names : tuple of str
    mirror_groups : collection of int
        Groups (components) that carry the mirror side: of an actuator's two grids, the one in such a group is
        its mirror grid (else the largest axis component is taken positive, see the module docstring).
    mirror_of : dict of SPOINT id to grid id, optional
        The mirror grid of actuators whose side is declared (those the component map adds); it wins.

    Returns
    -------
    ActuatorMap or None
        None when no MPC defines a SPOINT as a relative displacement.
    """
    spoints = set(bulk.spoints)
    rows = []
    for _, cards in sorted(bulk.mpcs.items()):
        for mpc in cards:
            parsed = _relative_displacement(mpc, spoints, grid_rotation, _mirror_side(group_of_grid, mirror_groups),
                                            mirror_of or {})
            if parsed is not None:
                rows.append(parsed)
    if not rows:
        return None
    rows.sort()
    spoint_ids = np.array([r[0] for r in rows], dtype=np.int64)
    dup = spoint_ids[1:][spoint_ids[1:] == spoint_ids[:-1]]
    if dup.size:
        raise NastranImportError(f"SPOINTs {dup[:10].tolist()} are defined by more than one MPC")
    mirror = np.array([r[1] for r in rows], dtype=np.int64)
    group = np.array([group_of_grid(g) if group_of_grid else 0 for g in mirror], dtype=np.int64)
    return ActuatorMap(spoint_ids=spoint_ids, mirror_grid_ids=mirror,
                       body_grid_ids=np.array([r[2] for r in rows], dtype=np.int64),
                       axes=np.array([r[3] for r in rows], dtype=float), group=group, group_names=tuple(group_names))


def _mirror_side(group_of_grid, mirror_groups):
    """Whether a grid lies in a mirror group (always False without groups)."""
    marked = {int(g) for g in mirror_groups}
    if group_of_grid is None or not marked:
        return lambda grid: False
    return lambda grid: int(group_of_grid(grid)) in marked


def _relative_displacement(mpc, spoints: set[int], grid_rotation, on_mirror, mirror_of):
    """(spoint, grid A, grid B, axis) when ``mpc`` reads S = n·(u_A − u_B) with |n| = 1; else None."""
    terms = list(zip(mpc.nodes, mpc.components, mpc.coefficients, strict=True))
    s_terms = [t for t in terms if t[0] in spoints]
    if len(s_terms) != 1:
        return None
    spoint, _, s_coef = s_terms[0]
    vectors: dict[int, np.ndarray] = {}
    for nid, comps, coef in terms:
        if nid in spoints:
            continue
        for comp in str(comps):
            k = int(comp)
            if k > 3:
                return None
            vectors.setdefault(nid, np.zeros(3))[k - 1] += -coef / s_coef
    if len(vectors) != 2:
        return None
    (ga, va), (gb, vb) = vectors.items()
    na = grid_rotation[ga] @ va
    nb = grid_rotation[gb] @ vb
    if np.linalg.norm(na + nb) > _AXIS_TOL * max(np.linalg.norm(na), 1.0):
        raise NastranImportError(f"MPC {mpc.conid} for SPOINT {spoint}: grid terms {ga} and {gb} are not equal and "
                                 "opposite, so it is no relative displacement S = n·(u_A − u_B)")
    if abs(np.linalg.norm(na) - 1.0) > _AXIS_TOL:
        raise NastranImportError(f"MPC {mpc.conid} for SPOINT {spoint}: the axis has length {np.linalg.norm(na):.6g}; "
                                 "scale the coefficients to a unit axis (S in metres)")
    # S = na·(u_a − u_b) = nb·(u_b − u_a): the grid in a mirror component is the mirror grid; else orient the axis
    # with its dominant component positive and call the grid on its positive side the mirror grid (study §2)
    marks = on_mirror(ga), on_mirror(gb)
    if int(spoint) in mirror_of and mirror_of[int(spoint)] in (ga, gb):
        mirror, body, axis = (ga, gb, na) if mirror_of[int(spoint)] == ga else (gb, ga, nb)
    elif marks[0] != marks[1]:
        mirror, body, axis = (ga, gb, na) if marks[0] else (gb, ga, nb)
    else:
        dominant = int(np.argmax(np.abs(na)))
        mirror, body, axis = (ga, gb, na) if na[dominant] > 0 else (gb, ga, nb)
    return int(spoint), int(mirror), int(body), tuple(axis)


def spoint_shapes_from_grids(grid_shapes: np.ndarray, grid_ids: np.ndarray, actuators: ActuatorMap) -> np.ndarray:
    """Actuator rows of mode shapes formed from the two grids: S = n·(u_mirror − u_body).

    Used where the modal deck leaves the actuator MPCs out (they stall MYSTRAN's SOL 103).

    Parameters
    ----------
    grid_shapes : (n_m, n_g, 6)
        Grid shapes in basic.
    grid_ids : (n_g,) ascending
    actuators : ActuatorMap

    Returns
    -------
    (n_m, n_a) ndarray [m per unit modal coordinate]
    """
    mirror = np.searchsorted(grid_ids, actuators.mirror_grid_ids)
    body = np.searchsorted(grid_ids, actuators.body_grid_ids)
    relative = grid_shapes[:, mirror, :3] - grid_shapes[:, body, :3]
    return np.einsum("mak,ak->ma", relative, actuators.axes)
