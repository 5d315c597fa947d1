"""Record a control loop's standard topics (docs/logging.md) with one call per step.

``rovpilot sim`` and the MAVLink daemon (``rovpilot run``) record through this, so their
logs analyse the same way. Ground truth (/sim/truth) comes from an in-process run, or
from firmware_sim's own ``--truth-log`` files beside a lockstep daemon log. ``step``
takes the loop's values (numpy arrays are copied by encoding) and the step's vehicle
time in ns; the 3D-view topics (/vehicle/pose, /tf) go out at ``viz_period_s`` of log
time, the static world -> ned transform every ``static_period_s`` and, latched, at the
start of every file (as is the reference path), so each file of a run opens alone in a
3D panel; ``every`` records only every k-th step (long offline runs); ``pace`` holds
each step until its time has passed on the wall clock (an in-process simulation watched
live). Foxglove stamps (``timestamp``) carry the recorder's ``time_offset_ns`` like the
log times; ``t`` fields stay on the vehicle's clock.
Cost per step: ``rovpilot bench record`` (loop_step_us).
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from rovpilot.physics.rotation import error_vectors as error_vectors_into
from rovpilot.record import messages as m
from rovpilot.record import topics as tp
from rovpilot.record import viz
from rovpilot.record.recorder import Recorder
from rovpilot.samples import (
    AttitudeSample,
    DepthSample,
    ImuSample,
    PositionSample,
    PowerSample,
    RangeSample,
    Sample,
    ServoSample,
)
from rovpilot.vehicle import esc

SEGMENTS_PER_MESSAGE = 2000
#: DISTANCE_SENSOR orientation -> the name /telemetry/range gives it
RANGE_NAMES = {0: "forward", 2: "starboard", 4: "aft", 6: "port", 24: "up", 25: "down"}


def error_vectors(ref_eta: Sequence[float], ref_eta_dot: Sequence[float],
                  eta: Sequence[float], nu: Sequence[float]) -> tuple[list[float], list[float]]:
    """(e, e_dot): e = eta_d - eta (NED, m and rad, angles wrapped to (-pi, pi] as the
    controllers wrap them), e_dot = eta_dot_d - J(eta) nu; ``physics.rotation`` computes
    both, so the logged error is the one the controller saw."""
    e, e_dot = np.empty(6), np.empty(6)
    error_vectors_into(_vec6(ref_eta), _vec6(ref_eta_dot), _vec6(eta), _vec6(nu), e, e_dot)
    return e.tolist(), e_dot.tolist()


def _vec6(v: Sequence[float]) -> np.ndarray:
    return np.ascontiguousarray(v, dtype=np.float64)[:6]


def mission_message(name: str, text: str, path: str = "") -> m.Mission:
    """/mission: the mission text as run, with its SHA-256."""
    return m.Mission(name, text, hashlib.sha256(text.encode()).hexdigest(), path)


def segments_message(t_ns: int, mission: str, spans: Iterable[Any],
                     t0: float = 0.0) -> m.MissionSegments:
    """/mission/segments from trajectory spans (objects with index, kind, speed, start, end,
    cruise_start, cruise_end in trajectory time); ``t0`` is the vehicle time (s) of
    trajectory time 0."""
    return m.MissionSegments(t_ns * 1e-9, mission, [
        m.SegmentInfo(int(s.index), str(s.kind), float(s.speed), t0 + s.start, t0 + s.end,
                      t0 + s.cruise_start, t0 + s.cruise_end)
        for s in spans
    ])


def sample_path(trajectory: Any, max_poses: int = 2000) -> list[list[float]]:
    """Up to ``max_poses`` reference poses (NED eta) evenly spaced in time over a
    trajectory (an object with ``duration`` and ``sample(t)``), for /reference/path."""
    duration = float(trajectory.duration)
    n = max(2, min(int(max_poses), int(duration / 0.05) + 1))
    return [list(map(float, trajectory.sample(duration * k / (n - 1)).eta)) for k in range(n)]


class LoopRecorder:
    """Per-step recording of reference, estimate, truth, error, wrench, thrusters,
    controller internals and timing on the contract's topics."""

    def __init__(self, recorder: Recorder, *, viz_period_s: float = 0.1, every: int = 1,
                 controller: str = "", static_period_s: float = 1.0,
                 pace: bool = False) -> None:
        self.recorder = recorder
        self.every = max(int(every), 1)
        self.controller = controller
        self._viz_ns = int(viz_period_s * 1e9)
        self._static_ns = int(static_period_s * 1e9)
        self._next_viz: int | None = None
        self._next_static: int | None = None
        self._pace = bool(pace)  # hold each step until its time on the wall clock (live sim)
        self._pace_start: tuple[int, float] | None = None
        self._last_event_ns = -(2**62)
        self._k = 0

    def step(
        self, t_ns: int, *, reference: Any = None, estimate: Any = None,
        truth: tuple[Sequence[float], Sequence[float]] | None = None,
        tau: Sequence[float] | None = None, tau_achieved: Sequence[float] | None = None,
        thrust: Sequence[float] | None = None, pwm: Sequence[float] | None = None,
        saturated: Sequence[bool] | None = None, internal: dict[str, Any] | None = None,
        timing: tuple[float, float, float, float] | None = None,
        output: tuple[Sequence[float], Sequence[float]] | None = None,
    ) -> None:
        """Record one control step at vehicle time ``t_ns``.

        ``reference``: ``rovpilot.typedefs.Reference``; ``estimate``: ``StateEstimate``;
        ``truth``: (eta, nu) of the simulator; ``tau``/``tau_achieved``: body wrench;
        ``thrust`` (N) / ``pwm`` (us) / ``saturated`` per thruster: what the controller
        commanded (/thrusters/command); ``output``: (thrust N, pwm us) of what the ESCs
        actually get and give (/thrusters/output: SERVO_OUTPUT_RAW on a vehicle, the
        lagged plant thrust in simulation); ``internal``: the controller's
        ``internal_state()``; ``timing``: (period, jitter, telemetry_age, compute) in s,
        measured by the daemon (absent in process, where nothing is measured).
        """
        if self._pace:
            self._wait_until(t_ns)
        k, self._k = self._k, self._k + 1
        if k % self.every:
            return
        rec, t = self.recorder, t_ns * 1e-9
        if reference is not None:
            rec.write(tp.REFERENCE, t_ns, m.Reference(
                t, reference.eta, reference.eta_dot, reference.eta_ddot, int(reference.segment)))
        if estimate is not None:
            rec.write(tp.ESTIMATE, t_ns, m.State(t, estimate.eta, estimate.nu,
                                                valid=bool(estimate.valid)))
        if truth is not None:
            rec.write(tp.TRUTH, t_ns, m.State(t, truth[0], truth[1]))
        if reference is not None and estimate is not None:  # the error the controller sees
            e, e_dot = error_vectors(reference.eta, reference.eta_dot, estimate.eta, estimate.nu)
            rec.write(tp.ERROR, t_ns, m.Error(t, *e, *e_dot))
        if tau is not None:
            rec.write(tp.WRENCH, t_ns, m.Wrench(t, tau, tau if tau_achieved is None
                                                else tau_achieved))
        flags = [] if saturated is None else (
            saturated.tolist() if isinstance(saturated, np.ndarray) and saturated.dtype == bool
            else [bool(s) for s in saturated])
        if thrust is not None:
            rec.write(tp.THRUSTER_COMMAND, t_ns, m.Thrusters(
                t, thrust, [] if pwm is None else pwm, flags))
        if output is not None:
            rec.write(tp.THRUSTER_OUTPUT, t_ns, m.Thrusters(t, output[0], output[1]))
        if internal is not None:
            rec.write(tp.CONTROL_INTERNAL, t_ns, m.ControllerState.from_internal(
                t, self.controller, internal, flags))
        if timing is not None:
            rec.write(tp.TIMING, t_ns, m.LoopTiming(t, *timing))
        pose = truth[0] if truth is not None else (estimate.eta if estimate is not None
                                                   else None)
        if pose is not None and (self._next_viz is None or t_ns >= self._next_viz):
            stamp = t_ns + rec.time_offset_ns
            if self._next_static is None:
                rec.latch(tp.TF, t_ns, viz.ned_in_world(stamp))
                self._next_static = t_ns + self._static_ns
            elif t_ns >= self._next_static:
                rec.write(tp.TF, t_ns, viz.ned_in_world(stamp))
                self._next_static = t_ns + self._static_ns
            self._next_viz = t_ns + self._viz_ns
            rec.write(tp.VEHICLE_POSE, t_ns, viz.vehicle_pose(stamp, pose))
            rec.write(tp.TF, t_ns, viz.body_transform(stamp, pose))

    def _wait_until(self, t_ns: int) -> None:
        """Sleep until ``t_ns`` (relative to the first step) has passed on the wall clock, so
        an in-process simulation runs in real time for a live viewer."""
        now = time.monotonic()
        if self._pace_start is None:
            self._pace_start = (t_ns, now)
            return
        delay = (t_ns - self._pace_start[0]) * 1e-9 - (now - self._pace_start[1])
        if delay > 0:
            time.sleep(delay)

    def mission(self, t_ns: int, name: str, text: str, spans: Iterable[Any], *, path: str = "",
                t0: float = 0.0, reference_path: Sequence[Sequence[float]] | None = None,
                roll: bool = True) -> None:
        """Mission start: roll to a new file, then /mission, /mission/segments (in messages of
        up to ``SEGMENTS_PER_MESSAGE`` spans, e.g. ``Trajectory.segment_spans()``), an
        event (/events and /log), and (optionally) the reference path for the 3D view (NED
        poses), latched: repeated at the start of every later file."""
        rec = self.recorder
        rec.unlatch(tp.REFERENCE_PATH)  # the previous mission's path ends here
        if roll:
            rec.roll()
        rec.write(tp.MISSION, t_ns, mission_message(name, text, path))
        batch: list[Any] = []
        for span in spans:  # a 24 h wall run has ~10^5 spans: several messages
            batch.append(span)
            if len(batch) == SEGMENTS_PER_MESSAGE:
                rec.write(tp.MISSION_SEGMENTS, t_ns, segments_message(t_ns, name, batch, t0))
                batch = []
        if batch:
            rec.write(tp.MISSION_SEGMENTS, t_ns, segments_message(t_ns, name, batch, t0))
        self.event(t_ns, "mission_start", name)
        if reference_path is not None:
            rec.latch(tp.REFERENCE_PATH, t_ns,
                      viz.path(t_ns + rec.time_offset_ns, reference_path))

    def event(self, t_ns: int, kind: str, detail: str = "", level: str = "info") -> None:
        """An /events entry mirrored on /log (Foxglove's log panel). ``t`` is ``t_ns``; the
        log time is never before the previous event's (clocks of events may lag each other:
        a mission starts at its tick's time after start-up lines stamped at wall time)."""
        log_ns = max(int(t_ns), self._last_event_ns)
        self._last_event_ns = log_ns
        self.recorder.write(tp.EVENTS, log_ns, m.Event(t_ns * 1e-9, kind, detail))
        self.recorder.log(level, f"{kind}: {detail}" if detail else kind, t_ns)

    def telemetry(self, s: Sample, outputs: Sequence[int], voltage: float,
                  arrival: float | None = None) -> None:
        """One decoded telemetry sample on its /telemetry topic; SERVO_OUTPUT_RAW as
        /thrusters/output: the PWM (us) of the thruster ``outputs`` (0-based output
        indices) and the thrust (N) they give at ``voltage`` (V). Range readings without a
        distance, and servo reports too short for the outputs, are not recorded.

        Stamped by ``arrival`` (loop time the message arrived, s) when given, so a link that
        reorders packets still gives a log whose times never go backwards: the log time is
        the arrival, the publish time and the message's ``t`` the sample's own time
        ``s.t``. Without ``arrival`` (an offline producer) all three are ``s.t``."""
        msg = self._telemetry_message(s, outputs, voltage)
        if msg is None:
            return
        own_ns = max(round(s.t * 1e9), 0)
        if arrival is None:
            self.recorder.write(msg[0], own_ns, msg[1])
        else:
            self.recorder.write(msg[0], max(round(arrival * 1e9), 0), msg[1],
                                publish_time_ns=own_ns)

    @staticmethod
    def _telemetry_message(s: Sample, outputs: Sequence[int],
                           voltage: float) -> tuple[str, Any] | None:
        """(topic, message) a sample is recorded as, or None (not recorded)."""
        if isinstance(s, AttitudeSample):
            return tp.TELEMETRY_ATTITUDE, m.Attitude(
                s.t, s.roll, s.pitch, s.yaw, s.rollspeed, s.pitchspeed, s.yawspeed)
        if isinstance(s, ImuSample):
            return tp.TELEMETRY_IMU, m.Imu(s.t, list(s.accel), list(s.gyro))
        if isinstance(s, DepthSample):
            return tp.TELEMETRY_DEPTH, m.Depth(s.t, s.depth, s.pressure)
        if isinstance(s, PositionSample):
            return tp.TELEMETRY_POSITION, m.Position(s.t, *s.position, *s.velocity)
        if isinstance(s, RangeSample):
            if not math.isfinite(s.distance):
                return None
            return tp.TELEMETRY_RANGE, m.Range(
                s.t, s.distance, RANGE_NAMES.get(s.orientation, str(s.orientation)),
                s.beam_width)
        if isinstance(s, ServoSample):
            if max(outputs, default=-1) >= len(s.outputs):
                return None
            pwm = [s.outputs[i] for i in outputs]
            return tp.THRUSTER_OUTPUT, m.Thrusters(s.t, esc.thrust_from_pulses(pwm, voltage),
                                                   pwm)
        if isinstance(s, PowerSample):
            return tp.TELEMETRY_POWER, m.Power(
                s.t, s.voltage, s.current if math.isfinite(s.current) else -1.0)
        return None

    def command(self, t: float, pwm: Sequence[int]) -> None:
        """A command that is no control step's (neutral, a start-up probe or pulse): the
        PWM (us) on /thrusters/command at loop time ``t`` (s), zero thrust, no flags."""
        n = len(pwm)
        self.recorder.write(tp.THRUSTER_COMMAND, max(round(t * 1e9), 0),
                            m.Thrusters(t, [0.0] * n, list(pwm), [False] * n))
