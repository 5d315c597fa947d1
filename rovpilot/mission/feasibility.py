"""Feasibility from the vehicle model: does any segment ask for a steady speed along a body
axis that the vehicle cannot hold (``rovpilot.vehicle.performance.max_steady_speed``)?

Each leaf's peak body velocity is split into body x (surge), y (sway) and z (heave, + =
down) components, forward and backward, and each component is checked against that axis'
limit in that direction. Combined loading of several axes at once is not checked.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from rovpilot.mission.trajectory import Trajectory

if TYPE_CHECKING:
    from rovpilot.vehicle.params import VehicleParams

AXIS_NAMES = {"x": "surge", "y": "sway", "z": "heave"}
_DIRECTION_WORDS = {("x", "+"): "forward", ("x", "-"): "backward", ("y", "+"): "to starboard",
                    ("y", "-"): "to port", ("z", "+"): "down", ("z", "-"): "up"}
_SPEED_FIELDS = {"step": "step_speed"}


@dataclass(frozen=True)
class Finding:
    """A segment asks for ``speed`` (m/s) along body ``axis`` in ``direction`` ("+"/"-")
    above the vehicle's steady ``limit`` (m/s), set by ``limited_by``."""

    field: str
    kind: str
    axis: str
    direction: str
    speed: float
    limit: float
    limited_by: str
    vehicle: str

    @property
    def reason(self) -> str:
        words = _DIRECTION_WORDS[(self.axis, self.direction)]
        return (f"{self.kind} at {self.speed:.2f} m/s loads body {self.axis} "
                f"({AXIS_NAMES[self.axis]}, {words}) beyond {self.vehicle}'s maximum steady "
                f"speed {self.limit:.3f} m/s on that axis (limited by {self.limited_by})")


def performance_module() -> Any | None:
    """``rovpilot.vehicle.performance`` if it is installed, else None."""
    try:
        from rovpilot.vehicle import performance
    except ModuleNotFoundError as exc:
        if exc.name == "rovpilot.vehicle.performance":
            return None
        raise
    return performance


def speed_limits(params: VehicleParams) -> dict[tuple[str, str], Any]:
    """``SpeedLimit`` per (axis, direction) for x, y, z and "+", "-"."""
    performance = performance_module()
    if performance is None:
        return {}
    limits = {}
    for axis in ("x", "y", "z"):
        for direction in ("+", "-"):
            try:
                limit = performance.max_steady_speed(params, axis, direction=direction)
            except TypeError:  # a version without directions: the slower of the two
                limit = performance.max_steady_speed(params, axis)
            limits[(axis, direction)] = limit
    return limits


def check_feasibility(trajectory: Trajectory, params: VehicleParams,
                      limits: dict[tuple[str, str], Any] | None = None) -> list[Finding]:
    """Every (segment, axis, direction) asking for more than the steady limit; the largest
    demand per (segment field, axis, direction)."""
    limits = speed_limits(params) if limits is None else limits
    worst: dict[tuple[str, str, str], Finding] = {}
    for leaf, off in trajectory.representatives():
        peaks = leaf.peak_body_velocity(off)
        field = f"{leaf.field}.{_SPEED_FIELDS.get(leaf.kind, 'speed')}"
        for axis, (forward, backward) in zip("xyz", peaks, strict=True):
            for direction, speed in (("+", forward), ("-", backward)):
                limit = limits.get((axis, direction))
                if limit is None or speed <= limit.speed_mps + 1e-9:
                    continue
                key = (field, axis, direction)
                if key not in worst or worst[key].speed < speed:
                    worst[key] = Finding(field, leaf.kind, axis, direction, speed,
                                         float(limit.speed_mps), str(limit.limited_by),
                                         params.name)
    return list(worst.values())


def describe_limits(limits: dict[tuple[str, str], Any]) -> Iterable[str]:
    """One line per axis and direction, e.g. ``z down: 0.673 m/s (current)``."""
    for (axis, direction), limit in sorted(limits.items()):
        words = _DIRECTION_WORDS[(axis, direction)]
        yield (f"{axis} ({AXIS_NAMES[axis]}) {words}: {limit.speed_mps:.3f} m/s "
               f"(limited by {limit.limited_by})")
