"""``rovpilot identify LOG --vehicle BASE --output FITTED.toml``: fit the vehicle flown in
a log (a ``rovpilot run`` or identification flight) and write it as a vehicle preset, with
gains for it beside it; refuses (exit 1, nothing written) when the fit cannot be trusted.
``rovpilot identify --connect URL --vehicle BASE --output FITTED.toml``: first fly the
excitation on the vehicle with the daemon (``rovpilot.ident.online``), then fit its log.
The logic is in ``rovpilot.ident``."""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from pathlib import Path

from rovpilot.cli.common import positive_float
from rovpilot.exceptions import ExitCode


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``identify`` sub-command."""
    p = subparsers.add_parser(
        "identify", help="fit the vehicle's model (inertia, damping, buoyancy, CG-CB, "
                         "thruster gains) from a flight log and write it as a preset")
    p.add_argument("log", nargs="*", help="the flight's MCAP files or its directory (none "
                                          "with --connect)")
    p.add_argument("--vehicle", required=True,
                   help="base vehicle preset or file (thruster layout, start point)")
    p.add_argument("--output", required=True, metavar="FITTED.toml",
                   help="where to write the fitted vehicle (gains go to FITTED.gains.toml)")
    p.add_argument("--mass", type=float, metavar="KG",
                   help="the vehicle's weighed mass (default: scaled from the base)")
    p.add_argument("--state", choices=("auto", "truth", "estimate"), default="auto",
                   help="state to fit against: /sim/truth, /estimate/state, or truth when "
                        "the log has it (default)")
    p.add_argument("--name", help="name of the fitted preset (default: the output's stem)")
    p.add_argument("--fit-geometry", action="store_true",
                   help="fit each thruster's moment arms too (its position), not the base's: "
                        "for a vehicle whose thrusters sit elsewhere (docs/vehicle.md)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    g = p.add_argument_group("flying the identification (--connect)")
    g.add_argument("--connect", metavar="URL",
                   help="fly the excitation on this autopilot first (tcp:HOST:PORT, "
                        "udpin:HOST:PORT, udpout:HOST:PORT, /dev/DEVICE[,BAUD])")
    g.add_argument("--config", metavar="FILE", help="daemon configuration file (as run)")
    g.add_argument("--configure", action="store_true", default=None,
                   help="set SERVOn_FUNCTION and RC_OVERRIDE_TIME instead of refusing")
    g.add_argument("--arm", action="store_true", default=None,
                   help="arm the autopilot if it is disarmed")
    g.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key file")
    g.add_argument("--lockstep", action="store_true",
                   help="the autopilot is firmware_sim in --lockstep")
    g.add_argument("--depth", type=positive_float, default=2.0, metavar="M",
                   help="working depth of the excitation (default 2 m)")
    g.add_argument("--tank", default="cabin", help="tank the vehicle is in: cabin or pool")
    g.add_argument("--thrust-fraction", type=positive_float, default=0.5, metavar="F",
                   help="peak demand as a fraction of each DOF's authority (default 0.5)")
    g.add_argument("--tilt", type=positive_float, default=20.0, metavar="DEG",
                   help="size the roll and pitch excitation to tilt the base vehicle this "
                        "far against its restoring moment (default 20 deg; more for a "
                        "vehicle stiffer than its base)")
    g.add_argument("--step", type=positive_float, default=4.0, metavar="S",
                   help="length of each half-doublet (default 4 s)")
    g.add_argument("--level-hold", action="store_true",
                   help="hold roll and pitch level while the other DOFs are excited (a "
                        "vehicle whose thrusters pitch it more than the base says)")
    g.add_argument("--log-dir", metavar="DIR",
                   help="where the flight's log goes (default: FITTED-flight/ beside the "
                        "output)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Identify, print the report; 0 written, 1 refused, 2 bad input."""
    from rovpilot.exceptions import RovpilotError
    from rovpilot.ident.data import IdentDataError
    from rovpilot.ident.identify import identify, report, write_preset
    from rovpilot.record.reader import LogReadError
    from rovpilot.vehicle.loader import load_vehicle

    output = Path(args.output)
    if output.exists() and not args.force:
        print(f"rovpilot identify: {output} exists (use --force)", file=sys.stderr)
        return ExitCode.USAGE
    if args.mass is not None and not args.mass > 0.0:
        print("rovpilot identify: --mass must be > 0", file=sys.stderr)
        return ExitCode.USAGE
    if bool(args.connect) == bool(args.log):
        print("rovpilot identify: give a flight log or --connect URL (one of them)",
              file=sys.stderr)
        return ExitCode.USAGE
    if args.connect and not args.thrust_fraction <= 1.0:
        print("rovpilot identify: --thrust-fraction must be in (0, 1]", file=sys.stderr)
        return ExitCode.USAGE
    logs = list(args.log)
    if args.connect:
        code, logs = _fly(args, output)
        if code:
            return code
    try:
        base = load_vehicle(args.vehicle)
        ident = identify(logs, base, args.name or output.stem, args.mass, args.state,
                         args.fit_geometry)
    except (IdentDataError, LogReadError, RovpilotError, OSError, ValueError) as exc:
        print(f"rovpilot identify: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    print("\n".join(report(ident)))
    if not ident.trusted:
        print(f"rovpilot identify: not writing {output}: the fit cannot be trusted",
              file=sys.stderr)
        return ExitCode.FAILED
    command = shlex.join(["rovpilot", "identify", *logs, "--vehicle", args.vehicle,
                          "--output", args.output,
                          *(["--mass", str(args.mass)] if args.mass is not None else []),
                          *(["--state", args.state] if args.state != "auto" else []),
                          *(["--fit-geometry"] if args.fit_geometry else [])])
    vehicle_path, gains_path = write_preset(ident, output, command)
    print(f"wrote {vehicle_path} and {gains_path}; fly it with --vehicle {vehicle_path} "
          f"--gains {gains_path}")
    return ExitCode.OK


def _fly(args: argparse.Namespace, output: Path) -> tuple[int, list[str]]:
    """Fly the identification with the daemon; (exit code, 0 when it completed; the log
    files). The link, signals and log are the daemon's, as for ``rovpilot run``."""
    import contextlib

    from rovpilot.cli.flight_args import open_link
    from rovpilot.cli.run import _install_signals
    from rovpilot.daemon.settings import find_config, load_config
    from rovpilot.exceptions import ConfigError, RovpilotError
    from rovpilot.files import child_path
    from rovpilot.ident.online import fly_identification, standard_plan
    from rovpilot.vehicle.loader import load_vehicle
    from rovpilot.world import named_tank

    def say(line: str) -> None:
        print(f"rovpilot identify: {line}", file=sys.stderr, flush=True)

    try:
        config = load_config(find_config(args.config), daemon={
            "configure": args.configure, "arm": args.arm,
            "signing_key_file": args.signing_key}, service={"connect": args.connect})
        base = load_vehicle(args.vehicle)
        tank = named_tank(args.tank)
        plan = standard_plan(base, args.thrust_fraction, args.step, math.radians(args.tilt))
    except (ConfigError, RovpilotError, OSError, ValueError) as exc:
        print(f"rovpilot identify: {exc}", file=sys.stderr)
        return int(ExitCode.USAGE), []
    if not args.depth < tank.depth - 1.0:
        print(f"rovpilot identify: --depth {args.depth:g} m leaves less than 1 m to the "
              f"{tank.name}'s floor ({tank.depth:g} m)", file=sys.stderr)
        return int(ExitCode.USAGE), []
    log = Path(args.log_dir) if args.log_dir else child_path(
        output.parent, f"{output.stem}-flight")
    settings = config.daemon
    say(f"connecting to {args.connect} as {settings.system_id}/{settings.component_id}")
    link = open_link(args.connect, settings, "identify")
    if isinstance(link, ExitCode):  # a bad key file (2) or no connection (3), said
        return int(link), []
    with contextlib.ExitStack() as stack:
        stack.callback(link.close)
        try:
            flight = fly_identification(
                link, base, settings, plan, tank, args.depth, log, lockstep=args.lockstep,
                level_hold=args.level_hold, say=say,
                signals=lambda session: _install_signals(session, stack))
        except (RovpilotError, OSError) as exc:
            print(f"rovpilot identify: log {log}: {exc}", file=sys.stderr)
            return int(ExitCode.USAGE), []
    summary = flight.summary
    say(f"flight: {summary.result}: {summary.detail} (exit {summary.exit_code}); "
        f"neutral confirmed: {'yes' if summary.neutral_confirmed else 'no'}")
    for path in flight.paths:
        say(f"log: {path}")
    if summary.exit_code != ExitCode.COMPLETED:
        say("not fitting: the identification flight did not complete")
        return int(summary.exit_code), []
    return int(ExitCode.OK), [str(p) for p in flight.paths]
