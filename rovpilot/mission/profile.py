"""Trapezoidal speed profile along a path: accelerate at ``accel`` to ``speed``, cruise,
decelerate to rest. Starts and ends at rest; position and velocity are continuous, the
acceleration is bounded by ``accel``. Works for any 1-D coordinate (m or rad)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class TrapezoidProfile:
    """Rest-to-rest motion over ``distance`` (>= 0) with peak rate ``peak`` (<= ``speed``).

    ``t_accel``: duration of each ramp (s); ``t_cruise``: time at ``peak`` (s).
    """

    distance: float
    speed: float
    accel: float
    peak: float
    t_accel: float
    t_cruise: float

    @classmethod
    def plan(cls, distance: float, speed: float, accel: float) -> TrapezoidProfile:
        """The fastest rest-to-rest profile over ``distance`` within ``speed`` and ``accel``
        (a triangle when the distance is too short to reach ``speed``)."""
        if distance < 0.0 or speed <= 0.0 or accel <= 0.0:
            raise ValueError("need distance >= 0, speed > 0, accel > 0")
        if distance == 0.0:
            return cls(0.0, speed, accel, 0.0, 0.0, 0.0)
        if distance * accel >= speed * speed:
            t_accel = speed / accel
            return cls(distance, speed, accel, speed, t_accel, distance / speed - t_accel)
        peak = math.sqrt(distance * accel)
        return cls(distance, speed, accel, peak, peak / accel, 0.0)

    @property
    def duration(self) -> float:
        """Total time (s)."""
        return 2.0 * self.t_accel + self.t_cruise

    @property
    def cruise(self) -> tuple[float, float]:
        """(start, end) of the cruise part, relative to the profile start (s); empty
        (start == end) for a triangular profile."""
        return (self.t_accel, self.t_accel + self.t_cruise)

    def at(self, tau: float) -> tuple[float, float, float]:
        """(s, ds/dt, d2s/dt2) at time ``tau`` (s) from the start; clamped outside."""
        a, ta, tc = self.accel, self.t_accel, self.t_cruise
        if tau <= 0.0:
            return (0.0, 0.0, 0.0)
        if tau < ta:
            return (0.5 * a * tau * tau, a * tau, a)
        if tau < ta + tc:
            return (0.5 * self.peak * ta + self.peak * (tau - ta), self.peak, 0.0)
        rest = 2.0 * ta + tc - tau
        if rest <= 0.0:
            return (self.distance, 0.0, 0.0)
        return (self.distance - 0.5 * a * rest * rest, a * rest, -a)
