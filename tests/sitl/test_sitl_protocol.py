"""firmware_sim's MAVLink protocol: heartbeat, parameters, arming, modes, streams,
several clients, UDP, bad frames."""

from __future__ import annotations

import socket

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from firmware_sim.client import spawn

pytestmark = pytest.mark.sitl

MAV_TYPE_SUBMARINE = 12
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
ARMED = 128


def _param(client, name: str, timeout: float = 5.0):
    client.send(mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
    return client.recv_match("PARAM_VALUE", timeout, lambda m: m.param_id == name)


def _set_param(client, name: str, value: float, ptype: int = 9):
    client.send(mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, ptype))
    return client.recv_match("PARAM_VALUE", 5.0, lambda m: m.param_id == name)


def test_heartbeat_is_an_ardusub_in_manual(start_sim, connect):
    client = connect(start_sim())
    hb = client.wait_for("HEARTBEAT")
    assert hb.type == MAV_TYPE_SUBMARINE
    assert hb.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.custom_mode == 19  # MANUAL
    assert not hb.base_mode & ARMED
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1


def test_parameter_list_and_set_round_trip(start_sim, connect):
    client = connect(start_sim())
    client.send(mavlink.MAVLink_param_request_list_message(1, 1))
    seen: dict[str, float] = {}
    count = None
    while count is None or len(seen) < count:
        msg = client.recv_match("PARAM_VALUE", 5.0)
        assert msg is not None, f"parameter list stopped after {len(seen)}"
        count = msg.param_count
        seen[msg.param_id] = msg.param_value
    for name in ("MAV_GCS_SYSID", "FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "BARO_SPEC_GRAV",
                 "BARO2_GND_PRESS", "RC_OVERRIDE_TIME", "MAV_SYSID", "SERVO16_FUNCTION"):
        assert name in seen
    # ArduSub 4.7's names only, as the real 4.7 SITL answers (--param-names 4.5 for old ones)
    assert "SYSID_MYGCS" not in seen and "SYSID_THISMAV" not in seen
    assert seen["MAV_GCS_SYSID"] == 255 and seen["RC_OVERRIDE_TIME"] == 3.0
    assert seen["SERVO9_FUNCTION"] == 59  # RCIN9, as sub-6dof.parm has it
    assert seen["SERVO1_FUNCTION"] == 33  # Motor1 by default

    reply = _set_param(client, "SERVO1_FUNCTION", 59, ptype=4)
    assert reply is not None and reply.param_value == 59 and reply.param_type == 4
    assert _param(client, "SERVO1_FUNCTION").param_value == 59
    # integer parameters are rounded like AP_Param does
    assert _set_param(client, "SERVO2_FUNCTION", 60.4, ptype=4).param_value == 60
    assert _set_param(client, "MAV_GCS_SYSID", 200, ptype=4).param_value == 200
    assert _param(client, "MAV_GCS_SYSID").param_value == 200
    # by index
    index = reply.param_index
    client.send(mavlink.MAVLink_param_request_read_message(1, 1, b"", index))
    by_index = client.recv_match("PARAM_VALUE", 5.0, lambda m: m.param_index == index)
    assert by_index.param_id == "SERVO1_FUNCTION"
    # unknown names are not answered (ArduPilot stays silent)
    client.send(mavlink.MAVLink_param_set_message(1, 1, b"NO_SUCH_PARAM", 1.0, 9))
    assert client.recv_match("PARAM_VALUE", 0.5, lambda m: m.param_id == "NO_SUCH_PARAM") is None


def test_arm_disarm_with_command_ack(start_sim, connect):
    client = connect(start_sim("--speedup", "4"))
    client.command(400, 1)
    ack = client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 400)
    assert ack is not None and ack.result == 0
    assert client.recv_match("HEARTBEAT", 5.0, lambda m: m.base_mode & ARMED) is not None
    client.command(400, 0)
    assert client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 400).result == 0
    assert client.recv_match("HEARTBEAT", 5.0, lambda m: not m.base_mode & ARMED) is not None
    client.command(400, 7)  # not 0 or 1
    assert client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 400).result == 4


