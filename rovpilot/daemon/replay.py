"""Replay a daemon log offline: its recorded telemetry through today's navigator, controller
and control step, at the recorded step times and against the recorded reference, and how
the commands differ from those the vehicle got.

The log supplies everything the loop saw: the telemetry samples (/telemetry/*, applied in
time order, each before the first step at or after its time), the supply voltage
(/telemetry/power, stamped on arrival: used from the first step after it), the tank frame
and the navigator's start (the ``frame`` event: samples up to that instant went into the
start pose, not through the feed), the reference of every step (/reference/state) and the
commands sent (/thrusters/command at the step times of /control/wrench). Identical code
and a lockstep log give identical PWM.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rovpilot.defaults import MEASURED_START_SIGMA
from rovpilot.record import messages as m
from rovpilot.record import topics as tp
from rovpilot.record.reader import LogReader
from rovpilot.samples import (
    AttitudeSample,
    DepthSample,
    ImuSample,
    PositionSample,
    PowerSample,
    RangeSample,
    Sample,
)
from rovpilot.typedefs import Reference

_BEAMS = {"forward": (1.0, 0.0, 0.0), "starboard": (0.0, 1.0, 0.0), "aft": (-1.0, 0.0, 0.0),
          "port": (0.0, -1.0, 0.0), "up": (0.0, 0.0, -1.0), "down": (0.0, 0.0, 1.0)}
_ORIENTATIONS = {"forward": 0, "starboard": 2, "aft": 4, "port": 6, "up": 24, "down": 25}


class ReplayError(ValueError):
    """The log lacks what a replay needs; says what."""


@dataclass
class ReplayResult:
    """PWM differences (us) between the recorded and the replayed commands, per channel."""

    steps: int
    identical_steps: int
    max_abs_us: list[int] = field(default_factory=list)
    mean_abs_us: list[float] = field(default_factory=list)
    first_difference_t: float | None = None
    samples: int = 0

    def summary(self) -> dict[str, Any]:
        """JSON-ready."""
        return dict(vars(self))


class _RecordedReference:
    """The recorded reference of each step, looked up by step time."""

    def __init__(self, refs: list[tuple[int, m.Reference]]) -> None:
        self.by_t = {round(r.t * 1e6): r for _, r in refs}
        self.out = Reference()
        self.duration = max((r.t for _, r in refs), default=0.0)

    def sample(self, t: float) -> Reference:
        r = self.by_t.get(round(t * 1e6))
        if r is None:
            raise ReplayError(f"no recorded reference at t = {t:.3f} s")
        self.out.eta[:] = r.eta
        self.out.eta_dot[:] = r.eta_dot
        self.out.eta_ddot[:] = r.eta_ddot
        self.out.segment = r.segment
        return self.out


def _samples(reader: LogReader) -> list[Sample]:
    out: list[Sample] = []
    for _, a in reader.read_messages(tp.TELEMETRY_ATTITUDE, m.Attitude):
        out.append(AttitudeSample(a.t, a.roll, a.pitch, a.yaw, a.rollspeed, a.pitchspeed,
                                  a.yawspeed))
    for _, i in reader.read_messages(tp.TELEMETRY_IMU, m.Imu):
        out.append(ImuSample(i.t, tuple(i.accel), tuple(i.gyro), "log"))
    for _, d in reader.read_messages(tp.TELEMETRY_DEPTH, m.Depth):
        out.append(DepthSample(d.t, d.depth, d.pressure, 0.0))
    for _, p in reader.read_messages(tp.TELEMETRY_POSITION, m.Position):
        out.append(PositionSample(p.t, (p.x, p.y, p.z), (p.vx, p.vy, p.vz)))
    for _, r in reader.read_messages(tp.TELEMETRY_RANGE, m.Range):
        beam = _BEAMS.get(r.direction)
        if beam is not None:
            out.append(RangeSample(r.t, r.distance, beam, _ORIENTATIONS[r.direction], 0,
                                   r.beam_width))
    for _, w in reader.read_messages(tp.TELEMETRY_POWER, m.Power):
        out.append(PowerSample(w.t, w.voltage, w.current))
    out.sort(key=lambda s: s.t)
    return out


def _run_metadata(reader: LogReader) -> dict[str, str]:
    """The recorder's ``rovpilot.run`` metadata (mission, controller, vehicle, seed, and
    the gains flown in logs that name them)."""
    from mcap.reader import make_reader

    meta: dict[str, str] = {}
    for path in reader.paths:
        with open(path, "rb") as stream:
            try:
                for record in make_reader(stream).iter_metadata():
                    if record.name == "rovpilot.run":
                        meta.update(record.metadata)
            except Exception:  # a cut file has no metadata section: use the defaults
                continue
    return meta


def replay(paths: list[str | Path], controller: str | None = None, gains: str | None = None,
           vehicle: str | None = None) -> ReplayResult:
    """Replay the daemon log in ``paths`` (see the module docstring); ``controller``,
    ``gains`` and ``vehicle`` default to the log's own."""
    from rovpilot.estimation import Navigator
    from rovpilot.estimation.feed import NavigatorFeed, TankFrame
    from rovpilot.mission import loads_mission
    from rovpilot.pilot.stack import build_stack
    from rovpilot.vehicle import load_vehicle

    reader = LogReader(paths)
    meta = _run_metadata(reader)
    missions = reader.read_messages(tp.MISSION, m.Mission)
    frames = [e for _, e in reader.read_messages(tp.EVENTS, m.Event) if e.kind == "frame"]
    if not missions or not frames:
        raise ReplayError(f"{', '.join(map(str, reader.paths))}: not a `rovpilot run` log "
                          "(no /mission or frame event)")
    mission = loads_mission(missions[-1][1].text, missions[-1][1].path or "<log>")
    f = json.loads(frames[-1].detail)
    params = load_vehicle(vehicle or meta.get("vehicle") or mission.vehicle)
    ctrl_name = controller or meta.get("controller", "mdsmac")
    stack = build_stack(params, ctrl_name, gains or meta.get("gains") or None)
    nav = Navigator(tank=mission.tank)
    nav.reset(float(f["t"]), np.asarray(f["pose"], dtype=float),
              float(f.get("position_sigma", MEASURED_START_SIGMA)))
    feed = NavigatorFeed(nav, TankFrame(tuple(f["origin"]), float(f["yaw"]), f["how"]),
                         use_position=bool(f.get("use_position", False)),
                         use_velocity=bool(f.get("use_velocity", True)))
    ref = _RecordedReference(reader.read_messages(tp.REFERENCE, m.Reference))
    step = stack.control_step(ref, reallocate=False)
    step_times = {round(w.t * 1e6) for _, w in reader.read_messages(tp.WRENCH, m.Wrench)}
    commands = [(c.t, c.pwm) for _, c in reader.read_messages(tp.THRUSTER_COMMAND,
                                                               m.Thrusters)
                if round(c.t * 1e6) in step_times]
    if not commands:
        raise ReplayError("the log has no control steps to replay")
    t_anchor = float(f["t"])
    # the feed starts after the anchor; the supply voltage was tracked all along
    samples = [s for s in _samples(reader)
               if s.t > t_anchor + 1e-9 or isinstance(s, PowerSample)]
    k = 0
    diffs: list[np.ndarray] = []
    first: float | None = None
    for t, pwm in commands:
        batch: list[Sample] = []
        while k < len(samples) and samples[k].t <= t + 1e-9:
            s = samples[k]
            if isinstance(s, PowerSample):
                if s.t >= t - 1e-9:
                    break  # stamped on arrival: it came after this step's command
                if 10.0 <= s.voltage <= 20.0:
                    step.voltage = s.voltage
            else:
                batch.append(s)
            k += 1
        feed.apply_all(batch)
        out = step(t, nav.estimate(t))
        assert out.pwm is not None
        d = np.abs(out.pwm.astype(np.int64) - np.asarray(pwm, dtype=np.int64))
        if first is None and d.any():
            first = t
        diffs.append(d)
    arr = np.array(diffs)
    return ReplayResult(len(commands), int(np.sum(~arr.any(axis=1))),
                        [int(v) for v in arr.max(axis=0)],
                        [float(v) for v in arr.mean(axis=0)], first, k)
