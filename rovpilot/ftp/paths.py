"""Which FTP paths name a mission in the served folder, and why any other is refused.

The mission folder is the FTP root ``/``; ``/missions`` is an alias of the same folder.
A file path is one mission name, optionally behind the root or the alias: ``foo.toml``,
``/foo.toml``, ``/missions/foo.toml``. A mission name is 1..64 ASCII characters of
``A-Z a-z 0-9 _ . -``, starts with a letter, digit or ``_`` (so no hidden names) and ends
in ``.toml``. Everything else (``..``, other absolute paths, subfolders, backslashes,
NUL inside the name, non-ASCII) is refused. Trailing NULs are a C string's terminator and
are dropped.
"""

from __future__ import annotations

import re

from rovpilot.ftp.protocol import Err

ROOT_ALIAS = "missions"
MAX_NAME_LEN = 64
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*\.toml")


class PathRefused(Exception):  # noqa: N818 (a refusal, reported to the client)
    """A path the server will not serve: ``error`` is the NAK code, ``reason`` the text."""

    def __init__(self, error: Err, reason: str) -> None:
        super().__init__(reason)
        self.error, self.reason = error, reason


def _text(raw: bytes) -> str:
    raw = raw.rstrip(b"\0")
    if b"\0" in raw:
        raise PathRefused(Err.FILE_PROTECTED, "path has a NUL byte inside it")
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        raise PathRefused(Err.FILE_PROTECTED, "path is not ASCII") from None
    if any(ord(c) < 0x20 or ord(c) == 0x7F for c in text):
        raise PathRefused(Err.FILE_PROTECTED, "path has a control character")
    if "\\" in text:
        raise PathRefused(Err.FILE_PROTECTED, "path has a backslash")
    return text


def _parts(text: str) -> list[str]:
    parts = [p for p in text.split("/") if p not in ("", ".")]
    if ".." in parts:
        raise PathRefused(Err.FILE_PROTECTED, "'..' is not allowed")
    if parts and parts[0] == ROOT_ALIAS:
        parts = parts[1:]
    return parts


def is_root(raw: bytes) -> bool:
    """Whether ``raw`` names the served folder (``""``, ``/``, ``.``, ``/missions``).
    Raises ``PathRefused`` for a path that could never be served."""
    return not _parts(_text(raw))


def mission_name(raw: bytes) -> str:
    """The mission name that the FTP path ``raw`` names (raises ``PathRefused``)."""
    text = _text(raw)
    parts = _parts(text)
    if not parts:
        raise PathRefused(Err.FILE_PROTECTED, "path names the folder, not a file")
    if len(parts) > 1:
        where = "outside the mission folder" if text.startswith("/") else "in a subfolder"
        raise PathRefused(Err.FILE_PROTECTED, f"{text!r} is {where}: only "
                                              f"/<name>.toml is served")
    name = parts[0]
    if name.startswith("."):
        raise PathRefused(Err.FILE_PROTECTED, "hidden names are not served")
    if not name.endswith(".toml"):
        raise PathRefused(Err.FILE_PROTECTED, f"{name!r}: only *.toml mission files are "
                                              f"served")
    if len(name) > MAX_NAME_LEN:
        raise PathRefused(Err.FILE_PROTECTED, f"name longer than {MAX_NAME_LEN} characters")
    if not NAME_PATTERN.fullmatch(name):
        raise PathRefused(Err.FILE_PROTECTED, f"{name!r}: a mission name uses only "
                                              f"A-Z a-z 0-9 _ . -")
    return name


def is_mission_name(name: str) -> bool:
    """Whether a directory entry's name is one the server lists and serves."""
    return len(name) <= MAX_NAME_LEN and NAME_PATTERN.fullmatch(name) is not None
