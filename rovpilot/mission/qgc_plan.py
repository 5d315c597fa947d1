"""A mission's path as a QGroundControl ``.plan`` file (JSON), to see it on QGC's or
Cockpit's map. No I/O: ``qgc_plan`` returns the document, the caller writes it.

The path is the mission's trajectory in the tank frame (x, y, z NED, m): its start, the end
of every span, and points at most ``ARC_STEP_M`` apart along arcs. The tank frame is tied
to the earth by ``origin`` (latitude, longitude in degrees of the tank's corner, x = y = 0)
and ``yaw_deg`` (the compass heading of the tank's x axis): north = x cos(yaw) - y sin(yaw),
east = x sin(yaw) + y cos(yaw), then degrees on a sphere of the WGS-84 equatorial radius
(a tank is tens of metres: the flat-earth error is far below a millimetre). Each point is
a ``SimpleItem`` MAV_CMD_NAV_WAYPOINT (16) in MAV_FRAME_GLOBAL_RELATIVE_ALT (3) with the
altitude -z (a submarine's depth below the surface as a negative altitude); the planned
home is the first point at the surface.
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from rovpilot.typedefs import Reference

EARTH_RADIUS_M = 6378137.0  # WGS-84 equatorial radius
ARC_STEP_M = 0.5  # most distance between two points along an arc
SAME_POINT_M = 0.01  # a point this close to the previous one is left out (turns, holds)
MAV_CMD_NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
MAV_FRAME_GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
MAV_AUTOPILOT_ARDUPILOTMEGA = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
MAV_TYPE_SUBMARINE = mavlink.MAV_TYPE_SUBMARINE


def path_points(trajectory: Any) -> list[tuple[float, float, float]]:
    """The trajectory's path (tank frame NED, m): start, span ends, points along arcs."""
    ref = Reference()
    points: list[tuple[float, float, float]] = []

    def add(t: float) -> None:
        x, y, z = (float(v) for v in trajectory.sample(t, ref).eta[:3])
        if not points or math.dist(points[-1], (x, y, z)) >= SAME_POINT_M:
            points.append((x, y, z))

    add(0.0)
    for span in trajectory.segment_spans():
        if span.kind == "arc" and span.length > ARC_STEP_M:
            n = math.ceil(span.length / ARC_STEP_M)
            for k in range(1, n):
                add(span.start + (span.end - span.start) * k / n)
        add(span.end)
    return points


def to_lat_lon(x: float, y: float, origin: tuple[float, float], yaw_deg: float
               ) -> tuple[float, float]:
    """Tank-frame (x, y) m to (latitude, longitude) degrees (see the module docstring)."""
    yaw = math.radians(yaw_deg)
    north = x * math.cos(yaw) - y * math.sin(yaw)
    east = x * math.sin(yaw) + y * math.cos(yaw)
    lat0, lon0 = origin
    lat = lat0 + math.degrees(north / EARTH_RADIUS_M)
    lon = lon0 + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return lat, lon


def check_origin(origin: tuple[float, float], yaw_deg: float) -> None:
    """ValueError unless the origin is a place on the earth and the heading finite."""
    lat, lon = origin
    if not (math.isfinite(lat) and -89.0 <= lat <= 89.0):
        raise ValueError(f"origin latitude {lat!r} must be within -89..89 degrees")
    if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise ValueError(f"origin longitude {lon!r} must be within -180..180 degrees")
    if not math.isfinite(yaw_deg):
        raise ValueError(f"heading {yaw_deg!r} must be a finite number of degrees")


def qgc_plan(mission: Any, origin: tuple[float, float], yaw_deg: float = 0.0) -> dict[str, Any]:
    """The ``.plan`` document of ``mission``'s path (see the module docstring)."""
    check_origin(origin, yaw_deg)
    points = path_points(mission.trajectory)
    items = []
    for number, (x, y, z) in enumerate(points, start=1):
        lat, lon = to_lat_lon(x, y, origin, yaw_deg)
        altitude = round(-z, 3)
        items.append({
            "AMSLAltAboveTerrain": None, "Altitude": altitude, "AltitudeMode": 1,
            "autoContinue": True, "command": MAV_CMD_NAV_WAYPOINT, "doJumpId": number,
            "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
            "params": [0, 0, 0, None, round(lat, 9), round(lon, 9), altitude],
            "type": "SimpleItem"})
    home_lat, home_lon = to_lat_lon(points[0][0], points[0][1], origin, yaw_deg)
    return {
        "fileType": "Plan",
        "groundStation": "QGroundControl",
        "version": 1,
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
        "mission": {
            "cruiseSpeed": 1, "hoverSpeed": 1,
            "firmwareType": MAV_AUTOPILOT_ARDUPILOTMEGA, "vehicleType": MAV_TYPE_SUBMARINE,
            "globalPlanAltitudeMode": 1,
            "items": items,
            "plannedHomePosition": [round(home_lat, 9), round(home_lon, 9), 0],
            "version": 2,
        },
    }
