"""``rovpilot sim MISSION.toml``: fly a mission in process and print its deviation summary."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from rovpilot.cli.flight_args import add_flight_arguments, default_log


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``sim`` sub-command."""
    p = subparsers.add_parser(
        "sim", help="fly a mission file in process (plant, sensors, controller, thrusters), "
                    "record it to MCAP and print the deviation summary")
    add_flight_arguments(p, seed_help="seed of disturbance and sensor noise",
                         json_help="print the analysis as one JSON object")
    p.add_argument("--disturbance", choices=("none", "gaussian", "paper"), default="gaussian",
                   help="gaussian: 2 N / 0.2 N m sigma held 1 s (default); paper: K*rand")
    p.add_argument("--K", type=float, default=1.0, help="K of the paper's K*rand (default 1)")
    p.add_argument("--current", type=float, nargs=3, metavar=("N", "E", "D"),
                   default=(0.0, 0.0, 0.0), help="steady water current (m/s, NED)")
    p.add_argument("--perturb", type=float, default=10.0, metavar="PCT",
                   help="model error of the simulated vehicle: added mass and damping +PCT %%, "
                        "mass +PCT/2 %% (default 10; 0 = exact model)")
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
    p.add_argument("--duration", type=float, help="seconds to fly (default: mission + 5 s)")
    p.add_argument("--control-rate", type=float, default=50.0, help="Hz (default 50)")
    p.add_argument("--plant-rate", type=float, default=200.0, help="Hz (default 200)")
    p.add_argument("--record-every", type=int, default=1, metavar="N",
                   help="record every N-th control step (long runs)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Validate, fly, record, analyse."""
    import json

    from tqdm import tqdm

    from rovpilot.analysis.run import analyze_run
    from rovpilot.analysis.table import format_table, json_safe
    from rovpilot.exceptions import ConfigError
    from rovpilot.mission import MissionError, load_mission
    from rovpilot.sim.mission_run import FlightOptions, fly_mission
    from rovpilot.sim.sensor_suite import SensorSetup
    from rovpilot.vehicle.disturbance import DisturbanceConfig, PerturbationConfig

    try:
        mission = load_mission(args.mission, strict=args.strict)
    except MissionError as exc:
        print(exc, file=sys.stderr)
        return 1
    for warning in mission.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    sonars = tuple(s for s in args.sonars.split(",") if s and s != "none")
    if args.disturbance == "paper":
        disturbance = DisturbanceConfig(mode="paper", K=args.K, current_ned=tuple(args.current))
    elif args.disturbance == "gaussian":
        disturbance = DisturbanceConfig(mode="gaussian", sigma=(2.0, 2.0, 2.0, 0.2, 0.2, 0.2),
                                        hold_time=1.0, current_ned=tuple(args.current))
    else:
        disturbance = DisturbanceConfig(current_ned=tuple(args.current))
    pct = args.perturb / 100.0
    perturbation = PerturbationConfig(mass=pct / 2, added_mass=pct, damping=pct) if pct else None
    try:
        options = FlightOptions(
            controller=args.controller, gains=args.gains, vehicle=args.vehicle, seed=args.seed,
            control_rate=args.control_rate, plant_rate=args.plant_rate,
            disturbance=disturbance, perturbation=perturbation, estimator=args.estimator,
            sensors=SensorSetup(sonars=sonars, dvl=args.dvl), duration=args.duration,
            record_every=args.record_every, live_port=args.live)
    except ValueError as exc:
        print(f"rovpilot sim: {exc}", file=sys.stderr)
        return 2
    log = None if args.log == "none" else Path(args.log) if args.log else default_log(
        mission.name, args.controller, args.seed)
    print(f"flying {mission.name} ({mission.source}) with {args.controller}, vehicle "
          f"{options.vehicle or mission.vehicle}, seed {args.seed}, estimator "
          f"{args.estimator}, disturbance {args.disturbance}", file=sys.stderr)
    bar = None if args.no_progress else tqdm(total=1000, unit="‰", file=sys.stderr,
                                             desc="sim", leave=False)

    def progress(fraction: float) -> None:
        if bar is not None:
            bar.n = int(1000 * fraction)
            bar.refresh()

    started = time.perf_counter()
    try:
        flight = fly_mission(mission, options, log, progress)
    except (ConfigError, ValueError) as exc:
        print(f"rovpilot sim: {exc}", file=sys.stderr)
        return 2
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - started
    print(f"flew {flight.duration:.1f} s of vehicle time in {wall:.1f} s of wall time "
          f"({flight.duration / max(wall, 1e-9):.0f}x real time)", file=sys.stderr)
    if flight.collision is not None:
        print(f"FAILED: {flight.collision}", file=sys.stderr)
    if flight.run is not None and flight.run.diverged:
        print(f"FAILED: diverged at t = {flight.run.diverged_at:.2f} s", file=sys.stderr)
    if not flight.log_paths:
        summary = flight.run.summary() if flight.run is not None else {}
        print(json.dumps(json_safe(summary), indent=None if args.json else 2))
        return 0 if flight.collision is None else 1
    for path in flight.log_paths:
        print(f"log: {path}", file=sys.stderr)
    if flight.dropped:
        print(f"warning: the recorder dropped {flight.dropped} samples", file=sys.stderr)
    result, _ = analyze_run(flight.log_paths, progress=False)
    print(json.dumps(json_safe(result)) if args.json else format_table(result))
    failed = flight.collision is not None or (flight.run is not None and flight.run.diverged)
    return 1 if failed else 0
