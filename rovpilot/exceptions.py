"""Exceptions shared across rovpilot. Every message names what was wrong and where."""

from __future__ import annotations


class RovpilotError(Exception):
    """Base class of every error rovpilot raises on purpose."""


class ConfigError(RovpilotError):
    """A configuration file (vehicle, gains, world, mission) is invalid.

    ``source`` is the file (or preset) name, ``field`` the dotted path of the offending
    field, ``reason`` what is wrong with it; ``line`` is given where the parser knows it.
    """

    def __init__(self, source: str, field: str, reason: str, line: int | None = None) -> None:
        self.source = source
        self.field = field
        self.reason = reason
        self.line = line
        where = f"{source}:{line}" if line is not None else source
        super().__init__(f"{where}: {field}: {reason}")


class VehicleConfigError(ConfigError):
    """A vehicle description is invalid (field-named)."""
