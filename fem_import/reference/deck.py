"""The reference LIDAR telescope satellite as a pyNastran BDF (study §2): mirrors, back-planes, actuators, hinges.

The optical assembly is built here; the central body, solar panels, baffle and spike come from
:mod:`.structure`. Two decks are written from one :class:`ReferenceDeck`:

* the **modal deck** (SOL 103): free-free, no SPOINTs and no MPCs (in MYSTRAN's SOL 103 the actuator MPCs
  stall the eigen-solution, mystran.md pitfalls), PARAM GRDPNT for the grid-point weight generator;
* the **static deck** (SOL 101): one SPOINT per actuator defined by MPC as stinger minus actuator-body axial
  displacement (study §2), one subcase per actuator with a unit SLOAD on its SPOINT, and the six rigid-body
  motions held by a statically determinate support (SPC 123456 at one bus grid). The actuator loads are
  self-equilibrated pairs, so the support carries no reaction and the SPOINT responses are those of the free
  structure: the condensed flexibility K̄⁻¹ of study eq. (22)/(39).

Actuator model (Fig. 2b): a steel stinger (CBAR) from the mirror grid M down through the back-plane, pinned to
the mirror (rotations released at M, translations transmitted), guided by two bearings (CBUSH, 6000 kN/m
across, 1 N/m along z) to the actuator body at the upper and lower skin; the body (massless housing CBARs tied
to the back-plane mid-surface grid, 0.05 kg CONM2 at each skin) carries the fixed half of the actuator. The
stinger's and body's spin about z touches nothing else (bearings K4…K6 = 0, torsion released at M and at the
back-plane), so those R3 DOFs are SPC'd explicitly: exact, and it keeps the MPC grids free of singular DOFs
(mystran.md §0.5).
"""

from __future__ import annotations

import logging
import math
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from activemirror.errors import ConfigError
from activemirror.fem_import.deck import deck_text
from activemirror.fem_import.reference.builder import (
    COMPONENTS,
    DeckBuilder,
    as_written,
    component_index,
    rod,
    tube,
)
from activemirror.fem_import.reference.eigen import SKIP_OFFDIAG_GENMASS
from activemirror.fem_import.reference.layout import central_layout, petal_azimuth, petal_layout
from activemirror.fem_import.reference.mesh import SurfaceMesh, ring_mesh
from activemirror.fem_import.reference.params import ALUMINIUM, STEEL, Material, ReferenceParams
from activemirror.fem_import.reference.structure import baffle, central_body, solar_panels, spike

__all__ = ["ReferenceDeck", "build_deck", "modal_deck_text", "static_deck_text", "SPOINT_BASE", "petal_hinge_inertia"]

logger = logging.getLogger(__name__)

#: SPOINT id of actuator i (0-based) is SPOINT_BASE + i + 1 (above every grid id).
SPOINT_BASE = 9_000_000
_SPC_SID, _MPC_SID, _EIGRL_SID = 1, 2, 1
_HOUSING = Material("housing_massless", ALUMINIUM.E, ALUMINIUM.nu, 0.0)


@dataclass(frozen=True)
class ReferenceDeck:
    """The bulk data of the reference model and what the build needs to know about it.

    Attributes
    ----------
    bulk : pyNastran BDF
        Everything common to both decks (no SPOINT, MPC, SLOAD, EIGRL, SPC).
    params : ReferenceParams
    grid_ids, grid_xyz, grid_component, grid_mass : arrays
        Sorted grid ids, basic positions [m], component index, booked translational lumped mass [kg].
    conm2_inertia : (n_components, 3, 3) float64
        Sum of the CONM2 own inertias per component [kg·m²] (part of the independent mass reference).
    actuator_* : arrays
        Per actuator: ``stinger`` (lower stinger grid, the MPC's stinger term), ``body`` (lower body grid),
        ``mirror`` (mirror attachment grid), ``backplane`` (back-plane grid), ``group`` (0 = centre, k = petal k).
    spoint_ids : (186,) int64
    torsion_spc_grids : (n,) int64
        Grids whose R3 is SPC'd (stinger and body spin, see the module docstring).
    support_grid : int
        Bus grid of the statically determinate support of the static deck.
    hinge_stiffness, hinge_inertia : float
        Rotational stiffness of one petal's hinge line [N·m/rad] and the petal inertia about it [kg·m²].
    special : dict of str to int or list
        ``los_grids`` (3 secondary-mirror grids), ``secondary_grid``, ``sensor_grid``, ``spike_grids``,
        ``hinge_pairs`` (central, petal grid of each hinge).
    notes : tuple of str
        The documented modelling choices, written as the deck header.
    """

    bulk: object
    params: ReferenceParams
    grid_ids: np.ndarray
    grid_xyz: np.ndarray
    grid_component: np.ndarray
    grid_mass: np.ndarray
    conm2_inertia: np.ndarray
    actuator_stinger: np.ndarray
    actuator_body: np.ndarray
    actuator_mirror: np.ndarray
    actuator_backplane: np.ndarray
    actuator_group: np.ndarray
    spoint_ids: np.ndarray
    torsion_spc_grids: np.ndarray
    support_grid: int
    hinge_stiffness: float
    hinge_inertia: float
    special: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def component_names(self) -> tuple[str, ...]:
        """Names of the component indices."""
        return COMPONENTS


