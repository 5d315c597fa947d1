"""Idle mode, ``rovpilot run --idle``: the daemon as a service on the vehicle.

It keeps one link to the autopilot and its own HEARTBEAT going, leaves the thrusters to the
autopilot (no RC override), serves the mission library over MAVLink FTP, and waits for a
start command: MAV_CMD_MISSION_START to our component with param1 = the mission's index in
the library and param2 = its name code (``rovpilot.daemon.library``). The mission then
flies exactly as ``rovpilot run`` flies it (start-up checks, failsafes, neutral on every
way out), recorded to a run folder of its own, and the service returns to idle with the
deviation table beside the log. MAV_CMD_DO_PAUSE_CONTINUE and MAV_CMD_DO_FLIGHTTERMINATION
pause, resume and abort it; SIGTERM ends the service (neutral first when flying).
Other front ends in other threads (the web page, ``rovpilot.web``) act through ``call``:
their uploads, starts, pauses and aborts run on the service's thread, through the same
FTP store and command handlers as a MAVLink sender's.

Status reaches a ground station without our tools: the HEARTBEAT's system_status
(STANDBY idle, ACTIVE flying, CRITICAL after a failsafe until the next start) and
custom_mode (``vehicle_link.MODE_*``), and a STATUSTEXT at every transition; systemd gets
READY, STATUS and watchdog pings through ``rovpilot.daemon.notify``.
"""

from __future__ import annotations

import json
import math
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from rovpilot.daemon.exceptions import ExitCode, LinkLostError
from rovpilot.daemon.library import MissionLibrary, StartRequest
from rovpilot.daemon.logstore import LogStore
from rovpilot.daemon.notify import Notifier
from rovpilot.daemon.settings import DaemonSettings, ServiceSettings
from rovpilot.daemon.vehicle_link import (
    MODE_IDLE,
    VehicleLink,
)
from rovpilot.exceptions import RovpilotError
from rovpilot.ftp.protocol import Op
from rovpilot.mission import MissionError

SEVERITY_CRITICAL = mavlink.MAV_SEVERITY_CRITICAL
SEVERITY_WARNING = mavlink.MAV_SEVERITY_WARNING
SEVERITY_INFO = mavlink.MAV_SEVERITY_INFO
_STATUS_EVERY_S = 5.0  # s between systemd STATUS updates while flying
#: FTP opcodes that change the library or finish an upload (validation): refused in flight
_CHANGING_OPS = frozenset({Op.TERMINATE_SESSION, Op.CREATE_FILE, Op.WRITE_FILE, Op.REMOVE_FILE,
                           Op.OPEN_FILE_WO, Op.RENAME})


#: A one-hold mission validated once at start: the validator's first call loads the mission
#: machinery, so the first upload is answered in time.
WARM_UP_MISSION = """format = 1
name = "warm-up"
vehicle = "paper-rov"
[tank]
name = "cabin"
[start]
position = [9.0, 11.0, 2.0]
heading = 0
[[segment]]
type = "hold"
duration = 1
"""


@dataclass
class FlightRecord:
    """One mission flown by the service: its name, how it ended, the log folder."""

    name: str
    code: int
    kind: str
    detail: str
    log: str | None
    flown_s: float
    analysis: dict[str, Any] | None = field(default=None, repr=False)


