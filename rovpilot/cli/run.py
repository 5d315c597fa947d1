"""``rovpilot run MISSION.toml``: the companion daemon. Flies a mission over MAVLink.

With ``--connect URL`` it talks to that autopilot (ArduSub on a vehicle, ArduSub SITL, or a
firmware_sim started separately). Without it, it starts firmware_sim as a child process in
lockstep on a free loopback port, with a world made from the mission (tank, start pose,
DVL, port sonar, disturbance and model error as ``rovpilot sim`` uses), flies against it and
stops it afterwards. Ends with the MCAP log and the deviation table of ``rovpilot
analyze``.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import time
from pathlib import Path
from typing import Any

from rovpilot.cli.flight_args import add_flight_arguments, default_log


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``run`` sub-command."""
    p = subparsers.add_parser(
        "run", help="the companion daemon: fly a mission over MAVLink (against a built-in "
                    "firmware_sim in lockstep unless --connect is given)")
    add_flight_arguments(p, seed_help="seed of the built-in firmware_sim's disturbance and "
                                      "sensor noise",
                         json_help="print the result as one JSON object")
    p.add_argument("--connect", metavar="URL",
                   help="autopilot connection: tcp:HOST:PORT, udpin:HOST:PORT, "
                        "udpout:HOST:PORT, /dev/DEVICE[,BAUD] (default: start firmware_sim)")
    p.add_argument("--config", metavar="FILE", help="daemon settings ([daemon] table, TOML)")
    p.add_argument("--system-id", type=int, help="our MAVLink system id (default 255)")
    p.add_argument("--component-id", type=int, help="our component id (default 191)")
    p.add_argument("--rate", type=float, help="control rate, Hz (default 50)")
    p.add_argument("--configure", action="store_true", default=None,
                   help="set SERVOn_FUNCTION and RC_OVERRIDE_TIME instead of refusing")
    p.add_argument("--set-gcs-sysid", action="store_true", default=None,
                   help="set MAV_GCS_SYSID/SYSID_MYGCS to our system id instead of refusing")
    p.add_argument("--arm", action="store_true", default=None, help="arm before the mission")
    p.add_argument("--bump-test", action="store_true", default=None,
                   help="before flying, pulse each thruster alone and check that the vehicle "
                        "turns (or accelerates) the way the preset's geometry says")
    p.add_argument("--anchor", choices=("start", "config"),
                   help="tie the tank frame to the vehicle's pose at start (default) or to "
                        "the configured tank origin in the autopilot's local frame")
    p.add_argument("--on-failsafe", choices=("exit", "hold", "surface"),
                   help="after neutral thrusters: exit (default), hold neutral, or surface")
    p.add_argument("--lockstep", action="store_true",
                   help="with --connect: the autopilot is firmware_sim in --lockstep")
    p.add_argument("--realtime", action="store_true",
                   help="built-in firmware_sim in real time instead of lockstep")
    p.add_argument("--live", type=int, metavar="PORT", help="serve the log's channels live "
                   "(Foxglove WebSocket on 127.0.0.1:PORT, 0 = any)")
    p.add_argument("--speedup", type=float, default=1.0,
                   help="built-in firmware_sim's speed-up with --realtime (default 1). The "
                        "daemon keeps the wall clock, so its rate in vehicle time drops by X: "
                        "for watching a run, not for judging one")
    p.set_defaults(func=run)


def world_for(mission: Any) -> str:
    """A firmware_sim world file (TOML text) for ``mission``: its tank and start pose, a
    DVL, a port-looking sonar, and the disturbance and model error ``rovpilot sim`` uses."""
    import math

    t = mission.tank
    x, y, z = (float(v) for v in mission.start[:3])
    yaw = math.degrees(float(mission.start[5]))
    return "\n".join([
        "# made by rovpilot run for the built-in firmware_sim",
        f"[tank]\nlength = {t.length!r}\nwidth = {t.width!r}\ndepth = {t.depth!r}",
        f"[start]\nposition = [{x!r}, {y!r}, {z!r}]\nattitude_deg = [0.0, 0.0, {yaw!r}]",
        '[disturbance]\nmode = "gaussian"\nsigma = [2.0, 2.0, 2.0, 0.2, 0.2, 0.2]\n'
        "hold_time = 1.0",
        "[perturbation]\nmass = 0.05\nadded_mass = 0.1\ndamping = 0.1",
        "[sensors.dvl]\nenabled = true",
        "[sensors.rangefinder]\nenabled = true\ndirection = [0.0, -1.0, 0.0]",
        "",
    ])


