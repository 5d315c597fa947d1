"""``rovpilot config check FILE`` / ``example`` / ``systemd``: the daemon's settings file;
``rovpilot config keygen FILE [--install --connect URL]``: its signing key."""

from __future__ import annotations

import argparse
import sys

from rovpilot.exceptions import ExitCode


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``config`` with ``check`` and ``example``."""
    p = subparsers.add_parser("config", help="check or print a daemon settings file "
                                             "(rovpilot run --config)")
    inner = p.add_subparsers(dest="config_command", metavar="ACTION", required=True)
    check = inner.add_parser("check", help="validate FILE: file:line: field: reason")
    check.add_argument("file", help="configuration file (TOML: [daemon], [service])")
    check.set_defaults(func=run_check)
    example = inner.add_parser("example", help="print a commented file with every default")
    example.set_defaults(func=run_example)
    keygen = inner.add_parser("keygen", help="write a new MAVLink 2 signing key file "
                                             "(mode 600) and, with --install, put it on the "
                                             "autopilot (SETUP_SIGNING)")
    keygen.add_argument("file", help="the key file to create (refused if it exists)")
    keygen.add_argument("--install", action="store_true",
                        help="send the key to the autopilot with SETUP_SIGNING and check it")
    keygen.add_argument("--connect", metavar="URL", help="the autopilot, for --install")
    keygen.add_argument("--current-key", metavar="FILE",
                        help="the key the autopilot signs with now (for --install on a "
                             "signed link)")
    keygen.add_argument("--system-id", type=int, default=255,
                        help="our system id for --install (default 255)")
    keygen.set_defaults(func=run_keygen)
    unit = inner.add_parser("systemd", help="print the systemd unit that runs the daemon as "
                                            "a service (docs/daemon.md)")
    unit.add_argument("--exec", dest="exec_start", metavar="PROGRAM",
                      help="the rovpilot program (default: this one)")
    unit.add_argument("--user", default="rovpilot", help="the service's user (default "
                                                         "rovpilot)")
    unit.add_argument("--config", default="/etc/rovpilot/rovpilot.toml", metavar="FILE",
                      help="the configuration file (default /etc/rovpilot/rovpilot.toml)")
    unit.set_defaults(func=run_systemd)


def run_check(args: argparse.Namespace) -> int:
    """0 when the file is valid (its settings printed), 2 with the reason when not."""
    from rovpilot.daemon.settings import load_config
    from rovpilot.exceptions import ConfigError

    try:
        config = load_config(args.file)
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return ExitCode.USAGE
    d, s = config.daemon, config.service
    print(f"ok   {args.file}: {d.rate_hz:g} Hz, system {d.system_id}/{d.component_id}, "
          f"anchor {d.anchor}, on failsafe {d.on_failsafe}; connect "
          f"{s.connect or '(built-in firmware_sim)'}, missions {s.missions}, logs {s.logs}")
    return ExitCode.OK


def run_keygen(args: argparse.Namespace) -> int:
    """Write a random key (0), install it when asked (3 when the autopilot did not take
    it), 2 for bad arguments or a file that exists."""
    import os

    from rovpilot.exceptions import ExitCode
    from rovpilot.link.signing import KEY_BYTES, SigningKeyError, load_key_file, write_key_file

    if args.install and not args.connect:
        print("rovpilot config keygen: --install needs --connect URL", file=sys.stderr)
        return ExitCode.USAGE
    try:
        current = load_key_file(args.current_key) if args.current_key else None
        key = os.urandom(KEY_BYTES)
        write_key_file(args.file, key)
    except (SigningKeyError, OSError) as exc:
        print(f"rovpilot config keygen: {args.file}: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    print(f"wrote {args.file} (mode 600): a 32-byte MAVLink 2 signing key")
    if args.install:
        from rovpilot.daemon.exceptions import StartupError
        from rovpilot.daemon.signing_setup import install_key

        try:
            install_key(args.connect, key, system_id=args.system_id, current_key=current,
                        say=print)
        except (StartupError, OSError, ValueError) as exc:
            print(f"rovpilot config keygen: {exc}", file=sys.stderr)
            return ExitCode.NO_ANSWER
    else:
        print("install it on the autopilot: rovpilot config keygen --install --connect URL "
              "(a new file), or give its 64 hex digits to the ground station's signing "
              "setup (MAVProxy: signing setup; QGroundControl: MAVLink signing)")
    print(f"then sign every link with it: signing_key_file = \"{args.file}\" in [daemon] "
          f"(or --signing-key {args.file} for run, doctor and rovpilot mission)")
    return ExitCode.OK


def run_systemd(args: argparse.Namespace) -> int:
    """Print the unit (2 when a value cannot go into one)."""
    import shutil
    from pathlib import Path

    from rovpilot.daemon.systemd import unit_text

    program = args.exec_start or shutil.which("rovpilot") or str(
        Path(sys.executable).with_name("rovpilot"))
    try:
        print(unit_text(str(Path(program).absolute()), args.user, args.config), end="")
    except ValueError as exc:
        print(f"rovpilot config systemd: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    return ExitCode.OK


def run_example(args: argparse.Namespace) -> int:
    """Print the example; it loads as the defaults."""
    from rovpilot.daemon.settings import EXAMPLE

    print(EXAMPLE, end="")
    return ExitCode.OK
