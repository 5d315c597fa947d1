"""The world the vehicle works in: a box-shaped tank (breeding cabin or test pool).

Local NED frame with its origin at a tank corner on the water surface: x along the tank's
length, y along its width, z down to the floor. Units: metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class Tank:
    """An axis-aligned box 0 <= x <= length, 0 <= y <= width, 0 <= z <= depth (m, NED)."""

    name: str
    length: float
    width: float
    depth: float

    def __post_init__(self) -> None:
        for key in ("length", "width", "depth"):
            if not getattr(self, key) > 0.0:
                raise ValueError(f"tank {key} must be > 0, got {getattr(self, key)!r}")

    @property
    def size(self) -> tuple[float, float, float]:
        """(length, width, depth) in metres."""
        return (self.length, self.width, self.depth)

    def wall_distances(self, point: ArrayLike) -> np.ndarray:
        """Distances (m) from a NED point to the six faces, ordered
        [x=0, x=length, y=0, y=width, surface z=0, floor z=depth]; negative = outside."""
        x, y, z = (float(c) for c in np.asarray(point, dtype=float)[:3])
        return np.array([x, self.length - x, y, self.width - y, z, self.depth - z])

    def clearance(self, point: ArrayLike) -> float:
        """Smallest distance (m) from the point to any wall, the floor or the surface."""
        return float(self.wall_distances(point).min())

    def contains(self, point: ArrayLike, margin: float = 0.0) -> bool:
        """True when the point is inside the tank with at least ``margin`` metres to spare."""
        return self.clearance(point) >= margin

    def ray_distance(self, origin: ArrayLike, direction: ArrayLike) -> float:
        """Distance (m) along a ray from ``origin`` (inside) to the first face it hits;
        ``inf`` if the direction is zero. Models a rangefinder (e.g. a Ping sonar)."""
        o = np.asarray(origin, dtype=float)[:3]
        d = np.asarray(direction, dtype=float)[:3]
        best = math.inf
        upper = (self.length, self.width, self.depth)
        for axis in range(3):
            if abs(d[axis]) < 1e-12:
                continue
            bound = upper[axis] if d[axis] > 0.0 else 0.0
            t = (bound - o[axis]) / d[axis]
            if 0.0 <= t < best:
                best = t
        norm = float(np.linalg.norm(d))
        return best * norm if norm > 0.0 and math.isfinite(best) else math.inf


def cabin() -> Tank:
    """GUOXIN 1 breeding cabin: 19.5 m long, 22.5 m wide, 14.5 m deep (the default)."""
    return Tank("cabin", 19.5, 22.5, 14.5)


def pool() -> Tank:
    """The paper's test pool: 130 m long, 6 m wide, 3.5 m deep."""
    return Tank("pool", 130.0, 6.0, 3.5)


def named_tank(name: str) -> Tank:
    """A tank by name: ``cabin`` or ``pool``."""
    tanks = {"cabin": cabin, "pool": pool}
    try:
        return tanks[name]()
    except KeyError:
        raise ValueError(f"unknown tank {name!r}; known: {', '.join(tanks)}") from None


def hull_extent(eta: ArrayLike, size: tuple[float, float, float]) -> tuple[float, float, float]:
    """Half-extents (m) along the NED axes of the vehicle's bounding box (L, W, H) rotated
    to attitude ``eta``: e_i = sum_j |R_ij| h_j."""
    from rovpilot.vehicle.gnc import Rzyx

    e = np.asarray(eta, dtype=float)
    A = np.abs(Rzyx(float(e[3]), float(e[4]), float(e[5]))) @ (np.asarray(size) / 2.0)
    return float(A[0]), float(A[1]), float(A[2])


def nearest_face(tank: Tank, eta: ArrayLike, size: tuple[float, float, float],
                 max_depth: float | None = None) -> tuple[float, str]:
    """(gap, face): the clearance (m, negative when through it) between the hull at ``eta``
    and the nearest of the four walls and the floor (or ``max_depth`` when shallower), and
    that face's name. The surface is not a face: breaking it is allowed."""
    ex, ey, ez = hull_extent(eta, size)
    x, y, z = (float(v) for v in np.asarray(eta, dtype=float)[:3])
    floor = tank.depth if max_depth is None else min(tank.depth, max_depth)
    gaps = (
        (x - ex, "x = 0 wall"), (tank.length - x - ex, f"x = {tank.length:g} wall"),
        (y - ey, "y = 0 wall"), (tank.width - y - ey, f"y = {tank.width:g} wall"),
        (floor - z - ez, "floor" if max_depth is None or floor == tank.depth
         else "depth limit"),
    )
    return min(gaps)
