"""µs per controller step (model terms included): compiled MDSMAC against its numpy
reference, the baselines, the per-period pieces around the step (internal_state, allocation
unsaturated and saturated, PWM conversion, navigator), and the 20 s case at 1 kHz."""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``rovpilot bench controller``."""
    parser.add_argument("--steps", type=int, default=100_000,
                        help="steps timed per compiled controller (default 100000)")
    parser.add_argument("--reference-steps", type=int, default=2_000,
                        help="steps timed for the numpy MDSMAC reference (default 2000)")
    parser.add_argument("--gains", default="ideal-1khz", help="gain preset (ideal-1khz)")
    parser.add_argument("--component-calls", type=int, default=20_000,
                        help="calls timed per component (internal_state, allocate, "
                             "pwm_from_thrust, navigator; default 20000)")
    parser.add_argument("--case", action="store_true",
                        help="also time one 20 s paper-table2 case (K = 10) per controller")


def _time(ctrl: Any, steps: int) -> float:
    """Mean µs per ``step`` on a slowly varying state (what a loop does)."""
    from rovpilot.typedefs import Reference, StateEstimate

    est = StateEstimate(eta=np.array([0.1, 9.9, 0.05, 0.01, -0.02, 0.03]),
                        nu=np.array([0.4, 0.05, 0.05, 0.01, 0.0, -0.01]))
    ref = Reference(eta=np.array([0.0, 10.0, 0.0, 0.0, 0.0, 0.0]),
                    eta_dot=np.array([0.5, 0.0, 0.05, 0.0, 0.0, 0.0]),
                    eta_ddot=np.array([0.0, -0.025, 0.0, 0.0, 0.0, 0.0]))
    ctrl.reset()
    ctrl.step(0.0, est, ref)  # compile / load the cache outside the timing
    step = ctrl.step
    start = time.perf_counter()
    for k in range(1, steps + 1):
        est.eta[0] = 1e-6 * k
        step(1e-3 * k, est, ref)
    return (time.perf_counter() - start) / steps * 1e6


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Time every controller's step; optionally one full 20 s case each."""
    from rovpilot.control import CONTROLLER_NAMES, make_controller
    from rovpilot.control.gains import load_gains
    from rovpilot.control.reference_mdsmac import ReferenceMDSMAC
    from rovpilot.vehicle.loader import load_preset
    from rovpilot.vehicle.model import VehicleModel

    model = VehicleModel(load_preset("paper-rov"))
    out: dict[str, Any] = {"vehicle": "paper-rov", "gains": args.gains, "steps": args.steps}
    for name in CONTROLLER_NAMES:
        out[f"{name}_us_per_step"] = _time(make_controller(name, model, args.gains), args.steps)
    ref = ReferenceMDSMAC(model, load_gains("mdsmac", args.gains))
    out["mdsmac_reference_us_per_step"] = _time(ref, args.reference_steps)
    out["mdsmac_speedup"] = out["mdsmac_reference_us_per_step"] / out["mdsmac_us_per_step"]
    out["mdsmac_bar_us"] = 20.0
    out["mdsmac_bar_met"] = out["mdsmac_us_per_step"] <= 20.0
    from rovpilot.bench.components import measure

    out.update(measure(model, make_controller("mdsmac", model, args.gains),
                       args.component_calls))
    if args.case:
        from rovpilot.sim.scenarios import run_case

        for name in CONTROLLER_NAMES:
            run_case("paper-table2", name, 10.0, 1, args.gains, 0.01)  # warm-up
            start = time.perf_counter()
            run_case("paper-table2", name, 10.0, 1, args.gains)
            out[f"{name}_case_20s_seconds"] = time.perf_counter() - start
    return out
