"""``rovpilot analyze LOG.mcap [MORE.mcap ...]``: tracking metrics of a recorded run."""

from __future__ import annotations

import argparse
import json
import sys


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = subparsers.add_parser(
        "analyze", help="metrics of a recorded run: deviations by hour, MSE/MAE, speed error")
    parser.add_argument("paths", nargs="+", metavar="LOG",
                        help="MCAP files of one run (rolled parts in order), a run directory "
                             "or a run name NAME.mcap standing for NAME_NNNN.mcap")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="DIR", help="write PNG plots into DIR")
    parser.add_argument("--checkpoints", metavar="H,H,...",
                        help="checkpoint hours (default 1,3,6,12,18,24, scaled to the same "
                             "fractions of a shorter run)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def _hours(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        hours = [float(h) for h in text.split(",") if h.strip()]
    except ValueError:
        raise SystemExit(f"rovpilot analyze: --checkpoints: not a list of hours: {text!r}") \
            from None
    if not hours or any(h <= 0 for h in hours):
        raise SystemExit(f"rovpilot analyze: --checkpoints: hours must be > 0: {text!r}")
    return hours


def run(args: argparse.Namespace) -> int:
    from rovpilot.analysis.run import AnalysisError, analyze_run
    from rovpilot.analysis.table import format_table, json_safe
    from rovpilot.record.reader import LogReadError

    try:
        result, series = analyze_run(
            args.paths, _hours(args.checkpoints),
            progress=not args.no_progress,
            keep_series=args.plot is not None,
        )
    except (AnalysisError, LogReadError) as exc:
        print(f"rovpilot analyze: {exc}", file=sys.stderr)
        return 1
    if args.plot:
        from rovpilot.analysis.plots import write_plots

        for p in write_plots(series, result, args.plot):
            print(f"wrote {p}", file=sys.stderr)
    if args.json:
        print(json.dumps(json_safe(result)))
    else:
        print(format_table(result))
    return 0
