"""The daemon against the real ArduPilot ArduSub SITL (vectored_6dof, BlueROV2 Heavy-like),
when its bundle is present: ``ROVPILOT_ARDUSUB_SITL`` names the bundle's folder (the one
holding ``run``); by default ``shared/ardusub-sitl`` beside the repository is tried. Skipped
with the reason when neither exists. ArduSub runs in real time (it has no lockstep), so the
daemon schedules on its own clock; ArduSub's physics differ from the bluerov2-heavy preset
(symmetric thrust curve, no added mass, stiffer restoring torque). The flight flies the
preset identify fitted on this SITL, whose thrust curve is still the T200's: a model
mismatch as on a real vehicle; the service test only starts its mission and aborts it.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from firmware_sim.client import stop_process

# real time; one worker runs every ArduSub module, one after the other (an xdist group;
# booted_ardusub also takes its port range under a lock, so a test run beside this one
# cannot pick the same)
pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.realtime,
              pytest.mark.xdist_group("ardusub")]

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data" / "sitl"


def _bundle() -> Path | None:
    for candidate in (os.environ.get("ROVPILOT_ARDUSUB_SITL"),
                      str(REPO.parent / "shared" / "ardusub-sitl")):
        if candidate and (Path(candidate) / "run").is_file():
            return Path(candidate)
    return None


def _free_base_port() -> int:
    """A port P with P, P+2, P+3 and P-259 free on 127.0.0.1 (ArduSub SITL needs all four).
    Each test worker searches its own part of the list first (two ArduSubs may boot at
    once); ``booted_ardusub`` also holds ``_port_lock`` until its ArduSub listens."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw")
    offset = 300 * (int(worker) % 2) if worker.isdigit() else 0
    for base in [*range(5900 + offset, 6500, 10), *range(5900, 5900 + offset, 10)]:
        ok = True
        for p in (base, base + 2, base + 3, base - 259):
            with socket.socket() as s:
                try:
                    s.bind(("127.0.0.1", p))
                except OSError:
                    ok = False
                    break
        if ok:
            return base
    raise RuntimeError("no free port range for ArduSub SITL")