def run(args: argparse.Namespace) -> int:
    """Validate, start up, fly, stop safely, analyse."""
    import json

    from rovpilot.daemon.exceptions import ExitCode
    from rovpilot.daemon.settings import DaemonSettings, load_settings
    from rovpilot.exceptions import ConfigError
    from rovpilot.mission import MissionError, load_mission
    from rovpilot.vehicle import load_vehicle

    try:
        mission = load_mission(args.mission, strict=args.strict)
    except MissionError as exc:
        print(exc, file=sys.stderr)
        return ExitCode.USAGE
    for warning in mission.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    builtin = args.connect is None
    overrides: dict[str, Any] = {
        "system_id": args.system_id, "component_id": args.component_id,
        "rate_hz": args.rate, "configure": True if builtin else args.configure,
        "set_gcs_sysid": args.set_gcs_sysid, "arm": args.arm, "bump_test": args.bump_test,
        # firmware_sim's local frame is the tank frame: its corner at the local origin
        "anchor": args.anchor or ("config" if builtin else None),
        "on_failsafe": args.on_failsafe}
    try:
        params = load_vehicle(args.vehicle or mission.vehicle)
        if args.config:
            settings = load_settings(args.config, **overrides)
        else:
            settings = DaemonSettings(**{k: v for k, v in overrides.items() if v is not None})
    except (ConfigError, ValueError) as exc:
        print(f"rovpilot run: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    log = None if args.log == "none" else Path(args.log) if args.log else default_log(
        mission.name, args.controller, args.seed, "-run")
    with contextlib.ExitStack() as stack:
        return _fly(args, mission, params, settings, log, builtin, stack, json)


