"""MAVLink 2 signing end to end against firmware_sim ``--signing-key``: a signed daemon
flies; an unsigned or wrongly keyed one is refused at start-up with signing named as the
reason; a signed service ignores an unsigned shore client's upload and start (the client
says why: signing) and obeys a signed one; a bad key file is bad input (exit 2) on every
command; ``rovpilot config keygen --install`` puts a new key on the autopilot with
SETUP_SIGNING. Every process started here is stopped here."""

from __future__ import annotations

import contextlib
import json
import os
import stat
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from test_sitl_daemon import builtin_world

from firmware_sim.client import stop_process
from rovpilot.link.signing import write_key_file

pytestmark = pytest.mark.sitl

DATA = Path(__file__).resolve().parent.parent / "data" / "sitl"
MISSION = DATA / "speed_z_0.15.toml"
KEY = bytes(range(1, 33))
RM = [sys.executable, "-m", "rovpilot"]


def _key_file(tmp_path: Path, key: bytes = KEY, name: str = "rov.key") -> Path:
    path = tmp_path / name
    write_key_file(path, key)
    return path


def _run(url: str, *extra: str, timeout: float = 180.0) -> tuple[int, dict, str]:
    proc = subprocess.run([*RM, "run", str(MISSION), "--connect", url, "--lockstep",
                           "--configure", "--arm", "--anchor", "config", "--log", "none",
                           "--json", "--no-progress", *extra],
                          capture_output=True, text=True, timeout=timeout)
    out = proc.stdout.strip().splitlines()
    return proc.returncode, json.loads(out[-1]) if out else {}, proc.stderr


def test_a_signed_daemon_flies_and_keeps_its_replay_state(start_sim, tmp_path: Path) -> None:
    sim = start_sim("--lockstep", "--world", builtin_world(MISSION, tmp_path),
                    "--signing-key", KEY.hex())
    key = _key_file(tmp_path)
    code, result, err = _run(f"tcp:127.0.0.1:{sim.tcp_port}", "--signing-key", str(key))
    assert code == 0, err
    assert result["result"] == "completed"
    assert result["telemetry"]["link"]["signing_rejects"] == 0
    state = json.loads((tmp_path / "rov.key.state").read_text())
    assert state["timestamp"] > 0 and state["streams"]  # the autopilot's stream remembered


@pytest.mark.parametrize("how", ["unsigned", "wrong key"])
def test_a_signing_failure_is_named_at_start_up(start_sim, tmp_path: Path, how: str) -> None:
    sim = start_sim("--lockstep", "--world", builtin_world(MISSION, tmp_path),
                    "--signing-key", KEY.hex())
    extra: tuple[str, ...] = ()
    if how == "wrong key":
        extra = ("--signing-key", str(_key_file(tmp_path, bytes(32 * [7]))),
                 "--config", str(_config(tmp_path, "heartbeat_wait_s = 3.0")))
    code, result, err = _run(f"tcp:127.0.0.1:{sim.tcp_port}", *extra)
    assert code == 3, err
    words = "signs its link" if how == "unsigned" else "dropped for signing"
    assert words in result["detail"], result["detail"]
    assert "MAV_GCS_SYSID" not in result["detail"]


