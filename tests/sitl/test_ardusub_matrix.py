"""The mission matrix on the real ArduSub SITL (issue 19), judged on ArduSub's own telemetry:
depth steps, a box with a sideways leg, a lawnmower at 0.15 m/s, a 0.5 m/s line, an arc and a
turn in place (``tests/data/sitl/ardusub_matrix/*.toml``), each a ``rovpilot run`` with the
default controller (MDSMAC) on ONE ArduSub boot (module-scoped fixture). Each completes with
no failsafe, cross-track RMS <= 5 cm, depth RMS <= 5 cm and saturated in <= 5 % of the
control periods.

The vehicle preset is not identified live: ``rovpilot identify`` against this SITL takes
about 6 min of real time on its own. The matrix flies the preset that identify wrote once
against the same bundle (``tests/data/sitl/ardusub-fitted.toml`` and its
``ardusub-fitted.gains.toml``, the documented gain rule; the header of the preset has the
exact commands). The judge is ArduSub's LOCAL_POSITION_NED (x, y and its z as the depth, its
EKF's, as the daemon logged it on ``/telemetry/position``), put into the tank frame with the
run's own frame event, against the reference the daemon flew, over the mission's own segments
(not the go-to-start). Cross-track: the horizontal error across the reference's direction of
travel where it moves (>= 1 cm/s), the whole horizontal error where it holds a point (a turn
in place, a depth step, a hold: every direction is across the track there).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from test_ardusub_sitl import DATA, booted_ardusub

from rovpilot.estimation.feed import TankFrame
from rovpilot.record import messages as m
from rovpilot.record import topics as tp
from rovpilot.record.reader import LogReader

# real time: CI runs it in the real-time pass (one process, normal priority) beside the
# niced rest; one worker for every ArduSub module (one xdist group), and booted_ardusub
# picks each boot's port range under a lock
pytestmark = [pytest.mark.sitl, pytest.mark.slow, pytest.mark.realtime,
              pytest.mark.xdist_group("ardusub"), pytest.mark.timeout(900)]

MATRIX = DATA / "ardusub_matrix"
PRESET = DATA / "ardusub-fitted.toml"
GAINS = DATA / "ardusub-fitted.gains.toml"
#: In the order flown: each mission starts where the one before ended (2 m deep). A
#: horizontal one first: the daemon then waits at the surface until ArduSub's EKF has a
#: position (from its GPS, which it keeps when submerged); a depth-only mission would dive
#: at once, and under water the EKF never gets one.
MISSIONS = ("box", "lawnmower", "line_0.5", "arc", "turn", "depth_steps")
MOVING = 0.01  # m/s of reference horizontal speed: along a track, not holding a point
BAR_CROSS_TRACK = 0.05  # m RMS
BAR_DEPTH = 0.05  # m RMS
BAR_SATURATED = 0.05  # fraction of control periods


def ardusub_tracking(log: Path) -> dict[str, float]:
    """Cross-track and depth RMS (m) of a ``rovpilot run`` log, on ArduSub's own
    LOCAL_POSITION_NED (see the module docstring), with the sample count."""
    reader = LogReader([str(log)])
    frames = [e for _, e in reader.read_messages(tp.EVENTS, m.Event) if e.kind == "frame"]
    assert frames, f"{log}: no frame event"
    f = json.loads(frames[-1].detail)
    frame = TankFrame(tuple(f["origin"]), float(f["yaw"]), f["how"])
    ref_t, ref_eta, ref_vel, seg = [], [], [], []
    pos_t, pos = [], []
    fields = {tp.REFERENCE: ["eta", "eta_dot", "segment"], tp.TELEMETRY_POSITION: ["x", "y", "z"]}
    for batch in reader.iter_batches([tp.REFERENCE, tp.TELEMETRY_POSITION], fields):
        if batch.topic == tp.REFERENCE:
            ref_t.append(batch.t)
            ref_eta.append(batch.fields["eta"])
            ref_vel.append(batch.fields["eta_dot"])
            seg.append(batch.fields["segment"])
        else:
            pos_t.append(batch.t)
            pos.append(np.column_stack([batch.fields["x"], batch.fields["y"],
                                        batch.fields["z"]]))
    t_r, eta, vel = np.concatenate(ref_t), np.concatenate(ref_eta), np.concatenate(ref_vel)
    own = np.concatenate(seg) >= 0  # the go-to-start transit is segment -1
    t_p, p = np.concatenate(pos_t), np.concatenate(pos)
    c, s = math.cos(frame.yaw), math.sin(frame.yaw)
    x = c * p[:, 0] - s * p[:, 1] + frame.origin[0]
    y = s * p[:, 0] + c * p[:, 1] + frame.origin[1]
    keep = own & (t_r >= t_p[0]) & (t_r <= t_p[-1])
    t = t_r[keep]
    e = np.column_stack([eta[keep, 0] - np.interp(t, t_p, x),
                         eta[keep, 1] - np.interp(t, t_p, y),
                         eta[keep, 2] - np.interp(t, t_p, p[:, 2])])
    v = vel[keep, :2]
    speed = np.linalg.norm(v, axis=1)
    moving = speed >= MOVING
    across = np.linalg.norm(e[:, :2], axis=1)  # holding a point: the whole horizontal error
    u = v[moving] / speed[moving, None]
    across[moving] = np.abs(u[:, 0] * e[moving, 1] - u[:, 1] * e[moving, 0])
    return {"cross_track_rms": float(np.sqrt(np.mean(across ** 2))),
            "cross_track_max": float(np.max(across)),
            "depth_rms": float(np.sqrt(np.mean(e[:, 2] ** 2))),
            "depth_max": float(np.max(np.abs(e[:, 2]))), "samples": int(t.size)}


@pytest.fixture(scope="module")
def ardusub_port(tmp_path_factory: pytest.TempPathFactory) -> Iterator[int]:
    """ONE ArduSub SITL for the module, on a free port at sea level, its workdir in a tmp
    folder; stopped after the module."""
    with booted_ardusub(tmp_path_factory.mktemp("ardusub")) as port:
        yield port


@pytest.mark.parametrize("mission", MISSIONS)
def test_mission_on_ardusub_sitl(ardusub_port: int, mission: str, tmp_path: Path) -> None:
    config = tmp_path / "daemon.toml"
    # ArduSub's EKF has a horizontal position some 20-40 s after boot: wait for it, and fuse
    # it alone (docs/daemon.md): with its velocity only the estimate drifts by about a metre
    # a minute from ArduSub's position, with both it stays 5-7 cm off it.
    config.write_text("[daemon]\nposition_wait_s = 90.0\nuse_position = true\n"
                      "use_velocity = false\n")
    proc = subprocess.run(
        [sys.executable, "-m", "rovpilot", "run", str(MATRIX / f"{mission}.toml"),
         "--connect", f"tcp:127.0.0.1:{ardusub_port}", "--configure", "--arm",
         "--config", str(config), "--vehicle", str(PRESET), "--gains", str(GAINS),
         "--log", str(tmp_path), "--json", "--no-progress"],
        capture_output=True, text=True, timeout=300)
    lines = proc.stdout.strip().splitlines()
    assert lines, proc.stderr[-3000:]
    result = json.loads(lines[-1])
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert result["result"] == "completed", result
    assert result["neutral_confirmed"]
    a = result["analysis"]
    assert a is not None and a["tracked"], a
    assert not a["events"]["failsafe"], a["events"]
    saturated = a["saturation"]["fraction"] if a["saturation"] else 0.0
    judged = ardusub_tracking(next(tmp_path.glob("*.mcap")))
    # per thruster, per second: reversals of the PWM command's steps, and changes of
    # direction across the ESC dead band
    activity = a.get("thrusters") or {}
    reversals = [round(r, 1) for r in activity.get("reversals_per_s", [])]
    changes = [round(r, 2) for r in activity.get("direction_changes_per_s", [])]
    print(f"{mission}: {json.dumps(judged)} saturated {100 * saturated:.2f} % "
          f"PWM reversals/s {reversals} direction changes/s {changes}")
    assert judged["samples"] > 100, judged
    assert judged["cross_track_rms"] <= BAR_CROSS_TRACK, judged
    assert judged["depth_rms"] <= BAR_DEPTH, judged
    assert saturated <= BAR_SATURATED, a["saturation"]
