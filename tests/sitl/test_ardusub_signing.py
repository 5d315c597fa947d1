"""Signing and the autopilot's own stop against the real ArduPilot ArduSub SITL (when its
bundle is present, as in ``test_ardusub_sitl``): ``rovpilot config keygen --install`` puts
a new key on ArduSub with SETUP_SIGNING over its second link; a daemon that signs with it
starts up and flies a short depth run on the first link; mid-flight a ground station on
the second link (signed too) disarms ArduSub, and the daemon goes neutral within one
period and exits 7. One ArduSub boot for the module; every process started here is
stopped here."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from test_ardusub_sitl import booted_ardusub
from test_sitl_daemon import Daemon

from firmware_sim.client import MavClient
from rovpilot.record import messages as m
from rovpilot.record.reader import LogReader
from rovpilot.vehicle import esc

# real time; one worker runs every ArduSub module, one after the other (an xdist group;
# booted_ardusub also takes its port range under a lock, so a test run beside this one
# cannot pick the same)
pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.realtime,
              pytest.mark.xdist_group("ardusub")]

DATA = Path(__file__).resolve().parent.parent / "data" / "sitl"
PERIOD = 1 / 50  # the daemon's default rate
RM = [sys.executable, "-m", "rovpilot"]


@pytest.fixture(scope="module")
def ardusub() -> Iterator[int]:
    """One ArduSub SITL for the module, at sea level, real time; yields its first TCP
    port (the second link is port + 2)."""
    with booted_ardusub() as port:
        yield port


@pytest.fixture(scope="module")
def signed(ardusub: int, tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    """ArduSub with a key of ours installed (keygen --install over its second link, which
    checks that ArduSub then signs with it): (port, key file)."""
    key = tmp_path_factory.mktemp("key") / "rov.key"
    keygen = subprocess.run([*RM, "config", "keygen", str(key), "--install", "--connect",
                             f"tcp:127.0.0.1:{ardusub + 2}"], capture_output=True, text=True,
                            timeout=60)
    assert keygen.returncode == 0, keygen.stdout + keygen.stderr
    assert "signs with the new key" in keygen.stdout
    return ardusub, key


def test_a_signed_daemon_flies_on_ardusub_and_a_disarm_stops_it(
        signed: tuple[int, Path], tmp_path: Path) -> None:
    ardusub, key = signed
    secret = bytes.fromhex(key.read_text().strip())

    mission = tmp_path / "down.toml"
    mission.write_text((DATA / "speed_z_0.15.toml").read_text().replace(
        'vehicle = "paper-rov"', 'vehicle = "bluerov2-heavy"'))
    config = tmp_path / "daemon.toml"  # ArduSub's noisy depth: see test_ardusub_sitl
    config.write_text("[daemon]\nsaturation_limit_s = 60.0\n")
    log = tmp_path / "log"
    daemon = Daemon(str(mission), "--connect", f"tcp:127.0.0.1:{ardusub}", "--configure",
                    "--arm", "--config", str(config), "--signing-key", str(key), "--log",
                    str(log), "--json")
    gcs: MavClient | None = None
    try:
        daemon.wait_line("rovpilot run: flying ", timeout=150)
        gcs = MavClient(ardusub + 2, sysid=254, compid=190, signing_key=secret)
        time.sleep(2.0)  # well into the flight
        gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        ack = gcs.recv_match("COMMAND_ACK", 5.0,
                             lambda a: a.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED, ack
        code = daemon.finish(60)
        result = _result(daemon)
    finally:
        if gcs is not None:
            gcs.close()
        daemon.stop()
    assert code == 7, "\n".join(daemon.lines)
    # ArduSub cuts its outputs the moment it disarms: SERVO_OUTPUT_RAW (10 Hz) shows it
    # before the next HEARTBEAT (1 Hz) does, or after; either ends the flight (exit 7)
    assert result["result"] in ("disarmed", "outputs_off"), result
    assert result["telemetry"]["link"]["signing_rejects"] == 0  # every frame signed right
    paths = sorted(str(p) for p in log.glob("run_*.mcap"))
    reader = LogReader(paths)
    events = [e for _, e in reader.read_messages("/events", m.Event)]
    (seen,) = [e for e in events if e.kind == "autopilot_stop"]
    assert "autopilot disarmed" in seen.detail or "cut its outputs" in seen.detail
    commands = [c for _, c in reader.read_messages("/thrusters/command", m.Thrusters)]
    driven = [c for c in commands if any(int(p) != esc.NEUTRAL_US for p in c.pwm)]
    assert driven and driven[-1].t > seen.t - 10 * PERIOD  # flying right up to it
    assert all(c.t < seen.t + PERIOD for c in driven), (driven[-1].t, seen.t)
    assert not [e for e in events if e.kind == "outputs_driven"]  # nobody else drove them


def test_an_unsigned_daemon_is_refused_by_signing_ardusub_and_says_why(
        signed: tuple[int, Path], tmp_path: Path) -> None:
    """On ArduSub's third link (SERIAL2). ArduPilot accepts unsigned frames on its first
    MAVLink channel whatever the key (taken for a secure USB port): an unsigned daemon on
    this SITL's first link was obeyed (measured), so it is not the one tried here."""
    ardusub, _ = signed
    proc = subprocess.run([*RM, "run", str(DATA / "speed_z_0.15.toml"), "--vehicle",
                           "bluerov2-heavy", "--connect", f"tcp:127.0.0.1:{ardusub + 3}",
                           "--configure", "--arm", "--log", "none", "--json",
                           "--no-progress"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 3, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "signs its link" in result["detail"], result["detail"]
    assert "MAV_GCS_SYSID" not in result["detail"]


def _result(daemon: Daemon) -> dict:
    assert daemon.proc.stdout is not None
    out = daemon.proc.stdout.read().decode().strip().splitlines()
    return json.loads(out[-1]) if out else {}
