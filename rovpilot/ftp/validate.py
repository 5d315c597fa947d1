"""A ``validate(name, data)`` for ``MissionFtpServer`` built on the mission loader: parses
the uploaded bytes as a mission file named ``name`` (no temporary file) and returns
``None`` when it loads, else its issues, one ``file:line: field: reason`` per line."""

from __future__ import annotations

from collections.abc import Callable

from rovpilot.mission.errors import MissionError
from rovpilot.mission.load import loads_mission


def mission_validator(*, strict: bool = False) -> Callable[[str, bytes], str | None]:
    """A validator that loads each upload with ``loads_mission`` (``strict`` as there)."""

    def validate(name: str, data: bytes) -> str | None:
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            return f"{name}: file: not UTF-8 text: {exc}"
        try:
            loads_mission(text, source=name, strict=strict)
        except MissionError as exc:
            return str(exc)
        return None

    return validate
