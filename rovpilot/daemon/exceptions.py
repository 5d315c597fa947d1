"""Errors of the daemon and the exit codes ``rovpilot run`` returns for them."""

from __future__ import annotations

from enum import IntEnum

from rovpilot.exceptions import RovpilotError


class ExitCode(IntEnum):
    """Process exit codes of ``rovpilot run`` (README lists them)."""

    COMPLETED = 0  # the mission ran to its end
    MISSION_FAILED = 1  # the autopilot reported a collision: stopped, neutral first
    USAGE = 2  # bad arguments, mission or configuration file
    STARTUP = 3  # a start-up check refused to fly (no heartbeat, sysid, servo functions...)
    FAILSAFE = 4  # a failsafe stopped the mission (stale telemetry, limits, capsize...)
    LINK_LOST = 5  # the autopilot's heartbeat or the connection was lost
    STOPPED = 6  # stopped by the operator (SIGINT/SIGTERM or an abort command)


class DaemonError(RovpilotError):
    """Base of the daemon's errors; ``code`` is the exit code it leads to."""

    code = ExitCode.FAILSAFE


class StartupError(DaemonError):
    """A start-up check failed: the daemon refuses to fly."""

    code = ExitCode.STARTUP


class LinkLostError(DaemonError):
    """No heartbeat from the autopilot within the limit, or the connection closed."""

    code = ExitCode.LINK_LOST
