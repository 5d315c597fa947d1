"""The vehicle's mission library: one folder of validated ``*.toml`` mission files, served
over MAVLink FTP and started by MAV_CMD_MISSION_START.

A start command names its mission by ``index`` (0-based, in the library's order: names
sorted by their UTF-8 bytes, hidden names skipped) and ``check``, the 24-bit code of the
name (``name_code``; 0 = no check). A float parameter carries integers up to 2^24 exactly,
so both survive COMMAND_LONG; the check makes a start refer to the file the sender listed,
not to whatever took that place since.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path

from rovpilot.ftp.paths import is_mission_name
from rovpilot.ftp.validate import mission_validator
from rovpilot.mission import Mission, load_mission

__all__ = ["MissionLibrary", "StartRequest", "is_mission_name", "name_code"]


def name_code(name: str) -> int:
    """The 24-bit check code of a mission file name (CRC-32 of its UTF-8, low 24 bits;
    never 0, which means "no check")."""
    return (zlib.crc32(name.encode()) & 0xFFFFFF) or 1


@dataclass(frozen=True)
class StartRequest:
    """A mission chosen by a start command: its file name and the loaded mission."""

    name: str
    mission: Mission


class MissionLibrary:
    """The mission folder (created when missing)."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        #: ``validate(name, data)``: None, or the file's errors as ``name:line: field:
        #: reason`` lines (the name is the sender's, not a temporary file's)
        self.validate = mission_validator()

    def names(self) -> list[str]:
        """The missions, in library order (sorted by UTF-8 bytes)."""
        found = [p.name for p in self.folder.iterdir()
                 if is_mission_name(p.name) and p.is_file() and not p.is_symlink()]
        return sorted(found, key=lambda n: n.encode())

    def resolve(self, index: int, check: int) -> str:
        """The name a start command means; ValueError saying why none."""
        names = self.names()
        if not names:
            raise ValueError("the mission library is empty")
        if not 0 <= index < len(names):
            raise ValueError(f"mission index {index} out of range (library has "
                             f"{len(names)} missions)")
        name = names[index]
        if check and name_code(name) != check:
            raise ValueError(f"mission {index} is {name!r} now, not the one asked for "
                             "(the library changed: list it again)")
        return name

    def load(self, name: str) -> Mission:
        """Load a library mission; MissionError as for any file."""
        if not is_mission_name(name):
            raise ValueError(f"{name!r} is not a mission file name")
        return load_mission(self.folder / name)

    def start(self, index: int, check: int) -> StartRequest:
        """Resolve and load what a start command asks for (ValueError / MissionError)."""
        name = self.resolve(index, check)
        return StartRequest(name, self.load(name))
