"""Fly a mission file in process: plant with thrusters, simulated sensors and navigator,
controller, allocation, T200 thrusters - recorded to MCAP like a real run.

``fly_mission`` is what ``rovpilot sim`` runs. The log carries the mission, reference,
estimate, simulator truth, error, wrench, thrusters, controller internals and events, so
``rovpilot analyze`` judges it exactly as it judges a tank log. A wall collision ends the
run as failed, with a ``collision`` event in the log (which still closes cleanly). With
``FlightOptions.crash_depth`` set, brief contact is not a collision: the wall pushes back
(``rovpilot.sim.contact``), each contact is a ``contact`` event and the result counts
them; only a penetration deeper than ``crash_depth`` ends the run.
"""

from __future__ import annotations

import itertools
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rovpilot.mission import Mission
from rovpilot.sim.closed_loop import ClosedLoop, RunAborted, RunResult, StepRecord
from rovpilot.sim.sensor_suite import SensorSetup, SensorSuite
from rovpilot.vehicle.disturbance import DisturbanceConfig, PerturbationConfig
from rovpilot.world import Tank, contacts, face_gaps


class CollisionError(RunAborted):
    """The vehicle's hull touched a tank wall or the floor."""

    def __init__(self, t: float, detail: str) -> None:
        self.t = t
        self.detail = detail
        super().__init__(f"collision at t = {t:.2f} s: {detail}")


@dataclass(frozen=True)
class FlightOptions:
    """How to fly: controller and gains, rates (Hz), disturbance, model error, sensors."""

    controller: str = "mdsmac"
    gains: str | None = None
    vehicle: str | None = None  # preset or file; default: the mission's
    seed: int = 0
    control_rate: float = 50.0
    plant_rate: float = 200.0
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig.everyday)
    perturbation: PerturbationConfig | None = field(default_factory=PerturbationConfig.scaled)
    estimator: str = "sensors"  # "sensors" (navigator) or "truth"
    sensors: SensorSetup = field(default_factory=SensorSetup)
    duration: float | None = None  # s; default: the mission's duration plus 5 s of hold
    record_every: int = 1
    viz_period_s: float = 0.1  # s of vehicle time between /vehicle/pose, /tf messages
    live_port: int | None = None  # serve the log live (Foxglove WebSocket) and fly in real time
    crash_depth: float | None = None  # m; None: any wall contact is a collision


@dataclass
class FlightResult:
    """What a flight did: the closed loop's result, the log files, a collision if any."""

    run: RunResult | None
    log_paths: list[Path]
    collision: CollisionError | None
    dropped: int
    duration: float
    partial: RunResult | None = None  # the run up to a collision (failed: diverged there)
    contact: dict[str, float | int] | None = None  # WallContact.summary() with crash_depth


def wall_contact(tank: Tank, eta: np.ndarray, size: tuple[float, ...]) -> str | None:
    """Which face the hull is through (the four walls and the floor; ``world.contacts``,
    as firmware_sim decides it), or None if clear. Breaking the surface is not a collision."""
    gaps = face_gaps(tank, eta, size).tolist()
    del gaps[4]  # the surface
    if min(gaps) >= 0.0:  # every period but a collision's: clear of all five
        return None
    through = [c for c in contacts(tank, eta, size) if c.face != "surface"]
    if not through:
        return None
    c = min(through, key=lambda c: c.clearance)
    x, y, z = (float(v) for v in eta[:3])
    return (f"hull at the {c.face}, clearance {c.clearance:+.3f} m (centre at x {x:.2f}, "
            f"y {y:.2f}, z {z:.2f} m)")


