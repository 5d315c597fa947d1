"""firmware_sim's run options (kept free of heavy imports for the CLI)."""

from __future__ import annotations

from dataclasses import dataclass, field

from rovpilot.defaults import DEFAULT_VEHICLE

DEFAULT_ENDPOINT = "tcpin:127.0.0.1:5760"


@dataclass
class SimOptions:
    """Command-line options of firmware_sim."""

    endpoints: list[str] = field(default_factory=lambda: [DEFAULT_ENDPOINT])
    vehicle: str = DEFAULT_VEHICLE
    mismatch: bool = False  # fly the vehicle changed as in firmware_sim.mismatch
    seed: int = 0
    world: str | None = None
    speedup: float = 1.0
    lockstep: bool = False
    lockstep_timeout: float = 1.0
    signing_key: bytes | None = None
    signing_state: str | None = None  # file keeping the signing timestamps across restarts
    max_links: int = 64  # TCP clients at once
    duration: float | None = None
    sysid: int = 1
    quiet: bool = False
    truth_log: str | None = None  # directory for /sim/truth (MCAP)
    param_names: str = "4.7"  # which ArduSub's parameter names: "4.7", "4.5" or "both"
