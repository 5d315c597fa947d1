"""Per-period costs of the pieces around the controller step, each timed alone on the
paper ROV: ``internal_state()``, ``Allocator.allocate`` (unsaturated and saturated demand;
and the flight stack's attitude-first allocation on the saturated demand and on one where
only heave does not fit), the thrusters' direction hold (``DirectionHold``: at cruise with
nothing to hold, and with sway noise handed off to the other thrusters),
``t200.pwm_from_thrust`` and one navigator period (attitude, IMU, depth, DVL velocity,
estimate). Used by ``rovpilot bench controller``."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np


def percentiles_us(call: Callable[[int], object], n: int) -> dict[str, float]:
    """p50 / p99 / mean (us) of ``n`` timed calls ``call(k)`` after one untimed warm-up."""
    call(0)
    clock = time.perf_counter_ns
    out = np.empty(n)
    for k in range(n):
        a = clock()
        call(k + 1)
        out[k] = (clock() - a) * 1e-3
    return {"p50": float(np.percentile(out, 50)), "p99": float(np.percentile(out, 99)),
            "mean": float(out.mean())}


def hold_sequences(alloc: Any, n: int) -> dict[str, list[Any]]:
    """Allocation results (one per 20 ms period) the direction hold is timed on:
    ``cruise`` (surge, sway and heave ahead, small noise on every DOF: no thruster is
    asked to reverse) and ``handoff`` (the same, with sway wandering around zero: the sway
    thrusters are held and their share re-solved through the null space in about half
    the periods)."""
    rng = np.random.default_rng(0)
    k = np.arange(n + 1)
    cruise = np.zeros((n + 1, 6))
    cruise[:, 0] = 20.0
    cruise[:, 1:3] = (6.0, 8.0)
    cruise += rng.normal(0.0, [0.5, 0.3, 0.5, 0.05, 0.05, 0.1], (n + 1, 6))
    handoff = cruise.copy()
    handoff[:, 1] = 3.0 * np.sin(0.9 * k) + rng.normal(0.0, 0.5, n + 1)
    return {name: [alloc.allocate(t) for t in taus]
            for name, taus in (("cruise", cruise), ("handoff", handoff))}


def measure(model: Any, controller: Any, n: int) -> dict[str, Any]:
    """Timings (us) of every component over ``n`` calls each, flattened for JSON."""
    from rovpilot.estimation import Navigator
    from rovpilot.typedefs import Reference, StateEstimate
    from rovpilot.vehicle import t200
    from rovpilot.vehicle.allocation import Allocator
    from rovpilot.vehicle.direction_hold import DirectionHold

    params = model.params
    est = StateEstimate(eta=np.array([0.1, 9.9, 0.05, 0.01, -0.02, 0.03]),
                        nu=np.array([0.4, 0.05, 0.05, 0.01, 0.0, -0.01]))
    ref = Reference(eta=np.array([0.0, 10.0, 0.0, 0.0, 0.0, 0.0]),
                    eta_dot=np.array([0.5, 0.0, 0.05, 0.0, 0.0, 0.0]))
    controller.reset()
    controller.step(0.0, est, ref)
    alloc = Allocator.from_params(params)
    first = Allocator.from_params(params, attitude_first=True)  # the flight stack's default
    volt = params.thrusters.voltage
    light = np.array([20.0, 5.0, 10.0, 0.5, 0.5, 2.0])  # N, N m: well inside the limits
    heavy = np.array([400.0, 150.0, 300.0, 5.0, 5.0, 60.0])  # beyond them: saturated
    heave_beyond = np.array([20.0, 5.0, 300.0, 0.5, 0.5, 2.0])  # only heave does not fit
    sat_result = alloc.allocate(heavy)
    first_result = first.allocate(heave_beyond)
    thrust = alloc.allocate(light).thrust
    nav = Navigator()
    nav.reset(0.0, np.array([5.0, 5.0, 2.0, 0.0, 0.0, 0.0]))
    f_rest = np.array([0.0, 0.0, -params.gravity])
    zeros, v = np.zeros(3), np.array([0.15, 0.0, 0.0])

    def navigator_period(k: int) -> object:
        t = 0.02 * k
        nav.update_attitude(t, zeros, zeros)
        nav.update_imu(t, f_rest)
        nav.update_depth(t, 2.0)
        nav.update_velocity(t, v)
        return nav.estimate(t)

    holds = {name: (DirectionHold(alloc.n), seq)
             for name, seq in hold_sequences(alloc, n).items()}

    def hold_period(name: str) -> Callable[[int], object]:
        hold, seq = holds[name]
        return lambda k: hold(0.02 * k, seq[k], alloc, volt)

    timings = {
        "internal_state": percentiles_us(lambda k: controller.internal_state(), n),
        "allocate": percentiles_us(lambda k: alloc.allocate(light), n),
        "allocate_saturated": percentiles_us(lambda k: alloc.allocate(heavy), n),
        "allocate_attitude_first_saturated": percentiles_us(
            lambda k: first.allocate(heavy), n),
        "allocate_attitude_first_heave_beyond": percentiles_us(
            lambda k: first.allocate(heave_beyond), n),
        "direction_hold": percentiles_us(hold_period("cruise"), n),
        "direction_hold_handoff": percentiles_us(hold_period("handoff"), n),
        "pwm_from_thrust": percentiles_us(lambda k: t200.pwm_from_thrust(thrust, volt), n),
        "navigator_period": percentiles_us(navigator_period, n),
    }
    out: dict[str, Any] = {"component_calls": n,
                           "allocate_saturated_scale": float(sat_result.scale),
                           "allocate_attitude_first_heave_beyond_scale":
                               float(first_result.scale),
                           "direction_hold_handoff_fraction":
                               holds["handoff"][0].held_periods / (n + 1)}
    for name, stats in timings.items():
        for key, value in stats.items():
            out[f"{name}_us_{key}"] = value
    return out
