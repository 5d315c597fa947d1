"""The daemon: start-up checks, then a mission flown at a fixed rate over MAVLink, with the
supervisor watching every period and neutral thrusters on every way out. Its parts:
telemetry in (``telemetry``), the ticks outside control steps (``ticker``), start-up
(``startup``), commands (``commands``), the safe stop (``safe_stop``); this module is the
flight loop that ties them together.

Per period: the driver's tick (``rovpilot.daemon.clock``) -> the navigator's estimate from
the telemetry decoded so far -> supervisor -> ``rovpilot.pilot.ControlStep`` (the chain the
in-process simulator runs) -> RC_CHANNELS_OVERRIDE on channels 9-16 -> recorder. Every
message is decoded as it arrives (``rovpilot.link.decode``) and fed to the navigator and
the log. The loop's timing (period, jitter, telemetry age, compute) is measured with the
real clock and recorded on /timing.
"""

from __future__ import annotations

import contextlib
import gc
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from rovpilot.daemon.clock import RealtimeDriver, Tick
from rovpilot.daemon.commands import FlightCommands
from rovpilot.daemon.exceptions import DaemonError, ExitCode, LinkLostError, StartupError
from rovpilot.daemon.safe_stop import safe_stop
from rovpilot.daemon.settings import DaemonSettings
from rovpilot.daemon.startup import StartupSequence
from rovpilot.daemon.stats import LoopStats
from rovpilot.daemon.supervisor import Failsafe, Supervisor
from rovpilot.daemon.ticker import Ticker
from rovpilot.daemon.topside import TopsideWatch
from rovpilot.daemon.vehicle_link import MODE_FLYING, MODE_STARTING, MODE_STOPPING, VehicleLink
from rovpilot.defaults import MEASURED_START_SIGMA, START_PLACEMENT_SIGMA
from rovpilot.estimation import Navigator
from rovpilot.estimation.feed import NavigatorFeed, TankFrame
from rovpilot.mission import Mission
from rovpilot.physics.constants import GRAVITY
from rovpilot.pilot.plan import FlightPlan, Transit
from rovpilot.pilot.stack import FlightStack
from rovpilot.pilot.step import ControlStep, StepOutput
from rovpilot.pilot.time_scale import TimeScale, TimeScaleConfig
from rovpilot.samples import AttitudeSample, DepthSample, PositionSample, Sample
from rovpilot.typedefs import StateEstimate
from rovpilot.vehicle.gnc import ssa

_PROGRESS_EVERY_S = 0.5  # loop time between progress callbacks


class StopFlyingError(DaemonError):
    """The loop ends before the plan does: a failsafe or the operator."""

    def __init__(self, code: ExitCode, kind: str, detail: str) -> None:
        self.code = code
        self.kind = kind
        self.detail = detail
        super().__init__(f"{kind}: {detail}")


@dataclass
class DaemonResult:
    """How a run ended: exit ``code``, the failsafe or stop ``kind`` and ``detail``, the
    start-up checks, loop time flown (s), loop statistics and decoder counters."""

    code: ExitCode
    kind: str = ""
    detail: str = ""
    checks: list[str] = field(default_factory=list)
    flown: float = 0.0
    stats: dict[str, Any] = field(default_factory=dict)
    telemetry: dict[str, Any] = field(default_factory=dict)
    neutral_confirmed: bool = False


