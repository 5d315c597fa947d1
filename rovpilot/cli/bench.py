"""``rovpilot bench NAME [--json]``: speed benchmarks (see ``rovpilot.bench``)."""

from __future__ import annotations

import argparse
import importlib
import json
from typing import Any


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``bench`` and one sub-parser per available benchmark."""
    from rovpilot.bench import BENCHMARKS

    parser = subparsers.add_parser("bench", help="run a speed benchmark")
    inner = parser.add_subparsers(dest="bench", metavar="NAME", required=True)
    for name in BENCHMARKS:
        module = importlib.import_module(f"rovpilot.bench.{name}")
        sub = inner.add_parser(name, help=(module.__doc__ or "").strip().splitlines()[0])
        sub.add_argument("--json", action="store_true", help="print one JSON object")
        module.add_arguments(sub)
        sub.set_defaults(func=run, bench_module=module)


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmark and print its result."""
    result = args.bench_module.run(args)
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key}: {_format(value)}")
    return 0
