"""Messages for Foxglove's 3D panel built from NED poses.

Foxglove displays z up; our world frame is NED. ``ned_in_world`` is the fixed transform
from a z-up ``world`` frame (x east, y north, z up) to ``ned``; the vehicle frame
``base_link`` (FRD body) is then posed in ``ned``, so the 3D view shows depth downwards.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from rovpilot.record.messages import (
    FrameTransform,
    Pose,
    PoseInFrame,
    PosesInFrame,
    Quaternion,
    Time,
    Vector3,
)

WORLD_FRAME = "world"
NED_FRAME = "ned"
BODY_FRAME = "base_link"
_H = math.sqrt(0.5)


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> Quaternion:
    """Unit quaternion of the ZYX (yaw, pitch, roll) rotation body -> NED."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return Quaternion(
        x=sr * cp * cy - cr * sp * sy,
        y=cr * sp * cy + sr * cp * sy,
        z=cr * cp * sy - sr * sp * cy,
        w=cr * cp * cy + sr * sp * sy,
    )


def pose_from_eta(eta: Sequence[float]) -> Pose:
    """Pose of NED ``eta`` = [x, y, z (m), roll, pitch, yaw (rad)]."""
    return Pose(
        Vector3(float(eta[0]), float(eta[1]), float(eta[2])),
        quaternion_from_euler(float(eta[3]), float(eta[4]), float(eta[5])),
    )


def vehicle_pose(log_time_ns: int, eta: Sequence[float]) -> PoseInFrame:
    """/vehicle/pose message: the vehicle in the ``ned`` frame."""
    return PoseInFrame(Time.from_ns(log_time_ns), NED_FRAME, pose_from_eta(eta))


def body_transform(log_time_ns: int, eta: Sequence[float]) -> FrameTransform:
    """/tf message ned -> base_link."""
    pose = pose_from_eta(eta)
    return FrameTransform(
        Time.from_ns(log_time_ns), NED_FRAME, BODY_FRAME, pose.position, pose.orientation
    )


def ned_in_world(log_time_ns: int) -> FrameTransform:
    """/tf message world (z up) -> ned: a half turn about (1, 1, 0)/sqrt(2)."""
    return FrameTransform(
        Time.from_ns(log_time_ns), WORLD_FRAME, NED_FRAME, Vector3(0.0, 0.0, 0.0),
        Quaternion(_H, _H, 0.0, 0.0),
    )


def path(log_time_ns: int, etas: Sequence[Sequence[float]]) -> PosesInFrame:
    """/reference/path message: a sequence of NED poses (e.g. the mission's reference)."""
    return PosesInFrame(Time.from_ns(log_time_ns), NED_FRAME, [pose_from_eta(e) for e in etas])
