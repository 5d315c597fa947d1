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
    # an override from a system that is not SYSID_MYGCS is dropped silently; the TIMESYNC
    # answer after them tells the sim time by which they were handled
    for _ in range(5):
        other.override([1700] * 8)
    other.send(mavlink.MAVLink_timesync_message(0, 1))
    handled_us = other.recv_match("TIMESYNC", 5.0).tc1 / 1000.0
    later = gcs.recv_match("SERVO_OUTPUT_RAW", 5.0, lambda m: m.time_usec > handled_us + 100_000)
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
    # lockstep makes the timing exact: sim time only moves one step per override (or per
    # 10 ms of silence), so the failsafe time does not depend on the host's load
    client = connect(start_sim("--lockstep", "--lockstep-timeout", "0.01"))
    client.send(mavlink.MAVLink_param_set_message(1, 1, b"FS_GCS_TIMEOUT", 2.0, 9))
    assert client.recv_match("PARAM_VALUE", 5.0, lambda m: m.param_id == "FS_GCS_TIMEOUT")
    client.command(400, 1)
    assert client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 400).result == 0
    client.override([1500] * 8)
    beats: list = []

    def keep_overriding(step: int, msgs: list) -> list[int]:
        beats.extend(m for m in msgs if m.get_type() == "HEARTBEAT")
        return [1500] * 8

    # overrides from the GCS id count as GCS traffic: 3 s of them keep it armed
    last_ms = client.run_steps(150, keep_overriding)
    assert last_ms >= 3000 and len(beats) >= 3
    assert all(b.base_mode & 128 for b in beats)
    # then silence: FS_GCS_TIMEOUT after the last override the failsafe disarms
    text = client.recv_match("STATUSTEXT", 10.0, lambda m: "GCS Failsafe" in m.text)
    assert text is not None
    marker = client.recv_match("SYSTEM_TIME", 5.0)
    assert marker.time_boot_ms - last_ms == pytest.approx(2000 + 20, abs=1)
    hb = client.recv_match("HEARTBEAT", 10.0)
    assert not hb.base_mode & 128 and hb.system_status == 5  # disarmed, CRITICAL
    # traffic again clears the failsafe
    client.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    assert client.recv_match("STATUSTEXT", 10.0, lambda m: "Cleared" in m.text) is not None


def test_pressure_and_depth_agree_the_ardusub_way(start_sim, connect, tmp_path):
    world = tmp_path / "deep.toml"
    world.write_text("[start]\nposition = [9.0, 11.0, 10.0]\n")  # 10 m down in the cabin
    client = connect(start_sim("--speedup", "4", "--world", str(world)))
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
            assert 5.0 < depth < 10.1  # rising slowly: positively buoyant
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