def _surface(b: DeckBuilder, component: str, mesh: SurfaceMesh, azimuth: float, z_of_r, pid: int) -> np.ndarray:
    """Add the grids and triangles of one surface; return the grid id of each mesh node."""
    xy = mesh.rotated(azimuth)
    r = np.hypot(xy[:, 0], xy[:, 1])
    ids = np.array([b.grid(component, (x, y, z)) for (x, y), z in zip(xy, z_of_r(r), strict=True)])
    for tri in mesh.triangles:
        b.shell(component, pid, ids[tri])
    return ids


def _optics(b: DeckBuilder, p: ReferenceParams) -> dict:
    """Mirrors, back-planes and actuators; returns the per-surface grid ids and the actuator grids."""
    m, a, bp = p.mirror, p.actuators, p.backplane
    mirror_pid = b.pshell_plate(m.material, m.thickness)
    bp_pid = b.pshell_sandwich(bp.skin, bp.skin_thickness, bp.core_thickness, bp.core_shear_modulus,
                               bp.core_areal_mass)
    offset = a.stinger_free_length + 0.5 * bp.depth
    stinger_pid = b.pbar_section(STEEL, rod(a.stinger_diameter))
    body_pid = b.pbar_section(_HOUSING, tube(0.5 * a.body_outer_diameter, a.body_wall))
    k_t, k_a = a.bearing_transverse_stiffness, a.bearing_axial_stiffness
    bearing_pid = b.pbush([k_t, k_t, k_a, 0.0, 0.0, 0.0])
    surfaces = []
    for k in range(7):
        if k == 0:
            layout = central_layout(m, a.central_rings)
            r_in, r_out, alpha, az = m.central_hole_radius, m.central_radius, None, 0.0
        else:
            layout = petal_layout(m, a.petal_rings)
            r_in, r_out, alpha, az = m.petal_inner_radius, m.outer_radius, m.petal_half_angle, petal_azimuth(k)
        mirror_mesh = ring_mesh(r_in, r_out, layout, p.mesh.mirror_divisions, alpha)
        bp_mesh = ring_mesh(r_in, r_out, layout, p.mesh.backplane_divisions, alpha)
        mirror_name = COMPONENTS[k]
        bp_name = COMPONENTS[7 + k]
        mirror_ids = _surface(b, mirror_name, mirror_mesh, az, m.sag, mirror_pid)
        bp_ids = _surface(b, bp_name, bp_mesh, az, lambda r: m.sag(r) - offset, bp_pid)
        surfaces.append({"mirror": mirror_ids, "backplane": bp_ids, "bp_mesh": bp_mesh,
                         "act_mirror": mirror_ids[mirror_mesh.actuator_nodes],
                         "act_backplane": bp_ids[bp_mesh.actuator_nodes]})
    acts = {key: [] for key in ("stinger", "body", "mirror", "backplane", "group", "spc")}
    half = 0.5 * bp.depth
    for k, surf in enumerate(surfaces):
        for gm, gp in zip(surf["act_mirror"], surf["act_backplane"], strict=True):
            pos = b.xyz(gp)
            s_u = b.grid("actuators", pos + [0.0, 0.0, half])
            s_l = b.grid("actuators", pos - [0.0, 0.0, half])
            b_u = b.grid("actuators", pos + [0.0, 0.0, half])
            b_l = b.grid("actuators", pos - [0.0, 0.0, half])
            b.bar("actuators", stinger_pid, int(gm), s_u, pa=456)
            b.bar("actuators", stinger_pid, s_u, s_l)
            b.bush("actuators", bearing_pid, s_u, b_u)
            b.bush("actuators", bearing_pid, s_l, b_l)
            b.bar("actuators", body_pid, b_u, int(gp), pb=4)
            b.bar("actuators", body_pid, int(gp), b_l, pa=4)
            b.conm2("actuators", b_u, 0.5 * a.body_mass)
            b.conm2("actuators", b_l, 0.5 * a.body_mass)
            for key, value in (("stinger", s_l), ("body", b_l), ("mirror", int(gm)), ("backplane", int(gp)),
                               ("group", k)):
                acts[key].append(value)
            acts["spc"] += [s_u, s_l, b_u, b_l]
    return {"surfaces": surfaces, "actuators": acts, "offset": offset}


