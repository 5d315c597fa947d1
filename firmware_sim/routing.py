"""MAVLink routing between firmware_sim's links, as ArduPilot's ``MAVLink_routing`` does it.

Every message teaches the router which link its source (system, component) is on. A
message with no target, or target system 0, is a broadcast: handled here and forwarded to
every other link. A message for this autopilot (its system, component 0 or 1) is handled
here only. A message for another system, or another component of ours, is forwarded to
the links where that target has been seen, and not handled. Forwarding sends the frame's
own bytes, so the source ids, sequence number and signature are the sender's. So a ground
station on one link reaches the companion's component on another, as on a vehicle.
"""

from __future__ import annotations

from typing import Any

from rovpilot.link.transport import Link

AUTOPILOT_COMPONENT = 1


class Router:
    """Routes learned per (system, component); see the module docstring."""

    def __init__(self, system_id: int) -> None:
        self.system_id = system_id
        self.routes: dict[tuple[int, int], Link] = {}
        self.forwarded = 0

    def route(self, link: Link, msg: Any, links: list[Link]) -> bool:
        """Learn from ``msg`` (received on ``link``), forward it where it goes; True when
        this autopilot should handle it too."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        self.routes[src] = link
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        if system == 0:
            self._forward(msg, [other for other in links if other is not link])
            return True
        if system == self.system_id and component in (0, AUTOPILOT_COMPONENT):
            return True
        targets = {id(ln) for (s, c), ln in self.routes.items()
                   if s == system and (component == 0 or c == component) and ln is not link}
        self._forward(msg, [ln for ln in links if id(ln) in targets])  # open links only
        return False

    def _forward(self, msg: Any, links: list[Link]) -> None:
        if not links:
            return
        raw = bytes(msg.get_msgbuf())
        for other in links:
            other.write(raw)
            self.forwarded += 1
