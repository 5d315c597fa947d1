"""Turn typed segments into a trajectory tree, checking what only geometry can tell
(arc radius against the start point, wall-run room, repeat bodies that do not repeat).

Problems are returned as ``(field, reason)`` pairs; the loader turns them into issues.
"""

from __future__ import annotations

import math

import numpy as np

from rovpilot.mission import model
from rovpilot.mission.limits import MAX_BUILT_LEAVES, MAX_DURATION_S, MAX_SPANS, MAX_WALL_LEVELS
from rovpilot.mission.profile import TrapezoidProfile
from rovpilot.mission.trajectory import (
    ArcMove,
    Hold,
    Move,
    Node,
    Pose,
    RepeatNode,
    Sequence,
    Trajectory,
    WallPasses,
    YawTurn,
)
from rovpilot.typedefs import FloatArray
from rovpilot.world import Tank

Problem = tuple[str, str]
ARC_ACCEL_MAX = 2.0  # m/s^2, the largest accel a segment may set
ARC_YAW_RATE_MAX = 90.0  # deg/s, the largest yaw_rate a segment may set
_TOL = 1e-6


class _TooComplexError(Exception):
    """Building would construct more than ``MAX_BUILT_LEAVES`` segments."""


def _hours(seconds: float) -> str:
    return f"{seconds / 3600.0:.4g} h" if math.isfinite(seconds) else "forever"