@contextlib.contextmanager
def _port_lock() -> Iterator[None]:
    """An exclusive lock (a file in the temporary folder) shared by every process of the
    test run that boots an ArduSub: picking a port range and starting on it are one step."""
    import fcntl
    import tempfile

    with open(Path(tempfile.gettempdir()) / "rovpilot-ardusub-ports.lock", "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


@contextlib.contextmanager
def booted_ardusub(workdir: Path | None = None) -> Iterator[int]:
    """ArduSub SITL on a free port range at sea level (home altitude 0: pressures then read
    like a real dive), real time, its workdir in ``workdir`` (None: the bundle's temporary
    one); yields its first TCP port (links on port, port + 2, port + 3) and stops it on the
    way out. Skips the test when the bundle is absent. The one boot every ArduSub test
    module uses."""
    bundle = _bundle()
    if bundle is None:
        pytest.skip("ArduSub SITL bundle not found (set ROVPILOT_ARDUSUB_SITL to its folder)")
    with _port_lock():  # until this ArduSub listens: another boot then sees its ports taken
        port = _free_base_port()
        argv = [str(bundle / "run"), "--port", str(port), "--speedup", "1",
                "--home", "-35.363262,149.165237,0,0"]
        if workdir is not None:
            argv += ["--workdir", str(workdir)]
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        try:
            assert proc.stdout is not None
            deadline = time.monotonic() + 60
            buf = b""
            while b"ardusub-sitl: ready" not in buf:
                if time.monotonic() > deadline or proc.poll() is not None:
                    pytest.fail(f"ArduSub SITL did not start: {buf.decode(errors='replace')}")
                if select.select([proc.stdout], [], [], 0.5)[0]:
                    buf += os.read(proc.stdout.fileno(), 4096)
        except BaseException:
            stop_process(proc, 15.0)
            raise
    try:
        yield port
    finally:
        stop_process(proc, 15.0)


@pytest.fixture
def ardusub() -> Iterator[int]:
    """ArduSub SITL for one test (``booted_ardusub``). Yields the TCP port."""
    with booted_ardusub() as port:
        yield port


def test_daemon_starts_up_and_flies_on_ardusub_sitl(ardusub: int, tmp_path: Path) -> None:
    mission = tmp_path / "short.toml"
    mission.write_text((DATA / "speed_x_0.50.toml").read_text().replace(
        'vehicle = "paper-rov"', 'vehicle = "bluerov2-heavy"').replace(
        "to = [15.0, 3.0]", "to = [8.0, 3.0]").replace("speed = 0.50", "speed = 0.30"))
    config = tmp_path / "daemon.toml"
    # ArduSub's EKF has a horizontal position ~40 s after boot: wait for it, as on a dive, and
    # fuse it (with ArduSub's velocity alone the estimate drifts off it). The vehicle is the
    # one identify fitted on this SITL, as an operator flies it (docs/vehicle.md): the
    # bluerov2-heavy preset's geometry is not SIM_Submarine's, and on it this line ended on
    # the tracking failsafe in a CI run (0.86 m off, the plan slowed to 0.2).
    config.write_text("[daemon]\nposition_wait_s = 90.0\nuse_position = true\n"
                      "use_velocity = false\n")
    proc = subprocess.run([sys.executable, "-m", "rovpilot", "run", str(mission), "--connect",
                           f"tcp:127.0.0.1:{ardusub}", "--configure", "--arm", "--config",
                           str(config), "--vehicle", str(DATA / "ardusub-fitted.toml"),
                           "--gains", str(DATA / "ardusub-fitted.gains.toml"),
                           "--log", str(tmp_path), "--json", "--no-progress"],
                          capture_output=True, text=True, timeout=240)
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    checks = "\n".join(result["startup"])
    # the start-up sequence against the real thing: 4.7 parameter names, streams, outputs
    assert "MAV_GCS_SYSID = 255" in checks
    assert "BARO2_GND_PRESS" in checks
    assert "outputs follow the overrides: SERVO_OUTPUT_RAW read 1508 us" in checks
    assert "position: LOCAL_POSITION_NED after" in checks
    assert "depth noise:" in checks
    assert proc.returncode == 0, proc.stderr
    assert result["neutral_confirmed"]
    a = result["analysis"]
    # a model-mismatch test: tracked on ArduSub's own telemetry (no truth available)
    assert a["actual_topic"] == "/estimate/state"
    assert max(a["max_deviation"][:3]) < 0.25, a["max_deviation"]
    assert a["max_angle_error_deg"] < 30.0


def test_service_on_ardusub_sitl_through_its_routing(ardusub: int, tmp_path: Path,
                                                     line_mission) -> None:
    """The service on one of ArduSub's links and the shore client on another: ArduSub
    routes FTP and commands between them as it does on a vehicle. Upload (a bad file
    refused with its reason), list, start; abort once flying; idle again. A client with
    QGroundControl's rules on the third link shows the daemon as a component of the
    vehicle, with its texts, through ArduSub's routing."""
    import signal

    from tools.qgc_rules import QgcRulesClient

    text = line_mission(start=(9.0, 11.0, 2.0), to=(12.0, 11.0), speed=0.2).replace(
        'vehicle = "paper-rov"', 'vehicle = "bluerov2-heavy"')
    good, bad = tmp_path / "good.toml", tmp_path / "bad.toml"
    good.write_text(text)
    bad.write_text(text.replace("speed = 0.2", "speed = 9.0"))
    shore = f"tcp:127.0.0.1:{ardusub + 2}"

    def mission(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "rovpilot", "mission", *args,
                               "--connect", shore, "--timeout", "20"], capture_output=True,
                              text=True, timeout=timeout)

    qgc = QgcRulesClient(f"tcp:127.0.0.1:{ardusub + 3}")
    svc = subprocess.Popen([sys.executable, "-m", "rovpilot", "run", "--idle", "--connect",
                            f"tcp:127.0.0.1:{ardusub}", "--configure", "--arm", "--mission-dir",
                            str(tmp_path / "missions"), "--log-dir", str(tmp_path / "logs"),
                            "--no-progress"], stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    try:
        assert svc.stderr is not None
        for line in svc.stderr:
            lines.append(line)
            if "found; idle" in line:
                break
        up = mission("upload", str(good), "--as", "dive.toml")
        assert up.returncode == 0, up.stdout + up.stderr
        refused = mission("upload", str(bad))
        assert refused.returncode == 1 and "bad.toml:" in refused.stdout, refused.stdout
        listed = mission("list")
        assert "dive.toml" in listed.stdout and "bad.toml" not in listed.stdout
        assert mission("start", "dive.toml").returncode == 0
        for line in svc.stderr:
            lines.append(line)
            if "flying short-line" in line:
                break
        aborted = mission("abort")
        assert aborted.returncode == 0 and "abort: accepted" in aborted.stdout
        for line in svc.stderr:
            lines.append(line)
            if "idle after dive.toml" in line:
                break
        assert "idle after dive.toml: abort" in lines[-1], "".join(lines[-20:])
        status = mission("status")
        assert ": idle, standby" in status.stdout, status.stdout
        shown = qgc.wait_text(191, "idle after dive.toml: abort", 10)
        assert shown is not None, qgc.view
        daemon = qgc.component(191)
        assert qgc.view.vehicle == 1 and daemon is not None and daemon.type == 18
        svc.send_signal(signal.SIGTERM)
        assert svc.wait(20) == 0
    finally:
        stop_process(svc, kill=True)
        qgc.close()
