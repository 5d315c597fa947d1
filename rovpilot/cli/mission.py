"""``rovpilot mission``: validate, show, plot and export mission files and print their JSON
Schema (the vehicle-side actions are in ``mission_remote``)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from rovpilot.cli.common import check_output_file, hms, number, plural
from rovpilot.exceptions import ExitCode


def register(subparsers: Any) -> None:
    """Add ``mission`` and its sub-commands."""
    parser = subparsers.add_parser(
        "mission", help="validate, show and plot mission files; upload and start them on "
                        "a vehicle",
        description="Validate, show and plot mission files; print their JSON Schema; "
                    "upload, list, start, pause, resume and abort missions on a vehicle "
                    "running `rovpilot run --idle` (--connect URL).")
    sub = parser.add_subparsers(dest="mission_command", metavar="ACTION")
    validate = sub.add_parser("validate", help="check mission files (exit 1 when any "
                                                "file has an error)")
    validate.add_argument("files", nargs="+", metavar="FILE")
    validate.add_argument("--strict", action="store_true",
                          help="treat feasibility warnings as errors")
    validate.set_defaults(func=run_validate)
    show = sub.add_parser("show", help="segments, lengths, durations, speeds, feasibility")
    show.add_argument("file", metavar="FILE")
    show.add_argument("--strict", action="store_true",
                      help="treat feasibility warnings as errors (exit 2)")
    show.add_argument("--spans", action="store_true",
                      help="list every primitive span (can be long for wall runs)")
    show.set_defaults(func=run_show)
    plot = sub.add_parser("plot", help="top and side views of the path in the tank")
    plot.add_argument("file", metavar="FILE")
    plot.add_argument("-o", "--output", required=True, metavar="FIG",
                      help="figure to write: .png, .pdf or .svg (the directory must exist)")
    plot.add_argument("--points", type=number(int, min_value=2, max_value=10_000_000),
                      default=20000, help="samples along the mission (default 20000)")
    plot.set_defaults(func=run_plot)
    export = sub.add_parser(
        "export", help="write the mission's path for another tool (--plan: a "
                       "QGroundControl .plan, for QGC's or Cockpit's map)")
    export.add_argument("file", metavar="FILE")
    export.add_argument("--plan", action="store_true", required=True,
                        help="a QGroundControl .plan (JSON; the only format so far)")
    export.add_argument("--origin", required=True, metavar="LAT,LON",
                        help="latitude and longitude (degrees) of the tank's corner "
                             "(x = y = 0)")
    export.add_argument("--heading", type=float, default=0.0, metavar="DEG",
                        help="compass heading of the tank's x axis (degrees, default 0: "
                             "north)")
    export.add_argument("-o", "--output", required=True, metavar="OUT.plan",
                        help="file to write (.plan; the directory must exist)")
    export.set_defaults(func=run_export)
    schema = sub.add_parser("schema", help="print the mission format's JSON Schema")
    schema.set_defaults(func=run_schema)
    from rovpilot.cli import mission_remote

    mission_remote.register(sub)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])


def _load(path: str, strict: bool) -> Any:
    from rovpilot.mission import MissionError, load_mission

    try:
        return load_mission(path, strict=strict)
    except MissionError as exc:
        for issue in exc.issues:
            print(f"error: {issue}", file=sys.stderr)
        return None
    except Exception as exc:  # a validator bug: still one line, and the next file runs
        print(f"error: {path}: internal error while validating ({type(exc).__name__}: "
              f"{exc}); please report it with the file", file=sys.stderr)
        return None


def run_validate(args: argparse.Namespace) -> int:
    failed = 0
    for path in args.files:
        mission = _load(path, args.strict)
        if mission is None:
            failed += 1
            print(f"FAIL {path}")
            continue
        for warning in mission.warnings:
            print(f"warning: {_clarify(warning)}")
        for note in mission.notes:
            print(f"note: {path}: {note}")
        trajectory = mission.trajectory
        print(f"ok   {path}: {mission.name!r}, {plural(len(mission.segments), 'segment')}, "
              f"{_duration(trajectory.duration)}, {plural(len(mission.warnings), 'warning')}")
    return ExitCode.FAILED if failed else ExitCode.OK


def _duration(seconds: float) -> str:
    return hms(seconds)


def run_show(args: argparse.Namespace) -> int:
    from rovpilot.mission.feasibility import describe_limits, speed_limits
    from rovpilot.mission.summary import segment_rows
    from rovpilot.vehicle.loader import load_preset

    mission = _load(args.file, args.strict)
    if mission is None:
        return ExitCode.USAGE
    trajectory = mission.trajectory
    tank = mission.tank
    print(f"mission  {mission.name}  ({mission.source})")
    if mission.description:
        print(f"         {mission.description}")
    print(f"tank     {tank.name} {tank.length:g} x {tank.width:g} x {tank.depth:g} m, origin: "
          f"{mission.origin}")
    size = " x ".join(f"{v:g}" for v in mission.vehicle_size)
    print(f"vehicle  {mission.vehicle} ({size} m)")
    x, y, z, _, _, yaw = mission.start
    print(f"start    ({x:g}, {y:g}, {z:g}) m, heading {_deg(yaw):.1f} deg")
    print(f"duration {_duration(trajectory.duration)} ({trajectory.duration:.1f} s), "
          f"{plural(trajectory.span_count, 'span')}")
    print()
    header = f"{'segment':<24}{'kind':<10}{'spans':>7}{'length m':>11}{'time s':>11}" \
             f"{'speed m/s':>11}{'cruise s':>10}"
    print(header)
    print("-" * len(header))
    for row in segment_rows(trajectory):
        print(f"{row['field']:<24}{row['kind']:<10}{row['spans']:>7}{row['length']:>11.2f}"
              f"{row['time']:>11.1f}{row['speed']:>11}{row['cruise']:>10.1f}")
    if args.spans:
        print()
        for span in trajectory.segment_spans():
            print(f"  #{span.index:<6} {span.field:<24}{span.kind:<8} {span.start:10.2f} .. "
                  f"{span.end:10.2f} s  {span.length:7.2f} m  speed {span.speed:g}  cruise "
                  f"{span.cruise_start:.2f} .. {span.cruise_end:.2f}")
    print()
    limits = speed_limits(load_preset(mission.vehicle))
    if limits:
        print(f"feasibility: {mission.vehicle} maximum steady speeds (body axes)")
        for line in describe_limits(limits):
            print(f"  {_clarify(line)}")
    for warning in mission.warnings:
        print(f"warning: {_clarify(warning)}")
    for note in mission.notes:
        print(f"note: {note}")
    if not mission.warnings:
        print("feasibility: every segment within the vehicle's steady speeds")
    return ExitCode.OK


def _clarify(item: object) -> str:
    """Say which current limits a speed: the supply's, not the water's."""
    return (str(item).replace("limited by current", "limited by the supply current limit")
            .replace("limited by thrust", "limited by thruster thrust"))


def _deg(rad: float) -> float:
    import math

    return math.degrees(rad)


def run_plot(args: argparse.Namespace) -> int:
    from rovpilot.analysis.mission_plot import plot_mission

    output = check_output_file(args.output, "-o", ("png", "pdf", "svg"))
    mission = _load(args.file, False)
    if mission is None:
        return ExitCode.USAGE
    print(f"wrote {plot_mission(mission, output, args.points)}")
    return ExitCode.OK


def _origin(text: str) -> tuple[float, float] | None:
    parts = text.split(",")
    try:
        lat, lon = (float(p) for p in parts)
    except ValueError:
        return None
    return lat, lon


def run_export(args: argparse.Namespace) -> int:
    import json

    from rovpilot.mission.qgc_plan import qgc_plan

    origin = _origin(args.origin)
    if origin is None:
        print(f"error: --origin: {args.origin!r} is not LAT,LON (two numbers, degrees)",
              file=sys.stderr)
        return ExitCode.USAGE
    output = check_output_file(args.output, "-o", ("plan",))
    mission = _load(args.file, False)
    if mission is None:
        return ExitCode.USAGE
    try:
        plan = qgc_plan(mission, origin, args.heading)
    except ValueError as exc:
        print(f"error: --origin/--heading: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    output.write_text(json.dumps(plan, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {output}: {plural(len(plan['mission']['items']), 'waypoint')}")
    return ExitCode.OK


def run_schema(args: argparse.Namespace) -> int:
    import json

    from rovpilot.mission.schema import json_schema

    print(json.dumps(json_schema(), indent=2))
    return ExitCode.OK
