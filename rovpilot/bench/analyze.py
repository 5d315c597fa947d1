"""Analysis benchmark on a real log: ``rovpilot analyze --json`` timed in a child process
(with its peak RSS) on a run recorded by ``rovpilot sim`` (every topic a real run carries),
either one given with ``--log`` or one flown here from ``--mission``; decoded in the one
process (``--workers 1``) and by worker processes (``--workers N``), back to back in one
run, with their ratio."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from rovpilot.bench.missions import packaged_mission

#: Runs the CLI in a fresh interpreter and writes its own peak RSS in kB: Linux's VmHWM
#: (per address space, so it starts afresh at exec), else ru_maxrss (which on Linux carries
#: over the forking parent's footprint).
_CHILD = (
    "import resource, sys\n"
    "from rovpilot.cli import main\n"
    "rc = main(sys.argv[2:])\n"
    "peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
    "try:\n"
    "    with open('/proc/self/status') as f:\n"
    "        peak = next(int(l.split()[1]) for l in f if l.startswith('VmHWM:'))\n"
    "except (OSError, StopIteration):\n"
    "    pass\n"
    "with open(sys.argv[1], 'w') as f:\n"
    "    f.write(str(peak))\n"
    "sys.exit(rc)\n"
)
#: The requirement: a 24 h log at 50 Hz analysed within this many seconds.
BAR_S = 60.0
BAR_SAMPLES = 24 * 3600 * 50
#: The mission flown by default when the working directory is a checkout.
CHECKOUT_MISSION = "mission_files/wall_lawnmower.toml"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--log", metavar="RUN",
                        help="analyse this recorded run (MCAP file, run directory or "
                             "NAME.mcap), e.g. one written by `rovpilot sim`")
    parser.add_argument("--mission",
                        help="without --log: fly this mission with `rovpilot sim` (its "
                             "defaults: sensors, navigator, 50 Hz, every step recorded) and "
                             f"analyse that log (default {CHECKOUT_MISSION} in a checkout, "
                             "else the packaged line_arc_turn)")
    parser.add_argument("--duration", type=float,
                        help="without --log: seconds of the mission to fly (default: all)")
    parser.add_argument("--workers", type=int,
                        help="decoding processes of the parallel pass (default: analyze's, "
                             "the CPUs this process may use, at most 4)")


def _child(rss_file: Path, *argv: str) -> tuple[subprocess.CompletedProcess[str], float]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(rss_file), *argv],
                          stdout=subprocess.PIPE, text=True, check=False,
                          env={**os.environ, "PYTHONUNBUFFERED": "1"})
    return proc, time.perf_counter() - t0


def _fly(mission: str, duration: float | None, log: Path, rss_file: Path) -> float:
    argv = ["sim", mission, "--log", str(log), "--no-progress", "--json"]
    if duration is not None:
        argv += ["--duration", str(duration)]
    proc, elapsed = _child(rss_file, *argv)
    if proc.returncode != 0:
        raise RuntimeError(f"rovpilot sim {mission} failed (exit {proc.returncode})")
    return elapsed


def _analyze(paths: list[Path], workers: int, rss_file: Path) -> tuple[dict[str, Any], float,
                                                                        float]:
    """(analyze's JSON, wall seconds, peak RSS in MB) with ``workers`` decoding processes."""
    proc, elapsed = _child(rss_file, "analyze", *map(str, paths), "--json", "--no-progress",
                           "--workers", str(workers))
    if proc.returncode != 0:
        raise RuntimeError(f"rovpilot analyze failed (exit {proc.returncode}); see stderr")
    return json.loads(proc.stdout), elapsed, int(rss_file.read_text()) / 1024.0


def run(args: argparse.Namespace) -> dict[str, Any]:
    from rovpilot.record.reader import LogReader, default_workers, expand_run

    workers = args.workers or default_workers()

    with tempfile.TemporaryDirectory() as tmp:
        rss_file = Path(tmp) / "rss.txt"
        flown_s = None
        mission = ""
        if args.log:
            log = Path(args.log)
        else:
            log = Path(tmp) / "run"
            mission = args.mission or (CHECKOUT_MISSION if Path(CHECKOUT_MISSION).is_file()
                                       else str(packaged_mission("line_arc_turn", Path(tmp))))
            flown_s = _fly(mission, args.duration, log, rss_file)
        paths = expand_run([log])
        counts = LogReader(paths).message_counts()
        size = sum(p.stat().st_size for p in paths)
        result, alone_s, alone_mb = _analyze(paths, 1, rss_file)
        shared, elapsed, rss_mb = _analyze(paths, workers, rss_file)
    if shared != result:
        raise RuntimeError(f"rovpilot analyze --workers {workers} gave another result than "
                           "--workers 1")
    samples = int(result["samples"])
    span_s = float(result.get("duration_s") or 0.0)
    messages = sum(counts.values())
    us_per_sample = elapsed / max(samples, 1) * 1e6  # incl. interpreter start: short logs
    return {
        "log": str(args.log) if args.log else f"flown: {Path(mission).name}",
        "files": len(paths),
        "file_mb": size / 1e6,
        "topics": len(counts),
        "messages": messages,
        "samples_per_topic": samples,
        "vehicle_hours": span_s / 3600.0,
        "fly_s": flown_s,
        "workers": workers,
        "analyze_s": elapsed,
        "analyze_us_per_sample": us_per_sample,
        "messages_per_s": messages / elapsed,
        "analyze_peak_rss_mb": rss_mb,
        "one_process_s": alone_s,
        "one_process_peak_rss_mb": alone_mb,
        "workers_speedup": alone_s / elapsed,
        "bar": f"{BAR_SAMPLES} samples per topic (24 h at 50 Hz) within {BAR_S:g} s",
        # the shipped "24 h" wall run is 86,288 s (4,314,400 samples): judged against the bar
        "within_bar": (elapsed <= BAR_S) if samples >= 0.99 * BAR_SAMPLES else None,
        "message_counts": counts,
    }
