"""The mission file format, declared once: the validator checks files against these
definitions and ``json_schema()`` exports the same definitions as a JSON Schema for editors.

Quantities are written as plain numbers in the field's file unit (m, m/s, m/s^2, deg,
deg/s, deg/s^2, s) or as strings with a unit of the same kind, e.g. ``"24 h"``,
``"15 cm/s"``. Angles are degrees in files (radians are refused, so a file never mixes the
two); the loader converts them to radians.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from rovpilot.defaults import DEFAULT_VEHICLE
from rovpilot.mission.limits import MAX_COUNT, MAX_DURATION_S

FORMAT_VERSION = 1

#: Accepted units per kind of quantity: unit -> factor to the file unit (first entry).
UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "cm": 0.01, "mm": 0.001},
    "speed": {"m/s": 1.0, "cm/s": 0.01, "mm/s": 0.001},
    "accel": {"m/s^2": 1.0, "m/s2": 1.0, "cm/s^2": 0.01},
    "angle": {"deg": 1.0},
    "angular_rate": {"deg/s": 1.0},
    "angular_accel": {"deg/s^2": 1.0, "deg/s2": 1.0},
    "duration": {"s": 1.0, "min": 60.0, "h": 3600.0},
}

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
QUANTITY_RE = re.compile(rf"^\s*(?P<value>{_NUMBER})\s*(?P<unit>\S+)\s*$")

SPEED_MIN = 0.1  # m/s, slowest commanded speed of a moving segment
SPEED_MAX = 1.0  # m/s, fastest
ACCEL_MIN = 0.001  # m/s^2: slower ramps take hours (and 0 never arrives)
YAW_RATE_MIN = 0.1  # deg/s
YAW_ACCEL_MIN = 0.1  # deg/s^2
ANGLE_MIN = 0.01  # deg, smallest arc
PASS_LENGTH_MIN = 0.01  # m
DURATION_MAX = MAX_DURATION_S  # s, a week
COUNT_MAX = MAX_COUNT  # repeat count, wall-run passes


@dataclass(frozen=True)
class FieldSpec:
    """One key of a table.

    ``kind``: ``string``, ``integer``, ``quantity`` (number or "value unit" string of
    ``dimension``), ``vector`` (list of quantities, allowed lengths in ``lengths``),
    ``enum`` (one of ``choices``), ``heading`` ("path", "keep" or an angle in degrees),
    ``table`` (nested table, ``table`` names its spec) or ``segments`` (array of segment
    tables). Bounds are in the file unit; ``exclusive`` makes ``minimum`` strict.
    """

    name: str
    kind: str
    doc: str
    dimension: str | None = None
    minimum: float | None = None
    maximum: float | None = None
    exclusive: bool = False
    choices: tuple[str, ...] = ()
    lengths: tuple[int, ...] = ()
    required: bool = False
    default: Any = None
    table: str | None = None


@dataclass(frozen=True)
class TableSpec:
    """A TOML table: its keys, and groups of keys of which exactly one must be given
    (``one_of``), at most one (``at_most_one``), or which need others (``requires``)."""

    name: str
    doc: str
    fields: tuple[FieldSpec, ...]
    one_of: tuple[tuple[str, ...], ...] = ()
    at_most_one: tuple[tuple[str, ...], ...] = ()
    requires: tuple[tuple[str, tuple[str, ...]], ...] = ()

    def field(self, name: str) -> FieldSpec | None:
        """The spec of key ``name``, or None if the table has no such key."""
        for spec in self.fields:
            if spec.name == name:
                return spec
        return None

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(spec.name for spec in self.fields)


def _speed(doc: str = "cruise speed along the path (m/s)", required: bool = True) -> FieldSpec:
    return FieldSpec("speed", "quantity", doc, "speed", SPEED_MIN, SPEED_MAX, required=required)


def _accel() -> FieldSpec:
    return FieldSpec("accel", "quantity", "acceleration limit along the path (m/s^2); "
                     "default from [defaults]", "accel", ACCEL_MIN, 2.0)


def _heading(doc: str) -> FieldSpec:
    return FieldSpec("heading", "heading", doc, "angle", -360.0, 360.0)


def _common(kind: str) -> tuple[FieldSpec, ...]:
    return (
        FieldSpec("type", "enum", "segment kind", choices=(kind,), required=True),
        FieldSpec("label", "string", "free text shown by `rovpilot mission show`"),
    )


def _depth_target(doc: str) -> FieldSpec:
    return FieldSpec("depth", "quantity", doc, "length", 0.0, None)


_HEADING_DOC = ('"path" (face along the horizontal path), "keep" (hold the current yaw) or a '
                "fixed yaw in degrees (NED: 0 = +x, 90 = +y); default from [defaults]")

SEGMENT_TABLES: dict[str, TableSpec] = {
    "line": TableSpec(
        "line",
        "straight move to a point, or by a length in a direction",
        (*_common("line"),
         FieldSpec("to", "vector", "end point [x, y] or [x, y, z] (m, NED)", "length",
                   lengths=(2, 3)),
         FieldSpec("length", "quantity", "length of the horizontal move (m)", "length", 0.0,
                   None, exclusive=True),
         FieldSpec("direction", "quantity", "azimuth of the move (deg, NED: 0 = +x, 90 = +y)",
                   "angle", -360.0, 360.0),
         _depth_target("end depth (m); default: unchanged (or the z of `to`)"),
         _speed(), _accel(), _heading(_HEADING_DOC)),
        one_of=(("to", "length"),),
        requires=(("length", ("direction",)), ("direction", ("length",))),
    ),
    "arc": TableSpec(
        "arc",
        "circular arc about a vertical axis through `centre`, from the current position; "
        "with `depth` it is a helix",
        (*_common("arc"),
         FieldSpec("centre", "vector", "arc centre [x, y] (m, NED)", "length", lengths=(2,),
                   required=True),
         FieldSpec("radius", "quantity", "radius (m); if given it must equal the distance "
                   "from the current position to the centre (a consistency check)", "length",
                   0.0, None, exclusive=True),
         FieldSpec("angle", "quantity", "swept angle (deg, > 0)", "angle", ANGLE_MIN,
                   36000.0, required=True),
         FieldSpec("direction", "enum", "sense of rotation seen from above: cw (north to "
                   "east) or ccw", choices=("cw", "ccw"), required=True),
         _depth_target("depth at the end of the arc (m): a helix; default: unchanged"),
         _speed(), _accel(), _heading(_HEADING_DOC)),
    ),
    "turn": TableSpec(
        "turn",
        "yaw in place",
        (*_common("turn"),
         FieldSpec("heading", "quantity", "target yaw (deg, NED)", "angle", -360.0, 360.0),
         FieldSpec("by", "quantity", "relative yaw change (deg, + = clockwise from above)",
                   "angle", -3600.0, 3600.0),
         FieldSpec("direction", "enum", "way to turn to `heading`", choices=(
             "shortest", "cw", "ccw")),
         FieldSpec("yaw_rate", "quantity", "yaw rate limit (deg/s)", "angular_rate",
                   YAW_RATE_MIN, 90.0),
         FieldSpec("yaw_accel", "quantity", "yaw acceleration limit (deg/s^2)",
                   "angular_accel", YAW_ACCEL_MIN, 180.0)),
        one_of=(("heading", "by"),),
        requires=(("direction", ("heading",)),),
    ),
    "hold": TableSpec(
        "hold",
        "station keeping at the current pose",
        (*_common("hold"),
         FieldSpec("duration", "quantity", "how long (s)", "duration", 0.0, DURATION_MAX,
                   exclusive=True, required=True)),
    ),
    "depth": TableSpec(
        "depth",
        "vertical move at the current x, y and yaw",
        (*_common("depth"),
         FieldSpec("depth", "quantity", "target depth (m)", "length", 0.0, None),
         FieldSpec("by", "quantity", "relative depth change (m, + = deeper)", "length"),
         _speed("vertical speed (m/s)"), _accel()),
        one_of=(("depth", "by"),),
    ),
    "wall_run": TableSpec(
        "wall_run",
        "back-and-forth passes along a wall at a stand-off distance, stepping depth after "
        "each pass (bouncing between depth_min and depth_max); heading fixed along the wall",
        (*_common("wall_run"),
         FieldSpec("wall", "enum", "the wall: x_min (x = 0), x_max (x = length), y_min "
                   "(y = 0) or y_max (y = width)", choices=("x_min", "x_max", "y_min", "y_max"),
                   required=True),
         FieldSpec("standoff", "quantity", "distance from the wall to the vehicle centre (m)",
                   "length", 0.0, None, exclusive=True, required=True),
         FieldSpec("pass_length", "quantity", "length of one pass (m)", "length",
                   PASS_LENGTH_MIN, None, required=True),
         FieldSpec("start", "quantity", "coordinate along the wall where the first pass "
                   "starts (m); default: passes centred on the wall", "length", 0.0, None),
         FieldSpec("depth_start", "quantity", "depth of the first pass (m)", "length", 0.0,
                   None, required=True),
         FieldSpec("depth_step", "quantity", "depth change after each pass (m, + = deeper; "
                   "0 = all passes at one depth)", "length", -20.0, 20.0, required=True),
         FieldSpec("depth_min", "quantity", "shallowest pass depth (m); default depth_start "
                   "or the deepest level reached", "length", 0.0, None),
         FieldSpec("depth_max", "quantity", "deepest pass depth (m); default: the deepest "
                   "depth with room for the vehicle", "length", 0.0, None),
         FieldSpec("duration", "quantity", "total duration (s): as many whole passes as fit",
                   "duration", 0.0, DURATION_MAX, exclusive=True),
         FieldSpec("passes", "integer", "number of passes", minimum=1, maximum=COUNT_MAX),
         FieldSpec("heading", "quantity", "fixed yaw (deg); default: the direction of the "
                   "first pass", "angle", -360.0, 360.0),
         _speed("speed along the wall (m/s)"), _accel(),
         FieldSpec("step_speed", "quantity", "speed of the depth steps (m/s); default: speed",
                   "speed", SPEED_MIN, SPEED_MAX)),
        one_of=(("duration", "passes"),),
    ),
    "repeat": TableSpec(
        "repeat",
        "repeat the nested [[segment.segment]] tables `count` times; a body that does not "
        "end where it started repeats shifted by its displacement",
        (*_common("repeat"),
         FieldSpec("count", "integer", "number of repetitions", minimum=1, maximum=COUNT_MAX,
                   required=True),
         FieldSpec("segment", "segments", "the body", required=True)),
    ),
}

TABLES: dict[str, TableSpec] = {
    "mission": TableSpec(
        "mission",
        "a rovpilot mission file",
        (FieldSpec("format", "integer", f"format version (this is {FORMAT_VERSION})",
                   minimum=FORMAT_VERSION, maximum=FORMAT_VERSION, required=True),
         FieldSpec("name", "string", "mission name", required=True),
         FieldSpec("description", "string", "free text"),
         FieldSpec("vehicle", "string", "vehicle preset name", default=DEFAULT_VEHICLE),
         FieldSpec("origin", "table", "the named origin of the local NED frame",
                   table="origin"),
         FieldSpec("tank", "table", "the tank (default: the breeding cabin)", table="tank"),
         FieldSpec("defaults", "table", "defaults for segment fields", table="defaults"),
         FieldSpec("start", "table", "start pose", table="start", required=True),
         FieldSpec("segment", "segments", "the segments, in order", required=True)),
    ),
    "origin": TableSpec(
        "origin",
        "where x, y, z = 0 is: a named point, the frame is local NED (x along the tank's "
        "length, y along its width, z down from the surface)",
        (FieldSpec("name", "string", "name of the origin, e.g. 'cabin corner A, surface'"),
         FieldSpec("frame", "enum", "frame convention", choices=("ned",), default="ned")),
    ),
    "tank": TableSpec(
        "tank",
        "a named tank (cabin 19.5 x 22.5 x 14.5 m, pool 130 x 6 x 3.5 m) or a custom box",
        (FieldSpec("name", "string", "cabin, pool, or any name with all three sizes",
                   default="cabin"),
         FieldSpec("length", "quantity", "x extent (m)", "length", 0.0, None, exclusive=True),
         FieldSpec("width", "quantity", "y extent (m)", "length", 0.0, None, exclusive=True),
         FieldSpec("depth", "quantity", "z extent (m)", "length", 0.0, None, exclusive=True)),
    ),
    "defaults": TableSpec(
        "defaults",
        "values used by segments that do not set them",
        (FieldSpec("accel", "quantity", "acceleration limit (m/s^2)", "accel", ACCEL_MIN, 2.0,
                   default=0.1),
         FieldSpec("heading", "heading", _HEADING_DOC, "angle", -360.0, 360.0,
                   default="path"),
         FieldSpec("yaw_rate", "quantity", "yaw rate limit (deg/s)", "angular_rate",
                   YAW_RATE_MIN, 90.0, default=15.0),
         FieldSpec("yaw_accel", "quantity", "yaw acceleration limit (deg/s^2)",
                   "angular_accel", YAW_ACCEL_MIN, 180.0, default=15.0)),
    ),
    "start": TableSpec(
        "start",
        "start pose of the vehicle centre",
        (FieldSpec("position", "vector", "[x, y, z] (m, NED)", "length", lengths=(3,),
                   required=True),
         FieldSpec("heading", "quantity", "yaw (deg, NED)", "angle", -360.0, 360.0,
                   default=0.0)),
    ),
}


# ---------------------------------------------------------------- JSON Schema export

def _quantity_schema(spec: FieldSpec) -> dict[str, Any]:
    number: dict[str, Any] = {"type": "number"}
    if spec.minimum is not None:
        number["exclusiveMinimum" if spec.exclusive else "minimum"] = spec.minimum
    if spec.maximum is not None:
        number["maximum"] = spec.maximum
    units = "|".join(re.escape(u) for u in UNITS[str(spec.dimension)])
    string = {"type": "string", "pattern": rf"^\s*{_NUMBER}\s*({units})\s*$"}
    return {"anyOf": [number, string]}


def _field_schema(spec: FieldSpec) -> dict[str, Any]:
    out: dict[str, Any]
    if spec.kind == "string":
        out = {"type": "string"}
    elif spec.kind == "integer":
        out = {"type": "integer"}
        if spec.minimum is not None:
            out["minimum"] = int(spec.minimum)
        if spec.maximum is not None:
            out["maximum"] = int(spec.maximum)
    elif spec.kind == "enum":
        out = {"enum": list(spec.choices)} if len(spec.choices) > 1 else {
            "const": spec.choices[0]}
    elif spec.kind == "quantity":
        out = _quantity_schema(spec)
    elif spec.kind == "heading":
        out = {"anyOf": [{"enum": ["path", "keep"]}, *_quantity_schema(spec)["anyOf"]]}
    elif spec.kind == "vector":
        item = _quantity_schema(FieldSpec(spec.name, "quantity", "", spec.dimension))
        out = {"type": "array", "items": item, "minItems": min(spec.lengths),
               "maxItems": max(spec.lengths)}
    elif spec.kind == "table":
        out = {"$ref": f"#/$defs/{spec.table}"}
    elif spec.kind == "segments":
        out = {"type": "array", "minItems": 1, "items": {"$ref": "#/$defs/segment"}}
    else:  # pragma: no cover - a spec bug
        raise ValueError(f"unknown field kind {spec.kind!r}")
    out["description"] = spec.doc
    if spec.default is not None:
        out["default"] = spec.default
    return out


def _table_schema(table: TableSpec) -> dict[str, Any]:
    out: dict[str, Any] = {
        "type": "object",
        "description": table.doc,
        "additionalProperties": False,
        "properties": {spec.name: _field_schema(spec) for spec in table.fields},
    }
    required = [spec.name for spec in table.fields if spec.required]
    if required:
        out["required"] = required
    all_of: list[dict[str, Any]] = []
    for group in table.one_of:
        all_of.append({"oneOf": [{"required": [name]} for name in group]})
    for group in table.at_most_one:
        all_of.append({"not": {"required": list(group)}})
    if all_of:
        out["allOf"] = all_of
    if table.requires:
        out["dependentRequired"] = {name: list(needs) for name, needs in table.requires}
    return out


def json_schema() -> dict[str, Any]:
    """The mission format as a JSON Schema (draft 2020-12) document."""
    defs: dict[str, Any] = {name: _table_schema(t) for name, t in TABLES.items()
                            if name != "mission"}
    for kind, table in SEGMENT_TABLES.items():
        defs[f"segment_{kind}"] = _table_schema(table)
    defs["segment"] = {"oneOf": [{"$ref": f"#/$defs/segment_{kind}"}
                                 for kind in SEGMENT_TABLES]}
    root = _table_schema(TABLES["mission"])
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"https://rovpilot.invalid/mission/v{FORMAT_VERSION}.schema.json",
        "title": f"rovpilot mission file, format {FORMAT_VERSION}",
        **root,
        "$defs": defs,
    }
