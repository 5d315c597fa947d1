"""A single-beam rangefinder (Ping sonar class) to the nearest tank face along a body-
fixed direction (default starboard, +Y), using ``Tank.ray_distance``.

Distances in metres; readings outside [min_range, max_range] are reported as None (no
echo). White noise and quantization to ``resolution``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rovpilot.sensors.noise import GaussianBlock
from rovpilot.vehicle.gnc import Rzyx
from rovpilot.world import Tank


@dataclass(frozen=True)
class RangefinderConfig:
    """Beam ``direction`` (body frame, normalised on use), mounting offset ``position``
    (body, m), range limits (m), noise std (m) and resolution (m)."""

    direction: tuple[float, float, float] = (0.0, 1.0, 0.0)
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    min_range: float = 0.3
    max_range: float = 30.0
    noise: float = 0.01
    resolution: float = 0.01

    def __post_init__(self) -> None:
        if not math.hypot(*self.direction) > 0.0:
            raise ValueError("rangefinder direction must be non-zero")
        if not 0.0 <= self.min_range < self.max_range:
            raise ValueError("rangefinder needs 0 <= min_range < max_range")
        if not self.noise >= 0.0 or not self.resolution > 0.0:
            raise ValueError("rangefinder noise must be >= 0 and resolution > 0")


class Rangefinder:
    """Seeded rangefinder in a tank."""

    def __init__(self, tank: Tank, config: RangefinderConfig | None = None, seed: int = 0):
        self.tank = tank
        self.config = config or RangefinderConfig()
        self._noise = GaussianBlock(seed)
        d = np.asarray(self.config.direction, dtype=float)
        self._direction_body = d / np.linalg.norm(d)
        self._offset_body = np.asarray(self.config.position, dtype=float)

    def true_distance(self, eta: ArrayLike) -> float:
        """Noise-free distance (m) from the sensor to the first face along the beam."""
        e = np.asarray(eta, dtype=float)
        R = Rzyx(e[3], e[4], e[5])
        origin = e[:3] + R @ self._offset_body
        return self.tank.ray_distance(origin, R @ self._direction_body)

    def measure(self, eta: ArrayLike) -> float | None:
        """Measured distance (m) or None when out of range (no echo)."""
        c = self.config
        d = self.true_distance(eta)
        if not math.isfinite(d):
            return None
        d += c.noise * self._noise.one()
        d = round(d / c.resolution) * c.resolution
        if d < c.min_range or d > c.max_range:
            return None
        return d
