"""The daemon over every kind of link firmware_sim serves (UDP, a serial pseudo-terminal
through pyserial), pause / resume while flying, and an intruder on another link driving
the thrusters as the GCS id (caught in flight, and still reported after neutral)."""

from __future__ import annotations

import contextlib
import json
import math
import random
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from test_sitl_daemon import Daemon, builtin_world

from firmware_sim.client import MavClient, stop_process
from rovpilot.record import messages as m
from rovpilot.record import topics as tp
from rovpilot.record.reader import LogReader

pytestmark = pytest.mark.sitl

DATA = Path(__file__).resolve().parent.parent / "data" / "sitl"
MISSION = DATA / "speed_z_0.15.toml"


@contextlib.contextmanager
def _daemon(*args: str) -> Iterator[subprocess.Popen[str]]:
    """``rovpilot run ARGS`` until it is flying (stderr read up to that line); killed and
    closed on the way out whatever happened."""
    proc = subprocess.Popen([sys.executable, "-m", "rovpilot", "run", *args, "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        for line in proc.stderr:
            if "rovpilot run: flying " in line:
                break
        else:
            pytest.fail("the daemon never started flying")
        yield proc
    finally:
        stop_process(proc, kill=True)


def _free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("kind", ["udp", "serial"])
def test_daemon_flies_over_udp_and_serial(start_sim, tmp_path: Path, kind: str) -> None:
    if kind == "udp":
        port = _free_udp_port()
        sim = start_sim("--lockstep", "--world", builtin_world(MISSION, tmp_path), "--endpoint",
                        f"udpin:127.0.0.1:{port}")
        url = f"udpout:127.0.0.1:{port}"
    else:
        sim = start_sim("--lockstep", "--world", builtin_world(MISSION, tmp_path),
                        "--endpoint", "pty")
        url = f"{sim.pty_path},115200"
    proc = subprocess.run([sys.executable, "-m", "rovpilot", "run", str(MISSION), "--connect",
                           url, "--lockstep", "--configure", "--arm", "--anchor", "config",
                           "--log",
                           str(tmp_path / "log"), "--json", "--no-progress"],
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["result"] == "completed" and result["neutral_confirmed"]
    assert result["telemetry"]["link"]["bad_frames"] == 0
    (seg,) = [s for s in result["analysis"]["speed_segments"] if s["v_set"] > 0]
    assert seg["speed_error"] <= 0.05, seg


def test_sigusr1_pauses_and_sigusr2_resumes(tmp_path: Path) -> None:
    """While paused the reference holds still at rest; after resuming the mission carries
    on and still ends completed (the pause adds to the plan's length). In lockstep, so the
    pause lasts however much vehicle time passes in three wall seconds."""
    with _daemon(str(MISSION), "--log", str(tmp_path)) as proc:
        time.sleep(1.0)  # into the depth run: moving down at 0.15 m/s
        proc.send_signal(signal.SIGUSR1)
        # three wall seconds of pause: in lockstep that is >= 0.5 s of vehicle time even at
        # 0.2x real time, as a starved CI worker may run (a loaded machine gave 0.18 s in one)
        time.sleep(3.0)
        proc.send_signal(signal.SIGUSR2)
        code = proc.wait(120)
    assert code == 0
    paths = sorted(str(p) for p in tmp_path.glob("run_*.mcap"))
    reader = LogReader(paths)
    events = {e.kind: e for _, e in reader.read_messages("/events", m.Event)}
    pause, resume = events["pause"], events["resume"]
    assert resume.t - pause.t > 0.5
    refs = [r for _, r in reader.read_messages("/reference/state", m.Reference)]
    held = [r for r in refs if pause.t + 0.05 < r.t < resume.t - 0.05]
    assert len(held) > 20
    assert all(math.isclose(r.eta[2], held[0].eta[2]) for r in held)
    assert all(abs(v) < 1e-12 for r in held for v in r.eta_dot)
    after = [r for r in refs if r.t > resume.t + 1.0]
    if pause.t < events["mission_start"].t + 20.0:  # paused before the descent was over
        assert max(r.eta[2] for r in after) > held[0].eta[2] + 0.05  # moving on down


def test_a_ground_station_pauses_resumes_and_aborts_through_the_autopilot(
        start_sim, connect, tmp_path: Path) -> None:
    """A GCS on its own link sends commands to the daemon's component; firmware_sim routes
    them (as ArduPilot does) to the daemon's link, and the daemon's COMMAND_ACK back."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    sim = start_sim("--lockstep", "--world", builtin_world(MISSION, tmp_path))
    with _daemon(str(MISSION), "--connect", f"tcp:127.0.0.1:{sim.tcp_port}", "--lockstep",
                 "--configure", "--arm", "--anchor", "config", "--log",
                 str(tmp_path / "log")) as proc:
        gcs = connect(sim, sysid=254, compid=190)
        texts: list[str] = []

        def command(cmd: int, p1: float) -> None:
            gcs.send(mavlink.MAVLink_command_long_message(255, 191, cmd, 0, p1, 0, 0, 0, 0, 0,
                                                          0))
            while True:
                got = gcs.recv_match(("COMMAND_ACK", "STATUSTEXT"), 10.0)
                assert got is not None, f"no ACK for command {cmd}"
                if got.get_type() == "STATUSTEXT":
                    if got.get_srcComponent() == 191:  # the daemon's own status line
                        texts.append(got.text)
                    continue
                if got.command == cmd:
                    break
            assert got.result == 0
            assert (got.get_srcSystem(), got.get_srcComponent()) == (255, 191)

        command(193, 0.0)  # MAV_CMD_DO_PAUSE_CONTINUE: pause
        time.sleep(0.5)
        command(193, 1.0)  # continue
        time.sleep(0.5)
        command(185, 1.0)  # MAV_CMD_DO_FLIGHTTERMINATION: abort
        code = proc.wait(60)
        assert "rovpilot: paused" in texts and "rovpilot: resumed" in texts, texts
    assert code == 6  # stopped by the operator
    paths = sorted(str(p) for p in (tmp_path / "log").glob("run_*.mcap"))
    kinds = [(e.kind, e.detail) for _, e in LogReader(paths).read_messages("/events", m.Event)]
    assert ("pause", "MAV_CMD_DO_PAUSE_CONTINUE") in kinds
    assert ("resume", "MAV_CMD_DO_PAUSE_CONTINUE") in kinds
    assert any(k == "stop" and "MAV_CMD_DO_FLIGHTTERMINATION" in d for k, d in kinds)


class Intruder(threading.Thread):
    """Another sender on its own link as 255/190 (the GCS system id, another component):
    ``pwm`` us on channels 9-16 at ``hz`` Hz with a seeded jitter of up to 2 ms, until
    ``stop``; what firmware_sim sends it is read and dropped. ``started``: the monotonic
    time of its first override."""

    def __init__(self, client: MavClient, seed: int, pwm: int = 1700, hz: float = 50.0):
        super().__init__(daemon=True)
        self.client = client
        self.rng = random.Random(seed)
        self.pwm = pwm
        self.period = 1.0 / hz
        self.started = math.nan
        self.sent = 0
        self._halt = threading.Event()

    def run(self) -> None:
        due = time.monotonic()
        self.started = due
        while not self._halt.is_set():
            self.client.override([self.pwm] * 8)
            self.sent += 1
            due += self.period + self.rng.uniform(-0.002, 0.002)
            while (left := due - time.monotonic()) > 0:
                self.client.recv(left)

    def stop(self) -> None:
        self._halt.set()
        self.join(5.0)


@pytest.mark.parametrize("seed", range(5))
def test_an_intruder_driving_the_thrusters_is_caught_within_3_s_and_after_neutral(
        start_sim, connect, tmp_path: Path, seed: int) -> None:
    """The issue's reproducer, in real time: mid-flight another link sends 1700 us on
    channels 9-16 at 50 Hz as 255/190 and keeps on. The outputs failsafe ends the flight
    within 3 s (seeded: the simulator's noise, the intruder's start and jitter), and once
    the daemon is neutral SERVO_OUTPUT_RAW still shows the intruder's pulses: "outputs
    still driven by another sender", said, logged and sent as STATUSTEXT."""
    sim = start_sim("--seed", str(seed), "--world", builtin_world(MISSION, tmp_path))
    log = tmp_path / "log"
    daemon = Daemon(str(MISSION), "--connect", f"tcp:127.0.0.1:{sim.tcp_port}",
                    "--configure", "--arm", "--anchor", "config", "--log", str(log))
    intruder = Intruder(connect(sim, sysid=255, compid=190), seed)
    try:
        daemon.wait_line("rovpilot run: flying ", timeout=120)
        watcher = connect(sim, sysid=254, compid=190)  # a ground station reading STATUSTEXT
        time.sleep(0.5 + random.Random(seed).uniform(0.0, 1.0))  # into the flight
        intruder.start()
        daemon.wait_line(r"outputs: the autopilot's outputs do not follow", timeout=10)
        caught = time.monotonic() - intruder.started
        texts: list[str] = []
        while not any("outputs still driven by another sender" in t for t in texts):
            got = watcher.recv_match("STATUSTEXT", 10.0, lambda s: s.get_srcComponent() == 191)
            assert got is not None, texts
            texts.append(got.text)
        code = daemon.finish(30)
    finally:
        if intruder.is_alive():
            intruder.stop()
        daemon.stop()
    print(f"seed {seed}: caught {caught:.2f} s (wall) after the intruder started")
    assert code == 4, "\n".join(daemon.lines)  # a failsafe
    assert any("outputs still driven by another sender" in line for line in daemon.lines)
    paths = sorted(str(p) for p in log.glob("run_*.mcap"))
    reader = LogReader(paths)
    # Caught within 3 s, counted in the autopilot's own reports rather than on the wall
    # clock: SERVO_OUTPUT_RAW comes at 10 Hz, so at most 30 reports from the first one that
    # shows the intruder's 1700 us to the failsafe.
    fs_log_t = next(t for t, e in reader.read_messages("/events", m.Event)
                    if e.kind == "failsafe")
    outputs = [(t, o.pwm) for t, o in reader.read_messages(tp.THRUSTER_OUTPUT, m.Thrusters)]
    first = next(t for t, pwm in outputs if max(pwm) >= 1690)
    reports = sum(1 for t, _ in outputs if first <= t <= fs_log_t)
    assert 1 <= reports <= 30, f"seed {seed}: {reports} output reports before the failsafe"
    events = [e for _, e in reader.read_messages("/events", m.Event)]
    kinds = [e.kind for e in events]
    assert "outputs_driven" in kinds and kinds.index("outputs_driven") > max(
        i for i, e in enumerate(events) if e.kind == "failsafe"), kinds
    (neutral,) = [e for e in events if e.kind == "neutral"]
    assert "driven by another sender" in neutral.detail


def test_while_holding_neutral_every_new_drive_is_reported(start_sim, connect,
                                                           tmp_path: Path) -> None:
    """``on_failsafe = "hold"``: the intruder that ended the flight is reported while the
    daemon holds neutral; it stops, the outputs read neutral, it starts again: reported
    again. SIGTERM then ends the hold."""
    sim = start_sim("--world", builtin_world(MISSION, tmp_path))
    config = tmp_path / "hold.toml"
    config.write_text('[daemon]\non_failsafe = "hold"\n')
    daemon = Daemon(str(MISSION), "--connect", f"tcp:127.0.0.1:{sim.tcp_port}",
                    "--configure", "--arm", "--anchor", "config", "--config", str(config),
                    "--log", "none")
    client = connect(sim, sysid=255, compid=190)
    first = Intruder(client, seed=1)
    again = Intruder(client, seed=2)
    try:
        daemon.wait_line("rovpilot run: flying ", timeout=120)
        time.sleep(0.5)
        first.start()
        daemon.wait_line(r"outputs: the autopilot's outputs do not follow", timeout=10)
        daemon.wait_line("outputs still driven by another sender: ", timeout=10)
        daemon.wait_line("holding neutral until stopped", timeout=10)
        first.stop()
        with contextlib.suppress(AssertionError):  # read all it said: neutral only, 2.5 s
            daemon.wait_line("(?!)", timeout=2.5)  # (longer than the watch's 1 s)
        before = _said(daemon)
        again.start()
        deadline = time.monotonic() + 10.0
        while _said(daemon) <= before and time.monotonic() < deadline:
            with contextlib.suppress(AssertionError):  # reads on; old lines count too
                daemon.wait_line("outputs still driven by another sender: ", timeout=1.0)
        again.stop()
        daemon.proc.send_signal(signal.SIGTERM)
        code = daemon.finish(30)
    finally:
        for intruder in (first, again):
            if intruder.is_alive():
                intruder.stop()
        daemon.stop()
    assert code == 4, "\n".join(daemon.lines)
    said = [line for line in daemon.lines if "outputs still driven by another sender: " in line]
    assert len(said) == _said(daemon)
    # said at once, and anew after the neutral-only pause (a pulse train that gets through
    # only now and then may be said more than once: each time after 1 s of neutral)
    assert before >= 1 and len(said) > before, said


def _said(daemon: Daemon) -> int:
    """How many "outputs still driven" lines the daemon has printed so far (read)."""
    return sum("outputs still driven by another sender: " in line for line in daemon.lines)
