"""What drives the daemon's loop: the wall clock on a vehicle, the autopilot's end-of-step
markers in lockstep SITL. Nothing above this module knows which.

``next_tick()`` blocks (serving the link meanwhile) until the next control period is due
and returns a ``Tick``: the loop time ``t`` (s, the time base every sample is stamped on)
and the wall time it started at. ``RealtimeDriver`` schedules ticks at t0 + k * period on
the monotonic clock (drift-free: a late tick does not shift the next ones; ticks missed by
more than a period are skipped and counted as overruns). ``LockstepDriver`` returns at each
SYSTEM_TIME marker of firmware_sim with t = its time_boot_ms.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from rovpilot.daemon.exceptions import LinkLostError
from rovpilot.daemon.vehicle_link import VehicleLink

#: Real time: the last part (s) of each wait is spent on the clock rather than in select().
SPIN_S = 0.001


@dataclass(frozen=True)
class Tick:
    """One control period: loop time ``t`` (s), when it was due (``scheduled``, s of loop
    time) and the wall time (monotonic s) the loop woke for it: ``t - scheduled`` is the
    period's jitter, measured before the pending telemetry is read."""

    t: float
    scheduled: float
    wall: float


class RealtimeDriver:
    """Fixed-rate ticks on the monotonic clock (see the module docstring)."""

    lockstep = False

    def __init__(self, link: VehicleLink, period: float) -> None:
        self.link = link
        self.period = float(period)
        self.next_due: float | None = None
        self.overruns = 0

    def now(self) -> float:
        """Loop time now (s): the monotonic clock."""
        return time.monotonic()

    def next_tick(self) -> Tick:
        """Wait for the next due time, serving the link; returns the tick."""
        link = self.link
        if self.next_due is None:
            self.next_due = time.monotonic()
        due = self.next_due
        while True:
            now = time.monotonic()
            link.heartbeat(now)
            if now >= due - SPIN_S:
                break
            link.poll(min(due - SPIN_S - now, 0.05))
        while time.monotonic() < due:  # the last stretch on the clock: no select() latency
            pass
        woke = time.monotonic()
        late = woke - due
        if late > self.period:
            skipped = int(late // self.period)
            self.overruns += skipped
            due += skipped * self.period
        self.next_due = due + self.period
        link.poll(0.0)  # the newest telemetry: whatever already arrived, without waiting
        return Tick(woke, due, woke)


class LockstepDriver:
    """One tick per firmware_sim end-of-step marker (SYSTEM_TIME); ``timeout`` wall
    seconds without one means the link is lost."""

    lockstep = True

    def __init__(self, link: VehicleLink, period: float, timeout: float = 3.0) -> None:
        self.link = link
        self.period = float(period)
        self.timeout = float(timeout)
        self.t = 0.0
        self.overruns = 0
        self._marker: float | None = None
        self._first = True
        self._pending_heartbeat = 0.0
        self._kicked = False
        self.kick: Any = None  # sends a neutral command: releases firmware_sim's first step
        self._chain = link.sink
        link.sink = self._sink

    def _sink(self, msg: Any, now: float) -> None:
        if msg.get_type() == "SYSTEM_TIME" and msg.get_srcSystem() == self.link.target_system:
            self._marker = msg.time_boot_ms * 1e-3
        if self._chain is not None:
            self._chain(msg, now)

    def chain(self, sink: Any) -> None:
        """Set the sink that sees every message after the marker check."""
        self._chain = sink

    def now(self) -> float:
        """Loop time now (s): the time of the last marker."""
        return self.t

    def next_tick(self) -> Tick:
        """Wait for the next marker; returns its tick."""
        link = self.link
        deadline = time.monotonic() + self.timeout
        kick_at = time.monotonic() + 0.3
        while self._marker is None:
            wall = time.monotonic()
            if self._first and not self._kicked and wall >= kick_at and self.kick is not None:
                # the t = 0 marker went out before we connected: our first command
                # releases the simulator's first step
                self.kick()
                self._kicked = True
            if wall >= deadline:
                raise LinkLostError(f"{link.url}: no end-of-step marker (SYSTEM_TIME) for "
                                    f"{self.timeout:g} s in lockstep")
            if wall >= self._pending_heartbeat:
                link.heartbeat(wall, force=True)
                self._pending_heartbeat = wall + 1.0
            link.poll(min(deadline - wall, 0.2))
        t, self._marker = self._marker, None
        scheduled = t if self._first else self.t + self.period
        self._first = False
        self.t = t
        return Tick(t, scheduled, time.monotonic())
