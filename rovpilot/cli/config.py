"""``rovpilot config check FILE`` / ``rovpilot config example``: the daemon's settings file."""

from __future__ import annotations

import argparse
import sys


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``config`` with ``check`` and ``example``."""
    p = subparsers.add_parser("config", help="check or print a daemon settings file "
                                             "(rovpilot run --config)")
    inner = p.add_subparsers(dest="config_command", metavar="ACTION", required=True)
    check = inner.add_parser("check", help="validate FILE: file:line: field: reason")
    check.add_argument("file", help="settings file (TOML with a [daemon] table)")
    check.set_defaults(func=run_check)
    example = inner.add_parser("example", help="print a commented file with every default")
    example.set_defaults(func=run_example)


def run_check(args: argparse.Namespace) -> int:
    """0 when the file is valid (its settings printed), 2 with the reason when not."""
    from rovpilot.daemon.settings import load_settings
    from rovpilot.exceptions import ConfigError

    try:
        settings = load_settings(args.file)
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return 2
    print(f"ok   {args.file}: {settings.rate_hz:g} Hz, system {settings.system_id}/"
          f"{settings.component_id}, anchor {settings.anchor}, on failsafe "
          f"{settings.on_failsafe}")
    return 0


def run_example(args: argparse.Namespace) -> int:
    """Print the example; it loads as the defaults."""
    from rovpilot.daemon.settings import EXAMPLE

    print(EXAMPLE, end="")
    return 0
