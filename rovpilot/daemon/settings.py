"""The daemon's settings: ids, rates, start-up checks, failsafe limits and actions, and how
the mission's tank frame is tied to the autopilot's local frame.

Defaults are what a BlueOS/ArduSub vehicle expects; ``load_settings`` reads the
``[daemon]`` table of a TOML file (``rovpilot run --config FILE``) and names the file, the
field and the reason for every bad entry. Units: s, Hz, m, degrees in the file (radians in
code where noted).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rovpilot.exceptions import ConfigError

#: Streams the navigator and the supervisor use, with the rate (Hz) requested for each.
DEFAULT_STREAMS: dict[str, float] = {
    "ATTITUDE": 50.0,
    "RAW_IMU": 50.0,
    "SCALED_PRESSURE2": 10.0,
    "LOCAL_POSITION_NED": 50.0,
    "DISTANCE_SENSOR": 10.0,
    "SERVO_OUTPUT_RAW": 10.0,
    "SYS_STATUS": 2.0,
}
#: Streams without which the daemon refuses to fly.
REQUIRED_STREAMS: tuple[str, ...] = ("ATTITUDE", "RAW_IMU", "SCALED_PRESSURE2",
                                     "SERVO_OUTPUT_RAW")

FAILSAFE_ACTIONS = ("exit", "hold", "surface")
ANCHORS = ("start", "config")


@dataclass(frozen=True)
class DaemonSettings:
    """Everything ``rovpilot run`` can be told (see the module docstring).

    ``stale_*``: age (s) beyond which a telemetry kind counts as lost; ``link_timeout``: s
    without the autopilot's HEARTBEAT; ``capsize_deg``: |roll| or |pitch| limit;
    ``saturation_limit_s``: s of uninterrupted saturation; ``wall_margin`` (m) is kept
    between the hull and the tank's walls and floor; ``max_depth`` (m; None: the tank's).
    ``anchor``: "start" (the mission start is where the vehicle is) or "config" (the tank
    corner lies at ``tank_origin_local`` m, rotated ``tank_yaw_local_deg``, in the
    autopilot's LOCAL_POSITION_NED frame). ``position_wait_s``: wait up to this long for
    LOCAL_POSITION_NED before flying (ArduSub's EKF gives a horizontal position ~40 s after
    boot); without one the horizontal estimate drifts until ``max_position_sigma``.
    """

    system_id: int = 255
    component_id: int = 191
    rate_hz: float = 50.0
    heartbeat_wait_s: float = 10.0
    link_timeout: float = 3.0
    stale_attitude: float = 0.3
    stale_imu: float = 0.3
    stale_depth: float = 1.0
    max_position_sigma: float = 2.0
    capsize_deg: float = 60.0
    saturation_limit_s: float = 10.0
    wall_margin: float = 0.05
    max_depth: float | None = None
    on_failsafe: str = "exit"
    configure: bool = False
    set_gcs_sysid: bool = False
    override_time: float = 1.0
    streams: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_STREAMS))
    min_rate_fraction: float = 0.7
    measure_s: float = 2.0
    arm: bool = False
    bump_test: bool = False
    anchor: str = "start"
    tank_origin_local: tuple[float, float] = (0.0, 0.0)
    tank_yaw_local_deg: float = 0.0
    start_tolerance_m: float = 0.1
    start_tolerance_deg: float = 10.0
    transit_speed: float = 0.2
    hold_after_s: float = 5.0
    use_position: bool = False
    position_wait_s: float = 0.0
    ground_pressure: float | None = None
    neutral_confirm_s: float = 2.0

    def __post_init__(self) -> None:
        problems = []
        if not 1 <= self.system_id <= 255:
            problems.append(("system_id", "must be 1..255"))
        if not 1 <= self.component_id <= 255:
            problems.append(("component_id", "must be 1..255"))
        if not (math.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 400.0):
            problems.append(("rate_hz", "must be 1..400 Hz"))
        for name in ("heartbeat_wait_s", "link_timeout", "stale_attitude", "stale_imu",
                     "stale_depth", "max_position_sigma", "capsize_deg",
                     "saturation_limit_s", "override_time", "measure_s", "transit_speed",
                     "start_tolerance_m", "start_tolerance_deg", "neutral_confirm_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                problems.append((name, f"must be a number > 0, got {v!r}"))
        if self.on_failsafe not in FAILSAFE_ACTIONS:
            problems.append(("on_failsafe", f"must be one of {', '.join(FAILSAFE_ACTIONS)}"))
        if self.anchor not in ANCHORS:
            problems.append(("anchor", f"must be one of {', '.join(ANCHORS)}"))
        if not 0.0 < self.min_rate_fraction <= 1.0:
            problems.append(("min_rate_fraction", "must be in (0, 1]"))
        if self.override_time > 3.0:
            problems.append(("override_time", "above ArduSub's 3 s default is unsafe"))
        unknown = [s for s in self.streams if s not in DEFAULT_STREAMS
                   and s not in ("SCALED_IMU2", "BATTERY_STATUS")]
        if unknown:
            problems.append(("streams", f"unknown stream {unknown[0]!r}"))
        if problems:
            name, reason = problems[0]
            raise ValueError(f"{name}: {reason}")

    @property
    def period(self) -> float:
        """The control period (s)."""
        return 1.0 / self.rate_hz


def load_settings(path: str | Path, **overrides: Any) -> DaemonSettings:
    """Settings from the ``[daemon]`` table of a TOML file, then ``overrides``; raises
    ConfigError(file, field, reason)."""
    source = str(path)
    try:
        doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(source, "-", f"cannot read: {exc.strerror or exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, "-", f"not valid TOML: {exc}") from exc
    table = doc.get("daemon", {})
    extra = sorted(set(doc) - {"daemon"})
    if extra:
        raise ConfigError(source, extra[0], "unknown table (expected [daemon])")
    if not isinstance(table, dict):
        raise ConfigError(source, "daemon", "must be a table")
    fields = {f.name: f for f in dataclasses.fields(DaemonSettings)}
    values: dict[str, Any] = {}
    for key, value in table.items():
        if key not in fields:
            raise ConfigError(source, f"daemon.{key}", "unknown key")
        default = getattr(DaemonSettings(), key)
        if isinstance(default, bool) and not isinstance(value, bool):
            raise ConfigError(source, f"daemon.{key}", "must be true or false")
        if isinstance(default, tuple):
            if not (isinstance(value, list) and len(value) == len(default)):
                raise ConfigError(source, f"daemon.{key}", f"must be {len(default)} numbers")
            value = tuple(float(v) for v in value)
        if isinstance(default, dict) and not isinstance(value, dict):
            raise ConfigError(source, f"daemon.{key}", "must be a table of Hz per message")
        values[key] = value
    values.update({k: v for k, v in overrides.items() if v is not None})
    try:
        return DaemonSettings(**values)
    except (ValueError, TypeError) as exc:
        raise ConfigError(source, "daemon", str(exc)) from exc
