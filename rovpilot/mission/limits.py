"""Bounds that keep validating any mission file fast and small, whatever it contains.

Every cap is checked *before* the work it bounds (files are measured before parsing,
nesting before recursing, durations and span counts arithmetically before anything is
expanded), so ``load_mission`` finishes in bounded time and memory for any input: at most
``MAX_FILE_BYTES`` of text, ``MAX_REPEAT_DEPTH`` nested repeats, ``MAX_BUILT_LEAVES``
primitive motions constructed while building (nested repeats build their body up to three
times per level), ``MAX_WALL_LEVELS`` depth levels per wall run.
"""

from __future__ import annotations

MAX_FILE_BYTES = 1_000_000  # bytes of mission text
MAX_REPEAT_DEPTH = 8  # repeats nested inside repeats (the top-level repeat is depth 1)
MAX_BUILT_LEAVES = 200_000  # primitive motions constructed while building a trajectory
MAX_DURATION_S = 7 * 86_400.0  # a mission (and each of its segments) lasts at most a week
MAX_SPANS = 10_000_000  # primitive motions in the expanded mission
MAX_WALL_LEVELS = 10_000  # depth levels of one wall run
MAX_EXTENT_M = 10_000.0  # any length or coordinate in a mission file (m)
MAX_COUNT = 10_000_000  # repeat count and wall-run passes
