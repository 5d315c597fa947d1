"""The lockstep handshake (``--lockstep``).

Each control tick k (sim time t_k = k / loop_hz):

1. firmware_sim sends the telemetry due at t_k, then a SYSTEM_TIME with
   ``time_boot_ms = t_k`` to every link: the end-of-step marker;
2. it waits until an RC_CHANNELS_OVERRIDE from SYSID_MYGCS arrives *after* that marker
   (the companion's command for step k), serving every other message meanwhile;
3. it applies the override and integrates the physics from t_k to t_k+1, then repeats.

Before the first override ever arrives it waits indefinitely (so a companion can connect,
set parameters and request streams at t = 0; a HEARTBEAT goes out every wall second so it
can find the vehicle). After that a missing override releases the step after
``timeout`` wall seconds (the previous override is held and the timeout is counted),
so a dead companion cannot hang the simulator. TIMESYNC answers carry sim time (ns).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class LockstepGate:
    """Release bookkeeping: counts of accepted overrides at the last marker."""

    timeout: float = 1.0
    marker_count: int = 0
    released_once: bool = False
    timeouts: int = 0

    def marker_sent(self, overrides_accepted: int) -> None:
        """Remember how many overrides had arrived when the step's marker went out."""
        self.marker_count = overrides_accepted

    def released(self, overrides_accepted: int) -> bool:
        """True once an override arrived after the marker."""
        if overrides_accepted > self.marker_count:
            self.released_once = True
            return True
        return False

    def deadline(self, wall_now: float) -> float | None:
        """Wall time at which the step is released anyway (None: wait for the first)."""
        return wall_now + self.timeout if self.released_once else None
