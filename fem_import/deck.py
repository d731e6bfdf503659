"""MYSTRAN-safe Nastran decks written from a pyNastran ``BDF`` built with its card API.

MYSTRAN 18 silently skips cards it does not know and mis-handles a few it does (see ``docs/design/mystran.md``),
so :func:`deck_text` refuses anything outside :data:`SUPPORTED_CARDS` before the solver ever runs, and applies
the MYSTRAN spelling of what it accepts:

* SPOINT components written as ``1`` (``0``/blank are fatal), one SPOINT per entry (a continuation fails);
* PBUSH continuation keywords (``B``, ``GE``, ``RCV``) stand in field 3;
* no grounded CELAS, no CONM2 offset in two or more axes (its rotational coupling has the wrong sign), MITC4+
  quads only on homogeneous PSHELLs (they ignore ``12I/T**3``);
* CONM2 inertia in a CID frame or at a CD-frame grid rewritten in basic, offsets there refused; an RBE3 across
  CD frames written as the MPCs of its least-squares fit, their set added to the Case Control's MPC request.

Cards that only other Nastran solutions use are left out of the written deck with a warning, so a user's NX or
MSC deck runs unedited: thermal materials (``MAT4``, ``MAT5``, :data:`IGNORED_CARDS`) and the output-only
PARAMs of :data:`IGNORED_PARAMS` (``POST`` would make MYSTRAN write a huge Femap file).

GRIDs, and every card whose values an 8-character field would round, are written in large field (16 characters),
so each value keeps the digits of the user's deck (small fields turn −0.9991996797 into −.9992); the rest, and the
eigen-method cards whose large form MYSTRAN misreads, stay in small field.
"""

from __future__ import annotations

import io
import logging
import re
from collections.abc import Sequence

import numpy as np

from activemirror.errors import UnsupportedCardError
from activemirror.fem_import._pynastran import MPC, MPCADD, print_card_16, print_float_8
from activemirror.fem_import.frames import (
    conm2_cd_rotation,
    conm2_cid_rotation,
    mystran_conm2_inertia,
    mystran_rbe3_rewrites,
)

__all__ = ["SUPPORTED_CARDS", "UNSUPPORTED_ALTERNATIVES", "IGNORED_CARDS", "IGNORED_PARAMS", "deck_text",
           "check_supported"]

logger = logging.getLogger(__name__)

#: Bulk-data cards verified to work in MYSTRAN 18.0 (docs/design/mystran.md §1).
SUPPORTED_CARDS = frozenset(
    """GRID CORD2R CORD2C CORD2S CQUAD4 CTRIA3 PSHELL PCOMP MAT1 MAT2 MAT8 CBAR PBAR PBARL CROD PROD CONROD
    CBUSH PBUSH CELAS1 CELAS2 CELAS3 CELAS4 PELAS CONM2 CMASS1 CMASS2 PMASS RBE2 RBE3 MPC MPCADD SPOINT SPC SPC1
    SPCADD SUPORT SLOAD FORCE MOMENT GRAV LOAD EIGRL EIGR PARAM""".split()
)

#: What to use instead of cards MYSTRAN skips or gets wrong.
UNSUPPORTED_ALTERNATIVES = {
    "CBEAM": "CBAR with PBAR/PBARL",
    "PBEAM": "PBAR",
    "PBEAML": "PBARL",
    "CDAMP1": "modal damping (activemirror applies it after the solve)",
    "CDAMP2": "modal damping (activemirror applies it after the solve)",
    "CVISC": "modal damping",
    "PDAMP": "modal damping",
    "CONM1": "CONM2 on a grid at the centre of mass",
    "RBAR": "RBE2",
    "RBE1": "RBE2 or RBE3",
    "GENEL": "CBUSH or CELAS springs",
    "DMIG": "explicit elements (DMIG is skipped by MYSTRAN)",
    "BSET": "SUPORT in SOL 31",
    "QSET": "SOL 31 Craig-Bampton",
    "FORCE1": "FORCE with an explicit direction",
    "FORCE2": "FORCE with an explicit direction",
    "PLOAD1": "FORCE/MOMENT at grids",
}

#: Cards without effect on a structural (SOL 101/103/31) solution: left out of the deck, with a warning.
IGNORED_CARDS = {
    "MAT4": "thermal material (conductivity, heat capacity): no stiffness or mass",
    "MAT5": "anisotropic thermal material: no stiffness or mass",
}

