"""``rovpilot doctor --connect URL``: check a vehicle before the first dive (the daemon's
start-up checks, all of them, changing nothing) and print a pass/fail table."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``doctor`` sub-command."""
    p = subparsers.add_parser(
        "doctor", help="check a vehicle before the first dive: heartbeat, GCS id, servo "
                       "functions, override timeout, streams, outputs, time sync, disk")
    p.add_argument("--connect", metavar="URL",
                   help="autopilot connection (as for `rovpilot run`; default: the "
                        "configuration's [service] connect)")
    p.add_argument("--vehicle", default=None,
                   help="vehicle preset or file: its channel map is checked (default: the "
                        "configuration's, else bluerov2-heavy)")
    p.add_argument("--config", metavar="FILE",
                   help="configuration file (default: as for `rovpilot run`)")
    p.add_argument("--system-id", type=int, help="our MAVLink system id (default 255)")
    p.add_argument("--component-id", type=int, help="our component id (default 191)")
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing key file (64 hex digits or passphrase:TEXT, mode 600; "
                        "rovpilot config keygen): sign the link, drop unsigned frames")
    p.add_argument("--lockstep", action="store_true",
                   help="the autopilot is firmware_sim in --lockstep")
    p.add_argument("--log-dir", default=None, help="where logs will go (disk check; "
                                                   "default: the configuration's log_dir)")
    p.add_argument("--json", action="store_true", help="print the checks as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run every check; 0 when all pass, 3 when one fails, 2 for bad arguments."""
    import json

    from rovpilot.cli.flight_args import open_link
    from rovpilot.daemon.doctor import examine
    from rovpilot.daemon.exceptions import ExitCode
    from rovpilot.daemon.settings import find_config, load_config
    from rovpilot.exceptions import ConfigError
    from rovpilot.vehicle import load_vehicle

    overrides: dict[str, Any] = {"system_id": args.system_id,
                                 "component_id": args.component_id,
                                 "signing_key_file": args.signing_key}
    try:
        config = load_config(find_config(args.config), daemon=overrides,
                             service={"connect": args.connect, "vehicle": args.vehicle,
                                      "log_dir": args.log_dir})
        params = load_vehicle(config.service.vehicle or "bluerov2-heavy")
    except (ConfigError, ValueError) as exc:
        print(f"rovpilot doctor: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    settings = config.daemon
    url = config.service.connect
    if not url:
        print("rovpilot doctor: no vehicle to check: give --connect URL (or [service] "
              "connect in the configuration)", file=sys.stderr)
        return ExitCode.USAGE
    link = open_link(url, settings, "doctor")
    if isinstance(link, ExitCode):  # a bad key file (2) or no connection (3), said
        return link
    try:
        results = examine(link, settings, params, config.service.logs
                          if args.log_dir is None and config.source
                          else Path(args.log_dir or "logs"), lockstep=args.lockstep)
    finally:
        link.close()
    ok = all(r.ok for r in results)
    if args.json:
        print(json.dumps({"ok": ok, "checks": [vars(r) for r in results]}))
    else:
        width = max(len(r.name) for r in results)
        for r in results:
            print(f"{r.name:<{width}}  {'pass' if r.ok else 'FAIL'}  {r.detail}")
        print("all checks passed" if ok else
              f"{sum(not r.ok for r in results)} of {len(results)} checks failed")
    return ExitCode.OK if ok else ExitCode.STARTUP
