"""Reference trajectories of the paper's simulations (NED, SI, radians).

Any object with ``sample(t) -> Reference`` can drive the closed loop (mission
trajectories do too); ``Helix`` writes into a reused ``Reference`` to stay allocation-free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rovpilot.typedefs import Reference


@dataclass
class Helix:
    """eta_d = [r sin(a t), r cos(a t), b t, 0, 0, 0] (the paper's helix).

    ``radius`` r (m), ``rate`` a (rad/s), ``climb`` b (m/s, positive down in NED).
    Horizontal speed r a: 0.5 m/s with the defaults (docs/experiments.md S1).
    """

    radius: float = 10.0
    rate: float = 0.05
    climb: float = 0.05
    _out: Reference = field(default_factory=Reference, repr=False)

    def sample(self, t: float) -> Reference:
        """Reference at time t (s). The returned object is reused by the next call."""
        r, a = self.radius, self.rate
        sa, ca = math.sin(a * t), math.cos(a * t)
        out = self._out
        out.eta[0] = r * sa
        out.eta[1] = r * ca
        out.eta[2] = self.climb * t
        out.eta_dot[0] = r * a * ca
        out.eta_dot[1] = -r * a * sa
        out.eta_dot[2] = self.climb
        out.eta_ddot[0] = -r * a * a * sa
        out.eta_ddot[1] = -r * a * a * ca
        return out

    @property
    def speed(self) -> float:
        """Total reference speed (m/s)."""
        return math.hypot(self.radius * self.rate, self.climb)


@dataclass
class ConstantPose:
    """A fixed NED pose (set point): eta_d constant, zero rates. ``pose``: 6 values."""

    pose: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    _out: Reference = field(default_factory=Reference, repr=False)

    def __post_init__(self) -> None:
        if len(self.pose) != 6:
            raise ValueError(f"ConstantPose needs 6 values, got {len(self.pose)}")
        self._out.eta[:] = self.pose

    def sample(self, t: float) -> Reference:
        """The set point (the same object every call)."""
        return self._out