#: NX/MSC output-control PARAMs MYSTRAN does not use: left out of the deck, with a warning.
IGNORED_PARAMS = {
    "POST": "Femap/Patran post-processing output (MYSTRAN would write a huge .NEU file)",
    "GPWG": "NX grid-point-weight output switch (activemirror requests GPWG itself where it needs it)",
    "LAMA": "NX eigenvalue-table output switch",
    "OGEOM": "NX geometry output switch",
}

_SPOINT_COMPONENT = "1"


def check_supported(bulk) -> None:
    """Raise :class:`UnsupportedCardError` for the first card or option MYSTRAN cannot handle.

    Parameters
    ----------
    bulk : pyNastran.bdf.bdf.BDF
    """
    rejected = sorted({_first_field(card) for card in getattr(bulk, "reject_lines", []) if card})
    if rejected:
        raise UnsupportedCardError(f"cards {rejected} are unknown to pyNastran and would reach MYSTRAN unchecked; "
                                   f"remove them or use one of {sorted(SUPPORTED_CARDS)}")
    for name in sorted(_card_names(bulk)):
        if name not in SUPPORTED_CARDS and name not in IGNORED_CARDS:
            hint = UNSUPPORTED_ALTERNATIVES.get(name, "one of the cards listed in activemirror.fem_import.deck.SUPPORTED_CARDS")
            raise UnsupportedCardError(f"card {name} is not supported by MYSTRAN 18 (it would be skipped); use {hint}")
    quad = bulk.params.get("QUAD4TYP")
    if quad is not None and str(quad.values[0]).upper().startswith("MITC"):
        _check_mitc4_pshells(bulk)
    for eid, elem in bulk.elements.items():
        if elem.type == "CELAS2" and (elem.nodes[0] in (None, 0) or elem.nodes[1] in (None, 0)):
            raise UnsupportedCardError(f"CELAS2 {eid} is grounded (a blank grid); MYSTRAN needs both ends: connect it to an SPC'd grid")
        if elem.type == "CELAS1" and (elem.nodes[0] in (None, 0) or elem.nodes[1] in (None, 0)):
            raise UnsupportedCardError(f"CELAS1 {eid} is grounded (a blank grid); MYSTRAN needs both ends: connect it to an SPC'd grid")
    for eid, mass in bulk.masses.items():
        if mass.type == "CONM2":
            if mass.cid not in (0, None) and mass.cid < 0:
                raise UnsupportedCardError(f"CONM2 {eid} has CID={mass.cid}; MYSTRAN needs CID >= 0")
            offsets = sum(abs(float(x)) > 0.0 for x in mass.X)
            if offsets and (mass.cid or 0) > 0:
                raise UnsupportedCardError(
                    f"CONM2 {eid} has an offset {list(mass.X)} in frame CID {mass.cid}; MYSTRAN 18 gets an offset mass "
                    "wrong unless it lies along one basic axis at a grid in basic axes: give the offset in basic (CID = 0), "
                    "or put the mass on a grid at its centre of mass and tie it with an RBE2")
            t = conm2_cd_rotation(bulk, mass) if offsets else None
            if t is not None and np.abs(np.abs(t).max(axis=0) - 1.0).max() > 1e-12:
                raise UnsupportedCardError(
                    f"CONM2 {eid} has an offset {list(mass.X)} at grid {mass.nid}, whose CD frame "
                    f"{bulk.nodes[mass.nid].cd} turns it into an offset in several axes; MYSTRAN 18 gets the mass "
                    "matrix wrong: put the mass on a grid at its centre of mass and tie it with an RBE2")
            if offsets >= 2:
                raise UnsupportedCardError(
                    f"CONM2 {eid} has an offset in {offsets} axes {list(mass.X)}; MYSTRAN 18 gets the rotational coupling "
                    "wrong: put the mass on a grid at its centre of mass and tie it with an RBE2"
                )


def _first_field(card) -> str:
    line = card[0] if isinstance(card, list | tuple) else str(card)
    return line.split(",")[0].split()[0].rstrip("*").upper() if line.strip() else "?"


