"""Physical constants, each defined once.

``GRAVITY`` is the local gravitational acceleration the simulated world has: the plant's
weight (``VehicleParams.gravity`` default), the simulated IMU's specific force, the
pressure sensor and the navigator's gravity compensation all use it, so a vehicle at rest
estimates zero acceleration. ``STANDARD_GRAVITY`` is g_n, the *unit* "1 g" of
accelerometer counts and MAVLink's milli-g fields; it converts units and is not physics.
"""

from __future__ import annotations

GRAVITY = 9.81  # m/s^2, local gravity of the simulated world (Fossen's value)
STANDARD_GRAVITY = 9.80665  # m/s^2, g_n (ISO 80000-3), the unit of "g" readings