def _hinge_points(p: ReferenceParams, offset: float) -> list[np.ndarray]:
    """Positions of the 12 hinges: petal k at azimuths φ_k ± β on the petal back-plane's inner edge."""
    m = p.mirror
    r = m.petal_inner_radius
    z = m.sag(r) - offset
    beta = math.radians(p.hinge.hinge_angle_deg)
    points = []
    for k in range(1, 7):
        for sign in (-1.0, 1.0):
            phi = petal_azimuth(k) + sign * beta
            points.append(np.array([r * math.cos(phi), r * math.sin(phi), z]))
    return points


def petal_hinge_inertia(b: DeckBuilder, p: ReferenceParams, k: int, axis_point: np.ndarray) -> float:
    """Inertia of petal ``k`` about its hinge axis [kg·m²] from the booked lumped masses.

    The axis runs through ``axis_point`` along the tangent at the petal's centre azimuth. Back-plane and
    actuator-body masses count with their full distance; the mirror and the stingers follow the hinge rotation
    only in the plane (along z they are held by the 1 N/m bearings alone), so they count with their height
    above the axis only.
    """
    phi = petal_azimuth(k)
    radial = np.array([math.cos(phi), math.sin(phi), 0.0])
    ids, xyz, comp, mass = b.arrays()
    rel = xyz - axis_point
    a_r = rel @ radial
    c_z = rel[:, 2]
    full = comp == component_index(f"petal_backplane_{k}")
    lever = comp == component_index(f"petal_{k}")
    inertia = float(np.sum(mass[full] * (a_r[full] ** 2 + c_z[full] ** 2)) + np.sum(mass[lever] * c_z[lever] ** 2))
    return inertia


def _petal_actuator_inertia(b: DeckBuilder, acts: dict, k: int, axis_point, radial) -> float:
    """Actuator share of a petal's hinge inertia (bodies: full distance; stingers: height only)."""
    total = 0.0
    for s_l, b_l, g in zip(acts["stinger"], acts["body"], acts["group"], strict=True):
        if g != k:
            continue
        for body in (b_l, b_l - 1):  # lower and upper body grids (ids s_u, s_l, b_u, b_l)
            rel = b.xyz(body) - axis_point
            total += b.grid_mass.get(body, 0.0) * ((rel @ radial) ** 2 + rel[2] ** 2)
        for stinger in (s_l, s_l - 1):
            rel = b.xyz(stinger) - axis_point
            total += b.grid_mass.get(stinger, 0.0) * rel[2] ** 2
    return total


def _hinges(b: DeckBuilder, p: ReferenceParams, optics: dict, central: list[int]) -> tuple[float, float, list]:
    """Hinge CBUSHes between the payload repository's top ring and each petal back-plane (study §2)."""
    points = _hinge_points(p, optics["offset"])
    beta = math.radians(p.hinge.hinge_angle_deg)
    inertias = []
    for k in range(1, 7):
        phi = petal_azimuth(k)
        radial = np.array([math.cos(phi), math.sin(phi), 0.0])
        axis_point = p.mirror.petal_inner_radius * math.cos(beta) * radial
        axis_point[2] = points[0][2]
        inertias.append(petal_hinge_inertia(b, p, k, axis_point)
                        + _petal_actuator_inertia(b, optics["actuators"], k, axis_point, radial))
        b.bulk.add_cord2r(10 + k, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], radial.tolist())
    inertia = float(np.mean(inertias))
    h = p.hinge
    stiffness = h.stiffness if h.stiffness is not None else (2.0 * math.pi * h.target_hz) ** 2 * inertia
    if not stiffness > 0.0:
        raise ConfigError(f"petal hinge stiffness {stiffness} N·m/rad must be > 0")
    kt = h.translational_stiffness
    half = as_written(0.5 * stiffness)
    stiffness = 2.0 * half
    hinge_pid = b.pbush([kt, kt, kt, 0.0, half, 0.0])
    pairs = []
    for i, (point, g_c) in enumerate(zip(points, central, strict=True)):
        k = i // 2 + 1
        surf = optics["surfaces"][k]
        g_p = b.grid(f"petal_backplane_{k}", point)
        inner = np.concatenate(surf["bp_mesh"].rings[:2])
        b.rbe2(f"petal_backplane_{k}", g_p, b.nearest(surf["backplane"][inner], point, count=3))
        b.bush("payload_repository", hinge_pid, g_c, g_p, cid=10 + k)
        pairs.append((g_c, g_p))
    logger.info("petal hinge: J = %.3f kg·m², k = %.1f N·m/rad per petal", inertia, stiffness)
    return stiffness, inertia, pairs


