"""Four small user-style Nastran decks, each writable in the basic frame or in CP/CD frames.

* :func:`segmented_mirror` — three glass segments (CQUAD4), each on an aluminium back-plate clamped at its
  corners, 22 voice-coil actuators (CBUSH, soft along the axis) read as SPOINTs by MPC, S = n·(u_mirror −
  u_body) (study §2); segment 2 tilted 12°, segment 3 hanging below its back-plate (actuator axes with a
  negative largest component); MPCs with the SPOINT dependent or independent and the grids in either order.
* :func:`hinged_bodies` — a free-free curved mirror panel on a curved back-plate (actuators along the
  surface normal), hinged to a flat base plate by two CBUSHes soft about the hinge line.
* :func:`truss_mirror` — two hexagonal segments (CTRIA3 + CQUAD4) on reaction plates, on a clamped CBAR/CROD
  truss with CONM2 masses, CBUSH mounts; a calibration mass on three rods (ω = √(EA/(Lm)) per rod).
* :func:`free_spacecraft` — free-free: a box bus, a mirror on three CROD bipods with RBE2 spiders, an RBE3
  instrument mass, a wing hinged by CELAS2 springs; actuator axes with a negative largest component.

``frames="basic"`` writes every grid with CP = CD = 0; ``frames="local"`` writes the same structure with
rectangular (rotated), cylindrical and spherical CP and CD frames (grid positions, MPC coefficients and
CBUSH orientation vectors expressed in them). Each :class:`SampleDeck` carries its component map (YAML for
:func:`activemirror.fem_import.actuators.read_component_map`) and the actuators as built (basic axes), the
truth the importer's reading is checked against. :func:`write_sample` writes ``deck.bdf`` and
``components.yaml``; the copies under ``examples/`` are these files.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from activemirror.atomic import atomic_write_text
from activemirror.errors import ConfigError
from activemirror.fem_import._pynastran import new_bdf
from activemirror.fem_import.frames import frame_coordinates, frame_rotation
from activemirror.fem_import.model import ActuatorMap

__all__ = ["FRAMES", "SampleDeck", "segmented_mirror", "hinged_bodies", "truss_mirror", "free_spacecraft", "SAMPLES",
           "sample_deck", "write_sample", "CALIBRATION_AREAS_M2", "CALIBRATION_MASS_KG", "CALIBRATION_ROD_M",
           "CALIBRATION_E_PA"]

logger = logging.getLogger(__name__)

#: The two ways each deck can be written.
FRAMES = ("basic", "local")

_GLASS = dict(E=9.1e10, nu=0.24, rho=2530.0)       # Zerodur-like glass [Pa, -, kg/m³]
_ALUMINIUM = dict(E=7.0e10, nu=0.33, rho=2700.0)   # [Pa, -, kg/m³]
#: Voice-coil actuator with its guiding flexures [N/m]: soft along the axis, stiff across.
_K_AXIAL, _K_LATERAL = 2.0e4, 5.0e6


@dataclass(frozen=True)
class SampleDeck:
    """A deck as text, its component map, and the actuators it was built with.

    Attributes
    ----------
    name : str
        Folder name under ``examples/`` (a key of :data:`SAMPLES`).
    frames : {"basic", "local"}
    deck : str
        The complete Nastran deck (SOL 103 with SPC/MPC requests).
    components : str
        The component map (YAML).
    actuators : ActuatorMap
        Per actuator SPOINT: mirror grid, body grid, unit axis n in basic (S = n·(u_mirror − u_body)),
        group = component index of the mirror grid in the map.
    clamped : bool
        Whether the structure is held by SPCs (else free-free).
    """

    name: str
    frames: str
    deck: str
    components: str
    actuators: ActuatorMap
    clamped: bool


def _rot(axis: str, deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    out = np.eye(3)
    out[i, i] = out[j, j] = c
    out[i, j], out[j, i] = -s, s
    return out


class _Writer:
    """Collects grids (basic positions, CP/CD choice), elements and MPCs; writes the deck in either frame set."""

    def __init__(self, frames: str):
        if frames not in FRAMES:
            raise ConfigError(f"frames={frames!r}: use one of {FRAMES}")
        self.local = frames == "local"
        self.bulk = new_bdf()
        self.frames: dict[int, tuple[str, np.ndarray, np.ndarray]] = {}
        self.xyz: dict[int, np.ndarray] = {}
        self.cd: dict[int, int] = {}

    def frame(self, cid: int, kind: str, axes: np.ndarray, origin) -> None:
        origin = np.asarray(origin, float)
        self.frames[cid] = (kind, np.asarray(axes, float), origin)
        if self.local:
            add = {"R": self.bulk.add_cord2r, "C": self.bulk.add_cord2c, "S": self.bulk.add_cord2s}[kind]
            add(cid, origin, origin + axes[:, 2], origin + axes[:, 0])

    def rotation(self, nid: int) -> np.ndarray:
        """T of grid ``nid`` as written (identity in the basic writing)."""
        cd = self.cd[nid]
        return np.eye(3) if cd == 0 else frame_rotation(*self.frames[cd], self.xyz[nid])

    def grid(self, nid: int, xyz_basic, cp: int = 0, cd: int = 0) -> None:
        xyz_basic = np.asarray(xyz_basic, float)
        cp, cd = (cp, cd) if self.local else (0, 0)
        self.xyz[nid], self.cd[nid] = xyz_basic, cd
        xyz = xyz_basic if cp == 0 else frame_coordinates(*self.frames[cp], xyz_basic)
        self.bulk.add_grid(nid, [float(v) for v in xyz], cp=cp, cd=cd)

    def relative_displacement(self, conid: int, spoint: int, mirror: int, body: int, axis: np.ndarray, *,
                              spoint_first: bool, mirror_first: bool) -> None:
        """MPC for S = n·(u_mirror − u_body), n in basic, each grid's terms in its CD frame."""
        grid_terms = []
        for nid, sign in ((mirror, 1.0), (body, -1.0)):
            v = sign * (self.rotation(nid).T @ axis)
            grid_terms.append([(nid, str(c + 1), float(v[c])) for c in range(3) if abs(v[c]) > 1e-12])
        if not mirror_first:
            grid_terms.reverse()
        terms = [t for ts in grid_terms for t in ts]
        s_term = (spoint, "0", -1.0)
        if spoint_first:
            terms = [s_term, *terms]
        else:  # a grid DOF is the dependent one: the term with the largest coefficient
            lead = max(range(len(terms)), key=lambda k: abs(terms[k][2]))
            terms = [terms[lead], s_term, *terms[:lead], *terms[lead + 1:]]
        self.bulk.add_mpc(conid, [t[0] for t in terms], [t[1] for t in terms], [t[2] for t in terms])

    def cbush(self, eid: int, pid: int, ga: int, gb: int, v_basic=None) -> None:
        """CBUSH with element axes from GA→GB and the orientation vector ``v_basic`` (in GA's CD frame), or
        CID = 0 (basic axes) when ``v_basic`` is None."""
        if v_basic is None:
            self.bulk.add_cbush(eid, pid, [ga, gb], x=None, g0=None, cid=0)
        else:
            v = self.rotation(ga).T @ np.asarray(v_basic, float)
            self.bulk.add_cbush(eid, pid, [ga, gb], x=[float(c) for c in v], g0=None)

    def text(self, title: str, case: list[str]) -> str:
        lines = [f"$ {title}", "SOL 103", "CEND", f"TITLE = {title}", *case, "BEGIN BULK"]
        for _, card in sorted(self.bulk.coords.items()):
            if card.cid:
                lines.append(card.write_card(size=16).rstrip("\n"))
        for _, node in sorted(self.bulk.nodes.items()):
            lines.append(node.write_card(size=16).rstrip("\n"))
        groups = [self.bulk.materials, self.bulk.properties, self.bulk.elements, self.bulk.masses,
                  self.bulk.rigid_elements]
        for group in groups:
            for _, card in sorted(group.items()):
                lines.append(card.write_card(size=8).rstrip("\n"))
        lines += [f"SPOINT  {sid:8d}" for sid in sorted(self.bulk.spoints)]
        for _, cards in sorted(self.bulk.mpcs.items()):
            lines += [mpc.write_card(size=16).rstrip("\n") for mpc in cards]
        for _, cards in sorted(self.bulk.spcs.items()):
            lines += [spc.write_card(size=8).rstrip("\n") for spc in cards]
        for _, method in sorted(self.bulk.methods.items()):
            lines.append(method.write_card(size=8).rstrip("\n"))
        for _, param in sorted(self.bulk.params.items()):
            lines.append(param.write_card(size=8).rstrip("\n"))
        lines.append("ENDDATA")
        return "\n".join(lines) + "\n"


