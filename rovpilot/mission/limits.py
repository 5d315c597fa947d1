"""Bounds that keep validating any mission file fast and small, whatever it contains.

Every cap is checked *before* the work it bounds (files are measured before parsing,
nesting before recursing, durations and span counts arithmetically before anything is
expanded), so ``load_mission`` finishes in bounded time and memory for any input: at most
``MAX_FILE_BYTES`` of text, ``MAX_REPEAT_DEPTH`` nested repeats, ``MAX_BUILT_LEAVES``
segments built (nested repeats build their body up to three times per level),
``MAX_CHECKED_POSES`` poses checked against the tank (arcs and turns sample at most one
revolution), ``MAX_WALL_LEVELS`` depth levels per wall run. The slowest files found take
about 1.4 s on a 2-core machine.
"""

from __future__ import annotations

MAX_FILE_BYTES = 1_000_000  # bytes of mission text
MAX_REPEAT_DEPTH = 8  # repeats nested inside repeats (the top-level repeat is depth 1)
MAX_BUILT_LEAVES = 20_000  # segments built while building a trajectory
MAX_CHECKED_POSES = 200_000  # poses checked against the tank (arcs and turns sample many)
MAX_DURATION_S = 7 * 86_400.0  # a mission (and each of its segments) lasts at most a week
MAX_SPANS = 10_000_000  # primitive motions in the expanded mission
MAX_WALL_LEVELS = 10_000  # depth levels of one wall run
MAX_EXTENT_M = 10_000.0  # any length or coordinate in a mission file (m)
MAX_COUNT = 10_000_000  # repeat count and wall-run passes
