"""Bookkeeping while the reference deck is written: ids by component, lumped grid masses, shared cards.

:class:`DeckBuilder` wraps a pyNastran ``BDF`` and hands out grid and element ids from per-component ranges
(component c owns ids (c+1)·100000 + 1 …), records each grid's component and position, and accumulates the
translational lumped mass MYSTRAN assigns to each grid (CTRIA3/CQUAD4: (ρt + NSM)·A/n per node, no rotary
inertia; CBAR: (ρA + NSM)·L/2 per end; CONM2 as given; nastran-io.md §8). That mass model is the independent
reference the grid-point weight generator (GPWG) is checked against, and the weight of each grid in the
"dominant component" of a mode.
"""

from __future__ import annotations

import logging
import math
import re

import numpy as np

from activemirror.fem_import._pynastran import new_bdf, print_float_8
from activemirror.fem_import.reference.params import Material

__all__ = ["COMPONENTS", "component_index", "DeckBuilder", "tube", "rod", "as_written"]

logger = logging.getLogger(__name__)

#: Components of the reference model, in index order (grid/element id ranges follow this order).
COMPONENTS = (
    "central_mirror", *(f"petal_{k}" for k in range(1, 7)),
    "central_backplane", *(f"petal_backplane_{k}" for k in range(1, 7)),
    "actuators", "payload_repository", "bus", "solar_panels", "baffle", "spike",
)


def component_index(name: str) -> int:
    """Index of component ``name`` in :data:`COMPONENTS`."""
    return COMPONENTS.index(name)


def as_written(value: float) -> float:
    """``value`` as it reads back from an 8-character Nastran field (the deck writer uses small fields for
    everything but GRID), so that the booked masses are those of the deck as written."""
    text = print_float_8(float(value)).strip()
    return float(re.sub(r"(?<=[0-9.])([+-])", r"e\1", text))


def tube(radius: float, wall: float) -> dict:
    """PBAR section of a thin-walled tube of outer ``radius`` and ``wall`` [m]: A, I1 = I2, J."""
    ri = radius - wall
    area = math.pi * (radius**2 - ri**2)
    inertia = math.pi * (radius**4 - ri**4) / 4.0
    return {"A": area, "i1": inertia, "i2": inertia, "j": 2.0 * inertia}


def rod(diameter: float) -> dict:
    """PBAR section of a solid round rod of ``diameter`` [m]."""
    r = 0.5 * diameter
    inertia = math.pi * r**4 / 4.0
    return {"A": math.pi * r * r, "i1": inertia, "i2": inertia, "j": 2.0 * inertia}


