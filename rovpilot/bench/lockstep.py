"""Lockstep SITL speed: firmware_sim (50 Hz control, 200 Hz physics) against a minimal
companion in a second process that receives telemetry and answers every step with an
RC_CHANNELS_OVERRIDE. Reports the real-time factor (sim seconds per wall second)."""

from __future__ import annotations

import argparse
import time
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``rovpilot bench lockstep``."""
    parser.add_argument("--steps", type=int, default=5000,
                        help="control periods timed (default 5000 = 100 s of sim time)")
    parser.add_argument("--vehicle", default="paper-rov", help="vehicle preset or TOML file")
    parser.add_argument("--rate", type=float, default=50.0,
                        help="rate (Hz) requested for ATTITUDE and SCALED_PRESSURE2 "
                             "(default 50); the other streams keep ArduSub's defaults")


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Start firmware_sim --lockstep, drive it for ``steps`` periods, time it."""
    from firmware_sim import streams
    from firmware_sim.client import MavClient, spawn

    sim = spawn(["--lockstep", "--endpoint", "tcpin:127.0.0.1:0", "--vehicle", args.vehicle,
                 ])
    try:
        client = MavClient(sim.tcp_port)
        for msg_id in (streams.ATTITUDE, streams.SCALED_PRESSURE2):
            client.set_interval(msg_id, args.rate)
        client.override([1500] * 8)  # first override releases step 0
        warmup = 50
        client.run_steps(warmup, lambda k, msgs: [1500] * 8)
        received = 0

        def command(step: int, msgs: list[Any]) -> list[int]:
            nonlocal received
            received += len(msgs)
            pwm = 1500 + (100 if (step // 100) % 2 else -100)
            return [pwm, pwm, pwm, pwm, 1500, 1500, 1500, 1500]

        start_ms = client.run_steps(1, command)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        end_ms = client.run_steps(args.steps, command)
        wall = time.perf_counter() - wall0
        client_cpu = time.process_time() - cpu0
        client.close()
    finally:
        err = sim.stop()
    stats = _exit_stats(err)
    sim_s = (end_ms - start_ms) / 1000.0
    total_steps = max(int(stats.get("ticks", 0)), 1)
    return {
        "steps": args.steps,
        "control_hz": 50.0,
        "physics_hz": 200.0,
        "sim_seconds": sim_s,
        "wall_seconds": wall,
        "realtime_factor": sim_s / wall if wall > 0 else float("inf"),
        "us_per_step": wall / args.steps * 1e6,
        "telemetry_messages_per_step": received / max(args.steps, 1),
        # CPU per step of each side (firmware_sim's includes its start-up wait): on a
        # shared machine the wall factor is lower than the CPU-bound one
        "sim_cpu_us_per_step": stats.get("cpu_time", 0.0) / total_steps * 1e6,
        "client_cpu_us_per_step": client_cpu / args.steps * 1e6,
        "cpu_bound_factor": sim_s / (client_cpu + stats.get("cpu_time", 0.0)
                                     * args.steps / total_steps),
        "lockstep_timeouts": stats.get("lockstep_timeouts"),
    }


def _exit_stats(stderr: str) -> dict[str, Any]:
    """firmware_sim's exit statistics (JSON on its stderr); {} if absent."""
    import json

    for line in stderr.splitlines():
        if line.startswith('{"firmware_sim"'):
            return dict(json.loads(line)["firmware_sim"])
    return {}
