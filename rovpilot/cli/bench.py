"""``rovpilot bench NAME [--json]``: speed benchmarks (see ``rovpilot.bench``)."""

from __future__ import annotations

import argparse
import importlib
import json
import re
import sys
from typing import Any

from rovpilot.cli.common import nonnegative_float, positive_int
from rovpilot.exceptions import ExitCode

#: Key suffixes of benchmark results and the unit they are printed with.
_UNITS: tuple[tuple[str, str], ...] = (
    ("us_per_step", "µs per step"), ("_us_per_sample", "µs per sample"),
    ("_per_s", "per s"), ("_ms", "ms"), ("_mb", "MB"), ("_seconds", "s"), ("_s", "s"),
    ("_hours", "h"), ("_hz", "Hz"), ("_bytes", "bytes"), ("_factor", "x"), ("speedup", "x"),
)


def plain(text: str) -> str:
    """Docstring text for a terminal: ``code`` markup dropped, lines joined."""
    return re.sub(r"``([^`]*)``", r"\1", " ".join(text.split()))


def first_sentence(text: str) -> str:
    """The first sentence of a docstring (up to ``. `` or ``: ``), as plain text."""
    flat = plain(text)
    match = re.search(r"[.:](\s|$)", flat)
    return flat[:match.start()] if match else flat


def _checked_numbers(parser: argparse.ArgumentParser) -> None:
    """Give every numeric benchmark option a range: counts >= 1, amounts >= 0 and finite."""
    for action in parser._actions:  # argparse has no public API to amend an option's type
        if action.type is int:
            action.type = positive_int
        elif action.type is float:
            action.type = nonnegative_float


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``bench`` and one sub-parser per available benchmark."""
    from rovpilot.bench import BENCHMARKS

    parser = subparsers.add_parser("bench", help="run a speed benchmark",
                                   description="Speed benchmarks; each prints its figures "
                                               "with units (--json: one JSON object).")
    inner = parser.add_subparsers(dest="bench", metavar="NAME", required=True)
    for name in BENCHMARKS:
        module = importlib.import_module(f"rovpilot.bench.{name}")
        doc = (module.__doc__ or "").strip()
        sub = inner.add_parser(name, help=first_sentence(doc), description=plain(doc))
        sub.add_argument("--json", action="store_true", help="print one JSON object")
        module.add_arguments(sub)
        _checked_numbers(sub)
        sub.set_defaults(func=run, bench_module=module)


def format_value(key: str, value: Any) -> str:
    """``12.3 µs per step``, ``4.1 MB``, ``true``: a result value with its unit."""
    if isinstance(value, bool) or value is None:
        return {True: "yes", False: "no", None: "-"}[value]
    if isinstance(value, dict):
        return ", ".join(f"{k} {format_value(k, v)}" for k, v in value.items())
    if isinstance(value, (int, float)):
        text = f"{value:.4g}" if isinstance(value, float) else f"{value:,}"
        for suffix, unit in _UNITS:
            if key.endswith(suffix):
                return f"{text} {unit}"
        return text
    return str(value)


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmark and print its result."""
    if not args.json:
        print(f"bench {args.bench}: running (this takes from seconds to a few minutes) ...",
              file=sys.stderr, flush=True)
    result = args.bench_module.run(args)
    if args.json:
        print(json.dumps(result))
    else:
        width = max((len(k) for k in result), default=0)
        for key, value in result.items():
            print(f"{key:<{width}}  {format_value(key, value)}")
    return ExitCode.OK