class Service:
    """The idle loop (see the module docstring). ``say``: one line each, for the journal.
    ``clock``: monotonic seconds. ``live``: what every flight's recorder also
    publishes to (an object with ``LiveServer.publish``: the web page's tap), or None."""

    def __init__(self, settings: DaemonSettings, service: ServiceSettings, link: VehicleLink,
                 *, say: Callable[[str], None] = lambda s: None,
                 notifier: Notifier | None = None,
                 clock: Callable[[], float] = time.monotonic, live: Any = None) -> None:
        from rovpilot.ftp import MissionFtpServer

        self.s = settings
        self.cfg = service
        self.link = link
        self.say = say
        self.clock = clock
        self.notifier = notifier or Notifier({})
        self.library = MissionLibrary(service.missions)
        self.logs = LogStore(service.logs, service.log_keep_days, service.log_max_gb * 1e9,
                             service.min_free_mb * 1e6)
        self.ftp = MissionFtpServer(self.library.folder, self.library.validate,
                                    max_file_bytes=round(service.max_mission_kb * 1024),
                                    max_files=service.max_missions,
                                    authorise_write=lambda who: settings.sender_refusal(who[0]))
        self.daemon: Any = None  # the Daemon flying now
        self.start_request: StartRequest | None = None
        self.stop_reason: str | None = None
        self.flights: list[FlightRecord] = []
        self.reporting: threading.Thread | None = None  # the last flight's analysis
        self._autopilot_seen = False
        self._silent = False
        self._next_status = -math.inf
        self.live = live
        self.current: str | None = None  # the library file flying now (or last flown)
        self.progress: tuple[float, float] | None = None  # (elapsed, total) s of the flight
        self._calls: queue.SimpleQueue[tuple[Callable[[float], Any], Future[Any]]] = \
            queue.SimpleQueue()
        link.sink = self._on_message
        link.on_heartbeat = lambda now: self.notifier.watchdog(self.clock())

    # --- messages ---------------------------------------------------------------------------
    def _on_message(self, m: Any, now: float) -> None:
        if self.serve_ftp(m, now):
            return
        kind = m.get_type()
        if kind == "HEARTBEAT" and not self._autopilot_seen and m.type != mavlink.MAV_TYPE_GCS \
                and m.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
            self._autopilot_seen = True
            self.link.target_system, self.link.target_component = (m.get_srcSystem(),
                                                                   m.get_srcComponent())
            self.link.last_heartbeat = now
            self.say(f"autopilot {m.get_srcSystem()}/{m.get_srcComponent()} found; idle")
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(m)

    def serve_ftp(self, m: Any, now: float) -> bool:
        """Answer a FILE_TRANSFER_PROTOCOL request addressed to our component (True), or
        leave the message alone (False): the autopilot's own FTP server is not ours."""
        if m.get_type() != "FILE_TRANSFER_PROTOCOL":
            return False
        link = self.link
        if not link.addressed_to_us(m):
            return False
        sender = (m.get_srcSystem(), m.get_srcComponent())
        payload = bytes(m.payload)
        flying = self.daemon is not None or self.start_request is not None
        if flying and len(payload) > 3 and payload[3] in _CHANGING_OPS:
            self._refuse_while_flying(m, payload, sender)
            return True
        reply = self.ftp.handle(payload, sender, now)
        for answer in reply.payloads:
            link.reply(m, mavlink.MAVLink_file_transfer_protocol_message(
                0, sender[0], sender[1], list(answer)))
        for severity, text in reply.notices:  # for the sender's ground station
            link.statustext(f"rovpilot: {text}", severity)
        for text in reply.events:  # for the journal and the flight's log
            self.say(text)
            if self.daemon is not None:
                self.daemon.event(self.daemon.driver.now(), "ftp", text)
        return True

    def _refuse_while_flying(self, request: Any, payload: bytes,
                             sender: tuple[int, int]) -> None:
        """While a mission flies the library is read-only: validating an upload takes up
        to a second of CPU, which the control loop must not lose. NAK Fail and say why."""
        from rovpilot.ftp.protocol import Err, FtpPacket, nak_to

        nak = nak_to(FtpPacket.decode(payload), Err.FAIL)
        self.link.reply(request, mavlink.MAVLink_file_transfer_protocol_message(
            0, sender[0], sender[1], list(nak.encode())))
        self.link.statustext("rovpilot: library read-only while a mission flies", 4)

    def _command(self, m: Any) -> None:
        link = self.link
        if not link.addressed_to_us(m):
            return
        cmd = int(m.command)
        result, text = self.command(cmd, m.param1, m.param2, m.get_srcSystem(), self.clock())
        link.reply(m, mavlink.MAVLink_command_ack_message(
            cmd, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()))
        if text:
            self.status(text, SEVERITY_INFO if result == mavlink.MAV_RESULT_ACCEPTED
                        else SEVERITY_WARNING)

    def command(self, cmd: int, param1: float, param2: float, sender: int | None,
                now: float) -> tuple[int, str]:
        """Carry out MAV_CMD ``cmd`` from MAVLink system ``sender`` (None: the service's
        own web page) at time ``now`` (the flight's loop time while one flies): the
        MAV_RESULT and the text for the ground station ("" when already said). Call it
        on the service's thread (``call``)."""
        if self.daemon is not None:  # the flight's own handler, as for a MAVLink command
            return self.daemon.commands.command(cmd, param1, now, sender), ""
        refusal = None if sender is None else self.s.sender_refusal(sender)
        if refusal is not None:
            return mavlink.MAV_RESULT_DENIED, f"command {cmd} refused: {refusal}"
        if cmd == mavlink.MAV_CMD_MISSION_START:
            return self._start(param1, param2)
        if cmd in (mavlink.MAV_CMD_DO_PAUSE_CONTINUE, mavlink.MAV_CMD_DO_FLIGHTTERMINATION):
            return mavlink.MAV_RESULT_DENIED, "idle: no mission is flying"
        return mavlink.MAV_RESULT_UNSUPPORTED, ""

    def upload(self, name: str, data: bytes) -> tuple[bool, list[str]]:
        """Store a whole mission file from the web page, through the FTP server's checks,
        validator and store (read-only while a mission flies, as over FTP): whether it was
        stored and the notices (the validator's ``name:line: field: reason`` lines). Call
        it on the service's thread (``call``)."""
        if self.daemon is not None or self.start_request is not None:
            return False, ["library read-only while a mission flies"]
        link = self.link
        reply, stored = self.ftp.upload(name, data, (link.system_id, link.component_id),
                                        authorised=True)
        for severity, text in reply.notices:
            link.statustext(f"rovpilot: {text}", severity)
        for text in reply.events:
            self.say(text.replace("ftp: ", "web: ", 1))
        return stored, [text for _, text in reply.notices]

    def call(self, fn: Callable[[float], Any], timeout: float = 10.0) -> Any:
        """Run ``fn(now)`` on the service's thread (between two polls while idle, between
        two messages while flying; ``now`` as for a command) and return its result; from
        another thread. TimeoutError when the service does not get to it in time."""
        done: Future[Any] = Future()
        self._calls.put((fn, done))
        return done.result(timeout)

    def _run_calls(self, now: float) -> None:
        while True:
            try:
                fn, done = self._calls.get_nowait()
            except queue.Empty:
                return
            if not done.set_running_or_notify_cancel():
                continue
            try:
                done.set_result(fn(now))
            except Exception as exc:  # the caller gets it; the service goes on
                done.set_exception(exc)

    def _in_flight(self, m: Any, now: float) -> bool:
        """Every message while a mission flies: queued calls first, then our FTP."""
        self._run_calls(now)
        return self.serve_ftp(m, now)

    def _start(self, index: float, check: float) -> tuple[int, str]:
        if self.start_request is not None:
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "a start is already pending"
        if self.busy_reporting():  # not while the last log's analysis takes the CPU
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "still analysing the last flight"
        if not self._autopilot_seen:
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "no autopilot heartbeat yet"
        if not (float(index).is_integer() and float(check).is_integer()):
            return (mavlink.MAV_RESULT_DENIED,
                    "start: param1 (index), param2 (code) must be integers")
        try:
            request = self.library.start(int(index), int(check))
        except (ValueError, MissionError) as exc:
            return mavlink.MAV_RESULT_DENIED, f"refused: {str(exc).splitlines()[0]}"
        self.start_request = request
        return mavlink.MAV_RESULT_ACCEPTED, f"starting {request.name}"

    def status(self, text: str, severity: int = SEVERITY_INFO) -> None:
        """A STATUSTEXT from our component (a GCS shows it) and a journal line."""
        self.say(text)
        self.link.statustext(f"rovpilot: {text}", severity)

    def request_stop(self, reason: str) -> None:
        """End the service (signal handlers call this); a flying mission stops first."""
        self.stop_reason = reason
        if self.daemon is not None:
            self.daemon.request_stop(reason)

    @property
    def pending_pause(self) -> bool | None:
        """A pause (True) or resume (False) for the mission flying now (SIGUSR1 / SIGUSR2
        set it, as on ``Daemon``)."""
        return None if self.daemon is None else self.daemon.pending_pause

    @pending_pause.setter
    def pending_pause(self, pause: bool | None) -> None:
        if self.daemon is not None:
            self.daemon.pending_pause = pause

    # --- the loop ---------------------------------------------------------------------------
    def run(self) -> ExitCode:
        """Idle until stopped; fly each mission started. Returns the exit code (0 when
        stopped by a signal; LINK_LOST when the connection closed)."""
        link = self.link
        link.state, link.mode = mavlink.MAV_STATE_STANDBY, MODE_IDLE
        t0 = time.perf_counter()  # the validator's first call loads the mission machinery
        self.library.validate("warm-up.toml", WARM_UP_MISSION.encode())
        self.say(f"mission validator ready in {time.perf_counter() - t0:.2f} s")
        self.notifier.notify(READY=1, STATUS=f"idle on {link.url}: waiting for the autopilot")
        self.say(f"idle on {link.url} as {link.system_id}/{link.component_id}: missions in "
                 f"{self.library.folder} ({len(self.library.names())}), logs in "
                 f"{self.logs.folder}")
        try:
            while self.stop_reason is None:
                now = self.clock()
                link.heartbeat(now)
                link.poll(0.05)
                for line in self.ftp.expire(now):
                    self.say(line)
                self._run_calls(now)
                self._watch_autopilot(now)
                request, self.start_request = self.start_request, None
                if request is not None and self.stop_reason is None:
                    self.fly(request)
        except LinkLostError as exc:
            if self.stop_reason is not None:  # Ctrl-C reached the built-in firmware_sim too
                self.notifier.notify(STOPPING=1, STATUS=f"stopped: {self.stop_reason}")
                return ExitCode.COMPLETED
            self.say(f"link lost: {exc}")
            self.notifier.notify(STOPPING=1, STATUS=f"link lost: {exc}")
            return ExitCode.LINK_LOST
        self.notifier.notify(STOPPING=1, STATUS=f"stopped: {self.stop_reason}")
        self.status(f"service stopped ({self.stop_reason})")
        if self.reporting is not None:
            self.reporting.join()  # the last report is written before the service ends
        return ExitCode.COMPLETED

    def _watch_autopilot(self, now: float) -> None:
        if not self._autopilot_seen:
            return
        silent = now - self.link.last_heartbeat > self.s.link_timeout
        if silent != self._silent:
            self._silent = silent
            text = ("autopilot silent for more than "
                    f"{self.s.link_timeout:g} s" if silent else "autopilot heard again")
            self.say(text)
            self.notifier.status(f"idle: {text}")

    def fly(self, request: StartRequest) -> FlightRecord:
        """Fly one mission from the library, then back to idle."""
        from rovpilot.daemon.flight import FlightSession, close_log, gains_flown, open_log
        from rovpilot.pilot.stack import build_stack
        from rovpilot.vehicle import load_vehicle

        mission, link, cfg = request.mission, self.link, self.cfg
        try:
            params = load_vehicle(cfg.vehicle or mission.vehicle)
        except (RovpilotError, ValueError, OSError) as exc:
            return self._refused(request, f"vehicle: {exc}")
        try:
            pruned = self.logs.prune()
        except OSError as exc:
            self.say(f"logs: retention failed: {exc}")
        else:
            if pruned.removed:
                self.say(f"logs: retention removed {len(pruned.removed)} run folders "
                         f"({pruned.freed / 1e6:.0f} MB)")
        recorder: tuple[Any, Any] | None = None
        folder: Path | None = None
        if self.logs.can_record():
            folder = self.logs.new_run(mission.name)
            try:
                recorder = open_log(folder, mission=mission.name, controller=cfg.controller,
                                    vehicle=params.name, seed="vehicle", lockstep=False,
                                    gains=gains_flown(params.name, cfg.gains or None),
                                    live=self.live)
            except (RovpilotError, OSError) as exc:
                self.status(f"not recording: {exc}", SEVERITY_WARNING)
                folder = None
        else:
            self.status(f"not recording: {self.logs.free_bytes() / 1e6:.0f} MB free, below "
                        f"{cfg.min_free_mb:g} MB", SEVERITY_WARNING)
        try:
            session = FlightSession(
                mission, self.s, link, build_stack(params, cfg.controller, cfg.gains or None),
                recorder=recorder, lockstep=False, say=self.say, progress=self._progress,
                handler=self._in_flight, name=request.name)
        except (RovpilotError, ValueError, OSError) as exc:  # gains that do not load
            if recorder is not None:
                close_log(recorder[0], self.say)
            link.sink = self._on_message
            return self._refused(request, str(exc))
        self.notifier.status(f"flying {request.name}")
        self.progress, self.current = None, request.name
        self.daemon = session.daemon
        try:
            summary = session.fly()
        finally:
            self.daemon = None
            link.sink = self._on_message
            link.mode = MODE_IDLE
        record = FlightRecord(request.name, summary.exit_code, summary.result, summary.detail,
                              None if folder is None else str(folder), summary.flown_s)
        self.flights.append(record)
        ended_well = summary.exit_code in (ExitCode.COMPLETED, ExitCode.STOPPED)
        link.state = mavlink.MAV_STATE_STANDBY if ended_well else mavlink.MAV_STATE_CRITICAL
        self.status(f"idle after {request.name}: {summary.result}",
                    SEVERITY_INFO if ended_well else SEVERITY_CRITICAL)
        self.notifier.status(f"idle; last: {request.name} {summary.result}")
        if folder is not None:  # the analysis of a long log takes a while: idle goes on
            self.reporting = threading.Thread(
                target=self._report, args=(folder, record, session),
                name="rovpilot-report", daemon=True)
            self.reporting.start()
        return record

    def _report(self, folder: Path, record: FlightRecord, session: Any) -> None:
        """Analyse the flight's log; ``result.json`` (the ``FlightSummary``: how it ended,
        loop statistics, analysis) and ``deviation.txt`` (the table) beside it."""
        from rovpilot.analysis.table import format_table

        analysis = session.analyse()
        record.analysis = analysis
        try:
            folder.mkdir(parents=True, exist_ok=True)
            (folder / "result.json").write_text(json.dumps(session.summary.to_json()),
                                                encoding="utf-8")
            if analysis is not None:
                table = format_table(analysis)
                (folder / "deviation.txt").write_text(table + "\n", encoding="utf-8")
                self.say(f"deviation table of {record.name} ({folder}):\n{table}")
        except OSError as exc:
            self.say(f"report not written to {folder}: {exc}")

    @property
    def autopilot_seen(self) -> bool:
        """Whether the autopilot's HEARTBEAT has been heard (its ids are the link's target)."""
        return self._autopilot_seen

    def busy_reporting(self) -> bool:
        """Whether the last flight's analysis is still running."""
        return self.reporting is not None and self.reporting.is_alive()

    def _refused(self, request: StartRequest, why: str) -> FlightRecord:
        """A started mission that cannot fly with this configuration: said, idle again."""
        self.status(f"cannot fly {request.name}: {why}", SEVERITY_CRITICAL)
        record = FlightRecord(request.name, int(ExitCode.USAGE), "refused", why, None, 0.0)
        self.flights.append(record)
        return record

    def _progress(self, elapsed: float, total: float) -> None:
        self.progress = (elapsed, total)
        now = self.clock()
        if now >= self._next_status:
            self._next_status = now + _STATUS_EVERY_S
            self.notifier.status(f"flying: {elapsed:.0f} of {total:.0f} s")

