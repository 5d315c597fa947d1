"""The error of a launch that could not begin: its exit code and what to tell the user."""

from __future__ import annotations

from rovpilot.exceptions import ExitCode, RovpilotError


class LaunchError(RovpilotError):
    """A flight or the service could not start: ``code`` is the exit code (``USAGE`` for a
    bad file or option, ``STARTUP`` for an autopilot that cannot be reached or started),
    the message says which file or connection and why."""

    def __init__(self, code: ExitCode, message: str) -> None:
        super().__init__(message)
        self.code = code
