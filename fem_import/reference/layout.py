"""Actuator positions on the seven mirrors (study §2, Fig. 2a): rings of nearly uniform density.

The central mirror (an annulus around the spike's hole) carries 36 actuators on three rings (6, 12, 18) and each 60° petal 25 on four rings
(4, 6, 7, 8). Rings lie at the centres of equal radial bands, and a ring's count is proportional to its
radius, so every actuator serves about the same mirror area (≈ 0.061 m² on the centre, 0.068 m² on a
petal). Pure numpy: positions are (r, φ) in the plane; heights follow from the paraboloid.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from activemirror.fem_import.reference.params import MirrorParams

__all__ = ["RingLayout", "central_layout", "petal_layout", "petal_azimuth", "all_actuators"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class RingLayout:
    """Actuators of one mirror, ring by ring, in the mirror's own polar frame.

    Attributes
    ----------
    radii : (n_rings,) float64
        Ring radii [m].
    counts : (n_rings,) int64
        Actuators per ring.
    offsets : (n_rings,) float64
        Angle of the first actuator of each ring relative to the mirror's centre line [rad].
    steps : (n_rings,) float64
        Angle between neighbouring actuators on each ring [rad].
    """

    radii: np.ndarray
    counts: np.ndarray
    offsets: np.ndarray
    steps: np.ndarray

    def polar(self) -> tuple[np.ndarray, np.ndarray]:
        """(r, φ) of every actuator [m, rad], ring by ring, in increasing angle."""
        r = np.repeat(self.radii, self.counts)
        phi = np.concatenate([o + s * np.arange(n) for o, s, n in zip(self.offsets, self.steps, self.counts,
                                                                         strict=True)])
        return r, phi


def _ring_radii(r_in: float, r_out: float, n_rings: int) -> np.ndarray:
    return r_in + (np.arange(n_rings) + 0.5) * (r_out - r_in) / n_rings


def central_layout(mirror: MirrorParams, rings: tuple[int, ...]) -> RingLayout:
    """Central mirror: full rings at the centres of equal bands of [r_hole, R], alternate rings rotated half a step.

    Parameters
    ----------
    mirror : MirrorParams
    rings : tuple of int
        Actuators per ring, innermost first.
    """
    radii = _ring_radii(mirror.central_hole_radius, mirror.central_radius, len(rings))
    counts = np.asarray(rings, dtype=np.int64)
    steps = 2.0 * np.pi / counts
    offsets = np.where(np.arange(len(rings)) % 2 == 1, 0.5 * steps, 0.0)
    return RingLayout(radii, counts, offsets, steps)


def petal_layout(mirror: MirrorParams, rings: tuple[int, ...]) -> RingLayout:
    """One petal sector |φ| ≤ α: each ring's actuators at the centres of equal angular cells.

    Parameters
    ----------
    mirror : MirrorParams
    rings : tuple of int
        Actuators per ring, innermost first.
    """
    radii = _ring_radii(mirror.petal_inner_radius, mirror.outer_radius, len(rings))
    counts = np.asarray(rings, dtype=np.int64)
    alpha = mirror.petal_half_angle
    steps = 2.0 * alpha / counts
    offsets = -alpha + 0.5 * steps
    return RingLayout(radii, counts, offsets, steps)


def petal_azimuth(k: int) -> float:
    """Azimuth of the centre line of petal ``k`` (1…6) [rad]: (k − 1)·60°."""
    return np.deg2rad(60.0 * (k - 1))


def all_actuators(mirror: MirrorParams, central_rings, petal_rings) -> tuple[np.ndarray, np.ndarray]:
    """Plane positions and mirror index of all actuators.

    Returns
    -------
    xy : (n_a, 2) float64
        [m], central mirror first, then petals 1…6.
    group : (n_a,) int64
        0 = central mirror, k = petal k.
    """
    xy, group = [], []
    r, phi = central_layout(mirror, central_rings).polar()
    xy.append(np.column_stack([r * np.cos(phi), r * np.sin(phi)]))
    group.append(np.zeros(r.size, dtype=np.int64))
    r, phi = petal_layout(mirror, petal_rings).polar()
    for k in range(1, 7):
        a = phi + petal_azimuth(k)
        xy.append(np.column_stack([r * np.cos(a), r * np.sin(a)]))
        group.append(np.full(r.size, k, dtype=np.int64))
    return np.vstack(xy), np.concatenate(group)