def _fly(args: argparse.Namespace, mission: Any, params: Any, settings: Any, log: Path | None,
         builtin: bool, stack: contextlib.ExitStack, json: Any) -> int:
    from rovpilot.analysis.run import analyze_run
    from rovpilot.analysis.table import format_table, json_safe
    from rovpilot.cli.common import megabytes
    from rovpilot.control.gains import gains_for_vehicle
    from rovpilot.daemon.exceptions import ExitCode
    from rovpilot.daemon.runner import Daemon
    from rovpilot.daemon.vehicle_link import VehicleLink
    from rovpilot.exceptions import RovpilotError
    from rovpilot.record import Recorder
    from rovpilot.record.loop import LoopRecorder

    say = _printer(args.json)
    lockstep = (not args.realtime) if builtin else args.lockstep
    recorder = loop_rec = None
    live = None
    if log is not None and args.live is not None:
        from rovpilot.record.live import LiveServer

        live = LiveServer(args.live)
        stack.callback(live.close)
        say(f"live view: {live.url} (Foxglove WebSocket)")
    if log is not None:
        try:
            recorder = Recorder(log, overflow="block" if lockstep else "drop", metadata={
                "mission": mission.name, "controller": args.controller,
                "vehicle": params.name, "seed": str(args.seed), "source": "rovpilot run"},
                # real time runs on the monotonic clock: stamp the log with the epoch's date
                time_offset_ns=0 if lockstep else time.time_ns() - time.monotonic_ns(),
                live=live)
        except (RovpilotError, OSError) as exc:
            print(f"rovpilot run: log {log}: {exc}", file=sys.stderr)
            return ExitCode.USAGE
        stack.callback(recorder.close)
        loop_rec = LoopRecorder(recorder, controller=args.controller)
    url = args.connect
    if builtin:
        from firmware_sim.client import spawn

        world_dir = recorder.directory if recorder is not None else Path(
            stack.enter_context(_tempdir()))
        world = world_dir / "world.toml"
        world.write_text(world_for(mission), encoding="utf-8")
        sim_args = ["--endpoint", "tcpin:127.0.0.1:0", "--vehicle", args.vehicle or
                    mission.vehicle, "--seed", str(args.seed), "--world", str(world)]
        sim_args += ["--lockstep", "--lockstep-timeout", "5"] if lockstep else [
            "--speedup", str(args.speedup)]
        if lockstep and recorder is not None:  # same time base: the truth beside our log
            sim_args += ["--truth-log", str(recorder.directory)]
        try:
            child = spawn(sim_args, die_with_parent=True)
        except (RuntimeError, TimeoutError) as exc:
            print(f"rovpilot run: the built-in firmware_sim did not start: {exc}",
                  file=sys.stderr)
            return ExitCode.STARTUP
        stack.callback(child.stop)
        say(f"firmware_sim started (pid {child.process.pid}, " + (
            "lockstep" if lockstep else f"real time x{args.speedup:g}") + ")")
        url = f"tcp:127.0.0.1:{child.tcp_port}"
    else:
        child = None
    say(f"connecting to {url} as {settings.system_id}/{settings.component_id}")
    try:
        link = VehicleLink(url, time.monotonic, system_id=settings.system_id,
                           component_id=settings.component_id)
    except (ConnectionError, OSError, ValueError) as exc:
        print(f"rovpilot run: {exc}", file=sys.stderr)
        return ExitCode.STARTUP
    stack.callback(link.close)
    bar = None if args.no_progress or args.json else _bar()
    if bar is not None:
        stack.callback(bar.close)

    def progress(elapsed: float, total: float) -> None:
        if bar is not None:
            bar.total = round(total, 1)
            bar.n = round(elapsed, 1)
            bar.refresh()

    daemon = Daemon(mission, settings, link, params=params, controller=args.controller,
                    gains=args.gains or gains_for_vehicle(params.name), lockstep=lockstep,
                    recorder=loop_rec, say=say, progress=progress)
    _install_signals(daemon, stack)
    started = time.perf_counter()
    result = daemon.run()
    wall = time.perf_counter() - started
    if bar is not None:
        bar.close()
    link.close()
    if recorder is not None:
        recorder.close()
    if child is not None:
        child.stop()  # firmware_sim closes its truth log
    summary: dict[str, Any] = {
        "exit_code": int(result.code), "result": result.kind, "detail": result.detail,
        "flown_s": result.flown, "wall_s": wall, "neutral_confirmed": result.neutral_confirmed,
        "startup": result.checks, "loop": result.stats, "telemetry": result.telemetry,
        "log": [str(p) for p in (recorder.paths if recorder is not None else [])]}
    if recorder is not None:
        summary["recorder_dropped"] = recorder.dropped
    code = result.code
    analysis = None
    if recorder is not None and result.flown > 0:
        paths = list(recorder.paths)
        if builtin and lockstep:  # firmware_sim's truth, on the same time base
            paths += sorted(recorder.directory.glob("truth_*.mcap"))
            summary["log"] = [str(p) for p in paths]
        try:
            analysis, _ = analyze_run(paths, progress=False)
        except Exception as exc:  # analysis is a report; a failure must not hide the run
            say(f"analysis failed: {exc}")
    if args.json:
        summary["analysis"] = analysis
        print(json.dumps(json_safe(summary)))
    else:
        say(f"{result.kind}: {result.detail} (exit {int(code)}); flew {result.flown:.1f} s "
            f"in {wall:.1f} s of wall time")
        loop = result.stats
        if "compute_ms" in loop:
            say("loop: {} periods, compute p99 {:.2f} ms, jitter p99 {:.2f} ms, telemetry age "
                "p99 {:.1f} ms, recorder p99 {:.3f} ms, overruns {}".format(
                    loop["periods"], loop["compute_ms"]["p99"], loop["jitter_ms"]["p99"],
                    loop["age_ms"]["p99"], loop.get("record_ms", {}).get("p99", float("nan")),
                    loop.get("overruns", 0)))
        for path in summary["log"]:
            say(f"log: {path}")
        if summary["log"]:
            size = megabytes(summary["log"])
            say(f"log size: {size:.1f} MB ({size / max(result.flown, 1e-9) * 3600:.0f} MB "
                "per hour of vehicle time)")
        if analysis is not None:
            print(format_table(analysis))
    return int(code)


def _printer(quiet: bool) -> Any:
    def say(line: str) -> None:
        print(f"rovpilot run: {line}", file=sys.stderr, flush=True)

    return say


def _bar() -> Any:
    from tqdm import tqdm

    return tqdm(total=1.0, unit="s", file=sys.stderr, desc="mission (vehicle s)", leave=False,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} s "
                           "[{elapsed}<{remaining}]")


@contextlib.contextmanager
def _tempdir() -> Any:
    import tempfile

    with tempfile.TemporaryDirectory(prefix="rovpilot-run-") as d:
        yield d


def _install_signals(daemon: Any, stack: contextlib.ExitStack) -> None:
    """SIGINT/SIGTERM stop (neutral first), SIGUSR1 pauses, SIGUSR2 resumes."""
    def stop(signum: int, frame: object) -> None:
        daemon.request_stop(signal.Signals(signum).name)

    def pause(signum: int, frame: object) -> None:
        daemon.pending_pause = signum == signal.SIGUSR1

    old = {sig: signal.signal(sig, handler) for sig, handler in (
        (signal.SIGINT, stop), (signal.SIGTERM, stop), (signal.SIGUSR1, pause),
        (signal.SIGUSR2, pause))}
    stack.callback(lambda: [signal.signal(s, h) for s, h in old.items()])
