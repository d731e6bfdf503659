r"""Secondary-mirror line of sight (study §10, Fig. 10).

Three grids where the secondary mirror joins the spike span its plane; their centroid is the mirror centre c
and the unit normal n of the deformed triangle the optical axis of the mirror. The image sensor's plane keeps
its reference orientation (its tilt is taken as rigid) and follows the sensor grid's translation. The line of
sight is where the line :math:`c + s\,n` meets that plane:

.. math:: s^* = \frac{(x_S - c)\cdot n_S}{n\cdot n_S}, \qquad p = c + s^* n,

and the LOS error is :math:`p - x_S` minus its value in the undeformed structure, expressed in two in-plane
axes of the sensor plane [m]. Positions are reference coordinates plus the grids' translations (T1 T2 T3,
basic); rotations of the grids are not needed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LineOfSight", "enclosing_radius"]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@dataclass(frozen=True)
class LineOfSight:
    """The LOS geometry of one model.

    Parameters
    ----------
    triangle_xyz : (3, 3) array
        Reference positions of the three secondary-mirror grids [m] (rows).
    sensor_xyz : (3,) array
        Reference position of the image-sensor grid [m].
    sensor_normal : (3,) array, optional
        Normal of the sensor plane; by default the reference normal of the triangle (a sensor facing the
        secondary mirror).
    """

    triangle_xyz: np.ndarray
    sensor_xyz: np.ndarray
    sensor_normal: np.ndarray | None = None

    def __post_init__(self):
        tri = np.asarray(self.triangle_xyz, dtype=float)
        object.__setattr__(self, "triangle_xyz", tri)
        object.__setattr__(self, "sensor_xyz", np.asarray(self.sensor_xyz, dtype=float))
        normal = self._normal(tri) if self.sensor_normal is None else _unit(np.asarray(self.sensor_normal, float))
        object.__setattr__(self, "sensor_normal", normal)
        axis_u = _unit(np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0]))
        object.__setattr__(self, "_axes", np.vstack([axis_u, np.cross(normal, axis_u)]))
        object.__setattr__(self, "_reference", self._raw(np.zeros((4, 3))))

    def _normal(self, tri: np.ndarray) -> np.ndarray:
        """Unit normal of triangle(s) ``(..., 3, 3)``, oriented towards the sensor."""
        n = _unit(np.cross(tri[..., 1, :] - tri[..., 0, :], tri[..., 2, :] - tri[..., 0, :]))
        centre = self.triangle_xyz.mean(axis=0)
        sign = np.sign(np.dot(np.cross(self.triangle_xyz[1] - self.triangle_xyz[0],
                                       self.triangle_xyz[2] - self.triangle_xyz[0]), self.sensor_xyz - centre))
        return n * (sign or 1.0)

    def _raw(self, translations: np.ndarray) -> np.ndarray:
        """Intersection point minus sensor position [m], (..., 3), for grid translations (..., 4, 3)."""
        tri = self.triangle_xyz + translations[..., :3, :]
        sensor = self.sensor_xyz + translations[..., 3, :]
        centre = tri.mean(axis=-2)
        n = self._normal(tri)
        s = np.einsum("...k,k->...", sensor - centre, self.sensor_normal) / (n @ self.sensor_normal)
        return centre + s[..., None] * n - sensor

    def mirror_centre_displacement(self, los_points: np.ndarray) -> np.ndarray:
        """Displacement of the secondary-mirror centre (triangle centroid) [m], (..., 3)."""
        return np.asarray(los_points)[..., :3, :3].mean(axis=-2)

    def error(self, los_points: np.ndarray) -> np.ndarray:
        """LOS error on the sensor plane [m], (..., 2), from the 6-DOF motion (..., 4, 6) of the four grids
        (three triangle grids, then the sensor grid)."""
        raw = self._raw(np.asarray(los_points)[..., :3])
        return (raw - self._reference) @ self._axes.T


def enclosing_radius(points_2d: np.ndarray) -> float:
    """Radius [m] of the circle about the ideal point (the origin) that encloses all ``points_2d`` (Fig. 17)."""
    pts = np.asarray(points_2d, dtype=float).reshape(-1, 2)
    return float(np.sqrt((pts**2).sum(axis=1)).max()) if pts.size else 0.0