def _check_mitc4_pshells(bulk) -> None:
    """MITC4+ in MYSTRAN 18 ignores PSHELL 12I/T**3 and has no bending without MID3 (mystran.md §0.7):
    allow it only for homogeneous plates (12I/T**3 = 1, MID2 and MID3 given)."""
    for pid, prop in sorted(bulk.properties.items()):
        if prop.type != "PSHELL":
            continue
        ratio = 1.0 if prop.twelveIt3 is None else float(prop.twelveIt3)
        if abs(ratio - 1.0) > 1e-12 or not prop.mid2 or not prop.mid3:
            raise UnsupportedCardError(
                f"PARAM,QUAD4TYP,MITC4+ with PSHELL {pid} (12I/T**3 = {ratio:g}, MID2 = {prop.mid2}, MID3 = {prop.mid3}): "
                "MYSTRAN's MITC4+ ignores 12I/T**3 and has no bending without MID3; use the default MIN4 element")


def _card_names(bulk) -> set[str]:
    """Names of all cards in ``bulk`` (pyNastran's card-type index, plus SPOINT which it does not list)."""
    names = {name for name, ids in bulk._type_to_id_map.items() if len(ids)}
    if bulk.spoints:
        names.add("SPOINT")
    return names


def deck_text(bulk, *, sol: int, case_control: Sequence[str], executive: Sequence[str] = (),
              extra_bulk: Sequence[str] = (), title: str = "") -> str:
    """Return a complete MYSTRAN input deck for ``bulk``.

    Parameters
    ----------
    bulk : pyNastran.bdf.bdf.BDF
        Model built with pyNastran's card API (``add_grid``, ``add_cquad4``, …). It is not modified.
    sol : int
        Solution sequence, e.g. 101 (statics), 103 (modes), 31 (Craig-Bampton).
    case_control : sequence of str
        Case Control lines, e.g. ``["METHOD = 1", "DISP(PLOT) = ALL"]`` (``ECHO = NONE`` is added).
    executive : sequence of str
        Extra Executive Control lines placed before ``CEND`` (e.g. ``OUTPUT4 KGG,MGG,,,//-1/21 $``).
    extra_bulk : sequence of str
        Bulk-data lines (free field) added without touching ``bulk``, e.g. the unit ``SLOAD`` of each subcase.
    title : str
        Written as a leading comment.

    Raises
    ------
    UnsupportedCardError
        If the model holds a card or option MYSTRAN does not support, naming it and the alternative.
    """
    check_supported(bulk)
    _warn_ignored(bulk)
    case_control, restore = _rbe3_as_mpcs(bulk, list(case_control))
    lines = [f"$ {title}" if title else "$ written by activemirror", f"SOL {int(sol)}", *executive, "CEND"]
    if not any(line.strip().upper().startswith("ECHO") for line in case_control):
        lines.append("ECHO = NONE")
    lines += [*case_control, "BEGIN BULK"]
    try:
        lines.append(_bulk_text(bulk))
    finally:
        restore()
    lines += [f"SPOINT  {sid:8d}" for sid in sorted(bulk.spoints)]
    lines += [*extra_bulk, "ENDDATA"]
    return "\n".join(lines) + "\n"


def _warn_ignored(bulk) -> None:
    """Log one warning per card type or PARAM of :data:`IGNORED_CARDS` / :data:`IGNORED_PARAMS` in ``bulk``."""
    for mid, mat in sorted(bulk.thermal_materials.items()):
        if mat.type in IGNORED_CARDS:
            logger.warning("%s %d left out of the MYSTRAN deck: %s", mat.type, mid, IGNORED_CARDS[mat.type])
    for name in sorted(set(bulk.params) & set(IGNORED_PARAMS)):
        logger.warning("PARAM,%s left out of the MYSTRAN deck: %s", name, IGNORED_PARAMS[name])


