"""``rovpilot sim MISSION.toml``: fly a mission in process and print its deviation summary."""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from rovpilot.cli.common import (
    UserError,
    check_log_target,
    check_output_dir,
    hms,
    megabytes,
    nonnegative_float,
    number,
    positive_float,
    positive_int,
    vehicle_time_bar,
)
from rovpilot.cli.flight_args import add_flight_arguments, default_log
from rovpilot.exceptions import ExitCode

#: Runs up to this long (s of vehicle time) record every control step by default.
FULL_RATE_UP_TO_S = 2 * 3600.0
#: ``--record-every`` for longer runs: every 10th step (5 Hz at 50 Hz control).
LONG_RUN_RECORD_EVERY = 10
#: Default ``--viz-period``: /vehicle/pose and /tf for Foxglove at 2 Hz of vehicle time.
DEFAULT_VIZ_PERIOD_S = 0.5


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``sim`` sub-command."""
    p = subparsers.add_parser(
        "sim", help="fly a mission file in process (plant, sensors, controller, thrusters), "
                    "record it to MCAP and print the deviation summary")
    add_flight_arguments(p, seed_help="seed of disturbance and sensor noise",
                         json_help="print the analysis as one JSON object")
    p.add_argument("--disturbance", choices=("none", "gaussian", "paper"), default="gaussian",
                   help="gaussian: 2 N / 0.2 N m sigma held 1 s (default); paper: K*rand")
    p.add_argument("--K", type=nonnegative_float, default=1.0,
                   help="K of the paper's K*rand, >= 0 (default 1)")
    p.add_argument("--current", type=number(float, min_value=-3.0, max_value=3.0), nargs=3,
                   metavar=("N", "E", "D"), default=(0.0, 0.0, 0.0),
                   help="steady water current (m/s, NED, each -3 .. 3)")
    p.add_argument("--perturb", type=number(float, min_value=-50.0, max_value=100.0),
                   default=10.0, metavar="PCT",
                   help="model error of the simulated vehicle: added mass and damping +PCT %%, "
                        "mass +PCT/2 %%, -50 .. 100 (default 10; 0 = exact model)")
    p.add_argument("--live", type=int, metavar="PORT", help="serve the log's channels live "
                   "(Foxglove WebSocket on 127.0.0.1:PORT, 0 = any) and fly in real time")
    p.add_argument("--estimator", choices=("sensors", "truth"), default="sensors",
                   help="sensors: IMU, attitude, depth and sonars through the navigator "
                        "(default); truth: perfect state")
    p.add_argument("--sonars", default="port,forward,aft",
                   help="sonar mountings, comma-separated from forward, aft, port, "
                        "starboard, or 'none' (default port,forward,aft)")
    p.add_argument("--no-dvl", dest="dvl", action="store_false",
                   help="fly without the DVL-like velocity source (IMU, depth and sonars only: "
                        "along-track position then drifts where no sonar reaches a wall)")
    p.add_argument("--duration", type=positive_float,
                   help="seconds of vehicle time to fly, > 0 (default: mission + 5 s)")
    p.add_argument("--control-rate", type=positive_float, default=50.0,
                   help="control rate, Hz (default 50)")
    p.add_argument("--plant-rate", type=positive_float, default=200.0,
                   help="plant rate, Hz, a whole multiple of the control rate (default 200)")
    p.add_argument("--record-every", type=_record_every, default=None, metavar="N",
                   help="record every N-th control step (default: every step for runs up to "
                        f"{FULL_RATE_UP_TO_S / 3600:g} h, about 250 MB per hour; every "
                        f"{LONG_RUN_RECORD_EVERY}th for longer runs, about 25 MB per hour)")
    p.add_argument("--viz-period", type=positive_float, default=DEFAULT_VIZ_PERIOD_S,
                   metavar="S", help="seconds of vehicle time between /vehicle/pose and /tf "
                                     f"messages for Foxglove (default {DEFAULT_VIZ_PERIOD_S:g})")
    p.set_defaults(func=run)


def _record_every(text: str) -> int:
    return int(positive_int(text))


def record_every_for(duration_s: float, given: int | None) -> int:
    """``--record-every``: as given, else 1 up to ``FULL_RATE_UP_TO_S`` and
    ``LONG_RUN_RECORD_EVERY`` beyond."""
    if given is not None:
        return given
    return 1 if duration_s <= FULL_RATE_UP_TO_S else LONG_RUN_RECORD_EVERY


def _check_rates(control_rate: float, plant_rate: float) -> None:
    ratio = plant_rate / control_rate
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        raise UserError(f"--plant-rate {plant_rate:g} Hz must be a whole multiple of "
                        f"--control-rate {control_rate:g} Hz (e.g. 200 and 50)")


def run(args: argparse.Namespace) -> int:
    """Validate, fly, record, analyse; 0 ok, 1 collision or divergence, 2 bad input."""
    from rovpilot.mission import MissionError, load_mission
    from rovpilot.sim.mission_run import FlightOptions
    from rovpilot.sim.sensor_suite import SensorSetup
    from rovpilot.vehicle.disturbance import DisturbanceConfig, PerturbationConfig

    _check_rates(args.control_rate, args.plant_rate)
    if args.seed < 0:
        raise UserError(f"--seed must be >= 0, got {args.seed}")
    log_arg = None if args.log == "none" else args.log
    if log_arg is not None:
        check_log_target(log_arg)
    elif args.log is None:  # the default, logs/<run>/ under the current directory
        check_output_dir("logs", "default log folder")
    try:
        mission = load_mission(args.mission, strict=args.strict)
    except MissionError as exc:
        print(exc, file=sys.stderr)
        return ExitCode.USAGE
    for warning in mission.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    duration = args.duration if args.duration is not None else \
        mission.trajectory.duration + 5.0
    every = record_every_for(duration, args.record_every)
    if args.record_every is None and every > 1 and args.log != "none":
        print(f"recording every {every}th control step ({args.control_rate / every:g} Hz) "
              f"for this {hms(duration)} run; --record-every 1 records every step",
              file=sys.stderr)
    sonars = tuple(s for s in args.sonars.split(",") if s and s != "none")
    if args.disturbance == "paper":
        disturbance = DisturbanceConfig(mode="paper", K=args.K, current_ned=tuple(args.current))
    elif args.disturbance == "gaussian":
        disturbance = DisturbanceConfig.everyday(current_ned=tuple(args.current))
    else:
        disturbance = DisturbanceConfig(current_ned=tuple(args.current))
    pct = args.perturb / 100.0
    perturbation = PerturbationConfig.scaled(pct) if pct else None
    try:
        options = FlightOptions(
            controller=args.controller, gains=args.gains, vehicle=args.vehicle, seed=args.seed,
            control_rate=args.control_rate, plant_rate=args.plant_rate,
            disturbance=disturbance, perturbation=perturbation, estimator=args.estimator,
            sensors=SensorSetup(sonars=sonars, dvl=args.dvl), duration=args.duration,
            record_every=every, viz_period_s=args.viz_period, live_port=args.live)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    # --log none: record to a scratch directory for the same table, keep nothing
    scratch = tempfile.TemporaryDirectory(prefix="rovpilot-sim-") if log_arg is None \
        and args.log == "none" else None
    log = Path(scratch.name) if scratch is not None else Path(log_arg) if log_arg \
        else default_log(mission.name, args.controller, args.seed)
    try:
        return _fly(args, mission, options, log, duration, keep=scratch is None)
    finally:
        if scratch is not None:
            scratch.cleanup()


def _fly(args: argparse.Namespace, mission: Any, options: Any, log: Path, duration: float,
         keep: bool) -> int:
    """Fly, report the log and print the deviation table."""
    import json

    from rovpilot.analysis.run import analyze_run
    from rovpilot.analysis.table import format_table, json_safe
    from rovpilot.exceptions import ConfigError
    from rovpilot.record.reader import default_workers
    from rovpilot.record.recorder import RecorderError
    from rovpilot.sim.mission_run import fly_mission

    if log.suffix == ".mcap":
        print(f"recording to {log.parent / (log.stem + '_NNNN.mcap')} (parts numbered from "
              "0000)", file=sys.stderr)
    print(f"flying {mission.name} ({mission.source}) with {args.controller}, vehicle "
          f"{options.vehicle or mission.vehicle}, seed {args.seed}, estimator "
          f"{args.estimator}, disturbance {args.disturbance}", file=sys.stderr)
    bar = vehicle_time_bar(duration, "sim", not args.no_progress)

    def progress(fraction: float) -> None:
        if bar is not None:
            bar.n = round(fraction * duration, 1)  # type: ignore[attr-defined]
            bar.refresh()  # type: ignore[attr-defined]

    started = time.perf_counter()
    try:
        flight = fly_mission(mission, options, log, progress)
    except (ConfigError, ValueError) as exc:
        raise UserError(str(exc)) from None
    except (RecorderError, OSError) as exc:
        raise UserError(f"cannot record to {log}: {exc}") from None
    finally:
        if bar is not None:
            bar.close()  # type: ignore[attr-defined]
    wall = time.perf_counter() - started
    print(f"flew {flight.duration:.1f} s of vehicle time in {wall:.1f} s of wall time "
          f"({flight.duration / max(wall, 1e-9):.0f}x real time)", file=sys.stderr)
    if flight.collision is not None:
        print(f"FAILED: {flight.collision}", file=sys.stderr)
    if flight.run is not None and flight.run.diverged:
        print(f"FAILED: diverged at t = {flight.run.diverged_at:.2f} s", file=sys.stderr)
    failed = flight.collision is not None or (flight.run is not None and flight.run.diverged)
    if not flight.log_paths:
        return ExitCode.FAILED if failed else ExitCode.OK
    if keep:
        size = megabytes(flight.log_paths)
        hours = max(flight.duration, 1e-9) / 3600.0
        for path in flight.log_paths:
            print(f"log: {path}", file=sys.stderr)
        print(f"log size: {size:.1f} MB ({size / hours:.0f} MB per hour of vehicle time)",
              file=sys.stderr)
    if flight.dropped:
        print(f"warning: the recorder dropped {flight.dropped} samples", file=sys.stderr)
    result, _ = analyze_run(flight.log_paths, progress=False, workers=default_workers())
    print(json.dumps(json_safe(result)) if args.json else format_table(result))
    return ExitCode.FAILED if failed else ExitCode.OK
