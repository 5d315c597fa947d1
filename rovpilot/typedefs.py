"""Small value types passed between the layers every control period.

Frames and units: ``eta`` NED pose [x, y, z (m), phi, theta, psi (rad)]; ``nu`` body
velocity [u, v, w (m/s), p, q, r (rad/s)]; time ``t`` in seconds of vehicle time.
Arrays are float64 of shape (6,). Instances are cheap mutable holders so the hot loop can
reuse them instead of allocating.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

DOF_NAMES: tuple[str, ...] = ("x", "y", "z", "roll", "pitch", "yaw")


def _zeros6() -> FloatArray:
    return np.zeros(6)


@dataclass(slots=True)
class Reference:
    """Desired motion at one instant: eta_d (NED), its first and second time derivatives.

    ``segment`` is the index of the mission segment that produced it (-1: none).
    """

    eta: FloatArray = field(default_factory=_zeros6)
    eta_dot: FloatArray = field(default_factory=_zeros6)
    eta_ddot: FloatArray = field(default_factory=_zeros6)
    segment: int = -1


@dataclass(slots=True)
class StateEstimate:
    """Estimated (or true) vehicle state: NED pose ``eta``, body velocity ``nu``.

    ``valid`` is False when the estimator cannot vouch for the state (startup, NaN,
    diverged); consumers must then command neutral thrust.
    """

    t: float = 0.0
    eta: FloatArray = field(default_factory=_zeros6)
    nu: FloatArray = field(default_factory=_zeros6)
    valid: bool = True
