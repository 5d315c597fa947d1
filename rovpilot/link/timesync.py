"""One time base for every sample: the autopilot's boot time mapped to the companion's.

``local = boot + offset``. On a real link the offset comes from MAVLink TIMESYNC round
trips (the companion sends ``tc1 = 0, ts1 = its time in ns``; ArduPilot answers with
``tc1 = its boot time in ns`` and the same ``ts1``), repeated every second or so: of the
last ``WINDOW`` replies, the one with the shortest round trip sets the offset (the midpoint
of its round trip). A slow reply therefore does not spoil the estimate, and the estimate
still follows an autopilot clock that drifts against ours (a SITL running slower than real
time drifts by a second a minute).
Until one arrives the offset is taken from a message's arrival (which includes the link
delay). In lockstep and in process the time base is the vehicle time itself
(offset fixed at 0). Callers pass the local time ``now`` (s); no clocks are read here.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

#: TIMESYNC replies the offset is chosen from (about as many seconds).
WINDOW = 8


@dataclass
class TimeBase:
    """Maps autopilot boot time (s) to local time (s); see the module docstring."""

    offset: float | None = None
    fixed: bool = False
    best_rtt: float = math.inf
    source: str = "none"  # "fixed", "arrival" or "timesync"
    syncs: int = 0
    recent: collections.deque[tuple[float, float]] = field(
        default_factory=lambda: collections.deque(maxlen=WINDOW))  # (rtt, offset)

    @classmethod
    def vehicle_time(cls) -> TimeBase:
        """The lockstep / in-process base: local time is the autopilot's boot time."""
        return cls(offset=0.0, fixed=True, best_rtt=0.0, source="fixed")

    def to_local(self, boot_s: float, now: float) -> float:
        """Local time (s) of a sample stamped ``boot_s`` by the autopilot, received at
        local time ``now``."""
        if self.offset is None:
            self.offset = now - boot_s
            self.source = "arrival"
        return boot_s + self.offset

    @staticmethod
    def request(now: float) -> mavlink.MAVLink_timesync_message:
        """A TIMESYNC request stamped with local time ``now`` (s)."""
        return mavlink.MAVLink_timesync_message(0, round(now * 1e9))

    def on_reply(self, msg: mavlink.MAVLink_message, now: float) -> bool:
        """Take a TIMESYNC reply received at ``now`` (s); True when it improved the offset.
        Requests from the autopilot (tc1 = 0) and foreign replies are ignored."""
        if self.fixed or msg.tc1 == 0:
            return False
        sent = msg.ts1 * 1e-9
        rtt = now - sent
        if not 0.0 <= rtt < 10.0:
            return False  # not our request (or from before a clock jump)
        self.syncs += 1
        self.recent.append((rtt, 0.5 * (sent + now) - msg.tc1 * 1e-9))
        best = min(self.recent)
        changed = best[1] != self.offset
        self.best_rtt, self.offset = best
        self.source = "timesync"
        return changed
