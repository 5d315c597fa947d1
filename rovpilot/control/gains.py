"""Gain presets: TOML files (package data in ``rovpilot/control/presets``) holding one
table per controller, gains as a scalar (all six DOF) or six values [x, y, z, roll,
pitch, yaw]. A preset may name another in ``extends``; ``default`` holds every gain of
every controller, so the others give only what they change.

Errors are ``GainConfigError`` naming the file, the dotted field and the reason.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rovpilot.exceptions import ConfigError
from rovpilot.vehicle.params import FloatArray

FORMAT_VERSION = 1
_TOP_KEYS = {"format", "name", "description", "extends", "notes", "tuning"}


class GainConfigError(ConfigError):
    """A gain preset is invalid (field-named)."""


def controller_gain_names() -> dict[str, tuple[str, ...]]:
    """Gain names of every controller, by controller name."""
    from rovpilot.control import mdsmac, pid, smc, terminal

    return {
        "mdsmac": mdsmac.GAIN_NAMES,
        "pid": pid.GAIN_NAMES,
        "smc": smc.GAIN_NAMES,
        "ntsmc": terminal.NTSMC_GAINS,
        "atsmc": terminal.ATSMC_GAINS,
    }


def list_gain_presets() -> list[str]:
    """Names of the gain presets shipped with rovpilot."""
    folder = resources.files("rovpilot.control") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def gains_for_vehicle(vehicle: str) -> str | None:
    """The gain preset made for vehicle preset ``vehicle`` (same name), or None: the
    default gains (which are paper-rov's)."""
    return vehicle if vehicle in list_gain_presets() else None


def _read(preset: str | Path) -> tuple[dict[str, Any], str]:
    path = Path(preset)
    if path.suffix == ".toml":
        try:
            return tomllib.loads(path.read_text(encoding="utf-8")), str(path)
        except OSError as exc:
            raise GainConfigError(str(path), "file", f"cannot read: {exc}") from exc
        except tomllib.TOMLDecodeError as exc:
            raise GainConfigError(str(path), "toml", str(exc)) from exc
    resource = resources.files("rovpilot.control") / "presets" / f"{preset}.toml"
    if not resource.is_file():
        raise GainConfigError(str(preset), "preset",
                              f"unknown gain preset; known: {', '.join(list_gain_presets())}")
    source = f"preset:{preset}"
    try:
        return tomllib.loads(resource.read_text(encoding="utf-8")), source
    except tomllib.TOMLDecodeError as exc:  # pragma: no cover - shipped files are valid
        raise GainConfigError(source, "toml", str(exc)) from exc


def _vector(value: object, source: str, field: str) -> FloatArray:
    if isinstance(value, bool) or not isinstance(value, int | float | list):
        raise GainConfigError(source, field, f"expected a number or 6 numbers, got {value!r}")
    if isinstance(value, list):
        if len(value) != 6 or not all(isinstance(v, int | float) and not isinstance(v, bool)
                                      for v in value):
            raise GainConfigError(source, field, "expected 6 numbers [x, y, z, roll, pitch, "
                                  f"yaw], got {value!r}")
        arr = np.array(value, dtype=float)
    else:
        arr = np.full(6, float(value))
    if not np.all(np.isfinite(arr)):
        raise GainConfigError(source, field, "gains must be finite")
    return arr


def load_preset_tables(preset: str | Path, _seen: tuple[str, ...] = ()) -> dict[
        str, dict[str, FloatArray]]:
    """All controller tables of a preset, with its ``extends`` chain applied."""
    data, source = _read(preset)
    if source in _seen:
        raise GainConfigError(source, "extends", "cyclic extends chain")
    known = controller_gain_names()
    fmt = data.get("format", FORMAT_VERSION)
    if fmt != FORMAT_VERSION:
        raise GainConfigError(source, "format", f"unsupported format {fmt!r} "
                              f"(expected {FORMAT_VERSION})")
    tables: dict[str, dict[str, FloatArray]] = {}
    parent = data.get("extends")
    if parent is not None:
        if not isinstance(parent, str):
            raise GainConfigError(source, "extends", "must be a preset name")
        tables = load_preset_tables(parent, (*_seen, source))
    for key, value in data.items():
        if key in _TOP_KEYS:
            continue
        if key not in known:
            raise GainConfigError(source, key, f"unknown controller; known: "
                                  f"{', '.join(known)}")
        if not isinstance(value, dict):
            raise GainConfigError(source, key, "expected a table of gains")
        table = tables.setdefault(key, {})
        for gname, gval in value.items():
            if gname not in known[key]:
                raise GainConfigError(source, f"{key}.{gname}", "unknown gain; known: "
                                      f"{', '.join(known[key])}")
            table[gname] = _vector(gval, source, f"{key}.{gname}")
    return tables


def load_gains(controller: str, preset: str | Path = "default",
               overrides: Mapping[str, ArrayLike] | None = None) -> dict[str, FloatArray]:
    """Complete gains of ``controller`` from ``preset`` (over ``default``), then
    ``overrides`` (scalar or 6 values each)."""
    known = controller_gain_names()
    if controller not in known:
        raise GainConfigError(str(preset), "controller", f"unknown controller "
                              f"{controller!r}; known: {', '.join(known)}")
    base = load_preset_tables("default").get(controller, {})
    gains = dict(base)
    if str(preset) != "default":
        gains.update(load_preset_tables(preset).get(controller, {}))
    for key, value in (overrides or {}).items():
        if key not in known[controller]:
            raise GainConfigError("overrides", f"{controller}.{key}", "unknown gain")
        arr = np.asarray(value, dtype=float)
        gains[key] = np.full(6, float(arr)) if arr.ndim == 0 else _vector(
            arr.tolist(), "overrides", f"{controller}.{key}")
    missing = [g for g in known[controller] if g not in gains]
    if missing:
        raise GainConfigError(str(preset), controller, f"missing gains {', '.join(missing)}")
    return gains


def gains_to_toml_table(gains: Mapping[str, FloatArray]) -> dict[str, float | list[float]]:
    """Gains as TOML values: a scalar where all six DOF agree, else six values."""
    out: dict[str, float | list[float]] = {}
    for key, arr in gains.items():
        vals = [float(f"{v:.6g}") for v in np.asarray(arr, dtype=float)]
        out[key] = vals[0] if all(math.isclose(v, vals[0]) for v in vals) else vals
    return out
