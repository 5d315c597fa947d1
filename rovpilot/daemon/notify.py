"""systemd's service notification protocol (sd_notify), without a dependency: datagrams
such as ``READY=1``, ``STATUS=...``, ``WATCHDOG=1``, ``STOPPING=1`` to the unix socket
named by ``$NOTIFY_SOCKET`` (``@name`` is the abstract namespace). Outside systemd (no
variable) every call is a no-op; a failed send is counted, never raised, so the loop does
not depend on the service manager.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping


class Notifier:
    """One connection to the service manager. ``watchdog_s``: the interval systemd expects
    pings at (``$WATCHDOG_USEC``; None: no watchdog); ``watchdog(now)`` pings at half of
    it, as sd_watchdog_enabled(3) advises."""

    def __init__(self, environ: Mapping[str, str] | None = None) -> None:
        env = os.environ if environ is None else environ
        address = env.get("NOTIFY_SOCKET", "")
        self.address = "\0" + address[1:] if address.startswith("@") else address
        self.failures = 0
        self.sent = 0
        self._sock: socket.socket | None = None
        usec = env.get("WATCHDOG_USEC", "")
        pid = env.get("WATCHDOG_PID", "")
        mine = not pid or pid == str(os.getpid())
        self.watchdog_s = int(usec) / 1e6 if usec.isdigit() and int(usec) > 0 and mine \
            else None
        self._next_ping = -float("inf")
        if self.address:
            try:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
                # never block the loop: a unix datagram send waits while the receiver's
                # queue is full (10 datagrams by default); a full queue drops and counts
                self._sock.setblocking(False)
            except OSError:
                self.failures += 1

    @property
    def enabled(self) -> bool:
        """Whether a service manager listens."""
        return self._sock is not None

    def notify(self, **fields: str | int) -> bool:
        """Send ``KEY=value`` lines (e.g. ``notify(READY=1, STATUS="idle")``); True when
        sent."""
        if self._sock is None:
            return False
        text = "\n".join(f"{key}={value}" for key, value in fields.items())
        try:
            self._sock.sendto(text.encode(), self.address)
        except OSError:
            self.failures += 1
            return False
        self.sent += 1
        return True

    def status(self, text: str) -> None:
        """One line for ``systemctl status``."""
        self.notify(STATUS=text.replace("\n", " "))

    def watchdog(self, now: float) -> None:
        """Ping the watchdog when half its interval has passed since the last ping (``now``:
        monotonic s)."""
        if self.watchdog_s is not None and now >= self._next_ping:
            self._next_ping = now + self.watchdog_s / 2.0
            self.notify(WATCHDOG=1)

    def close(self) -> None:
        """Close the socket."""
        if self._sock is not None:
            self._sock.close()
            self._sock = None