def fly_mission(mission: Mission, options: FlightOptions, log: str | Path | None,
                progress: Callable[[float], None] | None = None) -> FlightResult:
    """Fly ``mission`` with ``options``; record to ``log`` (a directory or NAME.mcap; None:
    no recording). ``progress`` is called with the fraction done now and then."""
    from rovpilot.pilot.stack import build_stack
    from rovpilot.record import Recorder
    from rovpilot.record.loop import LoopRecorder, sample_path
    from rovpilot.vehicle import load_vehicle
    from rovpilot.vehicle.plant import Plant

    params = load_vehicle(options.vehicle or mission.vehicle)
    size = tuple(float(s) for s in params.size)
    dt = 1.0 / options.plant_rate
    period = round(options.plant_rate / options.control_rate) * dt
    plant = Plant(params, dt, disturbance=options.disturbance,
                  perturbation=options.perturbation, seed=options.seed)
    wall = None
    if options.crash_depth is not None:
        from rovpilot.sim.contact import WallContact

        wall = WallContact(mission.tank, size, options.crash_depth,
                           period=round(options.plant_rate / options.control_rate) * dt)
        plant.external = wall.wrench
    stack = build_stack(params, options.controller, options.gains or None)
    controller, allocator = stack.controller, stack.allocator
    trajectory = mission.trajectory
    duration = options.duration if options.duration is not None else trajectory.duration + 5.0
    estimator = None
    if options.estimator == "sensors":
        estimator = SensorSuite(mission.tank, mission.start, options.sensors,
                                density=params.fluid_density, gravity=params.gravity,
                                seed=options.seed + 1)
    elif options.estimator != "truth":
        raise ValueError(f"unknown estimator {options.estimator!r} (sensors, truth)")

    recorder = None
    loop_rec = None
    live = None
    if log is not None:
        if options.live_port is not None:
            from rovpilot.record.live import LiveServer

            live = LiveServer(options.live_port)
            print(f"live view: {live.url} (Foxglove WebSocket)", file=sys.stderr)
        recorder = Recorder(log, overflow="block", metadata={
            "mission": mission.name, "controller": options.controller,
            "vehicle": params.name, "seed": str(options.seed)}, live=live)
        loop_rec = LoopRecorder(recorder, controller=options.controller,
                                every=options.record_every, pace=live is not None,
                                viz_period_s=options.viz_period_s)
        loop_rec.mission(0, mission.name, mission.text, trajectory.segment_spans(),
                         path=mission.source, reference_path=sample_path(trajectory),
                         roll=False)

    steps_total = max(1, round(duration / period))
    report_every = max(1, steps_total // 200)
    counter = itertools.count()

    def on_step(step: StepRecord, plant_: Any, ctrl: Any) -> None:
        k = next(counter)
        contact = wall_contact(mission.tank, plant_.eta, size)
        if contact is not None and wall is not None:
            before = wall.episodes
            depth = wall.observe(plant_.eta)
            if depth <= wall.crash_depth:
                if loop_rec is not None and wall.episodes > before:
                    loop_rec.event(round(step.t * 1e9), "contact", contact, "warning")
                contact = None
        elif wall is not None:
            wall.observe(plant_.eta)
        if contact is not None:
            raise CollisionError(step.t, contact)
        if loop_rec is not None:
            out = step.output
            loop_rec.step(round(step.t * 1e9), reference=step.reference, estimate=step.estimate,
                          truth=(plant_.eta, plant_.nu), tau=step.tau,
                          tau_achieved=plant_.tau_applied, thrust=step.command,
                          pwm=None if out is None else out.pwm,
                          saturated=step.thruster_flags, internal=ctrl.internal_state(),
                          output=None if out is None else (plant_.thrust, out.pwm))
        if progress is not None and k % report_every == 0:
            progress(k / steps_total)

    loop = ClosedLoop(plant, controller, trajectory, allocator=allocator,
                      estimator=estimator, callback=on_step, control_period=period)
    collision: CollisionError | None = None
    result: RunResult | None = None
    try:
        result = loop.run(duration, eta0=mission.start)
    except CollisionError as exc:
        collision = exc
    finally:
        t_end = collision.t if collision is not None else (
            result.duration if result is not None else 0.0)
        if recorder is not None and loop_rec is not None:  # /events and /log
            t_ns = round(t_end * 1e9)
            if collision is not None:
                loop_rec.event(t_ns, "collision", collision.detail, "error")
            elif result is not None and result.diverged:
                loop_rec.event(t_ns, "diverged", "position error beyond limit", "error")
            loop_rec.event(t_ns, "mission_end", mission.name)
            try:
                recorder.close()
            finally:
                if live is not None:
                    live.close()
    if progress is not None:
        progress(1.0)
    return FlightResult(
        run=result,
        log_paths=list(recorder.paths) if recorder is not None else [],
        collision=collision,
        dropped=recorder.dropped if recorder is not None else 0,
        duration=t_end,
        partial=collision.result if collision is not None else None,
        contact=wall.summary() if wall is not None else None,
    )
