"""Load a mission file: parse, check every field, build the trajectory, check it against
the tank and the vehicle, and either return a ``Mission`` or raise one ``MissionError``
listing every problem (a file that fails is never half used)."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import Any

from rovpilot.defaults import DEFAULT_VEHICLE
from rovpilot.exceptions import ConfigError
from rovpilot.files import read_bounded_text, read_failure
from rovpilot.mission import model
from rovpilot.mission.build import build_trajectory
from rovpilot.mission.errors import MissionError, MissionIssue
from rovpilot.mission.feasibility import check_feasibility, performance_module
from rovpilot.mission.limits import MAX_FILE_BYTES
from rovpilot.mission.locate import LineLocator
from rovpilot.mission.parse import DocumentChecker, build_segments, resolve_defaults, short_repr
from rovpilot.mission.schema import FORMAT_VERSION, TABLES
from rovpilot.mission.validate import check_geometry
from rovpilot.vehicle.loader import toml_error_line
from rovpilot.world import Tank, named_tank


def load_mission(path: str | Path, *, strict: bool = False) -> model.Mission:
    """Load and validate the mission file at ``path``. With ``strict``, feasibility
    warnings (speeds the vehicle cannot hold) are errors. Raises ``MissionError``."""
    source = str(path)
    try:
        text = read_bounded_text(path, MAX_FILE_BYTES)
    except OSError as exc:
        reason = read_failure(exc)
        if reason.startswith("larger than"):
            reason += ": not a mission file"
        raise MissionError([MissionIssue(source, "file", None, reason)]) from exc
    return loads_mission(text, source=source, strict=strict)


def loads_mission(text: str, source: str = "<string>", *, strict: bool = False
                  ) -> model.Mission:
    """Load and validate a mission given as TOML text (``source`` names it in errors)."""
    text = text.removeprefix("\ufeff")  # a UTF-8 byte-order mark is not TOML
    if len(text) > MAX_FILE_BYTES:
        raise MissionError([MissionIssue(source, "file", None, f"longer than "
                                         f"{MAX_FILE_BYTES} characters: not a mission file")])
    try:
        doc = tomllib.loads(text)
    except RecursionError as exc:
        raise MissionError([MissionIssue(source, "toml", None, "nested too deeply to read "
                                         "(arrays or tables inside each other)")]) from exc
    except tomllib.TOMLDecodeError as exc:
        line = toml_error_line(exc)
        reason = re.sub(r"\s*\(at (line \d+, column \d+|end of document)\)", "", str(exc))
        raise MissionError([MissionIssue(source, "toml", line,
                                         f"TOML syntax error: {reason}")]) from exc
    except ValueError as exc:  # an integer of more than 4300 digits (int's own limit)
        reason = ("a number has more than 4300 digits" if "digits" in str(exc)
                  else f"cannot read: {exc}")
        raise MissionError([MissionIssue(source, "toml", None, reason)]) from exc
    return _Loader(text, source, strict).load(doc)


class _Loader:
    def __init__(self, text: str, source: str, strict: bool) -> None:
        self.text, self.source, self.strict = text, source, strict
        self.checker = DocumentChecker(source, LineLocator(text))

    def issue(self, field: str, reason: str) -> None:
        self.checker.issue(field, reason)

    @property
    def issues(self) -> list[MissionIssue]:
        return self.checker.issues

    def fail_if_any(self) -> None:
        if self.issues:
            raise MissionError(self.issues)

    def load(self, doc: dict[str, Any]) -> model.Mission:
        version = doc.get("format")
        if isinstance(version, int) and not isinstance(version, bool) and (
                version != FORMAT_VERSION):
            self.issue("format", f"unsupported format version {version}; this rovpilot reads "
                       f"format {FORMAT_VERSION}")
            doc = {**doc, "format": FORMAT_VERSION}
        checked = self.checker.table(doc, TABLES["mission"], "") or {}
        self.fail_if_any()
        vehicle = checked.get("vehicle", DEFAULT_VEHICLE)
        params = self.vehicle(vehicle)
        tank = self.tank(checked.get("tank", {}))
        start = checked["start"]
        eta0 = model.start_pose(start["position"], math.radians(start.get("heading", 0.0)))
        defaults = resolve_defaults(checked.get("defaults"))
        segments = build_segments(checked["segment"], defaults, self.issue)
        self.fail_if_any()
        assert params is not None and tank is not None
        size = (float(params.size[0]), float(params.size[1]), float(params.size[2]))
        trajectory, problems = build_trajectory(eta0, segments, tank, size)
        for field, reason in problems:
            self.issue(field, reason)
        failed = {field.split(".")[0] for field, _ in problems}
        for field, reason in check_geometry(trajectory, tank, size, params.name):
            if field.split(".")[0] not in failed:
                self.issue(field, reason)
        self.fail_if_any()
        warnings, notes = self.feasibility(trajectory, params)
        self.fail_if_any()
        origin = checked.get("origin", {})
        return model.Mission(
            name=checked["name"], description=checked.get("description", ""),
            source=self.source, origin=origin.get("name", "tank corner at the surface"),
            tank=tank, vehicle=vehicle, vehicle_size=size, start=eta0, segments=segments,
            trajectory=trajectory, warnings=tuple(warnings), notes=tuple(notes),
            text=self.text,
        )

    def vehicle(self, name: str) -> Any:
        from rovpilot.vehicle.loader import load_preset

        try:
            return load_preset(name)
        except ConfigError as exc:
            self.issue("vehicle", f"{short_repr(name)}: {exc.reason} (a mission names a preset; "
                       "vehicle files are for the command line)")
            raise MissionError(self.issues) from exc

    def tank(self, values: dict[str, Any]) -> Tank | None:
        name = values.get("name", "cabin")
        sizes = [key for key in ("length", "width", "depth") if key in values]
        if sizes and len(sizes) < 3:
            missing = [key for key in ("length", "width", "depth") if key not in values]
            self.issue(f"tank.{missing[0]}", "a custom tank needs length, width and depth")
            return None
        if sizes:
            return Tank(name, values["length"], values["width"], values["depth"])
        try:
            return named_tank(name)
        except ValueError as exc:
            self.issue("tank.name", f"{exc} (or give length, width and depth)")
            return None

    def feasibility(self, trajectory: Any, params: Any) -> tuple[list[MissionIssue], list[str]]:
        notes = short_segment_notes(trajectory)
        if performance_module() is None:
            notes.append("feasibility not checked: rovpilot.vehicle.performance is missing")
            return [], notes
        warnings = []
        for finding in check_feasibility(trajectory, params):
            if self.strict:
                self.issue(finding.field, finding.reason + " (--strict)")
            else:
                warnings.append(MissionIssue(self.source, finding.field,
                                             self.checker.locator.line_of(finding.field),
                                             finding.reason))
        return warnings, notes


def short_segment_notes(trajectory: Any) -> list[str]:
    """Notes for moving segments too short to reach their speed (no cruise part)."""
    notes: dict[str, str] = {}
    for leaf, _ in trajectory.representatives():
        if leaf.speed > 0.0 and leaf.peak_speed < leaf.speed - 1e-9 and leaf.field not in notes:
            accel = leaf.profile.accel
            notes[leaf.field] = (
                f"{leaf.field}: {leaf.kind} never reaches its {leaf.speed:g} m/s (peak "
                f"{leaf.peak_speed:.2f} m/s): {leaf.length:.2f} m is shorter than the "
                f"{leaf.speed ** 2 / accel:.2f} m it needs at accel {accel:g} m/s^2")
    return list(notes.values())
