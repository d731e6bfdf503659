"""Central body, spike, solar panels and baffle of the reference satellite (study §2, simplified).

* **Payload repository**: a 12-post CFRP frame (CBAR) whose top ring carries the central side of the 12 petal
  hinges and, through RBE2, the central back-plane's outer edge; payload electronics as CONM2 on its bottom
  ring, which stands on the bus top (RBE2).
* **Bus**: a square box of CQUAD4 honeycomb walls with a CBAR frame along its edges; four equipment dummies and
  a propellant tank as CONM2 on grids at their own centres of mass, tied by RBE2 (no CONM2 offsets,
  mystran.md §0.6).
* **Spike**: a CFRP tube (CBAR; the study used shells) from a foot below the central back-plane, held by a
  six-strut cone from the payload top ring and by an RBE2 hub on the back-plane's inner edge, through the
  image-sensor grid at the primary's vertex up to the secondary mirror: a CONM2 tied by RBE2 to a triangle of
  three grids (the line-of-sight points of study §10) on three spokes.
* **Solar panels**: two CQUAD4 sandwich wings along ±y at the bus bottom, each on two CBAR hinge beams.
* **Baffle**: an asymmetric cylindrical CBAR truss (top height H + A·cos φ) standing on bipod struts from the
  bus; the foils are non-structural mass on the longerons and rings.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from activemirror.fem_import.reference.builder import DeckBuilder, tube
from activemirror.fem_import.reference.mesh import SurfaceMesh
from activemirror.fem_import.reference.params import (
    ALUMINIUM,
    CFRP_SKIN,
    CFRP_TUBE,
    TITANIUM,
    ReferenceParams,
)

__all__ = ["central_body", "spike", "solar_panels", "baffle"]

logger = logging.getLogger(__name__)


def _unique_nearest(b: DeckBuilder, candidates, point, count: int, used: set) -> list[int]:
    """The ``count`` nearest grids to ``point`` not yet in ``used`` (each RBE2 dependent only once)."""
    free = [g for g in candidates if g not in used]
    chosen = b.nearest(free, point, count)
    used.update(chosen)
    return chosen


def _bus(b: DeckBuilder, p: ReferenceParams) -> dict:
    """Box walls (CQUAD4 sandwich), edge frame (CBAR), equipment and tank (CONM2 + RBE2)."""
    s = p.structure
    n = p.mesh.bus_divisions
    nz = max(2, round(n * s.bus_height / (2.0 * s.bus_half_width)))
    hw, top = s.bus_half_width, s.payload_bottom_z
    x = np.linspace(-hw, hw, n + 1)
    z = np.linspace(top - s.bus_height, top, nz + 1)
    ids = {}
    for i in range(n + 1):
        for j in range(n + 1):
            for k in range(nz + 1):
                if i in (0, n) or j in (0, n) or k in (0, nz):
                    ids[i, j, k] = b.grid("bus", (x[i], x[j], z[k]))
    skins = 0.3e-3
    pid = b.pshell_sandwich(ALUMINIUM, skins, 0.02, 1.0e8, s.bus_wall_areal_mass - 2.0 * skins * ALUMINIUM.rho)
    faces = [((i, j, k), (i + 1, j, k), (i + 1, j + 1, k), (i, j + 1, k)) for k in (0, nz)
             for i in range(n) for j in range(n)]
    faces += [((i, j, k), (i, j, k + 1), (i, j + 1, k + 1), (i, j + 1, k)) for i in (0, n)
              for j in range(n) for k in range(nz)]
    faces += [((i, j, k), (i + 1, j, k), (i + 1, j, k + 1), (i, j, k + 1)) for j in (0, n)
              for i in range(n) for k in range(nz)]
    for quad in faces:
        b.shell("bus", pid, [ids[c] for c in quad])
    frame = b.pbar_section(ALUMINIUM, tube(0.025, 0.003))
    edges = set()
    for (i, j, k), gid in ids.items():
        on = [i in (0, n), j in (0, n), k in (0, nz)]
        if sum(on) < 2:
            continue
        for d, lim in ((0, n), (1, n), (2, nz)):
            nxt = [i, j, k]
            nxt[d] += 1
            if nxt[d] <= lim and tuple(nxt) in ids:
                on_n = [nxt[0] in (0, n), nxt[1] in (0, n), nxt[2] in (0, nz)]
                if sum(on_n) >= 2 and sum(a and c for a, c in zip(on, on_n, strict=True)) >= 2:
                    edges.add((gid, ids[tuple(nxt)]))
    for ga, gb in sorted(edges):
        b.bar("bus", frame, ga, gb)
    floor = [g for (i, j, k), g in ids.items() if k == 0]
    used: set = set()
    box = 0.4  # equipment boxes 0.4 m cubes: I = m·(2·0.4²)/12 about each axis
    for (sx, sy), mass in zip(((1, 1), (-1, 1), (-1, -1), (1, -1)), s.equipment_masses, strict=True):
        c = b.grid("bus", (0.5 * hw * sx, 0.5 * hw * sy, z[0] + 0.5 * box))
        b.conm2("bus", c, mass, [mass * 2.0 * box**2 / 12.0] * 3)
        b.rbe2("bus", c, _unique_nearest(b, floor, b.xyz(c), 4, used))
    tank = b.grid("bus", (0.0, 0.0, 0.5 * (z[0] + top)))
    walls = [[g for (i, j, k), g in ids.items() if cond(i, j) and 0 < k < nz]
             for cond in (lambda i, j: i == 0, lambda i, j: i == n, lambda i, j: j == 0, lambda i, j: j == n)]
    tank_nodes = [_unique_nearest(b, w, b.xyz(tank), 1, used)[0] for w in walls]
    b.conm2("bus", tank, s.tank_mass, [0.4 * s.tank_mass * 0.35**2] * 3)
    b.rbe2("bus", tank, tank_nodes)
    perimeter = lambda kk: [g for (i, j, k), g in ids.items() if k == kk and (i in (0, n) or j in (0, n))]  # noqa: E731
    return {"top": [g for (i, j, k), g in ids.items() if k == nz], "bottom": floor,
            "top_perimeter": perimeter(nz), "bottom_perimeter": perimeter(0),
            "support": ids[n, n, nz], "used": used}


def central_body(b: DeckBuilder, p: ReferenceParams, hinge_points, bp_ids: np.ndarray, bp_mesh: SurfaceMesh) -> dict:
    """Bus and payload repository; returns the hinge-side grids (in ``hinge_points`` order) and more."""
    s = p.structure
    bus = _bus(b, p)
    angles = np.array([math.atan2(q[1], q[0]) for q in hinge_points])
    order = np.argsort(angles)
    tube_pid = b.pbar_section(CFRP_TUBE, tube(0.04, 0.003))
    top = [b.grid("payload_repository", q) for q in hinge_points]
    bottom = [b.grid("payload_repository", (q[0], q[1], s.payload_bottom_z)) for q in hinge_points]
    n = len(top)
    for a, c in zip(order, np.roll(order, -1), strict=True):
        b.bar("payload_repository", tube_pid, top[a], top[c])
        b.bar("payload_repository", tube_pid, bottom[a], bottom[c])
        b.bar("payload_repository", tube_pid, top[a], bottom[c])
    for i in range(n):
        b.bar("payload_repository", tube_pid, bottom[i], top[i])
        b.conm2("payload_repository", bottom[i], s.payload_mass / n)
    edge = bp_ids[bp_mesh.rings[-1]]
    used_bp: set = set()
    for g in top:
        b.rbe2("payload_repository", g, _unique_nearest(b, edge, b.xyz(g), 2, used_bp))
    for g in bottom:
        b.rbe2("payload_repository", g, _unique_nearest(b, bus["top"], b.xyz(g), 1, bus["used"]))
    return {"hinge_grids": top, "spike_feet": top[1::2], "bus_grids": bus, "support_grid": bus["support"]}


def spike(b: DeckBuilder, p: ReferenceParams, bp_ids: np.ndarray, bp_mesh: SurfaceMesh, feet, offset: float) -> dict:
    """Spike, image sensor and secondary mirror (study §2, §10); returns the special grids."""
    s = p.structure
    z_bp = -offset
    pid = b.pbar_section(CFRP_TUBE, tube(s.spike_radius, s.spike_wall))
    foot = b.grid("spike", (0.0, 0.0, z_bp - s.spike_base_depth))
    hub = b.grid("spike", (0.0, 0.0, z_bp))
    sensor = b.grid("spike", (0.0, 0.0, 0.0))
    n_seg = 10
    chain = [foot, hub, sensor] + [b.grid("spike", (0.0, 0.0, s.spike_top_z * i / n_seg)) for i in range(1, n_seg + 1)]
    for ga, gb in zip(chain[:-1], chain[1:], strict=True):
        b.bar("spike", pid, ga, gb)
    b.rbe2("spike", hub, bp_ids[bp_mesh.rings[0]])
    cone = b.pbar_section(CFRP_TUBE, tube(0.03, 0.002))
    for g in feet:
        b.bar("spike", cone, foot, g)
    b.conm2("spike", sensor, s.sensor_mass)
    spoke = b.pbar_section(TITANIUM, tube(0.015, 0.003))
    z_top = s.spike_top_z
    los = []
    for ang in (90.0, 210.0, 330.0):
        a = math.radians(ang)
        los.append(b.grid("spike", (s.secondary_radius * math.cos(a), s.secondary_radius * math.sin(a), z_top)))
        b.bar("spike", spoke, chain[-1], los[-1])
    secondary = b.grid("spike", (0.0, 0.0, z_top + 0.05))
    r_sm = 0.25
    b.conm2("spike", secondary, s.secondary_mass,
            [s.secondary_mass * r_sm**2 / 4.0, s.secondary_mass * r_sm**2 / 4.0, s.secondary_mass * r_sm**2 / 2.0])
    b.rbe2("spike", secondary, los)
    return {"los_grids": los, "secondary_grid": secondary, "sensor_grid": sensor, "spike_grids": chain}


def solar_panels(b: DeckBuilder, p: ReferenceParams, bus: dict) -> None:
    """Two sandwich wings along ±y at the bus bottom, each on two hinge beams."""
    s = p.structure
    nx, ny = 8, 12
    skins = 0.3e-3
    pid = b.pshell_sandwich(CFRP_SKIN, skins, 0.02, 1.0e8, s.panel_areal_mass - 2.0 * skins * CFRP_SKIN.rho)
    beam = b.pbar_section(ALUMINIUM, tube(0.025, 0.002))
    hw = s.bus_half_width
    z = s.payload_bottom_z - s.bus_height
    for sign in (1.0, -1.0):
        x = np.linspace(-0.5 * s.panel_width, 0.5 * s.panel_width, nx + 1)
        y = sign * (hw + s.panel_offset + np.linspace(0.0, s.panel_span, ny + 1))
        ids = np.array([[b.grid("solar_panels", (xi, yj, z)) for yj in y] for xi in x])
        for i in range(nx):
            for j in range(ny):
                b.shell("solar_panels", pid, [ids[i, j], ids[i + 1, j], ids[i + 1, j + 1], ids[i, j + 1]])
        for xh in (-0.375 * s.panel_width, 0.375 * s.panel_width):
            root = b.nearest(bus["bottom_perimeter"], (xh, sign * hw, z))[0]
            panel = b.nearest(ids[:, 0], (xh, y[0], z))[0]
            b.bar("solar_panels", beam, root, panel)


def baffle(b: DeckBuilder, p: ReferenceParams, bus: dict) -> None:
    """Asymmetric baffle truss on bipod struts from the bus; foils as NSM on longerons and rings."""
    s = p.structure
    n_long, n_lev = 12, 4
    theta = np.deg2rad(15.0 + 30.0 * np.arange(n_long))
    height = s.baffle_height + s.baffle_asymmetry * np.cos(theta)
    ids = np.array([[b.grid("baffle", (s.baffle_radius * math.cos(t), s.baffle_radius * math.sin(t),
                                        s.baffle_base_z + h * lev / n_lev)) for lev in range(n_lev + 1)]
                    for t, h in zip(theta, height, strict=True)])
    length = float(np.sum(height)) + (n_lev + 1) * 2.0 * math.pi * s.baffle_radius
    foil = s.baffle_foil_areal_mass * 2.0 * math.pi * s.baffle_radius * float(np.mean(height))
    member = b.pbar_section(CFRP_TUBE, tube(0.03, 0.001), nsm=foil / length)
    diagonal = b.pbar_section(CFRP_TUBE, tube(0.02, 0.001))
    strut = b.pbar_section(CFRP_TUBE, tube(0.03, 0.0015))
    for i in range(n_long):
        j = (i + 1) % n_long
        for lev in range(n_lev + 1):
            b.bar("baffle", member, ids[i, lev], ids[j, lev])
            if lev < n_lev:
                b.bar("baffle", member, ids[i, lev], ids[i, lev + 1])
                b.bar("baffle", diagonal, ids[i, lev], ids[j, lev + 1])
        base = b.xyz(ids[i, 0])
        for ring in ("top_perimeter", "bottom_perimeter"):
            b.bar("baffle", strut, ids[i, 0], b.nearest(bus[ring], base)[0])
