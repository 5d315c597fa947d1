"""Trajectory-tracking controllers sharing one interface (``Controller``): MDSMAC (the
consistent form of the paper's law) and the baselines PID, SMC, NTSMC and ATSMC.

``make_controller(name, model, gains)`` builds one; gains come from TOML presets
(``rovpilot.control.gains``). All take the nominal model terms from a ``VehicleModel``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from numpy.typing import ArrayLike

from rovpilot.control.base import Controller, KernelController, PitchSingularityError
from rovpilot.vehicle.model import VehicleModel

CONTROLLER_NAMES: tuple[str, ...] = ("mdsmac", "atsmc", "ntsmc", "smc", "pid")

__all__ = ["CONTROLLER_NAMES", "Controller", "KernelController", "PitchSingularityError",
           "default_preset", "make_controller"]


def default_preset() -> str:
    """The preset controllers use when none is named: ``default`` (moderate gains for real
    thrusters; ``tuned`` is specific to the ideal-actuation 1 kHz Table 2 scenario)."""
    return "default"


def make_controller(name: str, model: VehicleModel,
                    gains: str | Path | Mapping[str, ArrayLike] | None = None,
                    **kwargs: float) -> KernelController:
    """Build controller ``name`` (mdsmac, pid, smc, ntsmc, atsmc) for ``model``.

    ``gains``: None (the default preset), a preset name or TOML path, or a mapping of
    gains overriding the default preset (scalars or 6 values).
    """
    from rovpilot.control.gains import load_gains
    from rovpilot.control.mdsmac import MDSMAC
    from rovpilot.control.pid import PID
    from rovpilot.control.smc import SMC
    from rovpilot.control.terminal import ATSMC, NTSMC

    classes: dict[str, type[KernelController]] = {
        "mdsmac": MDSMAC, "pid": PID, "smc": SMC, "ntsmc": NTSMC, "atsmc": ATSMC}
    key = name.lower()
    if key not in classes:
        raise ValueError(f"unknown controller {name!r}; known: {', '.join(CONTROLLER_NAMES)}")
    if gains is None:
        values = load_gains(key, default_preset())
    elif isinstance(gains, str | Path):
        values = load_gains(key, gains)
    else:
        values = load_gains(key, "default", overrides=gains)
    return classes[key](model, values, **kwargs)
