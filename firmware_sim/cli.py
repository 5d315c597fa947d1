"""Command-line options shared by ``python -m firmware_sim`` and ``rovpilot sitl``."""

from __future__ import annotations

import argparse

from firmware_sim.options import DEFAULT_ENDPOINT, SimOptions
from rovpilot.defaults import DEFAULT_VEHICLE


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add firmware_sim's options to ``parser``."""
    parser.add_argument("--endpoint", action="append", metavar="EP",
                        help=f"tcpin:HOST:PORT (default {DEFAULT_ENDPOINT}; port 0 = any), "
                             "udpin:HOST:PORT, udpout:HOST:PORT, pty, serial:DEV[:BAUD]; "
                             "repeat for several")
    parser.add_argument("--vehicle", default=DEFAULT_VEHICLE, help="vehicle preset or TOML file")
    parser.add_argument("--mismatch", action="store_true",
                        help="fly the vehicle changed so that no preset matches it (mass "
                             "+20 %%, net buoyancy +5 N, CG 2 cm lower, damping +30 %%, "
                             "third thruster 20 %% weak): model mismatch for SITL tests")
    parser.add_argument("--world", metavar="FILE", help="world file (TOML, see docs)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--speedup", type=float, default=1.0,
                        help="real-time factor (default 1)")
    parser.add_argument("--lockstep", action="store_true",
                        help="advance one control period per companion override")
    parser.add_argument("--lockstep-timeout", type=float, default=1.0, metavar="S",
                        help="wall seconds to wait for an override in lockstep (default 1)")
    parser.add_argument("--signing-key", metavar="HEX",
                        help="MAVLink 2 signing key, 32 bytes as 64 hex digits")
    parser.add_argument("--signing-state", metavar="FILE",
                        help="keep the signing timestamps in FILE across restarts "
                             "(replay protection; needs --signing-key)")
    parser.add_argument("--max-links", type=int, default=64, metavar="N",
                        help="TCP clients served at once; more are refused (default 64)")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="stop after this much simulated time")
    parser.add_argument("--sysid", type=int, default=1, help="SYSID_THISMAV (default 1)")
    parser.add_argument("--quiet", action="store_true", help="no statistics on exit")
    parser.add_argument("--param-names", choices=("4.7", "4.5", "both"), default="4.7",
                        help="answer ArduSub 4.7's parameter names (MAV_SYSID, MAV_GCS_SYSID; "
                             "default, like the ArduSub SITL), 4.5's (SYSID_THISMAV, "
                             "SYSID_MYGCS) or both")
    parser.add_argument("--truth-log", metavar="DIR", help="record the true state on "
                        "/sim/truth (MCAP, truth_NNNN.mcap in DIR) at every tick, stamped "
                        "with sim time")


def options_from_args(args: argparse.Namespace) -> SimOptions:
    """Validate parsed arguments into ``SimOptions`` (ValueError names the option)."""
    key = None
    if args.signing_key:
        try:
            key = bytes.fromhex(args.signing_key)
        except ValueError:
            raise ValueError("--signing-key: not hexadecimal") from None
        if len(key) != 32:
            raise ValueError(f"--signing-key: need 32 bytes (64 hex digits), got {len(key)}")
    if not args.speedup > 0:
        raise ValueError("--speedup: must be > 0")
    if not args.lockstep_timeout > 0:
        raise ValueError("--lockstep-timeout: must be > 0")
    if not 1 <= args.sysid <= 255:
        raise ValueError("--sysid: must be 1 ... 255")
    if not 1 <= args.max_links <= 100_000:
        raise ValueError("--max-links: must be 1 ... 100000")
    if args.signing_state and key is None:
        raise ValueError("--signing-state: needs --signing-key")
    return SimOptions(
        endpoints=args.endpoint or [DEFAULT_ENDPOINT], vehicle=args.vehicle,
        mismatch=args.mismatch, seed=args.seed,
        world=args.world, speedup=args.speedup, lockstep=args.lockstep,
        lockstep_timeout=args.lockstep_timeout, signing_key=key, duration=args.duration,
        sysid=args.sysid, quiet=args.quiet, signing_state=args.signing_state,
        max_links=args.max_links, truth_log=args.truth_log, param_names=args.param_names)


def run(args: argparse.Namespace) -> int:
    """Start firmware_sim from parsed arguments; returns the exit code."""
    import sys

    from firmware_sim.app import main
    from rovpilot.exceptions import ConfigError

    try:
        options = options_from_args(args)
        return main(options)
    except (ValueError, ConfigError, OSError) as exc:
        print(f"firmware_sim: error: {exc}", file=sys.stderr)
        return 2
