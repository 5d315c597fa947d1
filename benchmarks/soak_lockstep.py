"""Soak: firmware_sim in lockstep against a minimal companion for many hours of vehicle
time, sampling the firmware_sim process's RSS, open descriptors and CPU time every
simulated hour, and reporting the growth (target: flat within 5 %).

    python benchmarks/soak_lockstep.py [--hours 24] [--sample-hours 1] [--json]

The companion is ``firmware_sim.client.MavClient.run_steps`` answering every end-of-step
marker with a constant override (thrusters at 1550 us). Lockstep runs ~60-90x real time,
so 24 h of vehicle time takes ~15-25 wall minutes.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

LOOP_HZ = 50  # firmware_sim's default control rate (SYSTEM_TIME markers per sim second)
THRUST_US = [1550, 1450, 1550, 1450, 1500, 1500, 1500, 1500]


@dataclass
class Sample:
    """One reading of the firmware_sim process after ``sim_hours`` of vehicle time."""

    sim_hours: float
    wall_s: float
    rss_mib: float
    fds: int
    cpu_s: float  # user + system CPU since start


def read_process(pid: int) -> tuple[float, int, float]:
    """(RSS in MiB, open descriptors, user+system CPU s) of ``pid`` from /proc."""
    status = Path(f"/proc/{pid}/status").read_text()
    rss_kib = next(int(line.split()[1]) for line in status.splitlines()
                   if line.startswith("VmRSS:"))
    fds = len(os.listdir(f"/proc/{pid}/fd"))
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    cpu = (int(fields[11]) + int(fields[12])) / ticks  # utime, stime
    return rss_kib / 1024.0, fds, cpu


def growth(first: float, last: float) -> float:
    """Relative change (%) from ``first`` to ``last``."""
    return 100.0 * (last - first) / first if first else 0.0


def soak(hours: float, sample_hours: float, seed: int) -> dict[str, object]:
    """Run the soak; returns the samples and the growth figures."""
    from firmware_sim.client import MavClient, spawn

    sim = spawn(["--lockstep", "--endpoint", "tcpin:127.0.0.1:0", "--seed", str(seed),
                 "--lockstep-timeout", "5", "--quiet"])
    samples: list[Sample] = []
    client = None
    try:
        client = MavClient(sim.tcp_port)
        pid = sim.process.pid
        wall0 = time.monotonic()
        steps_per_sample = round(sample_hours * 3600 * LOOP_HZ)
        done = 0.0
        client.override(THRUST_US)  # releases step 0 (its marker went out before we came)
        rss, fds, cpu = read_process(pid)
        samples.append(Sample(0.0, 0.0, rss, fds, cpu))
        while done < hours - 1e-9:
            client.run_steps(steps_per_sample, lambda step, msgs: THRUST_US)
            done += sample_hours
            rss, fds, cpu = read_process(pid)
            samples.append(Sample(round(done, 6), time.monotonic() - wall0, rss, fds, cpu))
            s = samples[-1]
            print(f"sim {s.sim_hours:6.2f} h  wall {s.wall_s:8.1f} s  RSS {s.rss_mib:7.1f} MiB"
                  f"  fds {s.fds:3d}  CPU {s.cpu_s:8.1f} s", file=sys.stderr, flush=True)
    finally:
        if client is not None:
            client.close()
        sim.stop()
    return report(samples)


def report(samples: list[Sample]) -> dict[str, object]:
    """Growth from the first simulated hour's sample to the last (the start-up sample at
    0 h is before imports settle and is not the baseline)."""
    base = samples[1] if len(samples) > 2 else samples[0]
    last = samples[-1]
    per_hour = [b.cpu_s - a.cpu_s for a, b in itertools.pairwise(samples[1:])]
    out: dict[str, object] = {
        "samples": [asdict(s) for s in samples],
        "rss_growth_pct": growth(base.rss_mib, last.rss_mib),
        "fd_growth": last.fds - base.fds,
        "cpu_per_sample_first_s": per_hour[0] if per_hour else None,
        "cpu_per_sample_last_s": per_hour[-1] if per_hour else None,
        "cpu_per_sample_growth_pct": growth(per_hour[0], per_hour[-1]) if per_hour else None,
        "speed_x_real_time": 3600.0 * last.sim_hours / last.wall_s if last.wall_s else None,
    }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hours", type=float, default=24.0,
                        help="simulated hours to run (default 24)")
    parser.add_argument("--sample-hours", type=float, default=1.0,
                        help="simulated hours between samples (default 1)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    if not (args.hours > 0 and args.sample_hours > 0):
        parser.error("--hours and --sample-hours must be > 0")
    result = soak(args.hours, args.sample_hours, args.seed)
    if args.json:
        print(json.dumps(result))
    else:
        first, last = result["cpu_per_sample_first_s"], result["cpu_per_sample_last_s"]
        print(f"RSS growth {result['rss_growth_pct']:+.2f} % (first simulated hour to last), "
              f"descriptors {result['fd_growth']:+d}, CPU per sample first {first:.2f} s, "
              f"last {last:.2f} s ({result['cpu_per_sample_growth_pct']:+.1f} %), "
              f"{result['speed_x_real_time']:.0f}x real time")
    flat = abs(float(result["rss_growth_pct"])) <= 5.0 and result["fd_growth"] == 0  # type: ignore[arg-type]
    return 0 if flat else 1


if __name__ == "__main__":
    sys.exit(main())
