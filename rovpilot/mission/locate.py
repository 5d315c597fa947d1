"""Find the line of a field in mission TOML text by a light scan (tomllib reports lines only
for syntax errors). Handles ``[table]`` and ``[[segment]]`` / ``[[segment.segment]]`` headers
and ``key = value`` lines; anything fancier (inline tables, dotted keys) falls back to the
line of the enclosing table header, or None.
"""

from __future__ import annotations

import re

_HEADER_RE = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-\" ]+?)\s*\]\]?\s*(#.*)?$")
_KEY_RE = re.compile(r"^\s*(?:\"([^\"]+)\"|([A-Za-z0-9_\-]+))\s*=")
_INDEX_RE = re.compile(r"\[\d+\]$")


class LineLocator:
    """Maps table paths such as ``segment[2]`` or ``segment[1].segment[0]`` and their keys to
    1-based line numbers of the text they were parsed from."""

    def __init__(self, text: str) -> None:
        self._tables: dict[str, tuple[int, dict[str, int]]] = {"": (1, {})}
        counters: dict[str, int] = {}
        current = ""
        for number, raw in enumerate(text.splitlines(), start=1):
            header = _HEADER_RE.match(raw)
            if header and not raw.lstrip().startswith("#"):
                current = self._open_table(header.group(1) == "[[", header.group(2),
                                           counters, current)
                self._tables.setdefault(current, (number, {}))
                continue
            key = _KEY_RE.match(raw)
            if key:
                name = key.group(1) or key.group(2)
                self._tables.setdefault(current, (number, {}))[1].setdefault(name, number)

    def _open_table(self, is_array: bool, dotted: str, counters: dict[str, int],
                    current: str) -> str:
        """Resolve a header to a table path; array-of-tables parents resolve to their
        latest element, so ``[[segment.segment]]`` numbering restarts under each parent."""
        parts = [p.strip().strip('"') for p in dotted.split(".")]
        path = ""
        for depth, part in enumerate(parts):
            name = f"{path}.{part}" if path else part
            if depth < len(parts) - 1 or not is_array:
                latest = counters.get(name)
                path = f"{name}[{latest - 1}]" if latest else name
            else:
                index = counters.get(name, 0)
                counters[name] = index + 1
                path = f"{name}[{index}]"
        return path

    def line_of(self, field: str) -> int | None:
        """Line of ``field`` (dotted path, list indexes allowed at the end), or of its table
        header if the key itself is not written out; None if unknown."""
        if field in self._tables:
            return self._tables[field][0]
        table, _, key = field.rpartition(".")
        key = _INDEX_RE.sub("", key)
        while True:
            found = self._tables.get(table)
            if found is not None:
                line = found[1].get(key)
                if line is not None:
                    return line
                return found[0] if table else None
            if not table:
                return None
            table, _, key = table.rpartition(".")
            key = _INDEX_RE.sub("", key)