def _config(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "rovpilot.toml"
    path.write_text(f"[daemon]\n{text}\n")
    return path


@contextlib.contextmanager
def _service(*args: str) -> Iterator[subprocess.Popen[str]]:
    proc = subprocess.Popen([*RM, "run", "--idle", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        for line in proc.stderr:
            if "found; idle" in line:
                break
        else:
            pytest.fail("the service never found the autopilot")
        yield proc
    finally:
        stop_process(proc, kill=True)


def _mission(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*RM, "mission", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_a_signed_service_ignores_unsigned_shore_commands(start_sim, tmp_path: Path) -> None:
    sim = start_sim("--world", builtin_world(MISSION, tmp_path), "--signing-key", KEY.hex())
    key = _key_file(tmp_path)
    url = f"tcp:127.0.0.1:{sim.tcp_port}"
    missions = tmp_path / "missions"
    missions.mkdir()
    with _service("--connect", url, "--configure", "--arm", "--anchor", "config",
                  "--mission-dir", str(missions), "--log-dir", str(tmp_path / "logs"),
                  "--signing-key", str(key)):
        unsigned = _mission("upload", str(MISSION), "--connect", url, "--timeout", "3")
        assert unsigned.returncode in (1, 3), unsigned.stdout + unsigned.stderr  # unheard
        assert "signs its link (MAVLink 2 signing)" in unsigned.stdout, unsigned.stdout
        assert "--signing-key" in unsigned.stdout
        assert not list(missions.iterdir())
        start = _mission("start", "x.toml", "--connect", url, "--timeout", "3")
        abort = _mission("abort", "--connect", url, "--timeout", "3")
        assert start.returncode != 0 and abort.returncode == 3, start.stdout + abort.stdout
        assert "accepted" not in start.stdout + abort.stdout
        assert "signs its link" in abort.stdout, abort.stdout
        signed = _mission("upload", str(MISSION), "--connect", url, "--signing-key", str(key))
        assert signed.returncode == 0, signed.stdout + signed.stderr
        assert (missions / MISSION.name).is_file()
        status = _mission("status", "--connect", url, "--signing-key", str(key))
        assert status.returncode == 0 and "idle" in status.stdout, status.stdout


def test_keygen_writes_a_private_key_and_installs_it(start_sim, tmp_path: Path) -> None:
    sim = start_sim()
    path = tmp_path / "new.key"
    url = f"tcp:127.0.0.1:{sim.tcp_port}"
    proc = subprocess.run([*RM, "config", "keygen", str(path), "--install", "--connect", url],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "signs with the new key" in proc.stdout
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    assert len(bytes.fromhex(path.read_text().strip())) == 32
    again = subprocess.run([*RM, "config", "keygen", str(path)], capture_output=True,
                           text=True, timeout=30)
    assert again.returncode == 2  # never overwrites a key
    time.sleep(0.2)
    doctor = subprocess.run([*RM, "doctor", "--connect", url, "--vehicle", "paper-rov",
                             "--signing-key", str(path), "--json"], capture_output=True,
                            text=True, timeout=120)
    checks = {c["name"]: c for c in json.loads(doctor.stdout)["checks"]}
    assert checks["heartbeat"]["ok"], checks["heartbeat"]


def _bad_key(tmp_path: Path, how: str) -> Path:
    path = tmp_path / f"{how}.key"
    text = {"short": "abcd\n", "non-hex": "zz" * 32 + "\n",
            "world-readable": KEY.hex() + "\n"}[how]
    path.write_text(text)
    path.chmod(0o644 if how == "world-readable" else 0o600)
    return path


BAD_KEY_REASONS = {"short": "2 bytes, need 32", "non-hex": "not 64 hex digits",
                   "world-readable": "readable or writable by others"}


@pytest.mark.parametrize("how", sorted(BAD_KEY_REASONS))
@pytest.mark.parametrize("command", [
    ["run", str(MISSION)], ["run", "--idle"], ["doctor"], ["mission", "upload", str(MISSION)],
    ["mission", "abort"]], ids=lambda c: "-".join(c[:2]).replace(str(MISSION), "MISSION"))
def test_a_bad_signing_key_file_is_bad_input(tmp_path: Path, command: list[str],
                                             how: str) -> None:
    """Exit 2 with the file and the reason, before any connection is tried."""
    key = _bad_key(tmp_path, how)
    proc = subprocess.run([*RM, *command, "--connect", "tcp:127.0.0.1:9", "--signing-key",
                           str(key)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert str(key) in last and BAD_KEY_REASONS[how] in last, last
    assert "cannot connect" not in proc.stderr


@pytest.mark.parametrize("how", sorted(BAD_KEY_REASONS))
def test_identify_with_a_bad_signing_key_file_is_bad_input(tmp_path: Path, how: str) -> None:
    """``rovpilot identify --connect`` as the other commands: exit 2 with the file and the
    reason, no connection tried, no traceback."""
    key = _bad_key(tmp_path, how)
    proc = subprocess.run([*RM, "identify", "--connect", "tcp:127.0.0.1:9", "--vehicle",
                           "paper-rov", "--output", str(tmp_path / "fitted.toml"),
                           "--signing-key", str(key)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert str(key) in last and BAD_KEY_REASONS[how] in last, last
    assert "Traceback" not in proc.stderr and "cannot connect" not in proc.stderr
    assert not (tmp_path / "fitted.toml").exists()
