"""Defaults shared across rovpilot, in one place (a light module: nothing heavy imported)."""

from __future__ import annotations

#: The vehicle preset a mission, the simulator, firmware_sim and the benches use when none
#: is named.
DEFAULT_VEHICLE = "paper-rov"
