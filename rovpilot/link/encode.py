"""Sensor telemetry as ArduSub sends it: MAVLink messages built from the sensor models'
readings, in ArduSub's units (rad, mG, mrad/s, hPa, cdegC, cm, ms/us of boot time).

firmware_sim streams these messages to the companion, and the in-process simulator builds
the same messages and hands them to the same decoder (``rovpilot.link.decode``), so both
paths turn sensor readings into navigator input through one chain.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from rovpilot.sensors import AttitudeEstimate, ImuSample, PressureSample

INT16_MAX = 32767
UINT16_MAX = 65535
MAV_DISTANCE_SENSOR_ULTRASOUND = 1

#: MAV_SENSOR_ORIENTATION values of the six body axes and their beam (body FRD).
ORIENTATION_BEAMS: dict[int, tuple[float, float, float]] = {
    0: (1.0, 0.0, 0.0),  # ROTATION_NONE: forward
    2: (0.0, 1.0, 0.0),  # YAW_90: starboard
    4: (-1.0, 0.0, 0.0),  # YAW_180: aft
    6: (0.0, -1.0, 0.0),  # YAW_270: port
    24: (0.0, 0.0, -1.0),  # PITCH_90: up
    25: (0.0, 0.0, 1.0),  # PITCH_270: down
}


def sensor_orientation(direction: Sequence[float]) -> int:
    """MAV_SENSOR_ORIENTATION of the dominant axis of a body-frame direction."""
    axis = max(range(3), key=lambda i: abs(float(direction[i])))
    positive = float(direction[axis]) > 0.0
    return [(0, 4), (2, 6), (25, 24)][axis][0 if positive else 1]


def int16(value: float) -> int:
    """Round and saturate to the int16 range of MAVLink's IMU fields."""
    return int(max(-INT16_MAX - 1, min(INT16_MAX, round(value))))


def boot_ms(t: float) -> int:
    """Boot time (s) as MAVLink's uint32 ``time_boot_ms``."""
    return round(t * 1000.0) & 0xFFFFFFFF


def boot_us(t: float) -> int:
    """Boot time (s) as a 64-bit ``time_usec``."""
    return round(t * 1e6)


def attitude(t: float, a: AttitudeEstimate) -> mavlink.MAVLink_attitude_message:
    """ATTITUDE at boot time ``t`` (s)."""
    return mavlink.MAVLink_attitude_message(boot_ms(t), a.roll, a.pitch, a.yaw, a.rollspeed,
                                            a.pitchspeed, a.yawspeed)


def _imu_fields(s: ImuSample) -> list[int]:
    acc, gyro = s.accel_mg.tolist(), s.gyro_mrad.tolist()  # Python floats round faster
    return [int16(acc[0]), int16(acc[1]), int16(acc[2]),
            int16(gyro[0]), int16(gyro[1]), int16(gyro[2]), 0, 0, 0]


def raw_imu(t: float, s: ImuSample) -> mavlink.MAVLink_raw_imu_message:
    """RAW_IMU at boot time ``t`` (s): ArduPilot sends scaled mG and mrad/s in it."""
    return mavlink.MAVLink_raw_imu_message(boot_us(t), *_imu_fields(s), 0, 3000)


def scaled_imu2(t: float, s: ImuSample) -> mavlink.MAVLink_scaled_imu2_message:
    """SCALED_IMU2 at boot time ``t`` (s)."""
    return mavlink.MAVLink_scaled_imu2_message(boot_ms(t), *_imu_fields(s), 3000)


def scaled_pressure2(t: float, p: PressureSample) -> mavlink.MAVLink_scaled_pressure2_message:
    """SCALED_PRESSURE2 (the external depth sensor) at boot time ``t`` (s)."""
    return mavlink.MAVLink_scaled_pressure2_message(boot_ms(t), p.press_abs_hpa, 0.0,
                                                    p.temperature_cdeg, 0)


def distance_sensor(t: float, distance: float | None, min_range: float, max_range: float,
                    orientation: int, sensor_id: int = 0, beam_width: float = 0.0
                    ) -> mavlink.MAVLink_distance_sensor_message:
    """DISTANCE_SENSOR at boot time ``t`` (s): ``distance`` (m) or None for no echo, which
    ArduPilot reports as max + 1 cm with signal quality 1; ``beam_width`` (rad, full
    cone angle; 0: unknown) goes in horizontal_fov and vertical_fov (MAVLink 2)."""
    max_cm = round(max_range * 100)
    ok = distance is not None and math.isfinite(distance)
    current = round(distance * 100) if ok else max_cm + 1  # type: ignore[operator]
    return mavlink.MAVLink_distance_sensor_message(
        boot_ms(t), round(min_range * 100), max_cm, min(current, UINT16_MAX),
        MAV_DISTANCE_SENSOR_ULTRASOUND, sensor_id, orientation, 255, beam_width,
        beam_width, [0.0] * 4,
        100 if ok else 1)


def local_position_ned(t: float, position: Sequence[float], velocity: Sequence[float]
                       ) -> mavlink.MAVLink_local_position_ned_message:
    """LOCAL_POSITION_NED (m, m/s) at boot time ``t`` (s)."""
    return mavlink.MAVLink_local_position_ned_message(
        boot_ms(t), float(position[0]), float(position[1]), float(position[2]),
        float(velocity[0]), float(velocity[1]), float(velocity[2]))
