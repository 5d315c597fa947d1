"""Telemetry messages built from the simulated vehicle and the autopilot state, in
ArduSub's units: angles rad, IMU mG and mrad/s, pressure hPa, temperature cdegC, depth as
negative altitude (m / mm), speeds cm/s in GLOBAL_POSITION_INT, voltages mV, currents cA.

A message is built at most once per tick (cached) and then packed for every link.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from firmware_sim import streams as ids
from firmware_sim.autopilot import Autopilot
from firmware_sim.vehicle_sim import VehicleSim
from rovpilot.link import encode
from rovpilot.link.encode import int16 as _int16
from rovpilot.sensors import ardusub_depth
from rovpilot.vehicle.gnc import Rzyx

UINT16_MAX = 65535
INT16_MAX = 32767
# MAV_SYS_STATUS_SENSOR bits
SENSOR_GYRO = mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
SENSOR_ACCEL = mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
SENSOR_PRESSURE = mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
SENSOR_VISION_POSITION = mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION
SENSOR_MOTOR_OUTPUTS = mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
SENSOR_AHRS = mavlink.MAV_SYS_STATUS_AHRS
SENSOR_BATTERY = mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
SENSOR_PROXIMITY = mavlink.MAV_SYS_STATUS_SENSOR_PROXIMITY
#: ArduSub 4.5.0 official, as AUTOPILOT_VERSION encodes it.
FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (0 << 8) | 255
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2)


class Telemetry:
    """Builds (and caches per tick) the messages firmware_sim streams or sends on request."""

    def __init__(self, sim: VehicleSim, autopilot: Autopilot,
                 link_counters: Callable[[], tuple[int, int, int]],
                 unix_time: Callable[[], int]) -> None:
        self.sim = sim
        self.ap = autopilot
        self.link_counters = link_counters
        self.unix_time = unix_time
        self._cache: dict[int, mavlink.MAVLink_message] = {}
        self._cache_tick = -1
        self._builders: dict[int, Callable[[], mavlink.MAVLink_message]] = {
            ids.HEARTBEAT: self.heartbeat,
            ids.SYS_STATUS: self.sys_status,
            ids.SYSTEM_TIME: self.system_time,
            ids.RAW_IMU: self.raw_imu,
            ids.SCALED_IMU2: self.scaled_imu2,
            ids.SCALED_PRESSURE: self.scaled_pressure,
            ids.SCALED_PRESSURE2: self.scaled_pressure2,
            ids.ATTITUDE: self.attitude,
            ids.VFR_HUD: self.vfr_hud,
            ids.GLOBAL_POSITION_INT: self.global_position_int,
            ids.SERVO_OUTPUT_RAW: self.servo_output_raw,
            ids.RC_CHANNELS: self.rc_channels,
            ids.BATTERY_STATUS: self.battery_status,
            ids.AUTOPILOT_VERSION: self.autopilot_version,
        }
        if sim.dvl is not None:
            self._builders[ids.LOCAL_POSITION_NED] = self.local_position_ned
        if sim.rangefinder is not None:
            self._builders[ids.DISTANCE_SENSOR] = self.distance_sensor

    @property
    def streamable(self) -> frozenset[int]:
        """Message ids that can be streamed (everything but AUTOPILOT_VERSION)."""
        return frozenset(m for m in self._builders if m != ids.AUTOPILOT_VERSION)

    def available(self, msg_id: int) -> bool:
        """True when ``msg_id`` can be built (for MAV_CMD_REQUEST_MESSAGE)."""
        return msg_id in self._builders

    def all(self, msg_id: int) -> list[mavlink.MAVLink_message]:
        """Every message ``msg_id`` stands for this tick: one per rangefinder for
        DISTANCE_SENSOR (ids 0, 1, ...), else just ``get(msg_id)``."""
        if msg_id == ids.DISTANCE_SENSOR:
            return [self.get(msg_id)] + [self.distance_sensor(i)
                                         for i in range(1, len(self.sim.rangefinders))]
        return [self.get(msg_id)]

    def get(self, msg_id: int) -> mavlink.MAVLink_message:
        """The message ``msg_id`` for the current tick."""
        if self._cache_tick != self.sim.ticks:
            self._cache.clear()
            self._cache_tick = self.sim.ticks
        msg = self._cache.get(msg_id)
        if msg is None:
            msg = self._builders[msg_id]()
            self._cache[msg_id] = msg
        return msg

    # --- helpers ------------------------------------------------------------------------
    @property
    def _ms(self) -> int:
        return round(self.sim.t * 1000.0) & 0xFFFFFFFF

    @property
    def _us(self) -> int:
        return round(self.sim.t * 1e6)

    def depth_ardusub(self) -> float:
        """Depth (m, positive down) as ArduSub computes it from the external sensor."""
        return ardusub_depth(self.sim.pressure().pressure, self.sim.surface_pressure,
                             self.ap.params.get("BARO_SPEC_GRAV") or 1.0)

    def _v_ned(self) -> np.ndarray:
        eta, nu = self.sim.eta, self.sim.nu
        return Rzyx(eta[3], eta[4], eta[5]) @ nu[:3]

    # --- messages -----------------------------------------------------------------------
    def heartbeat(self) -> mavlink.MAVLink_message:
        ap = self.ap
        base = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
                | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
        if ap.mode in (3, 4, 7, 16):
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if ap.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        state = (mavlink.MAV_STATE_CRITICAL if ap.any_failsafe
                 else mavlink.MAV_STATE_ACTIVE if ap.armed else mavlink.MAV_STATE_STANDBY)
        return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_SUBMARINE,
                                                 mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
                                                 ap.mode, state, 3)

    def sys_status(self) -> mavlink.MAVLink_message:
        sensors = (SENSOR_GYRO | SENSOR_ACCEL | SENSOR_PRESSURE | SENSOR_MOTOR_OUTPUTS
                   | SENSOR_AHRS | SENSOR_BATTERY)
        if self.sim.dvl is not None:
            sensors |= SENSOR_VISION_POSITION
        if self.sim.rangefinder is not None:
            sensors |= SENSOR_PROXIMITY
        bat = self.sim.battery
        bad, rejects, unknown = self.link_counters()
        return mavlink.MAVLink_sys_status_message(
            sensors, sensors, sensors, 100, round(bat.voltage * 1000), round(bat.current * 100),
            round(bat.remaining * 100), 0, min(bad, UINT16_MAX), min(rejects, UINT16_MAX),
            min(unknown, UINT16_MAX), min(self.ap.counters.overrides_ignored, UINT16_MAX), 0,
            0, 0, 0)

    def system_time(self) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_system_time_message(self.unix_time(), self._ms)

    def raw_imu(self) -> mavlink.MAVLink_message:
        return encode.raw_imu(self.sim.t, self.sim.imu_sample(1))

    def scaled_imu2(self) -> mavlink.MAVLink_message:
        return encode.scaled_imu2(self.sim.t, self.sim.imu_sample(2))

    def scaled_pressure(self) -> mavlink.MAVLink_message:
        # the autopilot's own barometer inside the dry enclosure: surface pressure, 30 degC
        return mavlink.MAVLink_scaled_pressure_message(
            self._ms, self.sim.surface_pressure / 100.0, 0.0, 3000, 0)

    def scaled_pressure2(self) -> mavlink.MAVLink_message:
        return encode.scaled_pressure2(self.sim.t, self.sim.pressure())

    def attitude(self) -> mavlink.MAVLink_message:
        return encode.attitude(self.sim.t, self.sim.attitude())

    def vfr_hud(self) -> mavlink.MAVLink_message:
        v = self._v_ned()
        dvl = self.sim.dvl_sample()
        ground = float(np.hypot(*dvl.velocity[:2])) if dvl is not None else 0.0
        throttle = 0
        return mavlink.MAVLink_vfr_hud_message(0.0, ground, round(self.sim.heading_deg()) % 360,
                                               throttle, -self.depth_ardusub(), float(-v[2]))

    def global_position_int(self) -> mavlink.MAVLink_message:
        alt_mm = round(-self.depth_ardusub() * 1000.0)
        v = self._v_ned()
        dvl = self.sim.dvl_sample()
        vx, vy = (dvl.velocity[0], dvl.velocity[1]) if dvl is not None else (0.0, 0.0)
        return mavlink.MAVLink_global_position_int_message(
            self._ms, 0, 0, alt_mm, alt_mm, _int16(vx * 100), _int16(vy * 100),
            _int16(v[2] * 100), round(self.sim.heading_deg() * 100) % 36000)

    def local_position_ned(self) -> mavlink.MAVLink_message:
        s = self.sim.dvl_sample()
        assert s is not None
        return encode.local_position_ned(self.sim.t, s.position, s.velocity)

    def distance_sensor(self, index: int = 0) -> mavlink.MAVLink_message:
        """DISTANCE_SENSOR of rangefinder ``index`` (its id), orientation from its beam."""
        c = self.sim.rangefinders[index].config
        return encode.distance_sensor(self.sim.t, self.sim.range_reading(index), c.min_range,
                                      c.max_range, encode.sensor_orientation(c.direction),
                                      index, c.beam_width)

    def servo_output_raw(self) -> mavlink.MAVLink_message:
        out = self.ap.servo_outputs()
        return mavlink.MAVLink_servo_output_raw_message(self._us & 0xFFFFFFFF, 0, *out)

    def rc_channels(self) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_rc_channels_message(self._ms, 16, *self.ap.rc.values(), 0, 0, 255)

    def battery_status(self) -> mavlink.MAVLink_message:
        bat = self.sim.battery
        volts = [round(bat.voltage * 1000)] + [UINT16_MAX] * 9
        consumed_mah = round(bat.consumed_ah * 1000)
        energy_hj = round(bat.consumed_ah * 3600 * bat.voltage_full / 100)
        return mavlink.MAVLink_battery_status_message(
            0, 0, 3, INT16_MAX, volts, round(bat.current * 100), consumed_mah, energy_hj,
            round(bat.remaining * 100), 0, 1, [0] * 4, 0, 0)

    def autopilot_version(self) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_autopilot_version_message(
            CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
            self.ap.system_id, [0] * 18)

