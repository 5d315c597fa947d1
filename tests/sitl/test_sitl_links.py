"""Lockstep determinism, serial over a pty, MAVLink 2 signing, and a stock ground station
(MAVProxy) against firmware_sim."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

pytestmark = pytest.mark.sitl

WORLD = """
[tank]
name = "pool"
[start]
position = [20.0, 3.0, 1.5]
[disturbance]
mode = "gaussian"
sigma = [8.0, 8.0, 8.0, 0.5, 0.5, 0.5]
hold_time = 0.2
[perturbation]
mass = 0.1
damping = -0.2
"""


def _lockstep_run(start_sim, connect, world: Path, seed: int, steps: int = 150) -> list:
    sim = start_sim("--lockstep", "--world", str(world), "--seed", str(seed))
    client = connect(sim)
    for n in range(1, 9):
        name = f"SERVO{n}_FUNCTION"
        client.send(mavlink.MAVLink_param_set_message(1, 1, name.encode(), 58 + n, 4))
        assert client.recv_match("PARAM_VALUE", 5.0, lambda m, name=name: m.param_id == name)
    for msg_id in (30, 33):  # ATTITUDE, GLOBAL_POSITION_INT at the control rate
        client.set_interval(msg_id, 50.0)
        assert client.recv_match("COMMAND_ACK", 5.0, lambda m: m.command == 511).result == 0
    client.override([1500] * 8)  # releases step 0
    trace: list[tuple] = []

    def command(step: int, msgs: list) -> list[int]:
        for m in msgs:
            if m.get_type() == "ATTITUDE":
                trace.append((m.time_boot_ms, m.roll, m.pitch, m.yaw))
            elif m.get_type() == "GLOBAL_POSITION_INT":
                trace.append((m.time_boot_ms, m.relative_alt, m.vz))
        surge = 1500 + (step % 50) * 6
        return [surge, surge, 1600, 1600, 1700, 1300, 1550, 1450]

    last_ms = client.run_steps(steps, command)
    assert last_ms == pytest.approx(20 * steps, abs=40)  # sim time advanced step by step
    return trace


@pytest.mark.slow
def test_lockstep_same_seed_same_trajectory(start_sim, connect, tmp_path):
    world = tmp_path / "world.toml"
    world.write_text(WORLD)
    first = _lockstep_run(start_sim, connect, world, seed=7)
    second = _lockstep_run(start_sim, connect, world, seed=7)
    other = _lockstep_run(start_sim, connect, world, seed=8)
    assert len(first) > 250
    assert first == second
    assert first != other


def test_serial_through_a_pty_with_pyserial(start_sim):
    from pymavlink import mavutil

    sim = start_sim("--speedup", "4", "--endpoint", "pty", endpoint=False)
    link = mavutil.mavlink_connection(sim.pty_path, baud=115200, source_system=255)
    try:
        hb = link.wait_heartbeat(timeout=10)
        assert hb is not None and hb.type == 12
        link.mav.param_request_read_send(1, 1, b"RC_OVERRIDE_TIME", -1)
        msg = link.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
        assert msg is not None and msg.param_id == "RC_OVERRIDE_TIME"
        assert msg.param_value == 3.0
    finally:
        link.close()


def _ask(client) -> object:
    client.send(mavlink.MAVLink_param_request_read_message(1, 1, b"MAV_GCS_SYSID", -1))
    return client.recv_match("PARAM_VALUE", 1.5, lambda m: m.param_id == "MAV_GCS_SYSID")


@pytest.mark.slow
def test_signing_rejects_unsigned_and_wrongly_signed(start_sim, connect):
    key = bytes(range(32))
    sim = start_sim("--speedup", "4", "--signing-key", key.hex())
    unsigned = connect(sim)
    wrong = connect(sim, signing_key=bytes(32))
    signed = connect(sim, signing_key=key)
    assert _ask(unsigned) is None
    assert _ask(wrong) is None
    reply = _ask(signed)
    assert reply is not None and reply.get_signed()  # and our key verifies its signature
    status = signed.recv_match("SYS_STATUS", 5.0, lambda m: m.errors_count1 >= 2)
    assert status is not None  # errors_count1 = frames rejected by signing


def test_without_a_key_unsigned_frames_are_fine(start_sim, connect):
    client = connect(start_sim("--speedup", "4"))
    reply = _ask(client)
    assert reply is not None and not reply.get_signed()


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("mavproxy.py") is None
                    and not (Path(sys.executable).parent / "mavproxy.py").exists(),
                    reason="MAVProxy not installed (optional: pip install '.[gcs]')")
def test_mavproxy_sees_the_vehicle_and_fetches_parameters(start_sim, tmp_path):
    sim = start_sim("--speedup", "2")
    exe = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")
    proc = subprocess.Popen(
        [exe, f"--master=tcp:127.0.0.1:{sim.tcp_port}", "--non-interactive",
         "--default-modules=param", f"--state-basedir={tmp_path}",
         f"--logfile={tmp_path / 'mav.tlog'}", "--cmd=param fetch"],
        cwd=tmp_path, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True)
    parm = tmp_path / "mav.parm"
    try:
        deadline = time.monotonic() + 40.0
        while time.monotonic() < deadline and not (parm.exists() and parm.stat().st_size):
            time.sleep(0.2)
            assert proc.poll() is None, "MAVProxy exited early"
    finally:
        proc.terminate()
        try:
            out, _ = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
    assert "Detected vehicle 1:1" in out
    assert "MANUAL" in out
    values = dict(line.split()[:2] for line in parm.read_text().splitlines() if line.strip())
    assert float(values["MAV_GCS_SYSID"]) == 255 and "SYSID_MYGCS" not in values
    assert len(values) >= 30
