"""One mission flown by ``rovpilot run``: its log opened, the built-in firmware_sim started
where no autopilot is named, the link opened, the flight session flown, everything closed,
and the log analysed (firmware_sim's truth log included, on the same time base)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rovpilot.app.connect import open_link, scratch_dir, start_builtin
from rovpilot.app.errors import LaunchError
from rovpilot.daemon.flight import FlightSession, FlightSummary
from rovpilot.daemon.settings import DaemonSettings
from rovpilot.exceptions import ExitCode
from rovpilot.mission import Mission
from rovpilot.vehicle.params import VehicleParams


@dataclass(frozen=True)
class MissionRun:
    """What to fly and how. ``connect``: the autopilot's URL, or None for the built-in
    firmware_sim (``seed``, ``speedup``; lockstep unless ``realtime``); ``lockstep``: with
    ``connect``, that autopilot is firmware_sim in lockstep; ``log``: the MCAP folder or
    file (None: not recorded); ``live_port``: serve the log's channels live (Foxglove
    WebSocket); ``duration``: fly only this many seconds of mission time (s)."""

    mission: Mission
    params: VehicleParams
    settings: DaemonSettings
    controller: str
    gains: str | None
    vehicle: str | None
    connect: str | None
    log: Path | None
    seed: int = 0
    lockstep: bool = False
    realtime: bool = False
    speedup: float = 1.0
    live_port: int | None = None
    duration: float | None = None


@dataclass
class MissionOutcome:
    """The flight's summary and the analysis of its log (None when nothing was analysed)."""

    summary: FlightSummary
    analysis: dict[str, Any] | None


def fly_mission(run: MissionRun, stack: contextlib.ExitStack, *,
                say: Callable[[str], None],
                progress: Callable[[float, float], None] | None = None,
                on_session: Callable[[FlightSession], None] = lambda s: None
                ) -> MissionOutcome:
    """Fly ``run``; resources are closed with ``stack`` (the log, the link and the built-in
    firmware_sim are closed before the analysis). ``on_session`` gets the session before it
    flies (signal handlers). Raises ``LaunchError`` when the flight cannot begin (a log
    that does not open, no autopilot)."""
    from rovpilot.daemon.builtin import world_for
    from rovpilot.daemon.flight import close_log, gains_flown, open_log
    from rovpilot.exceptions import RovpilotError
    from rovpilot.pilot.stack import build_stack

    builtin = run.connect is None
    lockstep = (not run.realtime) if builtin else run.lockstep
    recorder = loop_rec = None
    live = None
    if run.log is not None and run.live_port is not None:
        from rovpilot.record.live import LiveServer

        live = LiveServer(run.live_port)
        stack.callback(live.close)
        say(f"live view: {live.url} (Foxglove WebSocket)")
    if run.log is not None:
        try:
            recorder, loop_rec = open_log(
                run.log, mission=run.mission.name, controller=run.controller,
                vehicle=run.params.name, seed=run.seed, lockstep=lockstep, live=live,
                gains=gains_flown(run.params.name, run.gains))
        except (RovpilotError, OSError) as exc:
            raise LaunchError(ExitCode.USAGE, f"log {run.log}: {exc}") from exc
        stack.callback(close_log, recorder, say)
    url = run.connect
    if url is None:
        world_dir = recorder.directory if recorder is not None else stack.enter_context(
            scratch_dir())
        url = start_builtin(world_for(run.mission), world_dir,
                            vehicle=run.vehicle or run.mission.vehicle, seed=run.seed,
                            lockstep=lockstep, speedup=run.speedup,
                            truth_dir=recorder.directory if lockstep and recorder is not None
                            else None, stack=stack, say=say)
    settings = run.settings
    say(f"connecting to {url} as {settings.system_id}/{settings.component_id}")
    link = open_link(url, settings)
    stack.callback(link.close)
    session = FlightSession(run.mission, settings, link,
                            build_stack(run.params, run.controller, run.gains),
                            recorder=(recorder, loop_rec) if recorder is not None else None,
                            lockstep=lockstep, say=say, progress=progress,
                            until=run.duration)
    on_session(session)
    summary = session.fly()
    link.close()
    stack.close()  # the built-in firmware_sim stops and closes its truth log
    truth = sorted(recorder.directory.glob("truth_*.mcap")) if (
        builtin and lockstep and recorder is not None) else []  # on the same time base
    return MissionOutcome(summary, session.analyse(truth))
