"""µs per plant RK4 step: the compiled kernel against the plain numpy reference."""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from rovpilot.defaults import DEFAULT_VEHICLE


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``rovpilot bench plant``."""
    parser.add_argument("--vehicle", default=DEFAULT_VEHICLE, help="vehicle preset or TOML file")
    parser.add_argument("--steps", type=int, default=200_000,
                        help="steps timed for the compiled plant (default 200000)")
    parser.add_argument("--reference-steps", type=int, default=2_000,
                        help="steps timed for the numpy reference (default 2000)")
    parser.add_argument("--dt", type=float, default=0.005, help="plant step (s), default 5 ms")


def _time_steps(plant: Any, command: np.ndarray, steps: int) -> float:
    """Seconds for ``steps`` calls of ``plant.step`` (one call per step, as a loop does)."""
    step = plant.step
    start = time.perf_counter()
    for _ in range(steps):
        step(command)
    return time.perf_counter() - start


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Time both plants on the same manoeuvre with thrusters, lag, current limit and the
    Gaussian disturbance on; also the batch path ``Plant.advance`` used for long runs."""
    from rovpilot.vehicle import load_vehicle
    from rovpilot.vehicle.disturbance import DisturbanceConfig
    from rovpilot.vehicle.plant import Plant, ReferencePlant

    params = load_vehicle(args.vehicle)
    dist = DisturbanceConfig(mode="gaussian", sigma=(5.0, 5.0, 5.0, 0.5, 0.5, 0.5),
                             hold_time=0.5)
    command = np.linspace(-20.0, 30.0, params.thrusters.count)
    fast = Plant(params, args.dt, disturbance=dist, seed=1)
    ref = ReferencePlant(params, args.dt, disturbance=dist, seed=1)
    fast.reset()
    fast.step(command)  # compile / load the cached kernel outside the timing
    ref.reset()
    ref.step(command)
    fast_s = _time_steps(fast, command, args.steps)
    ref_s = _time_steps(ref, command, args.reference_steps)
    batch_steps = args.steps
    start = time.perf_counter()
    fast.advance(command, batch_steps * args.dt)
    batch_s = time.perf_counter() - start
    us = fast_s / args.steps * 1e6
    ref_us = ref_s / args.reference_steps * 1e6
    day_steps = 24 * 3600 / 0.005
    return {
        "vehicle": params.name,
        "dt": args.dt,
        "us_per_step": us,
        "reference_us_per_step": ref_us,
        "speedup": ref_us / us,
        "batch_us_per_step": batch_s / batch_steps * 1e6,
        "day_at_200hz_s": day_steps * us / 1e6,
    }
