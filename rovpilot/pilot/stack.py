"""The flight stack, assembled once for every caller (the daemon, replay, the in-process
mission flight, the closed loop, the paper scenarios): vehicle parameters -> model ->
controller (named gains, or the vehicle's own preset) -> allocator -> ``ControlStep``.
No clocks, no I/O beyond reading the presets."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from numpy.typing import ArrayLike

from rovpilot import control
from rovpilot.control.base import Controller
from rovpilot.control.gains import flight_gains
from rovpilot.pilot.step import ControlStep, Supply, Trajectory
from rovpilot.vehicle.allocation import Allocator
from rovpilot.vehicle.model import VehicleModel
from rovpilot.vehicle.params import VehicleParams

Gains = str | Path | Mapping[str, ArrayLike] | None


@dataclass(frozen=True)
class FlightStack:
    """One vehicle's controller and allocator (None: ideal actuation, tau out)."""

    params: VehicleParams
    controller: Controller
    allocator: Any | None
    attitude_first: bool = True

    def supply(self, voltage: float | None = None, reallocate: bool = True) -> Supply:
        """The supply state of this stack's allocator at ``voltage`` (V; None: the
        thrusters' nominal), rebuilding the allocator's limits when the voltage moves
        (``reallocate``)."""
        params = self.params
        allocator_at = None
        if reallocate and self.allocator is not None:
            def allocator_at(volts: float) -> Allocator:  # thrust limits at a new voltage
                return Allocator.from_params(params, volts,
                                             attitude_first=self.attitude_first)
        return Supply(self.allocator, params if self.allocator is not None else None,
                      voltage, allocator_at)

    def control_step(self, trajectory: Trajectory, *, supply: Supply | None = None,
                     voltage: float | None = None, reallocate: bool = True) -> ControlStep:
        """The per-period chain tracking ``trajectory``, on ``supply`` (one made by
        ``supply()`` before, kept up to date) or a new one at ``voltage``."""
        if supply is None:
            supply = self.supply(voltage, reallocate)
        return ControlStep(self.controller, trajectory, supply=supply,
                           params=self.params if supply.allocator is not None else None)


def build_stack(params: VehicleParams, controller: str = "mdsmac", gains: Gains = None, *,
                ideal: bool = False, vehicle_gains: bool = True,
                attitude_first: bool = True, **controller_options: float) -> FlightStack:
    """The flight stack of vehicle ``params``: controller ``controller`` (mdsmac, pid, smc,
    ntsmc, atsmc) with ``gains`` (a preset name, TOML path or mapping of overrides; None:
    the vehicle's own preset when it has one and ``vehicle_gains``, else the default
    preset), and the vehicle's allocator unless ``ideal`` (tau drives the plant).
    ``attitude_first`` (default): when the demand does not fit, the allocator keeps the
    moments whole and scales each force axis on its own (``rovpilot.vehicle.allocation``),
    so a heave demand beyond the vertical thrusters leaves surge and sway alone; False:
    the whole demand is scaled along its own direction (docs/daemon.md, "Saturation is
    handled").
    """
    if gains is None and vehicle_gains:
        gains = flight_gains(params.name)
    ctrl = control.make_controller(controller, VehicleModel(params), gains, **controller_options)
    return FlightStack(params, ctrl, None if ideal else
                       Allocator.from_params(params, attitude_first=attitude_first),
                       attitude_first)