def _bulk_text(bulk) -> str:
    """Bulk data as pyNastran writes it (8-character fields), GRIDs and every card an 8-character field would
    round in large field (16 characters, no lost digits), SPOINT components set to 1, SPOINT entries left out
    (written one per entry by the caller), and the cards and PARAMs of :data:`IGNORED_CARDS` /
    :data:`IGNORED_PARAMS` left out."""
    spoints = set(bulk.spoints)
    restore = _set_spoint_components(bulk, spoints, _SPOINT_COMPONENT)
    inertia = _conm2_inertia_for_mystran(bulk)
    saved = bulk.spoints, bulk.nodes, bulk.thermal_materials, bulk.params
    try:
        grids = [node.write_card(size=16, is_double=False) for _, node in sorted(bulk.nodes.items())]
        bulk.spoints, bulk.nodes = {}, {}
        bulk.thermal_materials = {mid: m for mid, m in saved[2].items() if m.type not in IGNORED_CARDS}
        bulk.params = {name: p for name, p in saved[3].items() if name not in IGNORED_PARAMS}
        stream = io.StringIO()
        bulk.write_bulk_data(stream, size=8, is_double=False, interspersed=False, enddata=False, close=False)
        text = stream.getvalue()
        for card in _all_cards(bulk):
            if card.type not in _SMALL_FIELD_ONLY and not _exact_in_8_fields(card.repr_fields()):
                small = card.write_card(size=8, is_double=False)
                if small not in text:
                    raise UnsupportedCardError(f"{card.type} {card.repr_fields()[1]}: cannot be written without "
                                               "rounding its values (its small-field text was not found)")
                text = text.replace(small, card.comment + print_card_16(card.repr_fields()))
    finally:
        bulk.spoints, bulk.nodes, bulk.thermal_materials, bulk.params = saved
        restore()
        for mass, (cid, cid_ref), card_inertia in inertia:
            mass.cid, mass.cid_ref, mass.I = cid, cid_ref, card_inertia
    body = [line for line in text.splitlines() if not line.startswith("$pyNastran")]
    return "".join(grids) + "\n".join(body)


#: Cards always written in small field: MYSTRAN reads the second line of their large form as a continuation.
_SMALL_FIELD_ONLY = frozenset({"EIGR", "EIGRL", "PARAM"})


def _exact_in_8_fields(fields) -> bool:
    """Whether every real value of a card's ``fields`` reads back unchanged from an 8-character field."""
    return all(_exact_in_8(v) for v in fields if isinstance(v, float))


def _exact_in_8(value: float) -> bool:
    """Whether ``value`` reads back unchanged from its 8-character Nastran field (``-.9992``, ``1.2346-5``, ``1.+9``)."""
    match = _NASTRAN_REAL.match(print_float_8(value).strip())
    if match is None:
        return False
    mantissa, exponent = match.groups()
    return float(mantissa + (f"e{exponent}" if exponent else "")) == value


_NASTRAN_REAL = re.compile(r"^([+-]?(?:\d+\.?\d*|\.\d+))(?:[Ee]?([+-]\d+))?$")


#: The slots of a pyNastran ``BDF`` that hold the cards of :data:`SUPPORTED_CARDS` (SPOINTs are written apart).
_CARD_SLOTS = ("params", "nodes", "coords", "elements", "rigid_elements", "properties", "properties_mass",
               "materials", "thermal_materials", "masses", "spcs", "spcadds", "mpcs", "mpcadds", "loads",
               "load_combinations", "methods", "suport1")


def _all_cards(bulk):
    """Every card of ``bulk`` outside the SPOINTs, in id order within each slot (CORD 0, the basic frame, left out)."""
    for slot in _CARD_SLOTS:  # nodes are emptied by the caller (written in large field anyway)
        for key, value in sorted(getattr(bulk, slot).items(), key=lambda kv: str(kv[0]) if slot == "params" else kv[0]):
            if slot == "coords" and key == 0:
                continue
            yield from (value if isinstance(value, list) else [value])
    yield from bulk.suport


def _conm2_inertia_for_mystran(bulk) -> list[tuple[object, tuple, list[float]]]:
    """Write each CONM2 with inertia in a frame (CID > 0) or at a grid with a CD frame as CID = 0 with the inertia
    MYSTRAN's transform turns into the right tensor (:func:`activemirror.fem_import.frames.mystran_conm2_inertia`;
    offset ones with CID > 0 are refused before); returns (card, (CID, its reference), inertia as read) to restore."""
    changed = []
    for eid, mass in sorted(bulk.masses.items()):
        if mass.type != "CONM2":
            continue
        t, t_cid = conm2_cd_rotation(bulk, mass), conm2_cid_rotation(bulk, mass)
        if t is None and t_cid is None:
            continue
        # with CID > 0 always in basic: MYSTRAN's CID-to-basic step is checked only through the result
        written = mystran_conm2_inertia([float(v) for v in mass.I], t, t_cid, always=t_cid is not None)
        if written is None:
            continue
        logger.info("CONM2 %d at grid %d: inertia written in basic as %s for MYSTRAN's frame transforms", eid,
                    mass.nid, [float(f"{v:.6g}") for v in written])
        changed.append((mass, (mass.cid, getattr(mass, "cid_ref", None)), list(mass.I)))
        mass.cid, mass.cid_ref, mass.I = 0, None, written
    return changed