def _materials(w: _Writer, pshells: dict[int, tuple[int, float]]) -> None:
    for mid, mat in ((1, _GLASS), (2, _ALUMINIUM)):
        w.bulk.add_mat1(mid, mat["E"], None, mat["nu"], rho=mat["rho"])
    for pid, (mid, t) in sorted(pshells.items()):
        w.bulk.add_pshell(pid, mid1=mid, t=t, mid2=mid, mid3=mid)


def _plate(w: _Writer, base: int, eid0: int, pid: int, points: np.ndarray, cp: int, cd: int) -> dict:
    """Grids ``base + 10 i + j`` at ``points[i, j]`` (basic) and CQUAD4s ``eid0 + 10 i + j``; returns id per (i, j)."""
    n_i, n_j = points.shape[:2]
    ids = {(i, j): base + 10 * i + j for i in range(n_i) for j in range(n_j)}
    for (i, j), nid in ids.items():
        w.grid(nid, points[i, j], cp=cp, cd=cd)
    for i in range(n_i - 1):
        for j in range(n_j - 1):
            w.bulk.add_cquad4(eid0 + 10 * i + j, pid, [ids[i, j], ids[i + 1, j], ids[i + 1, j + 1], ids[i, j + 1]])
    return ids


def _actuator_map(rows, group_names) -> ActuatorMap:
    rows = sorted(rows)
    return ActuatorMap(spoint_ids=np.array([r[0] for r in rows], dtype=np.int64),
                       mirror_grid_ids=np.array([r[1] for r in rows], dtype=np.int64),
                       body_grid_ids=np.array([r[2] for r in rows], dtype=np.int64),
                       axes=np.array([r[3] for r in rows], dtype=float),
                       group=np.array([r[4] for r in rows], dtype=np.int64), group_names=tuple(group_names))


