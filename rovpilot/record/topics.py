"""Topic names of the recording contract (docs/logging.md) and the type each one carries."""

from __future__ import annotations

from rovpilot.record import messages as m

TELEMETRY_ATTITUDE = "/telemetry/attitude"
TELEMETRY_IMU = "/telemetry/imu"
TELEMETRY_DEPTH = "/telemetry/depth"
TELEMETRY_POSITION = "/telemetry/position"
TELEMETRY_RANGE = "/telemetry/range"
TELEMETRY_POWER = "/telemetry/power"
ESTIMATE = "/estimate/state"
REFERENCE = "/reference/state"
ERROR = "/control/error"
CONTROL_INTERNAL = "/control/internal"
WRENCH = "/control/wrench"
THRUSTER_COMMAND = "/thrusters/command"
THRUSTER_OUTPUT = "/thrusters/output"
TRUTH = "/sim/truth"
VEHICLE_POSE = "/vehicle/pose"
REFERENCE_PATH = "/reference/path"
TF = "/tf"
LOG = "/log"
TIMING = "/timing"
MISSION = "/mission"
MISSION_SEGMENTS = "/mission/segments"
EVENTS = "/events"

#: The type every contract topic carries.
TOPIC_TYPES: tuple[tuple[str, type[m.Message]], ...] = (
    (TELEMETRY_ATTITUDE, m.Attitude),
    (TELEMETRY_IMU, m.Imu),
    (TELEMETRY_DEPTH, m.Depth),
    (TELEMETRY_POSITION, m.Position),
    (TELEMETRY_RANGE, m.Range),
    (TELEMETRY_POWER, m.Power),
    (ESTIMATE, m.State),
    (REFERENCE, m.Reference),
    (ERROR, m.Error),
    (CONTROL_INTERNAL, m.ControllerState),
    (WRENCH, m.Wrench),
    (THRUSTER_COMMAND, m.Thrusters),
    (THRUSTER_OUTPUT, m.Thrusters),
    (TRUTH, m.State),
    (VEHICLE_POSE, m.PoseInFrame),
    (REFERENCE_PATH, m.PosesInFrame),
    (TF, m.FrameTransform),
    (LOG, m.Log),
    (TIMING, m.LoopTiming),
    (MISSION, m.Mission),
    (MISSION_SEGMENTS, m.MissionSegments),
    (EVENTS, m.Event),
)