def ssa(angle: float) -> float:
    """Smallest signed angle (rad) in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class _Builder:
    def __init__(self, tank: Tank, size: tuple[float, float, float]) -> None:
        self.tank, self.size = tank, size
        self.problems: list[Problem] = []
        self.quiet = 0  # > 0 while re-compiling a repeat body (problems already reported)
        self.built = 0  # segments built so far (repeat bodies count each time)

    def problem(self, field: str, reason: str) -> None:
        if not self.quiet and (field, reason) not in self.problems:
            self.problems.append((field, reason))

    # ------------------------------------------------------------------ helpers
    def align(self, nodes: list[Node], pose: Pose, yaw: float, field: str, rate: float,
              accel: float) -> Pose:
        """Turn in place (the short way) to ``yaw`` if needed; returns the new pose."""
        delta = ssa(yaw - pose[3])
        if abs(delta) < 1e-9:
            return pose
        turn = YawTurn(field, "align", "", pose, delta, rate, accel)
        nodes.append(turn)
        return turn.end

    def heading_yaw(self, heading: model.Heading, pose: Pose, path_yaw: float | None) -> float:
        if heading.mode == "fixed":
            return heading.yaw
        if heading.mode == "path" and path_yaw is not None:
            return path_yaw
        return pose[3]

    # ------------------------------------------------------------------ segments
    def segments(self, segments: tuple[model.Segment, ...], pose: Pose) -> list[Node]:
        nodes: list[Node] = []
        for segment in segments:
            self.built += 1
            if self.built > MAX_BUILT_LEAVES:
                raise _TooComplexError(segment.field)
            first = len(nodes)
            pose = getattr(self, f"_{segment.kind}")(segment, pose, nodes)
            self.check_size(segment.field, nodes[first:])
        return nodes

    def check_size(self, field: str, nodes: list[Node]) -> None:
        """A segment must last at most ``MAX_DURATION_S`` and expand to at most
        ``MAX_SPANS`` primitive motions (computed, never expanded)."""
        duration = sum(node.duration for node in nodes)
        spans = sum(node.span_count for node in nodes)
        if not duration <= MAX_DURATION_S:
            self.problem(field, f"lasts {_hours(duration)}: longer than the "
                         f"{_hours(MAX_DURATION_S)} a mission may last")
        elif spans > MAX_SPANS:
            self.problem(field, f"expands to {spans:.3g} motions: more than the "
                         f"{MAX_SPANS:.0e} a mission may have")

    def _line(self, seg: model.Line, pose: Pose, nodes: list[Node]) -> Pose:
        if seg.to is not None:
            tx, ty = seg.to
        else:
            assert seg.length is not None and seg.direction is not None
            tx = pose[0] + seg.length * math.cos(seg.direction)
            ty = pose[1] + seg.length * math.sin(seg.direction)
        tz = pose[2] if seg.depth is None else seg.depth
        dx, dy = tx - pose[0], ty - pose[1]
        if math.hypot(dx, dy, tz - pose[2]) < _TOL:
            self.problem(seg.field, f"zero-length line: it ends where it starts "
                         f"({pose[0]:g}, {pose[1]:g}, {pose[2]:g})")
            return pose
        path_yaw = math.atan2(dy, dx) if math.hypot(dx, dy) > _TOL else None
        yaw = self.heading_yaw(seg.heading, pose, path_yaw)
        pose = self.align(nodes, pose, yaw, seg.field, seg.yaw_rate, seg.yaw_accel)
        move = Move(seg.field, "line", seg.label, pose, (tx, ty, tz, pose[3]), seg.speed,
                    seg.accel)
        nodes.append(move)
        return move.end

    def _arc(self, seg: model.Arc, pose: Pose, nodes: list[Node]) -> Pose:
        cx, cy = seg.centre
        radius = math.hypot(pose[0] - cx, pose[1] - cy)
        if radius < 1e-3:
            self.problem(f"{seg.field}.centre", f"the arc starts at its centre ({cx:g}, {cy:g})"
                         ": the radius is zero")
            return pose
        if seg.radius is not None and abs(seg.radius - radius) > 0.01:
            self.problem(f"{seg.field}.radius", f"radius {seg.radius:g} m does not match the "
                         f"distance {radius:.3f} m from the arc's start point ({pose[0]:g}, "
                         f"{pose[1]:g}) to its centre ({cx:g}, {cy:g})")
            return pose
        sweep = seg.angle if seg.clockwise else -seg.angle
        dz = 0.0 if seg.depth is None else seg.depth - pose[2]
        if math.hypot(radius * seg.angle, dz) < _TOL:
            self.problem(seg.field, f"zero-length arc: {math.degrees(seg.angle):g} deg at "
                         f"radius {radius:g} m ends where it starts")
            return pose
        if not self.arc_flyable(seg, radius, dz):
            return pose
        theta0 = math.atan2(pose[1] - cy, pose[0] - cx)
        tangent = theta0 + (0.5 * math.pi if sweep > 0 else -0.5 * math.pi)
        yaw = self.heading_yaw(seg.heading, pose, tangent)
        pose = self.align(nodes, pose, yaw, seg.field, seg.yaw_rate, seg.yaw_accel)
        arc = ArcMove(seg.field, seg.label, pose, seg.centre, sweep, dz,
                      seg.heading.mode == "path", seg.speed, seg.accel)
        nodes.append(arc)
        return arc.end

    def arc_flyable(self, seg: model.Arc, radius: float, dz: float) -> bool:
        """At the profile's peak speed, the arc's centripetal acceleration and (when the
        heading follows the path) its yaw rate within the largest any segment may ask for
        (ARC_ACCEL_MAX m/s^2, ARC_YAW_RATE_MAX deg/s: the schema's accel and yaw_rate caps)."""
        length = math.hypot(radius * seg.angle, dz)
        peak = TrapezoidProfile.plan(length, seg.speed, seg.accel).peak
        horizontal = peak * radius * seg.angle / length
        centripetal = horizontal * horizontal / radius
        yaw_rate = math.degrees(horizontal / radius)
        if centripetal > ARC_ACCEL_MAX:
            self.problem(f"{seg.field}.speed", f"an arc of radius {radius:.3g} m at "
                         f"{horizontal:.3g} m/s needs {centripetal:.3g} m/s^2 towards its "
                         f"centre, more than {ARC_ACCEL_MAX:g} m/s^2 (slow down to at most "
                         f"{math.sqrt(ARC_ACCEL_MAX * radius):.3g} m/s or widen the arc)")
            return False
        if seg.heading.mode == "path" and yaw_rate > ARC_YAW_RATE_MAX:
            self.problem(f"{seg.field}.speed", f"an arc of radius {radius:.3g} m at "
                         f"{horizontal:.3g} m/s turns at {yaw_rate:.4g} deg/s, more than "
                         f"{ARC_YAW_RATE_MAX:g} deg/s (slow down, widen the arc or fix the "
                         "heading)")
            return False
        return True

    def _turn(self, seg: model.Turn, pose: Pose, nodes: list[Node]) -> Pose:
        if seg.by is not None:
            delta = seg.by
        else:
            assert seg.heading is not None
            if seg.direction == "cw":
                delta = (seg.heading - pose[3]) % (2.0 * math.pi)
            elif seg.direction == "ccw":
                delta = -((pose[3] - seg.heading) % (2.0 * math.pi))
            else:
                delta = ssa(seg.heading - pose[3])
        if abs(delta) < 1e-9:
            self.problem(seg.field, f"zero turn: the yaw is already "
                         f"{math.degrees(pose[3]) % 360.0:g} deg")
            return pose
        turn = YawTurn(seg.field, "turn", seg.label, pose, delta, seg.yaw_rate, seg.yaw_accel)
        nodes.append(turn)
        return turn.end

    def _hold(self, seg: model.Hold, pose: Pose, nodes: list[Node]) -> Pose:
        nodes.append(Hold(seg.field, seg.label, pose, seg.duration))
        return pose

    def _depth(self, seg: model.DepthChange, pose: Pose, nodes: list[Node]) -> Pose:
        z = seg.depth if seg.depth is not None else pose[2] + float(seg.by or 0.0)
        if abs(z - pose[2]) < _TOL:
            self.problem(seg.field, f"zero-length depth change: the depth is already {z:g} m")
            return pose
        move = Move(seg.field, "depth", seg.label, pose, (pose[0], pose[1], z, pose[3]),
                    seg.speed, seg.accel)
        nodes.append(move)
        return move.end

    def _wall_run(self, seg: model.WallRun, pose: Pose, nodes: list[Node]) -> Pose:
        tank, (length, width, height) = self.tank, self.size
        axis = 0 if seg.wall in ("y_min", "y_max") else 1
        extent = (tank.length, tank.width)[axis]
        across = {"y_min": seg.standoff, "y_max": tank.width - seg.standoff,
                  "x_min": seg.standoff, "x_max": tank.length - seg.standoff}[seg.wall]
        ok = True
        if seg.standoff < 0.5 * width - 1e-9:
            self.problem(f"{seg.field}.standoff", f"stand-off {seg.standoff:g} m is less than "
                         f"the vehicle's half-width {0.5 * width:g} m: it would touch the wall")
            ok = False
        other = (tank.width, tank.length)[axis]
        if seg.standoff > other - 0.5 * width:
            self.problem(f"{seg.field}.standoff", f"stand-off {seg.standoff:g} m puts the "
                         f"vehicle past the opposite wall ({other:g} m away)")
            ok = False
        margin = 0.5 * length
        room = extent - 2.0 * margin
        if seg.pass_length > room + 1e-9:
            self.problem(f"{seg.field}.pass_length", f"no room for the passes: {seg.pass_length:g}"
                         f" m passes need {seg.pass_length + 2 * margin:g} m of wall with the "
                         f"vehicle's half-length {margin:g} m at each end; the wall is "
                         f"{extent:g} m (passes of at most {room:.2f} m fit)")
            return pose
        a0 = 0.5 * (extent - seg.pass_length) if seg.start is None else seg.start
        sense = 1.0 if a0 <= 0.5 * extent else -1.0
        a1 = a0 + sense * seg.pass_length
        if min(a0, a1) < margin - 1e-9 or max(a0, a1) > extent - margin + 1e-9:
            self.problem(f"{seg.field}.start", f"no room for the passes: from {a0:g} m a "
                         f"{seg.pass_length:g} m pass reaches {a1:g} m, but the vehicle needs "
                         f"{margin:g} m to each end wall (usable {margin:g}..{extent - margin:g}"
                         " m)")
            ok = False
        levels = self.wall_levels(seg, 0.5 * height)
        if levels is None or not ok:
            return pose
        if seg.heading is not None:
            yaw = seg.heading
        else:  # along the first pass
            yaw = math.atan2(sense if axis == 1 else 0.0, sense if axis == 0 else 0.0)
        lead: list[Node] = []
        start = pose
        pose = self.align(lead, pose, pose[3] + ssa(yaw - pose[3]), seg.field, seg.yaw_rate,
                          seg.yaw_accel)
        yaw = pose[3]
        first = (a0, across) if axis == 0 else (across, a0)
        if math.dist(pose[:3], (*first, levels[0])) > _TOL:
            transit = Move(seg.field, "transit", seg.label, pose, (*first, levels[0], yaw),
                           seg.speed, seg.accel)
            lead.append(transit)
        lead_time = sum(node.duration for node in lead)
        probe = WallPasses(seg.field, seg.label, axis, across, a0, a1, levels, 1, yaw,
                           seg.speed, seg.step_speed, seg.accel)
        if seg.passes is not None:
            passes = seg.passes
        else:
            available = float(seg.duration or 0.0) - lead_time
            passes = max(1, math.floor((available + probe.t_step) / probe.t_cycle + 1e-9))
        passes_node = WallPasses(seg.field, seg.label, axis, across, a0, a1, levels, passes,
                                 yaw, seg.speed, seg.step_speed, seg.accel)
        nodes.append(Sequence([*lead, passes_node], start))
        return passes_node.end

    def wall_levels(self, seg: model.WallRun, half_height: float) -> list[float] | None:
        """Depths of the passes, from depth_start stepping by depth_step within bounds."""
        shallowest = half_height
        deepest = self.tank.depth - half_height
        low = seg.depth_min if seg.depth_min is not None else min(seg.depth_start, shallowest)
        high = seg.depth_max if seg.depth_max is not None else deepest
        bad = False
        for name, value in (("depth_min", seg.depth_min), ("depth_max", seg.depth_max),
                            ("depth_start", seg.depth_start)):
            if value is not None and not (shallowest - 1e-9 <= value <= deepest + 1e-9):
                self.problem(f"{seg.field}.{name}", f"{value:g} m leaves no room for the "
                             f"vehicle (half-height {half_height:g} m): pass depths must be "
                             f"within {shallowest:g}..{deepest:g} m in this {self.tank.depth:g}"
                             " m deep tank")
                bad = True
        if bad:
            return None
        if low > high:
            self.problem(f"{seg.field}.depth_min", f"depth_min {low:g} m is deeper than "
                         f"depth_max {high:g} m")
            return None
        if not (low - 1e-9 <= seg.depth_start <= high + 1e-9):
            self.problem(f"{seg.field}.depth_start", f"{seg.depth_start:g} m is outside "
                         f"depth_min..depth_max ({low:g}..{high:g} m)")
            return None
        step = seg.depth_step
        if abs(step) < 1e-9:
            return [seg.depth_start]
        bound = high if step > 0 else low
        count = math.floor((bound - seg.depth_start) / step + 1e-9) + 1
        if count > MAX_WALL_LEVELS:
            self.problem(f"{seg.field}.depth_step", f"a depth step of {step:g} m gives "
                         f"{count} depth levels within {low:g}..{high:g} m; at most "
                         f"{MAX_WALL_LEVELS} (use a larger step)")
            return None
        if count < 2:
            self.problem(f"{seg.field}.depth_step", f"no room for a depth step of {step:g} m "
                         f"from {seg.depth_start:g} m within {low:g}..{high:g} m")
            return None
        return [seg.depth_start + i * step for i in range(count)]

    def _repeat(self, seg: model.Repeat, pose: Pose, nodes: list[Node]) -> Pose:
        first = Sequence(self.segments(seg.body, pose), pose)
        if seg.count == 1:
            nodes.append(first)
            return first.end
        self.quiet += 1
        try:
            rest = Sequence(self.segments(seg.body, first.end), first.end)
            step = tuple(b - a for a, b in zip(first.end, rest.end, strict=True))
            if seg.count > 2:
                again = Sequence(self.segments(seg.body, rest.end), rest.end)
                if not _same_shifted(rest, again, step):  # type: ignore[arg-type]
                    self.quiet -= 1
                    self.problem(seg.field, "the body does not repeat as a shifted copy of "
                                 "itself (its third pass differs from its second by more "
                                 "than its displacement); write the iterations out")
                    self.quiet += 1
        finally:
            self.quiet -= 1
        node = RepeatNode(first, rest, seg.count, step)  # type: ignore[arg-type]
        nodes.append(node)
        return node.end


def _same_shifted(a: Sequence, b: Sequence, step: Pose, tol: float = 1e-6) -> bool:
    if len(a.children) != len(b.children) or abs(a.duration - b.duration) > tol:
        return False
    for x, y in zip(a.children, b.children, strict=True):
        expected = tuple(p + d for p, d in zip(x.start, step, strict=True))
        if abs(x.duration - y.duration) > tol or max(
                abs(e - q) for e, q in zip(expected, y.start, strict=True)) > tol:
            return False
    return True


def build_trajectory(start: FloatArray, segments: tuple[model.Segment, ...], tank: Tank,
                     size: tuple[float, float, float]) -> tuple[Trajectory, list[Problem]]:
    """The trajectory of ``segments`` from ``start`` (eta, NED m/rad) in ``tank`` for a
    vehicle of ``size`` (L, W, H m), and the problems found while building it."""
    builder = _Builder(tank, size)
    eta = np.asarray(start, dtype=float)
    pose: Pose = (float(eta[0]), float(eta[1]), float(eta[2]), float(eta[5]))
    try:
        root = Sequence(builder.segments(segments, pose), pose)
    except _TooComplexError as exc:
        builder.quiet = 0
        builder.problem(str(exc), f"too complex to check: building the mission takes more "
                        f"than {MAX_BUILT_LEAVES} segments (nested repeats build their body "
                        "up to three times per level); flatten the nesting")
        return Trajectory(Sequence([], pose)), builder.problems
    if not builder.problems:  # each segment within bounds: the sum may still not be
        builder.check_size("segment", [root])
    return Trajectory(root), builder.problems
