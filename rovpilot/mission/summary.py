"""A mission's segments summarised for people: one row per top-level segment."""

from __future__ import annotations

from typing import Any

from rovpilot.mission.trajectory import Trajectory


def segment_rows(trajectory: Trajectory) -> list[dict[str, Any]]:
    """One row per mission segment (top-level field) aggregating its spans: ``field``,
    ``kind``, ``spans``, ``length`` (m), ``time`` (s), ``speed`` (the speeds flown, m/s, as
    text), ``cruise`` (s at cruise speed)."""
    rows: dict[str, dict[str, Any]] = {}
    for span in trajectory.segment_spans():
        top = span.field.split(".")[0]
        row = rows.setdefault(top, {"field": top, "kind": "", "spans": 0, "length": 0.0,
                                    "time": 0.0, "speeds": set(), "cruise": 0.0})
        if not row["kind"] or row["kind"] == "align":
            row["kind"] = span.kind if span.field == top else "repeat"
        row["spans"] += 1
        row["length"] += span.length
        row["time"] += span.end - span.start
        row["cruise"] += span.cruise_end - span.cruise_start
        if span.speed > 0.0:
            row["speeds"].add(span.speed)
    for row in rows.values():
        speeds = sorted(row.pop("speeds"))
        row["speed"] = "/".join(f"{v:g}" for v in speeds) if speeds else "-"
        if row["kind"] in ("pass", "transit", "step"):
            row["kind"] = "wall_run"
    return list(rows.values())
