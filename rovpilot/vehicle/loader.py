"""Load and validate vehicle description files (TOML) into ``VehicleParams``.

Every error is a ``VehicleConfigError`` naming the file, the dotted field path and the
reason. Presets ship as package data in ``rovpilot/vehicle/presets/``.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from rovpilot.exceptions import VehicleConfigError
from rovpilot.files import SETTINGS_MAX_BYTES, read_bounded_text, read_failure
from rovpilot.physics.constants import GRAVITY
from rovpilot.typedefs import FloatArray
from rovpilot.vehicle.params import ThrusterLayout, VehicleParams, frozen_array

FORMAT_VERSION = 1

_TOP_KEYS = {"format", "name", "description", "notes", "body", "fluid", "hydrodynamics",
             "thrusters"}
_BODY_KEYS = {"size", "mass", "weight", "buoyancy", "volume", "inertia", "r_g", "r_b"}
_FLUID_KEYS = {"density", "gravity"}
_HYDRO_KEYS = {"added_mass", "linear_damping", "quadratic_damping"}
_THRUSTER_KEYS = {"model", "voltage", "time_constant", "slew_rate", "supply_current_limit",
                  "unit"}
_UNIT_KEYS = {"name", "group", "position", "direction", "channel", "gain"}


def list_presets() -> list[str]:
    """Names of the vehicle presets shipped with rovpilot."""
    folder = resources.files("rovpilot.vehicle") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


PRESET_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")


def is_preset_name(name: str) -> bool:
    """True when ``name`` names a shipped preset (a bare name: no path, no suffix)."""
    return bool(PRESET_NAME_RE.fullmatch(name)) and name in list_presets()


def load_preset(name: str) -> VehicleParams:
    """Load a shipped preset by name, e.g. ``paper-rov`` or ``bluerov2-heavy``. Only the
    shipped names are accepted: never a path (missions name presets; files are for the
    operator's command line, ``load_vehicle``)."""
    if not isinstance(name, str) or not is_preset_name(name):
        shown = repr(name) if len(str(name)) <= 40 else repr(str(name)[:40]) + "..."
        raise VehicleConfigError(
            shown, "preset", f"unknown vehicle preset; known: {', '.join(list_presets())}"
        )
    resource = resources.files("rovpilot.vehicle") / "presets" / f"{name}.toml"
    return loads_vehicle(resource.read_text(encoding="utf-8"), source=f"preset:{name}")


def load_vehicle(path_or_preset: str | Path) -> VehicleParams:
    """Load a vehicle from a preset name (when it is one) or else a TOML file path: for
    the operator's command line (``--vehicle``), never for names read from a mission."""
    if isinstance(path_or_preset, str) and is_preset_name(path_or_preset):
        return load_preset(path_or_preset)
    path = Path(path_or_preset)
    if path.suffix == ".toml" or path.exists():
        try:
            text = read_bounded_text(path, SETTINGS_MAX_BYTES)
        except OSError as exc:
            raise VehicleConfigError(str(path), "file", read_failure(exc)) from exc
        return loads_vehicle(text, source=str(path))
    return load_preset(str(path_or_preset))


def loads_vehicle(text: str, source: str = "<string>") -> VehicleParams:
    """Parse and validate a vehicle description given as TOML text."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleConfigError(source, "toml", str(exc), line=toml_error_line(exc)) from exc
    return _Builder(source).build(doc)


def toml_error_line(exc: tomllib.TOMLDecodeError) -> int | None:
    """Line number of a TOML syntax error (``lineno`` on Python >= 3.14, else the message)."""
    line = getattr(exc, "lineno", None)
    if isinstance(line, int):
        return line
    match = re.search(r"at line (\d+)", str(exc))
    return int(match.group(1)) if match else None


class _Builder:
    """Walks a parsed TOML document, checking each field as it is read."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, field: str, reason: str) -> VehicleConfigError:
        return VehicleConfigError(self.source, field, reason)

    # --- generic field readers -------------------------------------------------------
    def table(self, doc: Mapping[str, Any], key: str, allowed: set[str], path: str,
              required: bool = True) -> Mapping[str, Any]:
        value = doc.get(key)
        if value is None:
            if required:
                raise self.fail(path, "missing table")
            return {}
        if not isinstance(value, Mapping):
            raise self.fail(path, f"must be a table, got {type(value).__name__}")
        self.no_unknown(value, allowed, path)
        return value

    def no_unknown(self, table: Mapping[str, Any], allowed: set[str], path: str) -> None:
        unknown = sorted(set(table) - allowed)
        if unknown:
            prefix = f"{path}." if path else ""
            raise self.fail(f"{prefix}{unknown[0]}",
                            f"unknown key (allowed: {', '.join(sorted(allowed))})")

    def number(self, table: Mapping[str, Any], key: str, path: str, *,
               positive: bool = False, default: float | None = None) -> float:
        full = f"{path}.{key}"
        if key not in table:
            if default is None:
                raise self.fail(full, "missing")
            return default
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(full, f"must be a number, got {type(value).__name__}")
        value = float(value)
        if not np.isfinite(value):
            raise self.fail(full, "must be finite")
        if positive and value <= 0.0:
            raise self.fail(full, f"must be > 0, got {value:g}")
        return value

    def array(self, table: Mapping[str, Any], key: str, path: str,
              shapes: tuple[tuple[int, ...], ...], default: object = None) -> FloatArray:
        full = f"{path}.{key}"
        if key not in table:
            if default is None:
                raise self.fail(full, "missing")
            return np.array(default, dtype=float)
        try:
            arr = np.array(table[key], dtype=float)
        except (TypeError, ValueError) as exc:
            raise self.fail(full, f"must be an array of numbers ({exc})") from exc
        if arr.shape not in shapes:
            want = " or ".join("x".join(map(str, s)) for s in shapes)
            raise self.fail(full, f"must have shape {want}, got {'x'.join(map(str, arr.shape))}")
        if not np.all(np.isfinite(arr)):
            raise self.fail(full, "must contain finite numbers only")
        return arr

    def spd(self, matrix: FloatArray, field: str) -> None:
        if not np.allclose(matrix, matrix.T, rtol=0.0, atol=1e-9 * max(1.0, np.abs(matrix).max())):
            raise self.fail(field, "must be symmetric")
        eig = np.linalg.eigvalsh(matrix)
        if eig.min() <= 0.0:
            raise self.fail(field, f"must be positive definite (smallest eigenvalue {eig.min():g})")

    # --- sections ---------------------------------------------------------------------
    def build(self, doc: Mapping[str, Any]) -> VehicleParams:
        self.no_unknown(doc, _TOP_KEYS, "")
        fmt = doc.get("format", FORMAT_VERSION)
        if fmt != FORMAT_VERSION:
            raise self.fail("format", f"unsupported format {fmt!r}; this rovpilot reads "
                                      f"format {FORMAT_VERSION}")
        name = doc.get("name")
        if not isinstance(name, str) or not name:
            raise self.fail("name", "missing or not a string")
        description = doc.get("description", "")
        notes = doc.get("notes", [])
        if not isinstance(description, str):
            raise self.fail("description", "must be a string")
        if not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
            raise self.fail("notes", "must be a list of strings")

        fluid = self.table(doc, "fluid", _FLUID_KEYS, "fluid", required=False)
        density = self.number(fluid, "density", "fluid", positive=True, default=997.0)
        gravity = self.number(fluid, "gravity", "fluid", positive=True, default=GRAVITY)

        body = self.table(doc, "body", _BODY_KEYS, "body")
        size = self.array(body, "size", "body", ((3,),))
        if np.any(size <= 0.0):
            raise self.fail("body.size", "all dimensions must be > 0")
        mass = self.number(body, "mass", "body", positive=True)
        weight = self.number(body, "weight", "body", positive=True, default=mass * gravity)
        if "buoyancy" in body and "volume" in body:
            raise self.fail("body.volume", "give either buoyancy or volume, not both")
        if "volume" in body:
            buoyancy = density * gravity * self.number(body, "volume", "body", positive=True)
        else:
            buoyancy = self.number(body, "buoyancy", "body", positive=True)
        inertia = self.array(body, "inertia", "body", ((3,), (3, 3)))
        if inertia.shape == (3,):
            if np.any(inertia <= 0.0):
                raise self.fail("body.inertia", "moments of inertia must be > 0")
            inertia = np.diag(inertia)
        self.spd(inertia, "body.inertia")
        r_g = self.array(body, "r_g", "body", ((3,),), default=[0.0, 0.0, 0.0])
        r_b = self.array(body, "r_b", "body", ((3,),), default=[0.0, 0.0, 0.0])

        hydro = self.table(doc, "hydrodynamics", _HYDRO_KEYS, "hydrodynamics")
        added = self.array(hydro, "added_mass", "hydrodynamics", ((6,), (6, 6)))
        if added.shape == (6,):
            if np.any(added <= 0.0):
                raise self.fail("hydrodynamics.added_mass", "diagonal entries must be > 0")
            added = np.diag(added)
        self.spd(added, "hydrodynamics.added_mass")
        lin = self.array(hydro, "linear_damping", "hydrodynamics", ((6,),))
        quad = self.array(hydro, "quadratic_damping", "hydrodynamics", ((6,),))
        for key, arr in (("linear_damping", lin), ("quadratic_damping", quad)):
            if np.any(arr < 0.0):
                raise self.fail(f"hydrodynamics.{key}", "damping must be >= 0 on every DOF")

        thrusters = self.thrusters(doc)
        return VehicleParams(
            name=name,
            size=frozen_array(size, (3,)),
            mass=mass,
            weight=weight,
            buoyancy=buoyancy,
            inertia=frozen_array(inertia, (3, 3)),
            r_g=frozen_array(r_g, (3,)),
            r_b=frozen_array(r_b, (3,)),
            added_mass=frozen_array(added, (6, 6)),
            linear_damping=frozen_array(lin, (6,)),
            quadratic_damping=frozen_array(quad, (6,)),
            thrusters=thrusters,
            fluid_density=density,
            gravity=gravity,
            description=description,
            notes=tuple(notes),
        )

    def thrusters(self, doc: Mapping[str, Any]) -> ThrusterLayout:
        from rovpilot.vehicle.geometry import thrust_matrix

        th = self.table(doc, "thrusters", _THRUSTER_KEYS, "thrusters")
        model = th.get("model", "T200")
        if model != "T200":
            raise self.fail("thrusters.model", f"unknown thruster model {model!r} (known: T200)")
        units = th.get("unit")
        if not isinstance(units, list) or not units:
            raise self.fail("thrusters.unit", "need a list of [[thrusters.unit]] tables")
        names, groups, positions, directions, channels = [], [], [], [], []
        gains: list[float] = []
        for i, unit in enumerate(units):
            path = f"thrusters.unit[{i}]"
            if not isinstance(unit, Mapping):
                raise self.fail(path, "must be a table")
            self.no_unknown(unit, _UNIT_KEYS, path)
            name = unit.get("name", f"T{i + 1}")
            if not isinstance(name, str):
                raise self.fail(f"{path}.name", "must be a string")
            if name in names:
                raise self.fail(f"{path}.name", f"duplicate thruster name {name!r}")
            group = unit.get("group", "")
            if not isinstance(group, str):
                raise self.fail(f"{path}.group", "must be a string")
            pos = self.array(unit, "position", path, ((3,),))
            direction = self.array(unit, "direction", path, ((3,),))
            norm = float(np.linalg.norm(direction))
            if norm < 1e-9:
                raise self.fail(f"{path}.direction", "must not be the zero vector")
            channel = unit.get("channel", 9 + i)
            if isinstance(channel, bool) or not isinstance(channel, int) or not 1 <= channel <= 16:
                raise self.fail(f"{path}.channel", "must be an RC channel number 1..16")
            if channel in channels:
                raise self.fail(f"{path}.channel", f"channel {channel} used twice")
            gains.append(self.number(unit, "gain", path, positive=True, default=1.0))
            names.append(name)
            groups.append(group)
            positions.append(pos)
            directions.append(direction / norm)
            channels.append(channel)
        pos_arr = np.array(positions)
        dir_arr = np.array(directions)
        rank = int(np.linalg.matrix_rank(thrust_matrix(pos_arr, dir_arr), tol=1e-9))
        if rank < 6:
            raise self.fail("thrusters.unit",
                            f"thruster layout has rank(B) = {rank} < 6: not every DOF is actuated")
        n = len(names)
        return ThrusterLayout(
            names=tuple(names),
            groups=tuple(groups),
            positions=frozen_array(pos_arr, (n, 3)),
            directions=frozen_array(dir_arr, (n, 3)),
            channels=tuple(channels),
            voltage=self.number(th, "voltage", "thrusters", positive=True, default=16.0),
            time_constant=self.number(th, "time_constant", "thrusters", positive=True,
                                      default=0.05),
            slew_rate=self.number(th, "slew_rate", "thrusters", positive=True, default=400.0),
            supply_current_limit=self.number(th, "supply_current_limit", "thrusters",
                                             positive=True, default=25.0),
            model=model,
            gains=None if all(g == 1.0 for g in gains) else frozen_array(gains, (n,)),
        )
