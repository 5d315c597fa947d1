"""Battery (or tether supply) with internal resistance: V = V_oc(charge) - R I.

The open-circuit voltage falls linearly from ``voltage_full`` to ``voltage_empty`` as
charge is drawn. Voltages in V, currents in A, capacity in Ah, time in s.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class BatteryConfig:
    """``voltage_full`` None means the vehicle's nominal thruster voltage."""

    voltage_full: float | None = None
    voltage_empty: float = 13.0
    internal_resistance: float = 0.03  # ohm
    capacity_ah: float = 18.0
    hotel_current: float = 1.0  # A drawn by the electronics

    def __post_init__(self) -> None:
        if self.voltage_full is not None and not self.voltage_full > 0.0:
            raise ValueError("battery voltage_full must be > 0")
        if not self.internal_resistance >= 0.0:
            raise ValueError("battery internal_resistance must be >= 0")
        if not self.capacity_ah > 0.0:
            raise ValueError("battery capacity_ah must be > 0")
        if not self.hotel_current >= 0.0:
            raise ValueError("battery hotel_current must be >= 0")


class Battery:
    """Deterministic battery state; ``step(load_current, dt)`` draws charge."""

    def __init__(self, config: BatteryConfig | None = None, nominal_voltage: float = 16.0):
        self.config = config or BatteryConfig()
        self.voltage_full = self.config.voltage_full or nominal_voltage
        self.consumed_ah = 0.0
        self.current = self.config.hotel_current
        self.voltage = self.open_circuit_voltage()

    def open_circuit_voltage(self) -> float:
        """V_oc (V) at the present state of charge."""
        c = self.config
        frac = min(self.consumed_ah / c.capacity_ah, 1.0)
        return self.voltage_full - (self.voltage_full - c.voltage_empty) * frac

    def step(self, load_current: float, dt: float) -> float:
        """Draw ``load_current`` (A, thrusters) plus the hotel load for ``dt`` s; returns
        the terminal voltage V = V_oc - R I."""
        c = self.config
        self.current = max(load_current, 0.0) + c.hotel_current
        self.consumed_ah += self.current * max(dt, 0.0) / 3600.0
        self.voltage = max(self.open_circuit_voltage() - c.internal_resistance * self.current,
                           0.0)
        return self.voltage

    @property
    def remaining(self) -> float:
        """State of charge, 0 ... 1."""
        return max(0.0, 1.0 - self.consumed_ah / self.config.capacity_ah)
