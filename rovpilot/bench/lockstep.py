"""Lockstep SITL speed: firmware_sim (50 Hz control, 200 Hz physics) against a minimal
companion in a second process that receives telemetry and answers every step with an
RC_CHANNELS_OVERRIDE. Reports the real-time factor (sim seconds per wall second)."""

from __future__ import annotations

import argparse
import time
from typing import Any

from rovpilot.defaults import DEFAULT_VEHICLE


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``rovpilot bench lockstep``."""
    parser.add_argument("--steps", type=int, default=5000,
                        help="control periods timed (default 5000 = 100 s of sim time)")
    parser.add_argument("--vehicle", default=DEFAULT_VEHICLE, help="vehicle preset or TOML file")
    parser.add_argument("--client", choices=("minimal", "pymavlink"), default="minimal",
                        help="minimal: frames scanned by header, only SYSTEM_TIME decoded "
                             "(default); pymavlink: every message decoded by pymavlink")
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
        run_steps = client.run_steps
        if args.client == "minimal":
            run_steps = MinimalLockstep(client).run_steps
        wall0, cpu0 = time.perf_counter(), time.process_time()
        end_ms = run_steps(args.steps, command)
        wall = time.perf_counter() - wall0
        client_cpu = time.process_time() - cpu0
        client.close()
    finally:
        err = sim.stop()
    stats = _exit_stats(err)
    sim_s = (end_ms - start_ms) / 1000.0
    total_steps = max(int(stats.get("ticks", 0)), 1)
    return {
        "client": args.client,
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


class MinimalLockstep:
    """The least a companion must do per lockstep period: split the byte stream into
    MAVLink 2 frames by their headers, decode only the end-of-step SYSTEM_TIME, and answer
    with an RC_CHANNELS_OVERRIDE. What the simulator costs, without pymavlink's decoder."""

    SYSTEM_TIME_ID = 2

    def __init__(self, client: Any) -> None:
        self.client = client
        self.buffer = b""

    def run_steps(self, steps: int, command: Any) -> int:
        """Like ``MavClient.run_steps``; ``command`` gets the count of frames, not objects."""
        import struct

        sock, client = self.client.sock, self.client
        sock.settimeout(None)
        buf = self.buffer
        step = 0
        last_ms = 0
        frames = 0
        while step < steps:
            data = sock.recv(65536)
            if not data:
                raise ConnectionError("firmware_sim closed the connection")
            buf += data
            pos = 0
            while True:
                start = buf.find(b"\xfd", pos)
                if start < 0 or len(buf) - start < 12:
                    pos = len(buf) if start < 0 else start
                    break
                length = buf[start + 1]
                size = 12 + length + (13 if buf[start + 2] & 1 else 0)
                if len(buf) - start < size:
                    pos = start
                    break
                msg_id = buf[start + 7] | buf[start + 8] << 8 | buf[start + 9] << 16
                if msg_id == self.SYSTEM_TIME_ID:
                    payload = buf[start + 10 : start + 10 + length].ljust(12, b"\0")
                    last_ms = struct.unpack_from("<I", payload, 8)[0]
                    client.override(command(step, [None] * frames))
                    frames = 0
                    step += 1
                else:
                    frames += 1
                pos = start + size
                if step >= steps:
                    break
            buf = buf[pos:]
        self.buffer = buf
        return last_ms
