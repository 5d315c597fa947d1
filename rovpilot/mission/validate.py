"""Geometric checks of a built trajectory against the tank: the vehicle's box (centred on
the reference point, rotated by the reference yaw; roll and pitch are zero) must stay inside
the tank at every representative pose."""

from __future__ import annotations

import math

from rovpilot.mission.limits import MAX_CHECKED_POSES
from rovpilot.mission.trajectory import Pose, Trajectory
from rovpilot.world import Tank

_FACES = ("wall x = 0", "wall x = {length:g}", "wall y = 0", "wall y = {width:g}",
          "the surface", "the floor (z = {depth:g})")


def half_extents(size: tuple[float, float, float], yaw: float) -> tuple[float, float, float]:
    """Half-extents (m) along NED x, y, z of a box (L, W, H) yawed by ``yaw`` (rad)."""
    length, width, height = size
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return (0.5 * (length * c + width * s), 0.5 * (length * s + width * c), 0.5 * height)


def pose_problem(pose: Pose, tank: Tank, size: tuple[float, float, float],
                 vehicle: str) -> tuple[float, str] | None:
    """(worst shortfall in m, reason) if the vehicle at ``pose`` pokes out of the tank."""
    x, y, z, yaw = pose
    hx, hy, hz = half_extents(size, yaw)
    centre = (x, tank.length - x, y, tank.width - y, z, tank.depth - z)
    need = (hx, hx, hy, hy, hz, hz)
    shortfalls = [n - c for c, n in zip(centre, need, strict=True)]
    worst = max(range(6), key=lambda i: shortfalls[i])
    if shortfalls[worst] <= 1e-9:
        return None
    face = _FACES[worst].format(length=tank.length, width=tank.width, depth=tank.depth)
    where = f"({x:.2f}, {y:.2f}, {z:.2f})"
    if centre[worst] < 0.0:
        reason = (f"path leaves the {tank.name} at {where}: {-centre[worst]:.2f} m beyond "
                  f"{face}")
    else:
        reason = (f"path comes {centre[worst]:.2f} m from {face} at {where}, closer than "
                  f"{vehicle}'s half-size {need[worst]:.2f} m towards it "
                  f"({size[0]:g} x {size[1]:g} x {size[2]:g} m at yaw "
                  f"{math.degrees(yaw) % 360.0:.0f} deg)")
    return shortfalls[worst], reason


def check_geometry(trajectory: Trajectory, tank: Tank, size: tuple[float, float, float],
                   vehicle: str) -> list[tuple[str, str]]:
    """(field, reason) for the start pose and every segment that leaves the tank or comes
    closer to a wall, the floor or the surface than the vehicle's half-size; one (the
    worst) per field."""
    problems: dict[str, tuple[float, str]] = {}
    start = pose_problem(trajectory.start, tank, size, vehicle)
    if start is not None:
        return [("start.position", start[1].replace("path leaves", "start is outside")
                 .replace("path comes", "start is"))]
    checked = 0
    for leaf, off in trajectory.representatives():
        for pose in leaf.poses(off):
            checked += 1
            if checked > MAX_CHECKED_POSES:
                return [(leaf.field, f"too complex to check: more than {MAX_CHECKED_POSES} "
                         "poses against the tank (nested repeats of arcs and turns); "
                         "flatten the nesting")]
            found = pose_problem(pose, tank, size, vehicle)
            if found is not None and (leaf.field not in problems
                                      or problems[leaf.field][0] < found[0]):
                problems[leaf.field] = found
    return [(field, reason) for field, (_, reason) in problems.items()]
