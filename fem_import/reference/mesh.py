"""Triangle meshes of the mirrors and back-planes: the central disk and the 60° petal sectors (study §2).

Each surface is meshed ring by ring in its plane: rings at the boundary radii, at every actuator ring and in
between (``divisions`` bands between neighbouring actuator rings), each ring divided into arcs of about the
same length, and neighbouring rings "zipped" into triangles. On actuator rings the division is a multiple of
the actuator count (even on petals, where actuators sit at cell centres), so every actuator is a mesh node and
at least ``divisions`` element edges separate neighbouring actuators in both directions. The plane mesh is then
lifted onto the paraboloid (mirror) or onto its copy shifted down (back-plane).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from activemirror.fem_import.reference.layout import RingLayout

__all__ = ["SurfaceMesh", "ring_mesh"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SurfaceMesh:
    """A plane triangle mesh of one mirror or back-plane in the mirror's own polar frame.

    Attributes
    ----------
    xy : (n, 2) float64
        Node positions [m] (centre line along +x).
    triangles : (n_t, 3) int64
        Node indices, counter-clockwise seen from +z.
    rings : tuple of (n_i,) int64 arrays
        Node indices of each ring, innermost first, in increasing angle.
    ring_radii : (n_rings,) float64
    actuator_nodes : (n_a,) int64
        Node of each actuator, in :meth:`RingLayout.polar` order.
    """

    xy: np.ndarray
    triangles: np.ndarray
    rings: tuple[np.ndarray, ...]
    ring_radii: np.ndarray
    actuator_nodes: np.ndarray

    def rotated(self, angle: float) -> np.ndarray:
        """Node positions rotated by ``angle`` [rad] about z."""
        c, s = math.cos(angle), math.sin(angle)
        return self.xy @ np.array([[c, s], [-s, c]])


def _radii(r_in: float, r_out: float, layout: RingLayout, divisions: int) -> tuple[np.ndarray, dict]:
    """Ring radii and, for actuator rings, the index of the layout ring they carry."""
    keys = [r_in, *layout.radii.tolist(), r_out]
    spacing = float(np.mean(np.diff(layout.radii))) if layout.radii.size > 1 else (r_out - r_in)
    h = spacing / divisions
    radii = [r_in]
    for a, b in zip(keys[:-1], keys[1:], strict=True):
        n = max(1, int(round((b - a) / h)))
        radii += list(a + (b - a) * np.arange(1, n + 1) / n)
    radii = np.asarray(radii)
    carried = {int(np.argmin(np.abs(radii - r))): i for i, r in enumerate(layout.radii)}
    return radii, carried


def _ring_angles(r: float, h: float, alpha: float | None, layout: RingLayout, ring: int | None,
                 divisions: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Angles of one ring's nodes and, on an actuator ring, the positions of its actuators among them."""
    if ring is None:
        if alpha is None:
            n = max(6, math.ceil(2.0 * math.pi * r / h))
            return np.arange(n) * 2.0 * math.pi / n, None
        n = max(1, math.ceil(2.0 * alpha * r / h))
        return -alpha + 2.0 * alpha * np.arange(n + 1) / n, None
    n_act = int(layout.counts[ring])
    step = float(layout.steps[ring])
    mult = max(divisions, math.ceil(step * r / h))
    if alpha is None:
        angles = layout.offsets[ring] + step * np.arange(n_act * mult) / mult
        return angles, mult * np.arange(n_act)
    mult += mult % 2
    angles = -alpha + 2.0 * alpha * np.arange(n_act * mult + 1) / (n_act * mult)
    return angles, mult // 2 + mult * np.arange(n_act)


def _zip(a: np.ndarray, ia: np.ndarray, b: np.ndarray, ib: np.ndarray, closed: bool) -> list[tuple[int, int, int]]:
    """Triangles between two neighbouring rings (angles ``a``, ``b`` sorted; node ids ``ia``, ``ib``)."""
    if closed:
        a = np.append(a, a[0] + 2.0 * math.pi)
        b = np.append(b, b[0] + 2.0 * math.pi)
        ia = np.append(ia, ia[0])
        ib = np.append(ib, ib[0])
    tris = []
    i = j = 0
    na, nb = a.size - 1, b.size - 1
    while i < na or j < nb:
        if j == nb or (i < na and a[i + 1] - b[j] < b[j + 1] - a[i]):
            tris.append((ia[i], ia[i + 1], ib[j]))
            i += 1
        else:
            tris.append((ia[i], ib[j + 1], ib[j]))
            j += 1
    return tris


def ring_mesh(r_in: float, r_out: float, layout: RingLayout, divisions: int, alpha: float | None = None) -> SurfaceMesh:
    """Mesh an annulus (``alpha`` None) or an annular sector |φ| ≤ ``alpha`` with the actuators as nodes.

    Parameters
    ----------
    r_in, r_out : float
        Inner and outer radius [m] (``r_in`` > 0: the central mirror has a hole).
    layout : RingLayout
        Actuator rings of this surface.
    divisions : int
        Element edges between neighbouring actuators (≥ 1).
    alpha : float, optional
        Half-angle of a sector [rad].
    """
    radii, carried = _radii(r_in, r_out, layout, divisions)
    spacing = float(np.mean(np.diff(layout.radii))) if layout.radii.size > 1 else (r_out - r_in)
    h = spacing / divisions
    xy, rings, ring_angles = [], [], []
    act = np.zeros(int(layout.counts.sum()), dtype=np.int64)
    first = np.concatenate([[0], np.cumsum(layout.counts)])
    n = 0
    for k, r in enumerate(radii):
        ring = carried.get(k)
        angles, at = _ring_angles(float(r), h, alpha, layout, ring, divisions)
        ids = n + np.arange(angles.size)
        if ring is not None:
            act[first[ring]:first[ring + 1]] = ids[at]
        xy.append(np.column_stack([r * np.cos(angles), r * np.sin(angles)]))
        rings.append(ids)
        ring_angles.append(np.mod(angles, 2.0 * math.pi) if alpha is None else angles)
        n += angles.size
    tris = []
    for k in range(len(radii) - 1):
        a, ia, b, ib = ring_angles[k], rings[k], ring_angles[k + 1], rings[k + 1]
        if alpha is None:
            oa, ob = np.argsort(a), np.argsort(b)
            a, ia, b, ib = a[oa], ia[oa], b[ob], ib[ob]
        tris += _zip(a, ia, b, ib, closed=alpha is None)
    xy = np.vstack(xy)
    tris = np.asarray(tris, dtype=np.int64)
    p = xy[tris]
    signed = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1])
    tris[signed < 0] = tris[signed < 0][:, [0, 2, 1]]
    logger.debug("ring mesh r = %.3f…%.3f m: %d nodes, %d triangles", r_in, r_out, len(xy), len(tris))
    return SurfaceMesh(xy, tris, tuple(rings), radii, act)
