"""``rovpilot replay LOG``: a daemon log's telemetry through today's navigator and
controller, offline; how the commands differ from those the vehicle got."""

from __future__ import annotations

import argparse
import sys

from rovpilot.exceptions import ExitCode


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``replay`` sub-command."""
    p = subparsers.add_parser(
        "replay", help="feed a `rovpilot run` log's telemetry through the current navigator "
                       "and controller and compare the PWM commands")
    p.add_argument("log", nargs="+", help="the run's MCAP files or its directory")
    p.add_argument("--controller", help="controller (default: the log's)")
    p.add_argument("--gains", help="gain preset or file (default: the log's, else the "
                                        "vehicle's flight preset or 'default')")
    p.add_argument("--vehicle", help="vehicle preset or file (default: the log's)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Replay and report; exit 0 when every command is reproduced, 1 when some differ."""
    import json

    from rovpilot.daemon.replay import ReplayError, replay
    from rovpilot.exceptions import RovpilotError
    from rovpilot.record.reader import LogReadError

    try:
        result = replay(args.log, args.controller, args.gains, args.vehicle)
    except (ReplayError, LogReadError, RovpilotError, OSError) as exc:
        print(f"rovpilot replay: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    if args.json:
        print(json.dumps(result.summary()))
    else:
        print(f"replayed {result.steps} control steps from {result.samples} telemetry "
              f"samples: {result.identical_steps} identical "
              f"({100.0 * result.identical_steps / max(result.steps, 1):.1f} %)")
        print("PWM difference per channel (us): max " + " ".join(
            f"{v:d}" for v in result.max_abs_us) + "; mean " + " ".join(
            f"{v:.2f}" for v in result.mean_abs_us))
        if result.first_difference_t is not None:
            print(f"first difference at t = {result.first_difference_t:.3f} s")
    return ExitCode.OK if result.identical_steps == result.steps else ExitCode.FAILED
