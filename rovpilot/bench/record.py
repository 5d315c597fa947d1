"""Recorder benchmark: producer cost per ``write`` (with the writer thread busy) and the
writer's sustained throughput, on a realistic mix of control-loop messages."""

from __future__ import annotations

import argparse
import tempfile
import time
from typing import Any

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=20000,
                        help="control steps; each writes 6 messages (default 20000)")
    parser.add_argument("--queue-size", type=int, default=0,
                        help="recorder queue (default: room for every message, no drops)")
    parser.add_argument("--rate", type=float, default=0.0,
                        help="control steps per second of wall time (default 0: as fast as "
                             "possible); e.g. 1000 to see latency under a paced loop")


def run(args: argparse.Namespace) -> dict[str, Any]:
    from rovpilot.record import Recorder
    from rovpilot.record import messages as m
    from rovpilot.record import topics as tp

    eta = np.linspace(0.1, 0.6, 6)
    nu = np.linspace(-0.2, 0.3, 6)
    thrust = np.linspace(-10, 10, 8)
    per_call: list[float] = []
    steps = int(args.steps)
    with tempfile.TemporaryDirectory() as tmp:
        queue = args.queue_size or 6 * steps
        rec = Recorder(tmp, queue_size=queue, flush_period_s=1.0)
        period = 1.0 / args.rate if args.rate > 0 else 0.0
        clock = time.perf_counter_ns
        t_start = time.perf_counter()
        for i in range(steps):
            if period:
                while time.perf_counter() < t_start + i * period:
                    time.sleep(period / 4)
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
        produced = time.perf_counter() - t_start
        rec.close()
        total = time.perf_counter() - t_start
        size = sum(p.stat().st_size for p in rec.paths)
    us = np.asarray(per_call)
    n = us.size
    step_us = _loop_step_us(min(steps, 5000))
    return {
        "loop_recorder_step_us_p50": float(np.percentile(step_us, 50)),
        "loop_recorder_step_us_p99": float(np.percentile(step_us, 99)),
        "messages": n,
        "rate_steps_per_s": args.rate,
        "producer_us_mean": float(us.mean()),
        "producer_us_p50": float(np.percentile(us, 50)),
        "producer_us_p99": float(np.percentile(us, 99)),
        "producer_us_max": float(us.max()),
        "producer_wall_s": produced,
        "writer_msgs_per_s": (n - rec.dropped) / total,
        "dropped": rec.dropped,
        "file_bytes": size,
        "bytes_per_message": size / max(n - rec.dropped, 1),
        "producer_us_p999": float(np.percentile(us, 99.9)),
        "note": "per Recorder.write call (encode + enqueue; message construction excluded), "
                "timed while the writer thread runs; max includes OS preemption on a shared "
                "machine",
    }


def _loop_step_us(steps: int) -> np.ndarray:
    """Cost of one ``LoopRecorder.step`` with every standard topic of a control step
    (reference, estimate, truth, error, wrench, thrusters, internals, timing, pose)."""
    from rovpilot.record import Recorder
    from rovpilot.record.loop import LoopRecorder
    from rovpilot.typedefs import Reference, StateEstimate

    ref, est = Reference(), StateEstimate()
    internal = {k: [0.1] * 6 for k in ("s", "lambda_d", "alpha1", "K1", "K2", "h", "tau_d_hat")}
    thrust, pwm, sat = np.zeros(8), np.full(8, 1500.0), np.zeros(8, dtype=bool)
    out = np.empty(steps)
    with tempfile.TemporaryDirectory() as tmp:
        rec = Recorder(tmp, queue_size=20 * steps)
        loop = LoopRecorder(rec, controller="mdsmac")
        clock = time.perf_counter_ns
        for i in range(steps):
            t_ns = i * 20_000_000
            ref.eta[0] = est.eta[0] = i * 0.003
            a = clock()
            loop.step(t_ns, reference=ref, estimate=est, truth=(est.eta, est.nu), tau=est.nu,
                      thrust=thrust, pwm=pwm, saturated=sat, internal=internal,
                      timing=(0.02, 0.0, 0.001, 0.0005))
            out[i] = (clock() - a) * 1e-3
        rec.close()
    return out
