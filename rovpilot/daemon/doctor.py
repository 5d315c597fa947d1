"""``rovpilot doctor``: the daemon's start-up checks against a vehicle, all of them, without
flying and without changing anything: heartbeat, GCS system id, servo functions, override
timeout, depth calibration, stream rates, outputs following neutral overrides, time sync,
and disk space for the logs. Each check gives pass or fail with what it saw.

The only commands it sends are stream-rate requests and neutral (1500 us) RC overrides for
the rate measurement; it never sets a parameter or arms.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from rovpilot.daemon import startup
from rovpilot.daemon.exceptions import DaemonError
from rovpilot.daemon.runner import Daemon

#: Free space (bytes) the log folder should have: about 10 h of a full-rate log.
MIN_FREE_BYTES = 2 * 1024**3

#: The mission the checks are set up with (nothing is flown); ``{vehicle}``: a preset.
PROBE_MISSION = """format = 1
name = "doctor"
vehicle = "{vehicle}"
[tank]
name = "cabin"
[start]
position = [9.0, 11.0, 2.0]
heading = 0
[[segment]]
type = "hold"
duration = 1
"""


@dataclass(frozen=True)
class CheckResult:
    """One check: its name, whether it passed, and what it saw."""

    name: str
    ok: bool
    detail: str


def _run(d: Daemon, name: str, fn: Callable[[Daemon], None]) -> CheckResult:
    before = len(d.checks)
    try:
        fn(d)
    except DaemonError as exc:
        return CheckResult(name, False, str(exc))
    seen = "; ".join(line.split(": ", 1)[-1] for line in d.checks[before:])
    return CheckResult(name, True, seen)


def _time_sync(d: Daemon) -> CheckResult:
    tb = d.time_base
    if tb.fixed:
        return CheckResult("time sync", True, "lockstep: the autopilot's time is ours")
    if tb.source != "timesync":
        return CheckResult("time sync", False, "no TIMESYNC reply: sample times come from "
                                               "their arrival, link delay included")
    return CheckResult("time sync", True, f"TIMESYNC round trip {tb.best_rtt * 1e3:.1f} ms "
                                          f"({tb.syncs} replies)")


def _disk(log_dir: Path) -> CheckResult:
    folder = log_dir
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    free = shutil.disk_usage(folder).free
    ok = free >= MIN_FREE_BYTES
    return CheckResult("disk", ok, f"{free / 1024**3:.1f} GiB free under {log_dir} "
                                   f"(want {MIN_FREE_BYTES / 1024**3:.0f} GiB)")


def examine(d: Daemon, log_dir: Path) -> list[CheckResult]:
    """Every check, in start-up order; after a missing heartbeat nothing else can run."""
    d.s = replace(d.s, configure=False, set_gcs_sysid=False, arm=False, bump_test=False)
    results = [_run(d, "heartbeat", startup.heartbeat)]
    if results[0].ok:
        for name, fn in (("gcs sysid", startup.gcs_sysid),
                         ("servo functions", startup.servo_functions),
                         ("override time", startup.override_time),
                         ("depth", startup.depth_calibration),
                         ("streams", startup.request_streams),
                         ("rates and outputs", startup.measure)):
            results.append(_run(d, name, fn))
        results.append(_time_sync(d))
    results.append(_disk(log_dir))
    return results