class DeckBuilder:
    """Accumulates the bulk data of the reference model (see the module docstring)."""

    def __init__(self) -> None:
        self.bulk = new_bdf()
        self._next_grid = {}
        self._next_elem = {}
        self.grid_ids: list[int] = []
        self.grid_xyz: list[np.ndarray] = []
        self.grid_comp: list[int] = []
        self.grid_mass: dict[int, float] = {}
        self.conm2_inertia = np.zeros((len(COMPONENTS), 3, 3))
        self.element_comp: dict[int, int] = {}
        self.materials: dict[str, int] = {}
        self.rho: dict[int, float] = {}
        self.pbar: dict[int, tuple[float, float]] = {}
        self.pshell: dict[int, float] = {}
        self._next_pid = 1

    # ------------------------------------------------------------------ ids, grids and masses
    def grid(self, component: str, xyz) -> int:
        """Add a GRID of ``component`` at basic ``xyz`` [m]; return its id."""
        c = component_index(component)
        gid = self._next_grid.get(c, (c + 1) * 100000 + 1)
        self._next_grid[c] = gid + 1
        xyz = np.asarray(xyz, dtype=float)
        self.bulk.add_grid(gid, xyz.tolist())
        self.grid_ids.append(gid)
        self.grid_xyz.append(xyz)
        self.grid_comp.append(c)
        return gid

    def eid(self, component: str) -> int:
        """Next element id of ``component`` (elements, rigid elements and masses share the range)."""
        c = component_index(component)
        eid = self._next_elem.get(c, (c + 1) * 100000 + 1)
        self._next_elem[c] = eid + 1
        self.element_comp[eid] = c
        return eid

    def xyz(self, gid: int) -> np.ndarray:
        """Basic position of grid ``gid`` [m]."""
        return np.asarray(self.bulk.nodes[gid].xyz, dtype=float)

    def add_mass(self, gid: int, mass: float) -> None:
        """Book ``mass`` [kg] as translational lumped mass on grid ``gid``."""
        self.grid_mass[gid] = self.grid_mass.get(gid, 0.0) + float(mass)

    # ------------------------------------------------------------------ properties
    def material(self, mat: Material, *, G: float | None = None) -> int:
        """MAT1 id of ``mat`` (added once); with ``G`` a shear-only material for PSHELL MID3."""
        key = mat.name if G is None else f"{mat.name}-G{G:g}"
        if key not in self.materials:
            mid = len(self.materials) + 1
            if G is None:
                self.bulk.add_mat1(mid, as_written(mat.E), None, as_written(mat.nu), rho=as_written(mat.rho))
            else:
                self.bulk.add_mat1(mid, as_written(2.5 * G), as_written(G), None, rho=0.0)
            self.materials[key] = mid
            self.rho[mid] = as_written(mat.rho) if G is None else 0.0
        return self.materials[key]

    def _pid(self) -> int:
        pid = self._next_pid
        self._next_pid += 1
        return pid

    def pbar_section(self, mat: Material, section: dict, nsm: float = 0.0) -> int:
        """PBAR of ``section`` (:func:`tube`, :func:`rod`) in ``mat`` with non-structural mass [kg/m]."""
        pid = self._pid()
        mid = self.material(mat)
        sec = {k: as_written(v) for k, v in section.items()}
        nsm = as_written(nsm)
        self.bulk.add_pbar(pid, mid, A=sec["A"], i1=sec["i1"], i2=sec["i2"], j=sec["j"], nsm=nsm)
        self.pbar[pid] = (self.rho[mid] * sec["A"] + nsm, sec["A"])
        return pid

    def pshell_plate(self, mat: Material, thickness: float, nsm: float = 0.0) -> int:
        """Homogeneous Kirchhoff PSHELL (MID1 = MID2, 12I/T³ = 1, MID3 blank)."""
        pid = self._pid()
        mid = self.material(mat)
        thickness, nsm = as_written(thickness), as_written(nsm)
        self.bulk.add_pshell(pid, mid1=mid, t=thickness, mid2=mid, twelveIt3=1.0, nsm=nsm)
        self.pshell[pid] = self.rho[mid] * thickness + nsm
        return pid

    def pshell_sandwich(self, skin: Material, skin_thickness: float, core_thickness: float,
                        core_shear: float, nsm: float) -> int:
        """Sandwich PSHELL: skins as MID1/MID2 with 12I/T³ = (3d² + t_f²)/(4t_f²), core shear as MID3,
        core mass as NSM [kg/m²] (mystran.md §0.7, nastran-io.md §8)."""
        pid = self._pid()
        mid = self.material(skin)
        mid3 = self.material(skin, G=core_shear)
        d = core_thickness + skin_thickness
        ratio = as_written((3.0 * d * d + skin_thickness**2) / (4.0 * skin_thickness**2))
        t = as_written(2.0 * skin_thickness)
        nsm = as_written(nsm)
        self.bulk.add_pshell(pid, mid1=mid, t=t, mid2=mid, twelveIt3=ratio, mid3=mid3, tst=as_written(d / t), nsm=nsm)
        self.pshell[pid] = self.rho[mid] * t + nsm
        return pid

    def pbush(self, k6) -> int:
        """PBUSH with the six stiffnesses ``k6`` [N/m, N·m/rad]."""
        pid = self._pid()
        self.bulk.add_pbush(pid, [as_written(k) for k in k6], [], [])
        return pid

    # ------------------------------------------------------------------ elements
    def shell(self, component: str, pid: int, nodes) -> int:
        """CTRIA3 (3 nodes) or CQUAD4 (4 nodes); books (ρt + NSM)·A/n on each node."""
        eid = self.eid(component)
        nodes = [int(n) for n in nodes]
        p = np.array([self.xyz(n) for n in nodes])
        if len(nodes) == 3:
            self.bulk.add_ctria3(eid, pid, nodes)
            area = 0.5 * np.linalg.norm(np.cross(p[1] - p[0], p[2] - p[0]))
        else:
            self.bulk.add_cquad4(eid, pid, nodes)
            area = 0.5 * np.linalg.norm(np.cross(p[2] - p[0], p[3] - p[1]))
        for n in nodes:
            self.add_mass(n, self.pshell[pid] * area / len(nodes))
        return eid

    def bar(self, component: str, pid: int, ga: int, gb: int, *, pa: int = 0, pb: int = 0) -> int:
        """CBAR ``ga``→``gb`` (orientation vector: basic z unless the bar is nearly vertical, then x);
        books (ρA + NSM)·L/2 on each end."""
        eid = self.eid(component)
        a, b = self.xyz(ga), self.xyz(gb)
        axis = (b - a) / np.linalg.norm(b - a)
        v = [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0]
        self.bulk.add_cbar(eid, pid, [ga, gb], v, None, pa=pa, pb=pb)
        half = 0.5 * self.pbar[pid][0] * float(np.linalg.norm(b - a))
        self.add_mass(ga, half)
        self.add_mass(gb, half)
        return eid

    def bush(self, component: str, pid: int, ga: int, gb: int, cid: int = 0) -> int:
        """CBUSH between coincident grids with stiffness axes of coordinate system ``cid``."""
        eid = self.eid(component)
        self.bulk.add_cbush(eid, pid, [ga, gb], None, None, cid=cid)
        return eid

    def conm2(self, component: str, gid: int, mass: float, inertia=(0.0, 0.0, 0.0)) -> int:
        """CONM2 without offset on ``gid`` (mystran.md §0.6): ``mass`` [kg], principal ``inertia``
        (I11, I22, I33) about the grid in basic axes [kg·m²]."""
        eid = self.eid(component)
        i11, i22, i33 = (as_written(v) for v in inertia)
        mass = as_written(mass)
        self.bulk.add_conm2(eid, gid, mass, cid=0, I=[i11, 0.0, i22, 0.0, 0.0, i33])
        self.add_mass(gid, mass)
        self.conm2_inertia[component_index(component)] += np.diag([i11, i22, i33])
        return eid

    def rbe2(self, component: str, independent: int, dependents) -> int:
        """RBE2 tying all six components of ``dependents`` to ``independent``."""
        eid = self.eid(component)
        self.bulk.add_rbe2(eid, independent, "123456", [int(d) for d in dependents])
        return eid

    # ------------------------------------------------------------------ queries
    def nearest(self, gids, point, count: int = 1) -> list[int]:
        """The ``count`` grids of ``gids`` nearest to ``point``."""
        gids = np.asarray(list(gids))
        pos = np.array([self.xyz(g) for g in gids])
        order = np.argsort(np.linalg.norm(pos - np.asarray(point), axis=1), kind="stable")
        return [int(g) for g in gids[order[:count]]]

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Grid ids, positions, component indices and booked translational masses, sorted by id."""
        ids = np.asarray(self.grid_ids, dtype=np.int64)
        order = np.argsort(ids)
        xyz = np.asarray(self.grid_xyz)[order]
        comp = np.asarray(self.grid_comp, dtype=np.int64)[order]
        mass = np.array([self.grid_mass.get(int(g), 0.0) for g in ids[order]])
        return ids[order], xyz, comp, mass
