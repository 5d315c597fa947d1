"""The options ``rovpilot sim`` and ``rovpilot run`` share, with the same meaning: which
mission, controller, gains, vehicle and seed, where the log goes, how results print."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any


def add_flight_arguments(p: argparse.ArgumentParser, *, seed_help: str,
                         json_help: str, mission_optional: bool = False) -> None:
    """The mission positional and the shared options. ``mission_optional``: the mission
    may be left out (``run --idle``) and the controller defaults to None (the
    configuration file's, else mdsmac)."""
    if mission_optional:
        p.add_argument("mission", nargs="?", help="mission file (TOML); none with --idle")
    else:
        p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--controller", default=None if mission_optional else "mdsmac",
                   help="mdsmac, atsmc, ntsmc, smc, pid, or a baseline with what MDSMAC has: "
                        "atsmc-i, ntsmc-i, smc-i, pid-ff (default mdsmac)")
    p.add_argument("--gains", help="gain preset name or TOML file (default: the vehicle's "
                                   "flight preset, vehicle-<vehicle>, the gains README's "
                                   "tables compare; else 'default')")
    p.add_argument("--vehicle", help="vehicle preset or file (default: the mission's)")
    p.add_argument("--seed", type=int, default=0, help=seed_help)
    p.add_argument("--log", help="log directory or NAME.mcap (default: logs/<mission>-"
                                 "<controller>-s<seed>-<time>[-run]/); 'none' to skip recording")
    p.add_argument("--json", action="store_true", help=json_help)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--strict", action="store_true",
                   help="refuse missions with feasibility warnings")


def default_log(mission_name: str, controller: str, seed: int, suffix: str = "") -> Path:
    """``logs/<mission>-<controller>-s<seed>-<time><suffix>``, the mission's name as a
    slug, so the run folder stays under ``logs/`` whatever the name holds."""
    from rovpilot.files import child_path, slug

    stamp = time.strftime("%Y%m%d-%H%M%S")
    return child_path("logs", f"{slug(mission_name)}-{slug(controller)}-s{seed}-{stamp}{suffix}")


def open_link(url: str, settings: Any, command: str) -> Any:
    """The daemon's ``VehicleLink`` to ``url`` (``rovpilot.app.connect.open_link``), or
    an ``ExitCode`` after one line on stderr (``rovpilot COMMAND: ...``): ``USAGE`` for a
    signing key file that is unreadable, not a key or readable by others (the file and
    why), ``STARTUP`` when the connection cannot be opened."""
    import sys

    from rovpilot.app.connect import open_link as open_vehicle_link
    from rovpilot.app.errors import LaunchError

    try:
        return open_vehicle_link(url, settings)
    except LaunchError as exc:
        print(f"rovpilot {command}: {exc}", file=sys.stderr)
        return exc.code
