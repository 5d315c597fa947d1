"""A two-state (position, velocity) Kalman filter along one NED axis, driven by a measured
acceleration. Scalar arithmetic only: cheap enough for every control period."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class AxisFilter:
    """Kalman filter of ``[p, v]`` on one axis (m, m/s).

    Model: p' = v, v' = a_meas + w with w white noise of density ``accel_noise``
    (m/s^2/sqrt(Hz)); ``velocity_decay`` (1/s) pulls v toward 0 between measurements so a
    biased accelerometer cannot run the velocity away (a vehicle in water stops when it
    stops pushing: drag acts like this).
    """

    accel_noise: float
    velocity_decay: float = 0.0
    p: float = 0.0
    v: float = 0.0
    P00: float = 1.0
    P01: float = 0.0
    P11: float = 1.0

    def reset(self, p: float, v: float = 0.0, var_p: float = 1e-4, var_v: float = 1e-4) -> None:
        """Restart at position ``p`` (m) and velocity ``v`` (m/s) with the given variances."""
        self.p, self.v = p, v
        self.P00, self.P01, self.P11 = var_p, 0.0, var_v

    def predict(self, dt: float, accel: float) -> None:
        """Propagate ``dt`` seconds with measured acceleration ``accel`` (m/s^2)."""
        if dt <= 0.0:
            return
        k = math.exp(-self.velocity_decay * dt)
        self.p += self.v * dt + 0.5 * accel * dt * dt
        self.v = self.v * k + accel * dt
        q = self.accel_noise * self.accel_noise
        P00, P01, P11 = self.P00, self.P01, self.P11
        # F = [[1, dt], [0, k]];  P = F P F^T + Q (discrete white-acceleration noise)
        self.P00 = P00 + 2.0 * dt * P01 + dt * dt * P11 + q * dt**3 / 3.0
        self.P01 = k * (P01 + dt * P11) + q * dt * dt / 2.0
        self.P11 = k * k * P11 + q * dt

    def update_position(self, z: float, var: float) -> float:
        """Fuse a position measurement ``z`` (m) of variance ``var``; returns the innovation."""
        innov = z - self.p
        s = self.P00 + var
        k0, k1 = self.P00 / s, self.P01 / s
        self.p += k0 * innov
        self.v += k1 * innov
        P00, P01, P11 = self.P00, self.P01, self.P11
        self.P00 = (1.0 - k0) * P00
        self.P01 = (1.0 - k0) * P01
        self.P11 = P11 - k1 * P01
        return innov

    def update_velocity(self, z: float, var: float) -> float:
        """Fuse a velocity measurement ``z`` (m/s) of variance ``var``; returns the innovation."""
        innov = z - self.v
        s = self.P11 + var
        k0, k1 = self.P01 / s, self.P11 / s
        self.p += k0 * innov
        self.v += k1 * innov
        P00, P01, P11 = self.P00, self.P01, self.P11
        self.P00 = P00 - k0 * P01
        self.P01 = (1.0 - k1) * P01
        self.P11 = (1.0 - k1) * P11
        return innov
