"""The thruster path as ArduSub has it: overrides only from SYSID_MYGCS, RCIN9-16
passthrough to SERVO1-8 regardless of arming, hold for RC_OVERRIDE_TIME then 0, release
with 65534, the GCS failsafe, and the thrusters really pushing the vehicle."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

pytestmark = pytest.mark.sitl

SERVO_OUTPUT_RAW = 36
GLOBAL_POSITION_INT = 33


def _passthrough(client) -> None:
    """SERVO1..8_FUNCTION = RCIN9..16, checked with PARAM_VALUE."""
    for n in range(1, 9):
        name = f"SERVO{n}_FUNCTION"
        client.send(mavlink.MAVLink_param_set_message(1, 1, name.encode(), 58 + n, 4))
        reply = client.recv_match("PARAM_VALUE", 5.0, lambda m, name=name: m.param_id == name)
        assert reply is not None and reply.param_value == 58 + n


def _servos(msg) -> list[int]:
    return [getattr(msg, f"servo{i}_raw") for i in range(1, 9)]


def test_passthrough_disarmed_and_wrong_sysid_ignored(start_sim, connect):
    sim = start_sim("--speedup", "4")
    gcs = connect(sim)
    other = connect(sim, sysid=42)
    _passthrough(gcs)
    gcs.set_interval(SERVO_OUTPUT_RAW, 20.0)
    first = gcs.recv_match("SERVO_OUTPUT_RAW", 5.0)
    assert _servos(first) == [0] * 8  # no RC input: no pulse
    # an override from a system that is not SYSID_MYGCS is dropped silently
    for _ in range(5):
        other.override([1700] * 8)
    stamp = gcs.recv_match("SERVO_OUTPUT_RAW", 5.0).time_usec
    later = gcs.recv_match("SERVO_OUTPUT_RAW", 5.0, lambda m: m.time_usec > stamp + 200_000)
    assert _servos(later) == [0] * 8
    # from the GCS id it passes straight through, although the vehicle is disarmed
    pwm = [1100, 1200, 1300, 1400, 1600, 1700, 1800, 1900]
    gcs.override(pwm)
    out = gcs.recv_match("SERVO_OUTPUT_RAW", 5.0, lambda m: _servos(m)[0] != 0)
    assert _servos(out) == pwm
    hb = gcs.recv_match("HEARTBEAT", 5.0)
    assert not hb.base_mode & 128
    # channels 9-16: 0 and UINT16_MAX leave the channel alone, 65534 releases it now
    gcs.send(mavlink.MAVLink_rc_channels_override_message(
        1, 1, *([65535] * 8), 0, 65535, 65534, 1500, 0, 0, 0, 0, 0, 0))
    out = gcs.recv_match("SERVO_OUTPUT_RAW", 5.0, lambda m: m.servo3_raw == 0)
    assert _servos(out) == [1100, 1200, 0, 1500, 1600, 1700, 1800, 1900]


def test_outputs_hold_for_override_time_then_drop_to_zero(start_sim, connect):
    client = connect(start_sim("--speedup", "8"))
    _passthrough(client)
    client.set_interval(SERVO_OUTPUT_RAW, 50.0)
    client.override([1650] * 8)
    on = client.recv_match("SERVO_OUTPUT_RAW", 5.0, lambda m: m.servo1_raw == 1650)
    assert on is not None
    off = client.recv_match("SERVO_OUTPUT_RAW", 10.0, lambda m: m.servo1_raw != 1650)
    assert off is not None and _servos(off) == [0] * 8
    held = (off.time_usec - on.time_usec) / 1e6
    assert held == pytest.approx(3.0, abs=0.06)  # RC_OVERRIDE_TIME default 3 s


def test_gcs_failsafe_disarms_at_its_timeout(start_sim, connect):
    client = connect(start_sim("--speedup", "8"))
    client.set_interval(GLOBAL_POSITION_INT, 50.0)
    client.send(mavlink.MAVLink_param_set_message(1, 1, b"FS_GCS_TIMEOUT", 2.0, 9))
    client.recv_match("PARAM_VALUE", 5.0, lambda m: m.param_id == "FS_GCS_TIMEOUT")
    client.command(400, 1)
    assert client.recv_match("HEARTBEAT", 5.0, lambda m: m.base_mode & 128) is not None
    # overrides from the GCS id count as GCS traffic and keep it armed
    first_ms = last_ms = client.recv_match("GLOBAL_POSITION_INT", 5.0).time_boot_ms
    while last_ms < first_ms + 3000:  # longer than FS_GCS_TIMEOUT
        client.override([1500] * 8)
        last_ms = client.recv_match("GLOBAL_POSITION_INT", 5.0).time_boot_ms
    assert client.recv_match("HEARTBEAT", 5.0).base_mode & 128
    # then silence: the failsafe trips FS_GCS_TIMEOUT later and disarms
    text = client.recv_match("STATUSTEXT", 10.0, lambda m: "GCS Failsafe" in m.text)
    assert text is not None
    after = client.recv_match("GLOBAL_POSITION_INT", 5.0)
    assert (after.time_boot_ms - last_ms) / 1000.0 == pytest.approx(2.0, abs=0.3)
    hb = client.recv_match("HEARTBEAT", 5.0)
    assert not hb.base_mode & 128 and hb.system_status == 5  # disarmed, CRITICAL
    # traffic again clears the failsafe
    client.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    assert client.recv_match("STATUSTEXT", 5.0, lambda m: "Cleared" in m.text) is not None


def test_pressure_and_depth_agree_the_ardusub_way(start_sim, connect):
    client = connect(start_sim("--speedup", "4"))
    for msg_id in (74, 137):  # VFR_HUD, SCALED_PRESSURE2
        client.set_interval(msg_id, 50.0)
    p_ground = 101325.0
    for spec_grav in (1.0, 1.024):
        client.send(mavlink.MAVLink_param_set_message(1, 1, b"BARO_SPEC_GRAV", spec_grav, 9))
        client.recv_match("PARAM_VALUE", 5.0, lambda m: m.param_id == "BARO_SPEC_GRAV")
        for _ in range(5):
            pressure = client.recv_match("SCALED_PRESSURE2", 5.0)
            hud = client.recv_match("VFR_HUD", 5.0)
            depth = (pressure.press_abs * 100.0 - p_ground) / 9800.0 / spec_grav
            assert depth > 0.3  # starts 2 m down, rising slowly (positively buoyant)
            assert -hud.alt == pytest.approx(depth, abs=0.06)


def test_thrusters_push_the_vehicle_while_disarmed(start_sim, connect):
    client = connect(start_sim("--speedup", "8"))
    _passthrough(client)
    client.set_interval(GLOBAL_POSITION_INT, 25.0)
    start = client.recv_match("GLOBAL_POSITION_INT", 5.0).relative_alt
    # heave thrusters T5, T6 (channels 13, 14) push down (+Z): the vehicle goes deeper
    for _ in range(30):
        client.override([1500, 1500, 1500, 1500, 1800, 1800, 1500, 1500])
        msg = client.recv_match("GLOBAL_POSITION_INT", 5.0)
    assert msg.relative_alt < start - 200  # mm, more than 0.2 m deeper
