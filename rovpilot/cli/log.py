"""``rovpilot log check LOG.mcap [...]``: verify MCAP logs (exit 1 when something is wrong,
2 when a LOG is not there); ``rovpilot log info``: what a log holds (exit 2 for a missing or
non-MCAP file, 1 for a damaged one)."""

from __future__ import annotations

import argparse
import json
import sys

from rovpilot.exceptions import ExitCode


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("log", help="inspect and verify MCAP logs")
    sub = parser.add_subparsers(dest="log_command", metavar="ACTION")
    check = sub.add_parser(
        "check", help="verify summary, statistics, CRCs, schemas and time order; "
                      "recover a truncated file")
    check.add_argument("paths", nargs="+", metavar="LOG",
                       help="MCAP files, run directories or run names (NAME.mcap)")
    check.add_argument("--deep", action="store_true",
                       help="also re-read every message with mcap's own streaming reader")
    check.add_argument("--json", action="store_true", help="print one JSON object")
    check.set_defaults(func=run_check)
    info = sub.add_parser("info", help="topics, schemas, message counts, time span, metadata")
    info.add_argument("paths", nargs="+", metavar="LOG",
                      help="MCAP files, run folders, run names (NAME.mcap) or a folder of "
                           "run folders (its newest run)")
    info.set_defaults(func=run_info)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])


def _newest_runs(items: list[str]) -> list[str]:
    """Folders of run folders (``logs/``) stand for their newest run; the rest as given."""
    from pathlib import Path

    from rovpilot.cli.common import UserError
    from rovpilot.cli.runs import run_folders

    out = []
    for item in items:
        p = Path(item)
        if p.is_dir() and not any(p.glob("*.mcap")):
            folders = run_folders(p)
            if not folders:
                raise UserError(f"{p}: no MCAP files and no run folders in this directory")
            if len(folders) > 1:
                print(f"{p}: {len(folders)} run folders; checking the newest, "
                      f"{folders[0].name}", file=sys.stderr)
            item = str(folders[0])
        out.append(item)
    return out


def run_check(args: argparse.Namespace) -> int:
    from rovpilot.record.check import check_file
    from rovpilot.record.reader import LogReadError, expand_run

    try:
        paths = expand_run(_newest_runs(args.paths))
    except LogReadError as exc:
        print(f"rovpilot log check: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    reports = [check_file(p, deep=args.deep) for p in paths]
    ok = all(r.ok for r in reports)
    if args.json:
        print(json.dumps({"ok": ok, "files": [r.to_dict() for r in reports]}))
    else:
        for r in reports:
            print(f"{r.path}: {'OK' if r.ok else 'FAILED'}")
            for f in r.findings:
                print(f"  {f.level:7s} {f.text}")
    return ExitCode.OK if ok else ExitCode.FAILED


def run_info(args: argparse.Namespace) -> int:
    from rovpilot.cli.runs import resolve_runs
    from rovpilot.record.reader import LogReader, LogReadError

    files = [f for run in resolve_runs(args.paths) for f in run]
    try:
        reader = LogReader(files)
    except LogReadError as exc:
        print(f"rovpilot log info: {exc}", file=sys.stderr)
        return ExitCode.FAILED
    status = 0
    for path in reader.paths:
        summary = reader.summary(path)
        if summary is None or summary.statistics is None:
            print(f"rovpilot log info: {path}: no readable summary (cut short or damaged) - "
                  "see `rovpilot log check`", file=sys.stderr)
            status = 1
            continue
        try:
            _print_info(path, summary)
        except Exception as exc:  # damage the summary parse let through
            print(f"rovpilot log info: {path}: damaged ({type(exc).__name__}: "
                  f"{str(exc)[:200]}) - see `rovpilot log check`", file=sys.stderr)
            status = 1
    return status


def _print_info(path: object, summary: object) -> None:
    from mcap.reader import make_reader

    st = summary.statistics  # type: ignore[attr-defined]
    span = (st.message_end_time - st.message_start_time) * 1e-9
    print(f"{path}: {st.message_count} messages, {span:.3f} s of log time from "
          f"{st.message_start_time * 1e-9:.3f} s, {st.chunk_count} chunks")
    channels = summary.channels  # type: ignore[attr-defined]
    for cid, ch in sorted(channels.items(), key=lambda kv: kv[1].topic):
        schema = summary.schemas.get(ch.schema_id)  # type: ignore[attr-defined]
        n = st.channel_message_counts.get(cid, 0)
        print(f"  {ch.topic:24s} {schema.name if schema else '-':28s} {n:>10d}")
    with open(str(path), "rb") as stream:
        for meta in make_reader(stream).iter_metadata():
            items = ", ".join(f"{k}={v}" for k, v in sorted(meta.metadata.items()))
            print(f"  metadata {meta.name}: {items}")
