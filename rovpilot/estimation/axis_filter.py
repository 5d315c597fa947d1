"""A four-state Kalman filter along one NED axis: position, velocity, accelerometer bias
and the DVL's scale error, driven by the measured acceleration.

State ``x = [p, v, b, k]``: position (m), velocity (m/s), the accelerometer's bias
projected on this axis (m/s^2) and the DVL's relative scale error (0.005 = the DVL reads
0.5 % fast). The bias is observable through any position or velocity fix; the scale
error through a position fix (sonar, depth) while the vehicle moves, because the DVL's
velocity then disagrees with the distance covered. Plain floats, no allocation: cheap
enough for every control period.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rovpilot.typedefs import FloatArray

_N = 4


@numba.njit(cache=True)
def _predict(x: FloatArray, P: FloatArray, dt: float, accel: float, decay: float,
             q: float, qb: float, qk: float) -> None:  # pragma: no cover - compiled
    """x, P in place over ``dt`` s: F = [[1, dt, -dt^2/2, 0], [0, e, -dt, 0], I2]."""
    e = math.exp(-decay * dt)
    a = accel - x[2]
    x[0] += x[1] * dt + 0.5 * a * dt * dt
    x[1] = x[1] * e + a * dt
    f02 = -0.5 * dt * dt
    f12 = -dt
    FP = np.empty((4, 4))
    for j in range(4):
        FP[0, j] = P[0, j] + dt * P[1, j] + f02 * P[2, j]
        FP[1, j] = e * P[1, j] + f12 * P[2, j]
        FP[2, j] = P[2, j]
        FP[3, j] = P[3, j]
    for i in range(4):
        P[i, 0] = FP[i, 0] + dt * FP[i, 1] + f02 * FP[i, 2]
        P[i, 1] = e * FP[i, 1] + f12 * FP[i, 2]
        P[i, 2] = FP[i, 2]
        P[i, 3] = FP[i, 3]
    P[0, 0] += q * dt * dt * dt / 3.0
    P[0, 1] += q * dt * dt / 2.0
    P[1, 0] += q * dt * dt / 2.0
    P[1, 1] += q * dt
    P[2, 2] += qb * dt
    P[3, 3] += qk * dt


@numba.njit(cache=True)
def _update(x: FloatArray, P: FloatArray, h0: float, h1: float, h2: float, h3: float,
            innov: float, var: float) -> None:  # pragma: no cover - compiled
    """Kalman update in place with measurement row h and innovation ``innov``."""
    ph = np.empty(4)
    for i in range(4):
        ph[i] = P[i, 0] * h0 + P[i, 1] * h1 + P[i, 2] * h2 + P[i, 3] * h3
    s = h0 * ph[0] + h1 * ph[1] + h2 * ph[2] + h3 * ph[3] + var
    if not s > 0.0:
        return
    for i in range(4):
        x[i] += ph[i] / s * innov
    for i in range(4):
        gi = ph[i] / s
        for j in range(4):
            P[i, j] -= gi * ph[j]
    for i in range(4):  # keep P symmetric against rounding
        for j in range(i + 1, 4):
            m = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = m
            P[j, i] = m


class AxisFilter:
    """Kalman filter of ``[p, v, b, k]`` on one axis (see the module docstring).

    Model: p' = v, v' = a_meas - b + w (w white, density ``accel_noise`` m/s^2/sqrt(Hz)),
    b' and k' random walks of density ``bias_walk`` (m/s^2/sqrt(s)) and ``scale_walk``
    (1/sqrt(s)). ``velocity_decay`` (1/s) pulls v toward 0 between fixes (drag does this
    to a vehicle that stops pushing). A DVL velocity reads ``(1 + k) v``.
    """

    def __init__(self, accel_noise: float, velocity_decay: float = 0.0,
                 bias_walk: float = 0.0, scale_walk: float = 0.0) -> None:
        self.accel_noise = accel_noise
        self.velocity_decay = velocity_decay
        self.bias_walk = bias_walk
        self.scale_walk = scale_walk
        self.x: FloatArray = np.zeros(_N)
        self.P: FloatArray = np.diag([1.0, 1.0, 0.0, 0.0])

    p = property(lambda self: float(self.x[0]), lambda self, value: self._set(0, value),
                 doc="Position (m).")
    v = property(lambda self: float(self.x[1]), lambda self, value: self._set(1, value),
                 doc="Velocity (m/s).")
    b = property(lambda self: float(self.x[2]), lambda self, value: self._set(2, value),
                 doc="Accelerometer bias on this axis (m/s^2).")
    k = property(lambda self: float(self.x[3]), lambda self, value: self._set(3, value),
                 doc="DVL scale error (relative).")

    def _set(self, i: int, value: float) -> None:
        self.x[i] = value

    @property
    def P00(self) -> float:
        """Position variance (m^2)."""
        return float(self.P[0, 0])

    @property
    def P11(self) -> float:
        """Velocity variance ((m/s)^2)."""
        return float(self.P[1, 1])

    def reset(self, p: float, v: float = 0.0, var_p: float = 1e-4, var_v: float = 1e-4,
              var_b: float = 0.0, var_k: float = 0.0) -> None:
        """Restart at position ``p`` (m) and velocity ``v`` (m/s) with the given variances;
        bias and scale restart at 0 with variances ``var_b`` ((m/s^2)^2) and ``var_k``."""
        self.x[:] = (p, v, 0.0, 0.0)
        self.P[:] = np.diag([var_p, var_v, var_b, var_k])

    def predict(self, dt: float, accel: float) -> None:
        """Propagate ``dt`` seconds with measured acceleration ``accel`` (m/s^2)."""
        if dt <= 0.0:
            return
        _predict(self.x, self.P, dt, accel, self.velocity_decay,
                 self.accel_noise * self.accel_noise, self.bias_walk * self.bias_walk,
                 self.scale_walk * self.scale_walk)

    def update_position(self, z: float, var: float) -> float:
        """Fuse a position measurement ``z`` (m) of variance ``var``; returns the innovation."""
        innov = z - float(self.x[0])
        _update(self.x, self.P, 1.0, 0.0, 0.0, 0.0, innov, var)
        return innov

    def update_velocity(self, z: float, var: float, scaled: bool = False) -> float:
        """Fuse a velocity measurement ``z`` (m/s) of variance ``var``; ``scaled``: it is a
        DVL's, reading ``(1 + k) v``. Returns the innovation."""
        v, k = float(self.x[1]), float(self.x[3])
        if scaled:
            innov = z - (1.0 + k) * v
            _update(self.x, self.P, 0.0, 1.0 + k, 0.0, v, innov, var)
        else:
            innov = z - v
            _update(self.x, self.P, 0.0, 1.0, 0.0, 0.0, innov, var)
        return innov
