"""Recorder benchmark: what one control period pays to record (``LoopRecorder.step`` with
every standard topic: reference, estimate, truth, error, wrench, thrusters, controller
internals, timing, pose), with the writer thread running; then, for comparison, one
``Recorder.write`` of a prebuilt message, and the writer's sustained throughput."""

from __future__ import annotations

import argparse
import tempfile
import time
from typing import Any

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=1500,
                        help="control periods recorded (default 1500: 30 s at 50 Hz)")
    parser.add_argument("--queue-size", type=int, default=65536,
                        help="recorder queue in messages (default 65536, the Recorder's)")
    parser.add_argument("--rate", type=float, default=50.0,
                        help="control periods per second of wall time (default 50, the "
                             "daemon's pace: the writer thread competes for the GIL as in a "
                             "real loop); 0: as fast as possible (the queue may overflow and "
                             "drop, see loop_dropped)")


def _pace(start: float, k: int, period: float) -> None:
    while period and time.perf_counter() < start + k * period:
        time.sleep(period / 4)


def _percentiles(us: np.ndarray, prefix: str) -> dict[str, float]:
    return {f"{prefix}_p50": float(np.percentile(us, 50)),
            f"{prefix}_p99": float(np.percentile(us, 99)),
            f"{prefix}_p999": float(np.percentile(us, 99.9)),
            f"{prefix}_max": float(us.max()), f"{prefix}_mean": float(us.mean())}


def _loop_steps(steps: int, queue: int, period: float) -> dict[str, Any]:
    """Per-period ``LoopRecorder.step`` cost, as the daemon and ``rovpilot sim`` call it."""
    from rovpilot.record import Recorder
    from rovpilot.record.loop import LoopRecorder, error_vectors
    from rovpilot.typedefs import Reference, StateEstimate

    ref, est = Reference(), StateEstimate()
    error_vectors(ref.eta, ref.eta_dot, est.eta, est.nu)  # load the compiled kernel first
    internal = {k: [0.1] * 6 for k in ("s", "lambda_d", "alpha1", "K1", "K2", "h", "tau_d_hat")}
    thrust, pwm, sat = np.zeros(8), np.full(8, 1500.0), np.zeros(8, dtype=bool)
    out = np.empty(steps)
    with tempfile.TemporaryDirectory() as tmp:
        rec = Recorder(tmp, queue_size=queue)
        loop = LoopRecorder(rec, controller="mdsmac")
        clock = time.perf_counter_ns
        start = time.perf_counter()
        for i in range(steps):
            _pace(start, i, period)
            t_ns = i * 20_000_000
            ref.eta[0] = est.eta[0] = i * 0.003
            a = clock()
            loop.step(t_ns, reference=ref, estimate=est, truth=(est.eta, est.nu), tau=est.nu,
                      thrust=thrust, pwm=pwm, saturated=sat, internal=internal,
                      timing=(0.02, 0.0, 0.001, 0.0005))
            out[i] = (clock() - a) * 1e-3
        wall = time.perf_counter() - start
        rec.close()
        written, dropped = rec.written, rec.dropped
        size = sum(p.stat().st_size for p in rec.paths)
    result = _percentiles(out, "loop_step_us")
    result.update({"loop_steps": steps, "loop_wall_s": wall, "loop_messages": written,
                   "loop_dropped": dropped, "loop_file_bytes": size})
    return result


def _writes(steps: int, queue: int, period: float) -> dict[str, Any]:
    """One ``Recorder.write`` of a prebuilt message (6 per period), writer thread running."""
    from rovpilot.record import Recorder
    from rovpilot.record import messages as m
    from rovpilot.record import topics as tp

    eta = np.linspace(0.1, 0.6, 6)
    nu = np.linspace(-0.2, 0.3, 6)
    thrust = np.linspace(-10, 10, 8)
    per_call: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        rec = Recorder(tmp, queue_size=queue, flush_period_s=1.0)
        clock = time.perf_counter_ns
        t_start = time.perf_counter()
        for i in range(steps):
            _pace(t_start, i, period)
            t_ns = i * 20_000_000
            t = t_ns * 1e-9
            eta[0] = t * 0.15
            msgs = (
                (tp.REFERENCE, m.Reference(t, eta, nu, nu, 1)),
                (tp.ESTIMATE, m.State(t, eta, nu)),
                (tp.TRUTH, m.State(t, eta, nu)),
                (tp.ERROR, m.Error.from_vectors(t, nu, nu)),
                (tp.THRUSTER_COMMAND, m.Thrusters(t, thrust, thrust * 10 + 1500)),
                (tp.TIMING, m.LoopTiming(t, 0.02, 1e-5, 0.003, 0.0004)),
            )
            for topic, msg in msgs:
                a = clock()
                rec.write(topic, t_ns, msg)  # the measured call
                per_call.append((clock() - a) * 1e-3)
        rec.close()
        total = time.perf_counter() - t_start
        size = sum(p.stat().st_size for p in rec.paths)
    us = np.asarray(per_call)
    n = us.size
    result = _percentiles(us, "write_us")
    result.update({"write_messages": n, "write_dropped": rec.dropped,
                   "writer_msgs_per_s": (n - rec.dropped) / total,
                   "bytes_per_message": size / max(n - rec.dropped, 1)})
    return result


def run(args: argparse.Namespace) -> dict[str, Any]:
    steps = int(args.steps)
    period = 1.0 / args.rate if args.rate > 0 else 0.0
    out: dict[str, Any] = {"steps": steps, "rate_steps_per_s": args.rate,
                           "queue_size": args.queue_size}
    out.update(_loop_steps(steps, args.queue_size, period))
    out.update(_writes(steps, args.queue_size, period))
    out["note"] = ("loop_step_us: one LoopRecorder.step (message construction, encoding, "
                   "enqueue of every topic of a period), what a control period pays; "
                   "write_us: one Recorder.write of a prebuilt message. Max and p99.9 "
                   "include OS preemption on a shared machine")
    return out
