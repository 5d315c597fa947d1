"""``rovpilot analyze LOG.mcap [MORE.mcap ...]``: tracking metrics of a recorded run."""

from __future__ import annotations

import argparse
import json
import sys

from rovpilot.cli.common import UserError, check_output_dir, check_output_file, positive_int
from rovpilot.cli.runs import resolve_runs
from rovpilot.defaults import MAX_DECODE_WORKERS, PARALLEL_DECODE_MIN_BYTES
from rovpilot.exceptions import ExitCode


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "analyze", help="metrics of a recorded run: deviations by hour, MSE/MAE, speed error")
    parser.add_argument("paths", nargs="+", metavar="LOG",
                        help="MCAP files of one run (rolled parts in order), a run folder, "
                             "a run name NAME.mcap standing for NAME_NNNN.mcap, or a folder "
                             "of run folders such as logs/ (its newest run)")
    parser.add_argument("--all-runs", action="store_true",
                        help="with a folder of run folders: analyse every run, newest first")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="DIR", help="write PNG plots into DIR")
    parser.add_argument("--report", metavar="FILE",
                        help="write a one-page summary figure (.pdf or .png)")
    parser.add_argument("--checkpoints", metavar="H,H,...",
                        help="checkpoint hours (default 1,3,6,12,18,24, scaled to the same "
                             "fractions of a shorter run)")
    parser.add_argument("--workers", type=positive_int, metavar="N",
                        help="processes decoding a long log (default: the CPUs this "
                             f"process may use, at most {MAX_DECODE_WORKERS}; 1: decode "
                             "here; logs under "
                             f"{PARALLEL_DECODE_MIN_BYTES // 2**20} MB are always decoded "
                             "here)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def _hours(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        hours = [float(h) for h in text.split(",") if h.strip()]
    except ValueError:
        raise UserError(f"--checkpoints: not a list of hours: {text!r}") from None
    if not hours or any(not h > 0 or h == float("inf") for h in hours):
        raise UserError(f"--checkpoints: hours must be > 0: {text!r}")
    return hours


def run(args: argparse.Namespace) -> int:
    """Analyse each run; 0 ok, 1 a log is damaged, 2 bad arguments or unusable input."""
    from rovpilot.analysis.run import AnalysisError, analyze_run
    from rovpilot.analysis.table import format_table, json_safe
    from rovpilot.record.reader import LogReadError, default_workers

    hours = _hours(args.checkpoints)
    plot_dir = check_output_dir(args.plot, "--plot") if args.plot else None
    report = check_output_file(args.report, "--report", ("pdf", "png", "svg")) \
        if args.report else None
    runs = resolve_runs(args.paths, all_runs=args.all_runs)
    if report is not None and len(runs) > 1:
        raise UserError("--report writes one run's page: name one run, not --all-runs")
    results = []
    for files in runs:
        try:
            result, series = analyze_run(
                files, hours, progress=not args.no_progress,
                keep_series=plot_dir is not None or report is not None,
                workers=args.workers or default_workers())
        except (AnalysisError, LogReadError) as exc:
            print(f"rovpilot analyze: {exc}", file=sys.stderr)
            return ExitCode.FAILED
        if plot_dir is not None:
            from rovpilot.analysis.plots import write_plots

            target = plot_dir / files[0].parent.name if len(runs) > 1 else plot_dir
            for p in write_plots(series, result, target):
                print(f"wrote {p}", file=sys.stderr)
        if report is not None:
            from rovpilot.analysis.report import write_report

            print(f"wrote {write_report(series, result, report)}", file=sys.stderr)
        results.append(result)
        if not args.json:
            if len(runs) > 1:
                print(f"== {files[0].parent}")
            print(format_table(result))
            if len(runs) > 1:
                print()
    if args.json:
        print(json.dumps(json_safe(results[0] if len(runs) == 1 else results)))
    return ExitCode.OK