class Daemon:
    """Flies ``mission`` through ``link`` with ``stack`` (see the module docstring).

    ``recorder``: a ``rovpilot.record.LoopRecorder`` (None: no log). ``say``: where human
    messages go (one line each). ``progress(elapsed_s, plan_s)`` is called now and then.
    ``handler(msg, now)`` sees every message first and returns True for one it consumed
    (the service's MAVLink FTP server, which keeps serving while a mission flies).
    ``until``: fly only the first ``until`` s of mission time (after any go-to-start
    transit), then stop as at the mission's end (exit 0, kind ``duration``).
    """

    def __init__(self, mission: Mission, settings: DaemonSettings, link: VehicleLink, *,
                 stack: FlightStack, lockstep: bool = False, recorder: Any = None,
                 say: Callable[[str], None] = lambda s: None,
                 progress: Callable[[float, float], None] | None = None,
                 handler: Callable[[Any, float], bool] | None = None,
                 until: float | None = None) -> None:
        self.mission = mission
        self.s = settings
        self.link = link
        self.stack = stack
        self.params = params = stack.params
        self.rec = recorder
        self.say = say
        self.progress = progress
        self.lockstep = lockstep
        self.until = until
        self.controller = stack.controller
        #: the supply voltage (battery telemetry, from start-up on) and the allocator for it
        self.supply = stack.supply()
        self.channels: tuple[int, ...] = tuple(params.thrusters.channels)
        self.supervisor = Supervisor(settings, mission.tank, tuple(params.size))
        self.stop_request: tuple[ExitCode, str, str] | None = None
        self.commands = FlightCommands(link, event=self.event, status=self.status,
                                       stop=self._stop, refusal=settings.sender_refusal)
        self.ticker = Ticker.open(link, settings, self.channels, self.supply,
                                  lockstep=lockstep, recorder=recorder,
                                  supervisor=self.supervisor, event=self.event,
                                  command=self.commands.handle, stop=self._stop,
                                  handler=handler, status=self.status)
        self.telemetry = self.ticker.telemetry
        #: the operator's ground station, watched while flying (None: not configured)
        self.topside = TopsideWatch(settings.topside_sysid, settings.topside_timeout_s) \
            if settings.topside_sysid else None
        self.telemetry.topside = self.topside
        self._topside_paused = False  # the plan was paused because the topside went
        self.driver = self.ticker.driver
        self.navigator = Navigator(tank=mission.tank)
        self.checks: list[str] = []
        self.startup = StartupSequence(link, settings, self.ticker, params=params,
                                       navigator=self.navigator.config, check=self.check,
                                       needs_position=mission.trajectory.moves_horizontally())
        self.feed: NavigatorFeed | None = None
        self.step: ControlStep | None = None  # built with the flight plan, when flying
        self.stats = LoopStats()
        self._pending: list[Sample] = []  # samples for the navigator, fed at the next period
        self.log_failed = False  # the recorder's writer stopped (a full disk): said once

    @property
    def plan(self) -> FlightPlan | None:
        """The flight plan (None before the flight)."""
        return self.commands.plan

    @plan.setter
    def plan(self, plan: FlightPlan | None) -> None:
        self.commands.plan = plan

    @property
    def pending_pause(self) -> bool | None:
        """A pause (True) or resume (False) asked by a signal handler, applied next period."""
        return self.commands.pending_pause

    @pending_pause.setter
    def pending_pause(self, pause: bool | None) -> None:
        self.commands.pending_pause = pause

    def _stop(self, code: ExitCode, kind: str, detail: str) -> None:
        self.stop_request = (code, kind, detail)

    # --- recording helpers -------------------------------------------------------------------
    def event(self, t: float, kind: str, detail: str, level: str = "info") -> None:
        """Log an event (and a /log line) at loop time ``t``."""
        if self.rec is not None:
            self.rec.event(max(round(t * 1e9), 0), kind, detail, level)

    def status(self, text: str, severity: int = 6) -> None:
        """A STATUSTEXT from our component (ground stations show it; MAV_SEVERITY 6 info,
        4 warning, 2 critical): what the daemon is doing, at every transition."""
        self.link.statustext(f"rovpilot: {text}", severity)

    def check(self, line: str) -> None:
        """One start-up check result: printed, kept, logged."""
        self.checks.append(line)
        self.say(line)
        self.event(self.ticker.now(), "startup", line)

    # --- the run --------------------------------------------------------------------------
    def request_stop(self, reason: str) -> None:
        """Stop at the next period (signal handlers call this)."""
        self.stop_request = (ExitCode.STOPPED, "stopped", reason)

    def warm_up(self) -> float:
        """Run every compiled kernel once (controller, allocator, navigator) so the first
        period is not a compile; returns the wall seconds it took."""
        t0 = time.perf_counter()
        nav = Navigator(tank=self.mission.tank)
        nav.reset(0.0, self.mission.start)
        start = np.asarray(self.mission.start, dtype=float)
        nav.update_attitude(0.01, start[3:6], np.zeros(3))
        nav.update_imu(0.01, np.array([0.0, 0.0, -GRAVITY]))  # the filters' predict kernel
        nav.update_depth(0.01, float(start[2]))  # and their update kernel
        nav.update_velocity(0.01, np.zeros(3))
        est = nav.estimate(0.02)
        self.stack.control_step(self.mission.trajectory, supply=self.supply)(0.0, est)
        self.controller.reset()
        return time.perf_counter() - t0

    def run(self) -> DaemonResult:
        """Start up, fly, stop safely; never raises for a failsafe (see the result)."""
        result = DaemonResult(ExitCode.COMPLETED, checks=self.checks)
        self.link.mode = MODE_STARTING
        try:
            self.check(f"warm-up: compiled kernels ready in {self.warm_up():.2f} s")
            # The set-up objects need no more scanning: shorter GC pauses in flight. Done
            # before the start-up, not between arming and flying: a full collection can
            # take longer than RC_OVERRIDE_TIME on a loaded companion, and no override
            # goes out meanwhile.
            gc.collect()
            gc.freeze()
            report = self.startup.run()
            if report.depth_sigma is not None:  # the depth sensor is noisier than assumed
                self.navigator = Navigator(
                    replace(self.navigator.config, depth_sigma=report.depth_sigma),
                    tank=self.mission.tank)
            self.link.state = mavlink.MAV_STATE_ACTIVE
            self.link.mode = MODE_FLYING
            flight_start = time.monotonic()
            try:
                self._fly()
            finally:
                self.stats.flight_wall = time.monotonic() - flight_start
            result.kind = "completed"
            result.detail = f"{self.mission.name} flown to its end"
        except StopFlyingError as exc:
            result.code, result.kind, result.detail = exc.code, exc.kind, exc.detail
        except StartupError as exc:
            result.code, result.kind, result.detail = ExitCode.STARTUP, "startup", str(exc)
        except LinkLostError as exc:
            result.code, result.kind, result.detail = ExitCode.LINK_LOST, "link_lost", str(exc)
        except Exception as exc:  # a fault of ours: still neutral thrusters and a closed log
            result.code, result.kind = ExitCode.FAILSAFE, "exception"
            result.detail = f"{type(exc).__name__}: {exc}"
        finally:
            self.telemetry.autopilot.watching = False
            self.link.mode = MODE_STOPPING
            if result.code != ExitCode.COMPLETED:
                self.link.state = mavlink.MAV_STATE_CRITICAL
                self.say(f"{result.kind}: {result.detail}")
            with contextlib.suppress(OSError):
                self.status(f"{result.kind}: {result.detail}",
                            6 if result.code == ExitCode.COMPLETED else 2)
            now = self.ticker.now()
            self.event(now, "failsafe" if result.code in (
                ExitCode.FAILSAFE, ExitCode.LINK_LOST, ExitCode.MISSION_FAILED,
                ExitCode.AUTOPILOT) else "stop",
                       f"{result.kind}: {result.detail}",
                       "info" if result.code == ExitCode.COMPLETED else "error")
            taken = self.telemetry.autopilot_stop if result.code == ExitCode.AUTOPILOT else None
            result.neutral_confirmed = safe_stop(
                self.ticker, self.s, failsafe=result.code in (
                    ExitCode.FAILSAFE, ExitCode.LINK_LOST, ExitCode.MISSION_FAILED)
                or (taken is not None and taken.surface),
                surface=result.kind == "topside_lost",
                disarm=self.startup.report.armed_by_us and taken is None, say=self.say,
                event=self.event,
                forget_stop=self._forget_stop, stopped=lambda: self.stop_request is not None)
        plan = self.plan
        if plan is not None:
            now = self.ticker.now()
            paused = plan.paused_total + (now - plan.paused_at if plan.paused_at is not None
                                          else 0.0)
            result.flown = max(now - plan.t0 - paused, 0.0)  # vehicle time, pauses out
        result.stats = self.stats.summary()
        if plan is not None:
            self._report_time_scale(plan, plan.elapsed(self.ticker.now()), result)
        result.stats["overruns"] = self.driver.overruns
        # real time: periods run at their deadline, the telemetry late or lost
        result.stats["missed"] = getattr(self.driver, "missed", 0)
        result.stats["reallocations"] = self.supply.reallocations  # supply-voltage changes
        decoder = self.telemetry.decoder
        result.telemetry = {name: vars(c) for name, c in decoder.stats.by_type.items()}
        result.telemetry["foreign"] = decoder.stats.foreign
        if self.link.link is not None:
            ls = self.link.stats
            result.telemetry["link"] = {"received": ls.received, "bad_frames": ls.bad_frames,
                                        "signing_rejects": ls.signing_rejects,
                                        "unknown": ls.unknown, "sent": ls.sent}
        result.telemetry["time_base"] = self.telemetry.time_base.source
        return result

    def _report_time_scale(self, plan: FlightPlan, plan_s: float,
                           result: DaemonResult) -> None:
        """Plan time (``plan_s``) against the vehicle time flown and the lowest speed
        factor: in the result's stats, said, and logged (a "time_scale" event, JSON)."""
        ts = plan.time_scale
        if ts is None:
            return
        info = {"plan_s": round(plan_s, 3), "loop_s": round(result.flown, 3),
                "speed_factor_min": round(ts.s_low, 4), "slowed_s": round(ts.slowed_s, 3)}
        result.stats["time_scale"] = info
        self.say(f"time scaling: {info['plan_s']:.1f} s of plan in {info['loop_s']:.1f} s of "
                 f"vehicle time; speed factor down to {ts.s_low:.2f}, below 1 for "
                 f"{ts.slowed_s:.1f} s")
        self.event(self.ticker.now(), "time_scale", json.dumps(info))

    def _forget_stop(self) -> None:
        self.stop_request = None

    # --- flying -----------------------------------------------------------------------------
    def anchor(self, t: float) -> np.ndarray:
        """Tie the tank frame to the autopilot's, reset the navigator there; returns the
        vehicle's pose (tank frame) now."""
        latest = self.telemetry.latest
        att = latest.get(AttitudeSample)
        depth = latest.get(DepthSample)
        pos = latest.get(PositionSample)
        if att is None or depth is None:
            raise StartupError("no attitude or depth telemetry to start from")
        assert isinstance(att, AttitudeSample) and isinstance(depth, DepthSample)
        start = self.mission.start
        if self.s.anchor == "start":
            local = (pos.position[0], pos.position[1]) if isinstance(pos, PositionSample) \
                else (0.0, 0.0)
            frame = TankFrame.anchored(local, att.yaw, (float(start[0]), float(start[1])),
                                       float(start[5]))
            x, y = float(start[0]), float(start[1])
        else:
            if not isinstance(pos, PositionSample):
                raise StartupError("anchor = config needs LOCAL_POSITION_NED (a position "
                                   "source such as a DVL); none arrived")
            frame = TankFrame(self.s.tank_origin_local, math.radians(self.s.tank_yaw_local_deg),
                              "configured tank origin in the autopilot's local frame")
            x, y = frame.xy(pos.position[0], pos.position[1])
        pose = np.array([x, y, depth.depth, att.roll, att.pitch, ssa(att.yaw + frame.yaw)])
        sigma = START_PLACEMENT_SIGMA if self.s.anchor == "start" else MEASURED_START_SIGMA
        self.navigator.reset(t, pose, sigma)
        # machine-readable, for `rovpilot replay`: the frame and the navigator's start
        self.event(t, "frame", json.dumps({"origin": list(frame.origin), "yaw": frame.yaw,
                                           "how": frame.how, "t": t, "pose": pose.tolist(),
                                           "position_sigma": sigma,
                                           "use_position": self.s.use_position,
                                           "use_velocity": self.s.use_velocity}))
        self.feed = NavigatorFeed(self.navigator, frame, use_position=self.s.use_position,
                                  use_velocity=self.s.use_velocity)
        self._pending = self.telemetry.watch()  # fed at the next period, in canonical order
        self.check(f"frame: {frame.how}: tank = Rz({math.degrees(frame.yaw):.1f} deg) local + "
                   f"({frame.origin[0]:.2f}, {frame.origin[1]:.2f}) m; vehicle at x "
                   f"{x:.2f}, y {y:.2f}, depth {depth.depth:.2f} m")
        return pose

    def _fly(self) -> None:
        if isinstance(self.driver, RealtimeDriver):  # the flight's own schedule and count
            self.driver.next_due = None
            self.driver.overruns = 0
        tick = self.ticker.next_tick()
        pose = self.anchor(tick.t)
        start = self.mission.start
        off = math.dist(pose[:3], start[:3])
        dyaw = abs(float(ssa(float(pose[5]) - float(start[5]))))
        transit = None
        if off > self.s.start_tolerance_m or dyaw > math.radians(self.s.start_tolerance_deg):
            transit = Transit(pose, start, speed=self.s.transit_speed)
            self.check(f"go-to-start: {off:.2f} m and {math.degrees(dyaw):.0f} deg from the "
                       f"mission's start: transit of {transit.duration:.1f} s first")
        if self.link.autopilot_heartbeat is not None:  # from now on: armed, in this mode
            self.telemetry.autopilot.expect(self.link.autopilot_heartbeat)
        traj = self.mission.trajectory
        scale = TimeScale(TimeScaleConfig(s_min=self.s.speed_factor_min)) \
            if self.s.time_scaling else None
        plan = self.commands.plan = FlightPlan(traj, tick.t, transit, self.s.hold_after_s,
                                               time_scale=scale)
        step = self.step = self.stack.control_step(plan, supply=self.supply)
        self.controller.reset()
        if self.rec is not None:
            from rovpilot.record.loop import sample_path

            self.rec.mission(round(tick.t * 1e9), self.mission.name, self.mission.text,
                             traj.segment_spans(), path=self.mission.source,
                             t0=plan.mission_t0, reference_path=sample_path(traj), roll=False)
        if self.topside is not None:
            self.topside.start(tick.t)
        self.say(f"flying {self.mission.name}: {plan.duration:.0f} s of plan at "
                 f"{self.s.rate_hz:g} Hz")
        self.status(f"flying {self.mission.name}")
        next_progress = tick.t
        prev: Tick | None = None
        while True:
            if prev is not None:
                tick = self.ticker.next_tick()
            t = tick.t
            self.ticker.heartbeat(t)
            if self.stop_request is not None:
                raise StopFlyingError(*self.stop_request)
            self.commands.apply_pending(t)
            if plan.done(t):
                return
            if self.until is not None and plan.elapsed(t) - plan.transit_duration >= self.until:
                raise StopFlyingError(ExitCode.COMPLETED, "duration",
                                      f"the first {self.until:g} s of {self.mission.name}'s "
                                      f"{traj.duration:.0f} s flown (--duration)")
            if self._pending:
                assert self.feed is not None
                self.feed.apply_all(self._pending)
                self._pending.clear()
            est = self.navigator.estimate(t)
            sigma = float(self.navigator.position_sigma().max())
            hb_age = t - self.telemetry.heartbeat_t
            fs = self.supervisor.check(t, est, sigma, hb_age, t - self.telemetry.heard_t)
            warning = self.supervisor.heartbeat_warning(hb_age)
            if warning is not None:  # other messages still arrive: fly on, say so
                self.event(t, "link", warning, "warning")
                self.status(warning, 4)
            if fs is not None:
                raise StopFlyingError(failsafe_code(fs), fs.kind, fs.detail)
            if self.topside is not None:
                self._watch_topside(t)
            try:
                out = step(t, est)
            except Exception as exc:  # a controller or allocator fault must not fly on
                raise StopFlyingError(ExitCode.FAILSAFE, "exception",
                                 f"{type(exc).__name__}: {exc}") from exc
            assert out.pwm is not None
            fs = self.supervisor.check_tracking(t, est, out.reference, out.saturated)
            if fs is not None:
                raise StopFlyingError(failsafe_code(fs), fs.kind, fs.detail)
            if plan.time_scale is not None:
                plan.time_scale.observe(out.saturated, out.reference, est,
                                        self.supervisor.last_tracking_error)  # computed once
            pwm = [int(p) for p in out.pwm]
            self.link.override(self.channels, pwm)
            sent_wall = time.monotonic()
            compute = sent_wall - tick.wall  # read pending telemetry .. override sent
            self.supervisor.commanded(t, tuple(pwm))
            self._record_step(t, tick, prev, est, out, compute, sent_wall)
            prev = tick
            if self.progress is not None and t >= next_progress:
                next_progress = t + _PROGRESS_EVERY_S
                self.progress(plan.elapsed(t), plan.duration)

    def _watch_topside(self, t: float) -> None:
        """The topside's loss or return at loop time ``t``, acted on as ``on_topside_loss``
        says: continue (said), hold (pause until it is back) or surface (end the flight)."""
        assert self.topside is not None
        change = self.topside.check(t)
        if change is None:
            return
        action = self.s.on_topside_loss
        self.event(t, "topside", change.detail, "warning" if change.lost else "info")
        if change.lost and action == "surface":
            raise StopFlyingError(ExitCode.FAILSAFE, "topside_lost",
                                  f"{change.detail}: surfacing (on_topside_loss)")
        if change.lost:
            self.say(f"{change.detail}: {'holding' if action == 'hold' else 'flying on'}")
            self.status(f"{change.detail}: {'holding' if action == 'hold' else 'flying on'}", 4)
            plan = self.plan
            if action == "hold" and plan is not None and plan.paused_at is None:
                self.commands.pause(t, True, "topside lost")
                self._topside_paused = True
            return
        self.say(change.detail)
        self.status(change.detail, 6)
        if self._topside_paused:
            self._topside_paused = False
            self.commands.pause(t, False, "topside back")

    def _record_step(self, t: float, tick: Tick, prev: Tick | None, est: StateEstimate,
                     out: StepOutput, compute: float, sent_wall: float) -> None:
        st = self.stats
        period = tick.wall - prev.wall if prev is not None else self.s.period
        jitter = tick.t - tick.scheduled
        age = t - self.supervisor.last.get("attitude", t)
        st.add("compute", compute)
        st.add("jitter", jitter)
        st.add("age", age)
        if prev is not None:
            st.add("period", period)
        if math.isfinite(self.telemetry.attitude_wall):
            st.add("latency", sent_wall - self.telemetry.attitude_wall)
            self.telemetry.attitude_wall = math.nan
        if self.rec is None:
            st.add("total", compute)
            return
        r0 = time.perf_counter()
        self.rec.step(round(t * 1e9), reference=out.reference, estimate=est, tau=out.tau,
                      thrust=out.thrust, pwm=out.pwm, saturated=out.flags,
                      internal=self.controller.internal_state(),
                      timing=(period, jitter, age, compute))
        spent = time.perf_counter() - r0
        st.add("record", spent)
        st.add("total", compute + spent)
        error = self.rec.recorder.error
        if error is not None and not self.log_failed:
            self.log_failed = True  # the loop flies on; what was written stays readable
            self.say(f"recording stopped: {error}; the flight goes on without a log")
            self.status("recording stopped: " + (getattr(error, "strerror", None)
                                                  or type(error).__name__), 4)


def failsafe_code(fs: Failsafe) -> ExitCode:
    """The exit code of a failsafe."""
    return ExitCode.LINK_LOST if fs.kind == "link_lost" else ExitCode.FAILSAFE
