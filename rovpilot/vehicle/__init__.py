"""Vehicle physics, written once and shared by controllers, the in-process simulator and
firmware_sim: parameters and presets, model terms, thruster geometry, T200 curve,
allocation and the plant integrator.
"""

from rovpilot.vehicle.loader import list_presets, load_preset, load_vehicle, loads_vehicle
from rovpilot.vehicle.model import VehicleModel
from rovpilot.vehicle.params import ThrusterLayout, VehicleParams

__all__ = [
    "ThrusterLayout",
    "VehicleModel",
    "VehicleParams",
    "list_presets",
    "load_preset",
    "load_vehicle",
    "loads_vehicle",
]