def test_modes_by_command_and_set_mode(start_sim, connect):
    client = connect(start_sim("--speedup", "4"))
    client.command(176, 1, 2)  # MAV_CMD_DO_SET_MODE custom ALT_HOLD
    assert client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 176).result == 0
    assert client.recv_match("HEARTBEAT", 5.0, lambda m: m.custom_mode == 2) is not None
    client.send(mavlink.MAVLink_set_mode_message(1, 1, 9))  # SURFACE
    assert client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 11).result == 0
    assert client.recv_match("HEARTBEAT", 5.0, lambda m: m.custom_mode == 9) is not None
    client.command(176, 1, 16)  # POSHOLD needs a position source: none without a DVL
    assert client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 176).result == 4
    client.command(176, 1, 42)  # no such mode
    assert client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 176).result == 4
    client.command(31337)
    assert client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 31337).result == 3


def _rate(client, msg_type: str, count: int) -> float:
    """Rate (Hz) of ``msg_type`` measured in sim time (time_boot_ms) over ``count``."""
    stamps = []
    while len(stamps) < count:
        msg = client.recv_match(msg_type, 10.0)
        assert msg is not None
        stamps.append(msg.time_boot_ms)
    return (len(stamps) - 1) / ((stamps[-1] - stamps[0]) / 1000.0)


def test_message_interval_changes_the_measured_rate(start_sim, connect):
    client = connect(start_sim("--speedup", "5"))
    client.set_interval(30, 25.0)  # ATTITUDE 25 Hz
    assert client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 511).result == 0
    client.recv_match("ATTITUDE", 5.0)
    assert _rate(client, "ATTITUDE", 40) == pytest.approx(25.0, rel=0.10)
    client.set_interval(30, 5.0)
    client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 511)
    client.recv_match("ATTITUDE", 5.0)
    client.recv_match("ATTITUDE", 5.0)
    assert _rate(client, "ATTITUDE", 12) == pytest.approx(5.0, rel=0.10)
    # REQUEST_MESSAGE sends one now; an unknown id fails
    client.command(512, 148)
    assert client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 512).result == 0
    assert client.recv_match("AUTOPILOT_VERSION", 5.0) is not None
    client.command(512, 9999)
    assert client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 512).result == 4
    # the legacy REQUEST_DATA_STREAM switches a group (EXTRA2 = VFR_HUD) off; the reply to
    # a later request proves it was handled: nothing after it may be a VFR_HUD
    client.send(mavlink.MAVLink_request_data_stream_message(1, 1, 11, 0, 0))
    client.send(mavlink.MAVLink_param_request_read_message(1, 1, b"MAV_GCS_SYSID", -1))
    assert client.recv_match("PARAM_VALUE", 5.0) is not None
    assert client.recv_match("VFR_HUD", 1.0) is None


def test_timesync_and_system_time(start_sim, connect):
    client = connect(start_sim("--speedup", "4"))
    client.send(mavlink.MAVLink_timesync_message(0, 123456789))
    reply = client.recv_match("TIMESYNC", 5.0, lambda m: m.ts1 == 123456789)
    assert reply is not None and reply.tc1 >= 0
    st = client.recv_match("SYSTEM_TIME", 5.0)
    assert st is not None and st.time_boot_ms > 0


