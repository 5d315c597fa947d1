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
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rovpilot.cli.common import positive_float
from rovpilot.cli.flight_args import add_flight_arguments, default_log

if TYPE_CHECKING:  # imported where used: every command builds this parser
    from rovpilot.app.mission_flight import MissionRun


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` sub-command."""
    p = subparsers.add_parser(
        "run", help="the companion daemon: fly a mission over MAVLink (against a built-in "
                    "firmware_sim in lockstep unless --connect is given)")
    add_flight_arguments(p, seed_help="seed of the built-in firmware_sim's disturbance and "
                                      "sensor noise",
                         json_help="print the result as one JSON object",
                         mission_optional=True)
    p.add_argument("--idle", action="store_true",
                   help="the service: keep the link, serve the mission library over MAVLink "
                        "FTP and fly each mission a MAV_CMD_MISSION_START names, until "
                        "SIGTERM (docs/daemon.md)")
    p.add_argument("--mission-dir", metavar="DIR",
                   help="--idle: the mission library (default: the configuration's)")
    p.add_argument("--log-dir", metavar="DIR",
                   help="--idle: where run folders go (default: the configuration's)")
    p.add_argument("--web", type=int, metavar="PORT",
                   help="--idle: serve the web page and its JSON API on PORT (0: any free "
                        "port; default: the configuration's web_port, -1 = none) on "
                        "web_host (default 127.0.0.1; docs/daemon.md)")
    p.add_argument("--connect", metavar="URL",
                   help="autopilot connection: tcp:HOST:PORT, udpin:HOST:PORT, "
                        "udpout:HOST:PORT, /dev/DEVICE[,BAUD] (default: start firmware_sim)")
    p.add_argument("--config", metavar="FILE",
                   help="configuration file (TOML: [daemon], [service]); default: "
                        "$ROVPILOT_CONFIG, ~/.config/rovpilot/rovpilot.toml, "
                        "/etc/rovpilot/rovpilot.toml, the first that exists")
    p.add_argument("--system-id", type=int, help="our MAVLink system id (default 255)")
    p.add_argument("--component-id", type=int, help="our component id (default 191)")
    p.add_argument("--rate", type=float, help="control rate, Hz (default 50)")
    p.add_argument("--configure", action="store_true", default=None,
                   help="set SERVOn_FUNCTION and RC_OVERRIDE_TIME instead of refusing")
    p.add_argument("--set-gcs-sysid", action="store_true", default=None,
                   help="set MAV_GCS_SYSID/SYSID_MYGCS to our system id instead of refusing")
    p.add_argument("--arm", action="store_true", default=None,
                   help="arm the autopilot if it is disarmed (without: a disarmed autopilot "
                        "is refused, exit 3)")
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing key file (64 hex digits or passphrase:TEXT, mode 600; "
                        "rovpilot config keygen): sign the link, drop unsigned frames")
    p.add_argument("--bump-test", action="store_true", default=None,
                   help="before flying, pulse each thruster alone and check that the vehicle "
                        "turns (or accelerates) the way the preset's geometry says")
    p.add_argument("--dead-reckoning", action="store_true", default=None,
                   help="fly a mission that moves horizontally without LOCAL_POSITION_NED "
                        "(the horizontal estimate then drifts; default: wait for it, refuse "
                        "without it)")
    p.add_argument("--anchor", choices=("start", "config"),
                   help="tie the tank frame to the vehicle's pose at start (default) or to "
                        "the configured tank origin in the autopilot's local frame")
    p.add_argument("--on-failsafe", choices=("exit", "hold", "surface"),
                   help="after neutral thrusters: exit (default), hold neutral, or surface")
    p.add_argument("--lockstep", action="store_true",
                   help="with --connect: the autopilot is firmware_sim in --lockstep")
    p.add_argument("--realtime", action="store_true",
                   help="built-in firmware_sim in real time instead of lockstep")
    p.add_argument("--duration", type=positive_float, metavar="S",
                   help="fly only the first S seconds of mission time (after any go-to-start "
                        "transit), then stop as at the end: neutral, log closed, the analysis "
                        "of what was flown, exit 0")
    p.add_argument("--live", type=int, metavar="PORT", help="serve the log's channels live "
                   "(Foxglove WebSocket on 127.0.0.1:PORT, 0 = any)")
    p.add_argument("--speedup", type=float, default=1.0,
                   help="built-in firmware_sim's speed-up with --realtime (default 1). The "
                        "daemon keeps the wall clock, so its rate in vehicle time drops by X: "
                        "for watching a run, not for judging one")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Validate, start up, fly, stop safely, analyse (or, with ``--idle``, the service)."""
    import dataclasses

    from rovpilot.app.mission_flight import MissionRun
    from rovpilot.daemon.exceptions import ExitCode
    from rovpilot.daemon.settings import find_config, load_config
    from rovpilot.exceptions import ConfigError
    from rovpilot.mission import MissionError, load_mission
    from rovpilot.vehicle import load_vehicle

    daemon_overrides: dict[str, Any] = {
        "system_id": args.system_id, "component_id": args.component_id,
        "rate_hz": args.rate, "configure": args.configure,
        "set_gcs_sysid": args.set_gcs_sysid, "arm": args.arm, "bump_test": args.bump_test,
        "dead_reckoning": args.dead_reckoning,
        "anchor": args.anchor, "on_failsafe": args.on_failsafe,
        "signing_key_file": args.signing_key}
    service_overrides = {"connect": args.connect, "vehicle": args.vehicle,
                         "controller": args.controller, "gains": args.gains,
                         "mission_dir": args.mission_dir, "log_dir": args.log_dir,
                         "web_port": args.web}
    try:
        config = load_config(find_config(args.config), daemon=daemon_overrides,
                             service=service_overrides)
    except ConfigError as exc:
        print(f"rovpilot run: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    if config.source and not args.json:
        print(f"rovpilot run: configuration {config.source}", file=sys.stderr)
    builtin = not config.service.connect
    if builtin:  # firmware_sim: we may configure and arm it; its local frame is the tank's
        config = dataclasses.replace(config, daemon=dataclasses.replace(
            config.daemon, configure=True, arm=True, anchor=args.anchor or "config"))
    if args.idle:
        if args.duration is not None:
            print("rovpilot run: --duration is for one mission file, not --idle",
                  file=sys.stderr)
            return ExitCode.USAGE
        if args.mission:
            print("rovpilot run: --idle takes no mission file: missions come from the "
                  "library (rovpilot mission upload)", file=sys.stderr)
            return ExitCode.USAGE
        with contextlib.ExitStack() as stack:
            return _idle(args, config, stack)
    if not args.mission:
        print("rovpilot run: a mission file is needed (or --idle for the service)",
              file=sys.stderr)
        return ExitCode.USAGE
    try:
        mission = load_mission(args.mission, strict=args.strict)
    except MissionError as exc:
        print(exc, file=sys.stderr)
        return ExitCode.USAGE
    for warning in mission.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    try:
        params = load_vehicle(config.service.vehicle or mission.vehicle)
    except (ConfigError, ValueError) as exc:
        print(f"rovpilot run: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    log = None if args.log == "none" else Path(args.log) if args.log else default_log(
        mission.name, config.service.controller, args.seed, "-run")
    with contextlib.ExitStack() as stack:
        return _fly(args, MissionRun(
            mission, params, config.daemon, config.service.controller,
            config.service.gains or None, config.service.vehicle or None,
            config.service.connect or None, log, seed=args.seed, lockstep=args.lockstep,
            realtime=args.realtime, speedup=args.speedup, live_port=args.live,
            duration=args.duration), stack)


def _idle(args: argparse.Namespace, config: Any, stack: contextlib.ExitStack) -> int:
    """The service: idle, serve the library, fly what is started, until SIGTERM."""
    import json

    from rovpilot.app.errors import LaunchError
    from rovpilot.app.service_launch import start_service

    try:
        service = start_service(config, stack, seed=args.seed, speedup=args.speedup,
                                say=_printer(args.json))
    except LaunchError as exc:
        print(f"rovpilot run: {exc}", file=sys.stderr)
        return exc.code
    _install_signals(service, stack)
    code = service.run()
    if args.json:
        print(json.dumps({"exit_code": int(code), "flights": [
            {k: v for k, v in vars(f).items() if k != "analysis"} for f in service.flights]}))
    return int(code)


def _fly(args: argparse.Namespace, run: MissionRun, stack: contextlib.ExitStack) -> int:
    """Fly one mission (``rovpilot.app.mission_flight``) with a progress bar and the
    signals, then print its summary and deviation table."""
    import json

    from rovpilot.analysis.table import format_table
    from rovpilot.app.errors import LaunchError
    from rovpilot.app.mission_flight import fly_mission
    from rovpilot.cli.common import megabytes

    say = _printer(args.json)
    bar = None if args.no_progress or args.json else _bar()
    if bar is not None:
        stack.callback(bar.close)

    def progress(elapsed: float, total: float) -> None:
        if bar is not None:
            bar.total = round(total, 1)
            bar.n = round(elapsed, 1)
            bar.refresh()

    try:
        outcome = fly_mission(run, stack, say=say, progress=progress,
                              on_session=lambda session: _install_signals(session, stack))
    except LaunchError as exc:
        print(f"rovpilot run: {exc}", file=sys.stderr)
        return exc.code
    summary, analysis = outcome.summary, outcome.analysis
    code = summary.exit_code
    if args.json:
        print(json.dumps(summary.to_json()))
    else:
        say(f"{summary.result}: {summary.detail} (exit {code}); flew {summary.flown_s:.1f} s "
            f"in {summary.wall_s:.1f} s of wall time")
        loop = summary.loop
        if "compute_ms" in loop:
            say("loop: {} periods, compute p99 {:.2f} ms, jitter p99 {:.2f} ms, telemetry age "
                "p99 {:.1f} ms, recorder p99 {:.3f} ms, overruns {}".format(
                    loop["periods"], loop["compute_ms"]["p99"], loop["jitter_ms"]["p99"],
                    loop["age_ms"]["p99"], loop.get("record_ms", {}).get("p99", float("nan")),
                    loop.get("overruns", 0)))
        for path in summary.log:
            say(f"log: {path}")
        if summary.log:
            size = megabytes(summary.log)
            say(f"log size: {size:.1f} MB ({size / max(summary.flown_s, 1e-9) * 3600:.0f} MB "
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