def build_deck(p: ReferenceParams) -> ReferenceDeck:
    """Build the reference model's bulk data for parameters ``p``."""
    b = DeckBuilder()
    b.bulk.add_param("GRDPNT", [0])
    optics = _optics(b, p)
    central = optics["surfaces"][0]
    points = _hinge_points(p, optics["offset"])
    body = central_body(b, p, points, central["backplane"], central["bp_mesh"])
    stiffness, inertia, pairs = _hinges(b, p, optics, body["hinge_grids"])
    special = spike(b, p, central["backplane"], central["bp_mesh"], body["spike_feet"], optics["offset"])
    special["hinge_pairs"] = pairs
    solar_panels(b, p, body["bus_grids"])
    baffle(b, p, body["bus_grids"])
    ids, xyz, comp, mass = b.arrays()
    acts = optics["actuators"]
    n_act = len(acts["stinger"])
    return ReferenceDeck(
        bulk=b.bulk, params=p, grid_ids=ids, grid_xyz=xyz, grid_component=comp, grid_mass=mass,
        conm2_inertia=b.conm2_inertia.copy(),
        actuator_stinger=np.asarray(acts["stinger"], dtype=np.int64),
        actuator_body=np.asarray(acts["body"], dtype=np.int64),
        actuator_mirror=np.asarray(acts["mirror"], dtype=np.int64),
        actuator_backplane=np.asarray(acts["backplane"], dtype=np.int64),
        actuator_group=np.asarray(acts["group"], dtype=np.int64),
        spoint_ids=SPOINT_BASE + 1 + np.arange(n_act, dtype=np.int64),
        torsion_spc_grids=np.asarray(acts["spc"], dtype=np.int64),
        support_grid=int(body["support_grid"]), hinge_stiffness=float(stiffness), hinge_inertia=inertia,
        special=special, notes=_notes(p, stiffness, inertia),
    )


def _notes(p: ReferenceParams, stiffness: float, inertia: float) -> tuple[str, ...]:
    m, a, bp, s = p.mirror, p.actuators, p.backplane, p.structure
    target = f"{p.hinge.target_hz:g} Hz target" if p.hinge.target_hz is not None else "given stiffness"
    return (
        "activemirror reference LIDAR telescope satellite (stand-in for the study's proprietary FEM, study §2)",
        f"preset {p.preset}; SI units (m, kg, s, N); z = spin axis = actuator axes; vertex of the primary at 0",
        f"mirrors: 1 mm Zerodur (E 90.3 GPa, nu 0.243, rho 2530), paraboloid f = {m.focal_length} m, "
        f"centre r {m.central_hole_radius}-{m.central_radius} m, petals r {m.petal_inner_radius}-{m.outer_radius} m, CTRIA3 MIN3, K6ROT 0",
        f"back-planes: PSHELL sandwich, CFRP skins {bp.skin_thickness * 1e3:g} mm (E {bp.skin.E / 1e9:g} GPa, "
        f"quasi-isotropic, near-zero CTE, thermal loads not modelled), core {bp.core_thickness * 1e3:g} mm "
        f"G {bp.core_shear_modulus / 1e6:g} MPa, core mass {bp.core_areal_mass:g} kg/m2 as NSM",
        f"actuators: {a.n_central} + 6 x {a.n_petal}; steel stinger pinned at the mirror; bearings CBUSH "
        f"{a.bearing_transverse_stiffness / 1e3:g} kN/m transverse, {a.bearing_axial_stiffness:g} N/m axial; "
        f"body {a.body_mass} kg split on the two skins",
        f"petal hinges: 2 CBUSH per petal at +-{p.hinge.hinge_angle_deg:g} deg, rotational stiffness "
        f"{stiffness:.4g} N.m/rad per petal ({target}, J = {inertia:.4g} kg.m2, k = (2 pi f)^2 J)",
        f"bus: {2 * s.bus_half_width:g} m box, CQUAD4 walls + CBAR frame, equipment CONM2 + RBE2; payload "
        "repository: 12-post CBAR frame carrying the hinges and the central back-plane",
        f"solar panels: 2 x {s.panel_span:g} x {s.panel_width:g} m CQUAD4 on CBAR hinge beams at the bus bottom; "
        f"baffle: asymmetric CBAR truss r {s.baffle_radius:g} m with foil mass as PBAR NSM",
        f"spike: CFRP tube CBAR (study: shells) to z = {s.spike_top_z:g} m, secondary mirror {s.secondary_mass:g} kg "
        "CONM2 + RBE2 to a triangle of 3 LOS grids; image sensor grid at the vertex",
        "free-free; modal damping 0.005 on every mode applied downstream (study §3)",
    )