#: Segment layout: centre [m], orientation (columns: plate u, v axes and the normal from back-plate to mirror),
#: the CP and CD frames of the local writing for mirror and back-plate grids, actuator grids (i, j) of the 5 × 5 mesh.
_SEGMENTS = (
    ((-0.30, 0.0, 0.0), np.eye(3), (11, 11), (11, 11),
     ((1, 1), (1, 2), (1, 3), (2, 1), (2, 3), (3, 1), (3, 2), (3, 3))),
    ((0.0, 0.0, 0.02), _rot("x", 12.0), (12, 12), (12, 0),
     ((1, 1), (1, 3), (2, 1), (2, 2), (2, 3), (3, 1), (3, 3))),
    ((0.30, 0.0, 0.06), _rot("y", 8.0) @ _rot("x", 180.0), (13, 0), (13, 13),
     ((1, 2), (2, 1), (2, 2), (2, 3), (3, 1), (3, 2), (3, 3))),
)


def segmented_mirror(frames: str = "local") -> SampleDeck:
    """Three clamped glass segments on back-plates with 22 SPOINT/MPC actuators (see the module docstring).

    Segment k (1…3): mirror grids ``1000 k + 10 i + j``, back-plate grids ``1000 k + 500 + 10 i + j`` (5 × 5,
    0.2 m square, 30 mm apart along the segment normal), back-plate corners SPC 123456; actuator SPOINTs
    ``900000 + 100 k + a``. Local frames: segment 1 cylindrical (11), segment 2 rotated 12° (12, its
    back-plate grids with CD = 0), segment 3 spherical (13, its mirror grids with CP = 0).
    """
    w = _Writer(frames)
    side, gap, n = 0.2, 0.03, 5
    w.frame(11, "C", _rot("z", 30.0), (-0.45, -0.25, -0.40))
    w.frame(12, "R", _SEGMENTS[1][1], _SEGMENTS[1][0])
    w.frame(13, "S", _rot("z", -20.0) @ _rot("x", 10.0), (0.45, 0.20, -0.50))
    _materials(w, {11: (1, 0.006), 12: (1, 0.006), 13: (1, 0.006), 21: (2, 0.010), 22: (2, 0.010), 23: (2, 0.010)})
    w.bulk.add_pbush(30, [_K_AXIAL, _K_LATERAL, _K_LATERAL, 0.0, 0.0, 0.0], [], [])
    s = np.linspace(-side / 2, side / 2, n)
    clamp, rows = [], []
    names = ("segment_1", "segment_2", "segment_3", "backplate_1", "backplate_2", "backplate_3", "actuators")
    for k, (centre, axes, (cp_m, cd_m), (cp_b, cd_b), act) in enumerate(_SEGMENTS, start=1):
        centre = np.asarray(centre)
        uv = centre + s[:, None, None] * axes[:, 0] + s[None, :, None] * axes[:, 1]
        mirror = _plate(w, 1000 * k, 1000 * k, 10 + k, uv + gap * axes[:, 2], cp_m, cd_m)
        body = _plate(w, 1000 * k + 500, 1000 * k + 500, 20 + k, uv, cp_b, cd_b)
        clamp += [body[c] for c in ((0, 0), (0, n - 1), (n - 1, 0), (n - 1, n - 1))]
        for a, ij in enumerate(act, start=1):
            sp_id, m, b = 900000 + 100 * k + a, mirror[ij], body[ij]
            w.bulk.add_spoint(sp_id)
            # the bush from body to mirror; its axis is the actuator's (stiff across, soft along it)
            w.cbush(800 + 10 * k + a, 30, b, m, v_basic=axes[:, 0])
            # MPC forms: segment 1 SPOINT dependent; segment 2 SPOINT independent; segment 3 both, grids
            # in either order
            w.relative_displacement(2, sp_id, m, b, axes[:, 2], spoint_first=(k == 1 or (k == 3 and a % 2 == 0)),
                                    mirror_first=(k != 3 or a % 3 != 0))
            rows.append((sp_id, m, b, tuple(axes[:, 2]), k - 1))
    w.bulk.add_spc1(1, "123456", sorted(clamp))
    # the shells' drilling rotations touch nothing else: MYSTRAN's K6ROT holds them (a spring to ground about
    # each element normal), which a clamped structure takes without change to any other DOF
    w.bulk.add_param("K6ROT", [1.0])
    w.bulk.add_param("AUTOSPC", ["Y", 1.0e-8, 3])
    w.bulk.add_eigrl(10, nd=30)
    components = "\n".join([
        "# Segmented mirror: three glass segments (the mirror side of the actuators), their back-plates, and the",
        "# actuator bushes joining them.",
        "components:",
        "  segment_1:   {grids: [[1000, 1044]], mirror: true}   # a range may span ids that are not grids",
        "  segment_2:   {pids: [12], mirror: true}",
        "  segment_3:   {pids: [13], mirror: true}",
        "  backplate_1: {pids: [21]}",
        "  backplate_2: {pids: [22]}",
        "  backplate_3: {grids: [[3500, 3544]]}",
        "  actuators:   {pids: [30], connector: true}",
    ]) + "\n"
    return SampleDeck(name="segmented-mirror", frames=frames,
                      deck=w.text("segmented mirror, clamped back-plates", ["SPC = 1", "MPC = 2", "METHOD = 10"]),
                      components=components, actuators=_actuator_map(rows, names), clamped=True)