def test_several_tcp_clients_are_served(start_sim, connect):
    sim = start_sim("--speedup", "4")
    daemon, gcs = connect(sim), connect(sim, sysid=254)
    assert daemon.wait_for("HEARTBEAT") and gcs.wait_for("HEARTBEAT")
    daemon.send(mavlink.MAVLink_param_set_message(1, 1, b"FS_GCS_TIMEOUT", 7.5, 9))
    # a parameter change is announced on every link
    for client in (daemon, gcs):
        msg = client.recv_match("PARAM_VALUE", 5.0, lambda m: m.param_id == "FS_GCS_TIMEOUT")
        assert msg is not None and msg.param_value == 7.5
    # a stream request on one link does not change the other's rate
    daemon.set_interval(30, 50.0)
    daemon.recv_match("COMMAND_ACK", 5.0)
    daemon.recv_match("ATTITUDE", 5.0)
    gcs.recv_match("ATTITUDE", 5.0)
    assert _rate(daemon, "ATTITUDE", 40) == pytest.approx(50.0, rel=0.10)
    assert _rate(gcs, "ATTITUDE", 12) == pytest.approx(10.0, rel=0.10)


def test_bad_frames_are_counted_not_fatal(start_sim, connect):
    client = connect(start_sim("--speedup", "4"))
    client.wait_for("HEARTBEAT")
    good = mavlink.MAVLink_param_request_read_message(1, 1, b"MAV_GCS_SYSID", -1).pack(client.mav)
    broken = bytearray(good)
    broken[-1] ^= 0xFF  # CRC
    unknown = bytearray(good)
    unknown[7:10] = (0x3F, 0x42, 0x0F)  # message id 999999
    client.send_bytes(b"\x00garbage\xff" * 5 + bytes(broken) + bytes(unknown) + good)
    assert client.recv_match("PARAM_VALUE", 5.0, lambda m: m.param_id == "MAV_GCS_SYSID")
    status = client.recv_match("SYS_STATUS", 5.0, lambda m: m.errors_comm > 0)
    assert status is not None and status.errors_comm >= 2  # garbage prefix, bad CRC
    assert status.errors_count2 >= 1  # the unknown message id


def test_udp_endpoint(start_sim):
    sim = start_sim("--speedup", "4", "--endpoint", "udpin:127.0.0.1:0")
    port = int(next(ep for ep in sim.endpoints if ep.startswith("udpin:")).rsplit(":", 1)[1])
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(5.0)
    mav = mavlink.MAVLink(None, 255, 190)
    mav.robust_parsing = True
    try:
        hello = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav)
        sock.sendto(hello, ("127.0.0.1", port))
        found = None
        while found is None:
            data, _ = sock.recvfrom(65536)
            for msg in mav.parse_buffer(data) or []:
                if msg.get_type() == "HEARTBEAT":
                    found = msg
        assert found.type == MAV_TYPE_SUBMARINE
    finally:
        sock.close()


@pytest.mark.slow
def test_bad_endpoint_and_key_are_reported():
    with pytest.raises(RuntimeError, match="endpoint"):
        spawn(["--endpoint", "carrier-pigeon:1"])
    with pytest.raises(RuntimeError, match="signing-key"):
        spawn(["--signing-key", "abcd"])


def test_rovpilot_sitl_is_the_same_program():
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-m", "rovpilot", "sitl", "--endpoint", "tcpin:127.0.0.1:0",
         "--speedup", "10", "--duration", "1.0"],
        capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "firmware_sim: ready" in done.stdout
    assert '"sim_time": 1.0' in done.stderr


@pytest.mark.parametrize(("names", "answered", "silent"), [
    ("4.5", ("SYSID_MYGCS", "SYSID_THISMAV"), ("MAV_GCS_SYSID", "MAV_SYSID")),
    ("4.7", ("MAV_GCS_SYSID", "MAV_SYSID"), ("SYSID_MYGCS", "SYSID_THISMAV")),
])
def test_parameter_names_of_each_firmware(start_sim, connect, names, answered, silent):
    """ArduSub 4.7 renamed SYSID_THISMAV/SYSID_MYGCS; a read of the other version's name
    gets no answer at all (as on the real autopilots)."""
    client = connect(start_sim("--param-names", names))
    for name in answered:
        assert _param(client, name).param_value in (1, 255)
    for name in silent:
        client.send(mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
        assert client.recv_match("PARAM_VALUE", 1.0, lambda m, n=name: m.param_id == n) is None