def _header(rd: ReferenceDeck) -> str:
    return "".join(f"$ {line}\n" for line in rd.notes)


def _support_cards(rd: ReferenceDeck, *, static: bool) -> dict:
    """The cards that differ between the two decks, as pyNastran ``add_*`` calls keyed by their container."""
    spc = [("add_spc1", (_SPC_SID, "6", [int(g) for g in rd.torsion_spc_grids]))]
    if static:
        spc.append(("add_spc1", (_SPC_SID, "123456", [rd.support_grid])))
    return spc


@contextmanager
def _extra_cards(bulk, calls):
    """Add the cards of ``calls`` to ``bulk`` for the duration of the block, then remove them again."""
    saved = {name: dict(getattr(bulk, name)) for name in ("spcs", "mpcs", "loads", "methods", "spoints")}
    try:
        for method, args in calls:
            getattr(bulk, method)(*args)
        yield bulk
    finally:
        for name, value in saved.items():
            setattr(bulk, name, value)


def modal_deck_text(rd: ReferenceDeck, n_modes: int, sigma: float | None = None) -> str:
    """SOL 103 deck: free-free, ``n_modes`` Lanczos roots nearest the shift ``sigma`` [rad²/s²] (EIGRL N form,
    SIGMA in field 8; default σ = −1 for the rigid-body modes), shapes of every grid, and ``DEBUG,48,1``
    (skip MYSTRAN's O(N²) off-diagonal generalized-mass check, :mod:`.eigen`)."""
    shift = None if sigma is None else as_written(sigma)
    calls = _support_cards(rd, static=False) + [("add_eigrl", (_EIGRL_SID, None, None, int(n_modes), 0, None, shift))]
    case = [f"TITLE = activemirror reference satellite {rd.params.preset} modes", f"METHOD = {_EIGRL_SID}",
            f"SPC = {_SPC_SID}", "DISP(PLOT) = ALL"]
    with _extra_cards(rd.bulk, calls) as bulk:
        text = _header(rd) + deck_text(bulk, sol=103, case_control=case, title="modal deck (SOL 103)")
    return text.replace("\nBEGIN BULK\n", f"\nBEGIN BULK\n{SKIP_OFFDIAG_GENMASS}\n", 1)


def static_deck_text(rd: ReferenceDeck) -> str:
    """SOL 101 deck: SPOINT/MPC actuators, one unit-SLOAD subcase per actuator, support at one bus grid."""
    calls = _support_cards(rd, static=True)
    for sp, s_l, b_l in zip(rd.spoint_ids, rd.actuator_stinger, rd.actuator_body, strict=True):
        calls += [("add_spoint", ([int(sp)],)),
                  ("add_mpc", (_MPC_SID, [int(sp), int(s_l), int(b_l)], ["0", "3", "3"], [1.0, -1.0, 1.0])),
                  ("add_sload", (int(sp), [int(sp)], [1.0]))]
    case = [f"TITLE = activemirror reference satellite {rd.params.preset} influence functions",
            f"SPC = {_SPC_SID}", f"MPC = {_MPC_SID}", "DISP(PLOT) = ALL"]
    for i, sp in enumerate(rd.spoint_ids, start=1):
        case += [f"SUBCASE {i}", f"  LOAD = {int(sp)}"]
    with _extra_cards(rd.bulk, calls) as bulk:
        return _header(rd) + deck_text(bulk, sol=101, case_control=case, title="static deck (SOL 101)")
