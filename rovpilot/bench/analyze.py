"""Analysis benchmark: write a synthetic wall run (reference + truth at 50 Hz, default 24 h)
then time ``rovpilot analyze --json`` on it in a child process and report its peak RSS."""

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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--hours", type=float, default=24.0,
                        help="vehicle hours to synthesise (default 24)")
    parser.add_argument("--rate", type=float, default=50.0, help="samples per second")
    parser.add_argument("--log", metavar="FILE.mcap",
                        help="keep the synthetic log here (reused if it exists)")


def run(args: argparse.Namespace) -> dict[str, Any]:
    from rovpilot.record.synthetic import write_synthetic_run

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.log) if args.log else Path(tmp) / "synthetic.mcap"
        generated = None
        if not path.exists():
            t0 = time.perf_counter()
            write_synthetic_run(path, args.hours, args.rate, offset=(0.01, 0.02, 0.005),
                                ramp=(0.0, 1e-6, 0.0))
            generated = time.perf_counter() - t0
        rss_file = Path(tmp) / "rss.txt"
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-c", _CHILD, str(rss_file), "analyze", str(path), "--json"],
            stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"},
            check=False,
        )
        elapsed = time.perf_counter() - t0
        if proc.returncode != 0:
            raise RuntimeError(f"rovpilot analyze failed (exit {proc.returncode}); see stderr")
        result = json.loads(proc.stdout)
        rss_kb = int(rss_file.read_text())
        size = path.stat().st_size
    return {
        "hours": args.hours,
        "rate_hz": args.rate,
        "samples_per_topic": result["samples"],
        "file_mb": size / 1e6,
        "generate_s": generated,
        "analyze_s": elapsed,
        "messages_per_s": 2 * result["samples"] / elapsed,
        "analyze_peak_rss_mb": rss_kb / 1024.0,
        "checkpoints": result["checkpoints"],
        "bar_s": 60.0,
        "within_bar": elapsed <= 60.0,
    }