_MPC_REQUEST = re.compile(r"^\s*MPC\s*=\s*(\d+)\s*$", re.IGNORECASE)


def _rbe3_as_mpcs(bulk, case_control: list[str]):
    """Write each RBE3 across CD frames (:func:`activemirror.fem_import.frames.mystran_rbe3_rewrites`) as its MPC
    equations in a set of their own, put in force with the Case Control's MPC requests (an MPCADD with each
    requested set); return (the Case Control, a function undoing the change of ``bulk``)."""
    rewrites = mystran_rbe3_rewrites(bulk)
    if not rewrites:
        return case_control, lambda: None
    sid = max([*bulk.mpcs, *bulk.mpcadds], default=0) + 1
    cards = [MPC(sid, [g for g, _, _ in eq], [c for _, c, _ in eq], [a for _, _, a in eq])
             for eqs in rewrites.values() for eq in eqs]
    added = {sid: cards}
    requests, out, nxt = {}, [], sid + 1
    for line in case_control:
        match = _MPC_REQUEST.match(line)
        if match is None:
            out.append(line)
            continue
        own = int(match.group(1))
        if own not in requests:
            sets = ([s for card in bulk.mpcadds[own] for s in card.sets] if own in bulk.mpcadds else [own])
            requests[own] = nxt
            added[nxt] = [MPCADD(nxt, [*sets, sid])]
            nxt += 1
        out.append(f"MPC = {requests[own]}")
    if not any(_MPC_REQUEST.match(line) for line in case_control[: _first_subcase(case_control)]):
        out.insert(0, f"MPC = {sid}")
    removed = {eid: bulk.rigid_elements.pop(eid) for eid in rewrites}
    for key, value in added.items():
        (bulk.mpcadds if value[0].type == "MPCADD" else bulk.mpcs)[key] = value
    logger.info("RBE3 %s across CD frames written as MPC set %d for MYSTRAN", sorted(rewrites), sid)

    def restore():
        bulk.rigid_elements.update(removed)
        for key, value in added.items():
            (bulk.mpcadds if value[0].type == "MPCADD" else bulk.mpcs).pop(key, None)

    return out, restore


def _first_subcase(case_control: list[str]) -> int:
    """Index of the first ``SUBCASE`` line of ``case_control`` (its length if there is none)."""
    for k, line in enumerate(case_control):
        if line.strip().upper().startswith("SUBCASE"):
            return k
    return len(case_control)


def _set_spoint_components(bulk, spoints: set[int], value: str):
    """Set every SPOINT component on MPC, CELAS and SPC1 cards to ``value``; return a function undoing it."""
    undo = []

    def set_attr(obj, name, new):
        undo.append((obj, name, getattr(obj, name)))
        setattr(obj, name, new)

    for cards in bulk.mpcs.values():
        for mpc in cards:
            comps = [value if nid in spoints else c for nid, c in zip(mpc.nodes, mpc.components, strict=True)]
            set_attr(mpc, "components", comps)
    for elem in bulk.elements.values():
        if elem.type == "CELAS2":
            for attr, node in (("c1", elem.nodes[0]), ("c2", elem.nodes[1])):
                if node in spoints:
                    set_attr(elem, attr, int(value))
        elif elem.type == "CELAS1":
            for attr, node in (("c1", elem.nodes[0]), ("c2", elem.nodes[1])):
                if node in spoints:
                    set_attr(elem, attr, value)
    for cards in bulk.spcs.values():
        for spc in cards:
            if spc.type == "SPC1" and set(spc.nodes) <= spoints:
                set_attr(spc, "components", value)

    def restore():
        for obj, name, old in reversed(undo):
            setattr(obj, name, old)

    return restore