def hinged_bodies(frames: str = "local", hinge: str = "bush") -> SampleDeck:
    """A free-free curved mirror panel on a curved back-plate, hinged to a flat base (see the module docstring).

    ``hinge = "rbe2"``: the hinge is instead two RBE2s (ids 861, 862) from the back-plate's apex end grids to the
    base grids below them, each leaving the rotation about the hinge line free (CM 12346 in basic; in the local
    writing those two base grids take the cylindrical CD frame 21, whose z is the hinge line, and CM 12345), and
    its stiffness is two CBUSHes that resist only that rotation (PBUSH 41, K5) between the next grids along the
    line; the map's ``hinge`` component names them.

    Mirror grids ``1000 + 10 i + j`` on a cylinder of radius 0.6 m (axis along basic y through
    (0, 0, −0.6) m, ±15° by 0.24 m), back-plate grids ``2000 + …`` at radius 0.56 m, base grids ``3000 + …``
    (a flat plate at z = −0.1 m); nine actuators along the radial surface normal (SPOINTs ``900001…``); the hinge
    is two CBUSHes (basic axes, soft about y) between the back-plate's apex line and the base. Local frames:
    mirror and back-plate grids in a cylindrical frame (21) about the panel axis, base grids with CP in a spherical
    frame (23) and CD in a frame rotated about z (22): every CD frame has the shell normal as an axis, so
    AUTOSPC takes exactly the drilling rotations.
    """
    w = _Writer(frames)
    n, radius, gap, half_angle, length = 5, 0.6, 0.04, 15.0, 0.24
    axis_origin = np.array([0.0, 0.0, -radius])
    cyl_axes = np.column_stack([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # r from +z, θ towards +x, z = y
    w.frame(21, "C", cyl_axes, axis_origin)
    w.frame(22, "R", _rot("z", 25.0), (0.05, -0.03, -0.1))
    w.frame(23, "S", _rot("y", 15.0), (0.10, 0.30, -0.70))
    _materials(w, {1: (1, 0.006), 2: (2, 0.008), 3: (2, 0.012)})
    w.bulk.add_pbush(30, [_K_AXIAL, _K_LATERAL, _K_LATERAL, 0.0, 0.0, 0.0], [], [])
    hinge_k_rot = 40.0  # N·m/rad per bush about the hinge line
    if hinge == "bush":
        w.bulk.add_pbush(40, [2.0e7, 2.0e7, 2.0e7, 0.0, hinge_k_rot, 0.0], [], [])
    theta = np.radians(np.linspace(-half_angle, half_angle, n))
    y = np.linspace(-length / 2, length / 2, n)

    def shell(r):
        radial = np.stack([np.sin(theta), np.zeros(n), np.cos(theta)], axis=-1)
        return axis_origin + r * radial[:, None, :] + y[None, :, None] * np.array([0.0, 1.0, 0.0]), radial

    mpts, radial = shell(radius)
    bpts, _ = shell(radius - gap)
    mirror = _plate(w, 1000, 1000, 1, mpts, 21, 21)
    body = _plate(w, 2000, 2000, 2, bpts, 21, 21)
    bx = np.linspace(-0.15, 0.15, n)
    base_pts = np.stack(np.broadcast_arrays(bx[:, None], y[None, :], np.full((n, n), -0.1)), axis=-1)
    base = _plate(w, 3000, 3000, 3, base_pts, 23, 22)
    rows = []
    names = ("mirror", "backplate", "base", "actuators", "hinge")
    for a, (i, j) in enumerate([(i, j) for i in (1, 2, 3) for j in (1, 2, 3)], start=1):
        sp_id, m, b = 900000 + a, mirror[i, j], body[i, j]
        w.bulk.add_spoint(sp_id)
        w.cbush(800 + a, 30, b, m, v_basic=(0.0, 1.0, 0.0))
        w.relative_displacement(2, sp_id, m, b, radial[i], spoint_first=a % 2 == 1, mirror_first=a % 3 != 0)
        rows.append((sp_id, m, b, tuple(radial[i]), 0))
    if hinge not in ("bush", "rbe2"):
        raise ConfigError(f"hinge={hinge!r}: use 'bush' or 'rbe2'")
    if hinge == "bush":
        for a, j in enumerate((0, n - 1), start=1):
            w.cbush(850 + a, 40, body[2, j], base[2, j])
    else:
        w.bulk.add_pbush(41, [0.0, 0.0, 0.0, 0.0, hinge_k_rot, 0.0], [], [])
        for a, j in enumerate((1, n - 2), start=1):
            w.cbush(850 + a, 41, body[2, j], base[2, j])
        for a, j in enumerate((0, n - 1), start=1):
            if w.local:          # the hinge line is the z axis of frame 21 at these grids
                w.bulk.nodes[base[2, j]].cd = 21
                w.cd[base[2, j]] = 21
            w.bulk.add_rbe2(860 + a, body[2, j], "12345" if w.local else "12346", [base[2, j]])
    w.bulk.add_param("AUTOSPC", ["Y", 1.0e-8, 3])
    w.bulk.add_eigrl(10, nd=30)
    components = "\n".join([
        "# Hinged bodies: the mirror panel and its back-plate (one body with the actuators between them), the",
        "# base, and the hinge bushes joining back-plate and base.",
        "components:",
        "  mirror:    {pids: [1], mirror: true}",
        "  backplate: {pids: [2]}",
        "  base:      {grids: [[3000, 3044]]}",
        "  actuators: {pids: [30], connector: true}",
        f"  hinge:     {{pids: [{40 if hinge == 'bush' else 41}], connector: true}}",
    ]) + "\n"
    return SampleDeck(name="hinged-bodies", frames=frames,
                      deck=w.text("hinged bodies, free-free", ["MPC = 2", "METHOD = 10"]),
                      components=components, actuators=_actuator_map(rows, names), clamped=False)


#: The rods of the calibration mass of :func:`truss_mirror`: areas [m²] along the three axes of frame 33.
CALIBRATION_AREAS_M2 = (2.0e-6, 3.0e-6, 4.5e-6)
#: Calibration mass [kg], rod length [m] and rod modulus [Pa] of :func:`truss_mirror` (massless rods).
CALIBRATION_MASS_KG, CALIBRATION_ROD_M, CALIBRATION_E_PA = 2.0, 0.3, 7.0e10


def _hex_points(centre, r_inner: float, r_outer: float) -> dict[int, np.ndarray]:
    """Planar (x, y) of a hexagon's centre (0), inner ring (1…6) and outer vertices (11…16), vertex 11 along +x."""
    c = np.asarray(centre, float)
    out = {0: c.copy()}
    for k in range(6):
        a = math.radians(60.0 * k)
        out[1 + k] = c + r_inner * np.array([math.cos(a), math.sin(a)])
        out[11 + k] = c + r_outer * np.array([math.cos(a), math.sin(a)])
    return out


def _hex_shell(w: _Writer, base: int, pid: int, xyz: dict[int, np.ndarray], cp: int, cd: int) -> dict[int, int]:
    """Grids ``base + k`` at ``xyz[k]`` (basic); six CTRIA3 around the centre and six CQUAD4 in the outer ring."""
    ids = {k: base + k for k in xyz}
    for k, nid in ids.items():
        w.grid(nid, xyz[k], cp=cp, cd=cd)
    for k in range(6):
        a, b = 1 + k, 1 + (k + 1) % 6
        w.bulk.add_ctria3(base + 100 + k, pid, [ids[0], ids[a], ids[b]])
        w.bulk.add_cquad4(base + 110 + k, pid, [ids[a], ids[10 + a], ids[10 + b], ids[b]])
    return ids


def truss_mirror(frames: str = "local") -> SampleDeck:
    """Two hexagonal segments, each on a reaction plate, on a triangular truss clamped at its base ring.

    Segment k (1, 2; centres x = ∓0.21 m): mirror grids ``1000 k + …`` on a sphere of radius 4 m (centre of
    curvature (0, 0, 4) m), CTRIA3 inside and CQUAD4 outside (glass, PSHELL with MID2/MID3); reaction-plate grids
    ``1000 k + 500 + …`` 40 mm behind along the local normal (a ribbed plate: PSHELL ``12I/T³`` = 2); seven
    actuators per segment (centre and inner ring, CBUSH + SPOINT/MPC along the sphere normal, SPOINTs
    ``900000 + 100 k + a``); the plate's vertices 11, 13, 15 on CBUSH mounts (coincident grids) to truss nodes
    ``300 + 10 k + …`` joined by CBAR chords, each on a bipod of CRODs to base nodes ``400 + 10 k + …`` (SPC
    123456), CONM2 at the truss nodes. A calibration mass (grid 9001, CONM2) on three orthogonal massless CRODs
    from clamped grids: its modes are ω_i = sqrt(E A_i / (L m)) (:data:`CALIBRATION_AREAS_M2`). Local frames:
    mirror grids CP = CD spherical (31), plates and truss rotated rectangular (32), the calibration mass CD along
    its rods (33), base nodes CP cylindrical (34).
    """
    w = _Writer(frames)
    radius, gap = 4.0, 0.04
    centre_of_curvature = np.array([0.0, 0.0, radius])
    w.frame(31, "S", _rot("x", 180.0) @ _rot("z", 15.0), centre_of_curvature)
    w.frame(32, "R", _rot("z", 35.0) @ _rot("x", 6.0), (0.02, -0.03, -0.10))
    rod_axes = _rot("z", 40.0) @ _rot("y", 25.0) @ _rot("x", 10.0)
    w.frame(33, "R", rod_axes, (0.0, 0.45, -0.25))
    w.frame(34, "C", _rot("x", 4.0), (0.01, 0.02, -0.5))
    for mid, mat in ((1, _GLASS), (2, _ALUMINIUM)):
        w.bulk.add_mat1(mid, mat["E"], None, mat["nu"], rho=mat["rho"])
    w.bulk.add_mat1(3, CALIBRATION_E_PA, None, 0.3, rho=0.0)
    for k in (1, 2):
        w.bulk.add_pshell(10 + k, mid1=1, t=0.008, mid2=1, mid3=1)
        w.bulk.add_pshell(20 + k, mid1=2, t=0.006, mid2=2, twelveIt3=2.0, mid3=2, tst=0.8)
    w.bulk.add_pbush(30, [_K_AXIAL, _K_LATERAL, _K_LATERAL, 0.0, 0.0, 0.0], [], [])
    w.bulk.add_pbar(40, 2, A=2.0e-4, i1=2.0e-8, i2=2.0e-8, j=4.0e-8)
    w.bulk.add_prod(41, 2, 1.2e-4)
    w.bulk.add_pbush(50, [5.0e7, 5.0e7, 5.0e7, 2.0e3, 2.0e3, 2.0e3], [], [])
    for i, area in enumerate(CALIBRATION_AREAS_M2):
        w.bulk.add_prod(61 + i, 3, area)
    rows, clamp = [], []
    names = ("segment_1", "segment_2", "reaction_1", "reaction_2", "truss", "calibration", "actuators", "mounts")
    for k, cx in ((1, -0.21), (2, 0.21)):
        plane = _hex_points((cx, 0.0), 0.06, 0.12)
        mirror_xyz, normal = {}, {}
        for idx, (x, y) in plane.items():
            p = np.array([x, y, radius - math.sqrt(radius**2 - x * x - y * y)])
            mirror_xyz[idx], normal[idx] = p, (centre_of_curvature - p) / radius
        mirror = _hex_shell(w, 1000 * k, 10 + k, mirror_xyz, 31, 31)
        body = _hex_shell(w, 1000 * k + 500, 20 + k,
                          {i: mirror_xyz[i] - gap * normal[i] for i in mirror_xyz}, 32, 32)
        for a, idx in enumerate(range(7), start=1):
            sp_id, m, b = 900000 + 100 * k + a, mirror[idx], body[idx]
            w.bulk.add_spoint(sp_id)
            side = np.cross(normal[idx], [0.0, 1.0, 0.0])
            w.cbush(800 + 10 * k + a, 30, b, m, v_basic=side / np.linalg.norm(side))
            w.relative_displacement(2, sp_id, m, b, normal[idx], spoint_first=(a + k) % 2 == 0,
                                    mirror_first=a % 3 != 1)
            rows.append((sp_id, m, b, tuple(normal[idx]), k - 1))
        top = {}
        for v, idx in enumerate((11, 13, 15)):
            top[v] = 300 + 10 * k + v
            w.grid(top[v], mirror_xyz[idx] - gap * normal[idx], cp=32, cd=32)
            w.cbush(850 + 10 * k + v, 50, body[idx], top[v])  # basic axes, coincident grids
            w.bulk.add_conm2(350 + 10 * k + v, top[v], 0.4)
        base = {}
        for v, angle in enumerate((60.0, 180.0, 300.0)):
            a = math.radians(angle)
            base[v] = 400 + 10 * k + v
            w.grid(base[v], (cx + 0.2 * math.cos(a), 0.2 * math.sin(a), -0.30), cp=34, cd=32)
            clamp.append(base[v])
        for v in range(3):
            ga, gb = top[v], top[(v + 1) % 3]
            x = w.rotation(ga).T @ np.array([0.0, 0.0, 1.0])
            w.bulk.add_cbar(700 + 10 * k + v, 40, [ga, gb], x=[float(c) for c in x], g0=None)
            # top vertex v (at 0°, 120°, 240° about the segment centre) on the base nodes at ±60° from it
            w.bulk.add_crod(750 + 10 * k + 2 * v, 41, [top[v], base[v]])
            w.bulk.add_crod(751 + 10 * k + 2 * v, 41, [top[v], base[(v + 2) % 3]])
    mass_xyz = np.array([0.0, 0.45, -0.25])
    w.grid(9001, mass_xyz, cp=0, cd=33)
    w.bulk.add_conm2(9101, 9001, CALIBRATION_MASS_KG)
    for i in range(3):
        w.grid(9010 + i, mass_xyz - CALIBRATION_ROD_M * rod_axes[:, i], cp=33, cd=0)
        w.bulk.add_crod(9020 + i, 61 + i, [9010 + i, 9001])
        clamp.append(9010 + i)
    w.bulk.add_spc1(1, "123456", sorted(clamp))
    w.bulk.add_param("K6ROT", [1.0])
    w.bulk.add_param("AUTOSPC", ["Y", 1.0e-8, 3])
    w.bulk.add_eigrl(10, nd=30)
    components = "\n".join([
        "# Truss mirror: two hexagonal glass segments (the mirror side of the actuators), their reaction plates,",
        "# the truss they are mounted on, a calibration mass on three rods, and the actuator and mount bushes.",
        "components:",
        "  segment_1:   {pids: [11], mirror: true}",
        "  segment_2:   {pids: [12], mirror: true}",
        "  reaction_1:  {pids: [21]}",
        "  reaction_2:  {pids: [22]}",
        "  truss:       {pids: [40, 41]}",
        "  calibration: {pids: [61, 62, 63]}",
        "  actuators:   {pids: [30], connector: true}",
        "  mounts:      {pids: [50], connector: true}",
    ]) + "\n"
    return SampleDeck(name="truss-mirror", frames=frames,
                      deck=w.text("truss mirror, clamped base ring", ["SPC = 1", "MPC = 2", "METHOD = 10"]),
                      components=components, actuators=_actuator_map(rows, names), clamped=True)


def _celas_pair(w: _Writer, eid0: int, ga: int, gb: int, stiffness: tuple[float, ...]) -> None:
    """Six CELAS2 between coincident grids ``ga``, ``gb`` (one CD frame): ``stiffness`` [N/m, N·m/rad] along the
    basic axes x, y, z and about them, each on the grids' CD component along that axis. A CELAS2 component is
    one of the grids' CD directions, so the CD axes must be the basic ones up to order and sign."""
    t = w.rotation(ga)
    if np.abs(t - w.rotation(gb)).max() > 1e-12:
        raise ConfigError(f"CELAS2 pair {ga}-{gb}: the grids must share their CD frame")
    if np.abs(np.abs(t).max(axis=0) - 1.0).max() > 1e-12:
        raise ConfigError(f"CELAS2 pair {ga}-{gb}: the grids' CD axes are not the basic axes up to order and "
                          "sign, so no CELAS2 component lies along a basic axis; use a CBUSH with CID = 0")
    for i, k in enumerate(stiffness):
        c = 1 + int(np.argmax(np.abs(t.T @ np.eye(3)[i % 3]))) + 3 * (i // 3)
        w.bulk.add_celas2(eid0 + i, k, [ga, gb], c1=c, c2=c)


def free_spacecraft(frames: str = "local") -> SampleDeck:
    """A free-free spacecraft: a box bus, a mirror on three bipods, an instrument mass and a hinged wing.

    Bus: a 0.6 × 0.6 × 0.4 m box of CQUAD4 sandwich panels, grids ``100 + 9 i + 3 j + k`` (i, j, k = 0…2);
    an instrument (CONM2, 8 kg with inertia, grid 7001) on an RBE3 to the top face's corners; a wing (CQUAD4,
    grids ``5000 + 10 i + j``) hinged to the +y face by two sets of six CELAS2 between coincident grids, soft
    about the hinge line (basic x). The mirror assembly hangs below the bus, tilted 10° about x, looking down:
    a glass plate (grids ``1000 + 10 i + j``) on a back-plate (``2000 + …``), nine actuators along the normal
    from back-plate to mirror (largest component negative; SPOINTs ``900001…``, dependent or independent in
    their MPCs), held by three bipods of CRODs from the bus bottom to apex grids ``6001…6003``, each an RBE2
    spider to the back-plate. Local frames: bus CP cylindrical (41), wing CP rotated about z (42), mirror and
    back-plate CP spherical (43) and CD along the mirror (44), instrument CP spherical (43); bus, wing and
    instrument CD rotated 90° about z (45). MYSTRAN 18 gets a CONM2's inertia wrong at a grid whose CD axes are
    not the basic ones up to order and sign, and an RBE3 whose grids' CD frames differ from its reference
    grid's (docs/design/mystran.md, "CD frames"), so the instrument shares the bus's CD frame.
    """
    w = _Writer(frames)
    w.frame(41, "C", np.eye(3), (0.02, -0.01, 0.0))
    w.frame(42, "R", _rot("z", 30.0), (0.1, 0.0, 0.0))
    tilt = _rot("x", 190.0)  # columns: mirror u, v and the normal from back-plate to mirror (0, 0.17, -0.98)
    w.frame(43, "S", _rot("y", 70.0), (0.0, 0.05, -0.6))
    w.frame(44, "R", tilt, (0.0, 0.0, -0.33))
    w.frame(45, "R", _rot("z", 90.0), (0.05, -0.02, 0.1))
    _materials(w, {11: (1, 0.005), 12: (2, 0.008), 5: (2, 0.003)})
    w.bulk.add_pshell(1, mid1=2, t=0.002, mid2=2, twelveIt3=40.0, mid3=2, tst=5.0, nsm=1.5)
    w.bulk.add_pbush(30, [_K_AXIAL, _K_LATERAL, _K_LATERAL, 0.0, 0.0, 0.0], [], [])
    w.bulk.add_prod(70, 2, 5.0e-5)
    bus = {}
    for i in range(3):
        for j in range(3):
            for k in range(3):
                if (i, j, k) != (1, 1, 1):
                    bus[i, j, k] = 100 + 9 * i + 3 * j + k
                    w.grid(bus[i, j, k], (-0.3 + 0.3 * i, -0.3 + 0.3 * j, -0.2 + 0.2 * k), cp=41, cd=45)
    eid = 1
    for axis in range(3):
        for side in (0, 2):
            for a in range(2):
                for b in range(2):
                    def at(da, db, axis=axis, side=side, a=a, b=b):
                        idx = [0, 0, 0]
                        idx[axis], idx[(axis + 1) % 3], idx[(axis + 2) % 3] = side, a + da, b + db
                        return bus[tuple(idx)]
                    w.bulk.add_cquad4(eid, 1, [at(0, 0), at(1, 0), at(1, 1), at(0, 1)])
                    eid += 1
    # instrument on an RBE3 to the top face's corners
    w.grid(7001, (0.05, 0.0, 0.45), cp=43, cd=45)
    w.bulk.add_conm2(7101, 7001, 8.0, cid=0, I=[0.06, 0.0, 0.05, 0.0, 0.0, 0.04])
    corners = [bus[i, j, 2] for i in (0, 2) for j in (0, 2)]
    w.bulk.add_rbe3(7201, 7001, "123456", [1.0], ["123"], [corners])
    # mirror assembly
    n, side, gap = 5, 0.24, 0.03
    axes = tilt
    s = np.linspace(-side / 2, side / 2, n)
    uv = np.array([0.0, 0.0, -0.33]) + s[:, None, None] * axes[:, 0] + s[None, :, None] * axes[:, 1]
    mirror = _plate(w, 1000, 1000, 11, uv + gap * axes[:, 2], 43, 44)
    body = _plate(w, 2000, 2000, 12, uv, 43, 44)
    rows = []
    names = ("bus", "wing", "mirror", "backplate", "bipods", "actuators")
    for a, (i, j) in enumerate([(i, j) for i in (1, 2, 3) for j in (1, 2, 3)], start=1):
        sp_id, m, b = 900000 + a, mirror[i, j], body[i, j]
        w.bulk.add_spoint(sp_id)
        w.cbush(800 + a, 30, b, m, v_basic=axes[:, 0])
        w.relative_displacement(2, sp_id, m, b, axes[:, 2], spoint_first=a % 3 == 0, mirror_first=a % 2 == 1)
        rows.append((sp_id, m, b, tuple(axes[:, 2]), 2))
    spiders = (((0, 2), ((0, 1), (0, 2), (0, 3)), ((0, 0, 0), (0, 2, 0))),  # no actuator grid: its MPC may own it
               ((4, 0), ((4, 0), (3, 0), (4, 1)), ((2, 0, 0), (1, 0, 0))),
               ((4, 4), ((4, 4), (3, 4), (4, 3)), ((2, 2, 0), (1, 2, 0))))
    for v, (apex_ij, deps, feet) in enumerate(spiders, start=1):
        apex = 6000 + v
        w.grid(apex, uv[apex_ij] - gap * axes[:, 2], cp=43, cd=44)
        w.bulk.add_rbe2(6100 + v, apex, "123456", [body[ij] for ij in deps])
        for f, foot in enumerate(feet):
            w.bulk.add_crod(6200 + 10 * v + f, 70, [bus[foot], apex])
    # the wing: hinged at its root corners to the +y face's vertical edges
    wing = {}
    for i in range(3):
        for j in range(4):
            wing[i, j] = 5000 + 10 * i + j
            w.grid(wing[i, j], (-0.3 + 0.3 * i, 0.3 + 0.2 * j, 0.0), cp=42, cd=45)
    for i in range(2):
        for j in range(3):
            w.bulk.add_cquad4(5100 + 10 * i + j, 5, [wing[i, j], wing[i + 1, j], wing[i + 1, j + 1], wing[i, j + 1]])
    hinge_k_rot = 15.0  # N·m/rad per spring set about the hinge line
    for h, i in enumerate((0, 2)):
        _celas_pair(w, 5500 + 10 * h, bus[i, 2, 1], wing[i, 0], (2.0e8, 2.0e8, 2.0e8, hinge_k_rot, 2.0e5, 2.0e5))
    w.bulk.add_param("AUTOSPC", ["Y", 1.0e-8, 3])
    w.bulk.add_eigrl(10, nd=30)
    components = "\n".join([
        "# Free-free spacecraft: the bus (with the instrument grid on its RBE3), the hinged wing, the mirror (the",
        "# mirror side of the actuators) and its back-plate with the bipod apex grids, the bipods and actuators.",
        "components:",
        "  bus:       {pids: [1], grids: [7001]}",
        "  wing:      {pids: [5]}",
        "  mirror:    {pids: [11], mirror: true}",
        "  backplate: {pids: [12], grids: [[6001, 6003]]}",
        "  bipods:    {pids: [70], connector: true}",
        "  actuators: {pids: [30], connector: true}",
    ]) + "\n"
    return SampleDeck(name="free-spacecraft", frames=frames,
                      deck=w.text("free-free spacecraft, hinged wing", ["MPC = 2", "METHOD = 10"]),
                      components=components, actuators=_actuator_map(rows, names), clamped=False)


#: The sample decks by folder name.
SAMPLES = {"segmented-mirror": segmented_mirror, "hinged-bodies": hinged_bodies,
           "truss-mirror": truss_mirror, "free-spacecraft": free_spacecraft}


def sample_deck(name: str, frames: str = "local") -> SampleDeck:
    """The sample deck ``name`` (a key of :data:`SAMPLES`) written with ``frames``."""
    if name not in SAMPLES:
        raise ConfigError(f"sample deck {name!r}: choose one of {sorted(SAMPLES)}")
    return SAMPLES[name](frames)


def write_sample(sample: SampleDeck, folder: str | Path) -> tuple[Path, Path]:
    """Write ``folder/deck.bdf`` and ``folder/components.yaml`` (atomically); returns both paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    deck = atomic_write_text(folder / "deck.bdf", sample.deck)
    comps = atomic_write_text(folder / "components.yaml", sample.components)
    logger.info("wrote %s (%s frames) to %s", sample.name, sample.frames, folder)
    return Path(deck), Path(comps)
