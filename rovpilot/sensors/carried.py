"""The sensors a simulated vehicle carries by default, defined once for both simulators:
``rovpilot sim`` (the in-process suite) and the built-in firmware_sim of ``rovpilot run``
(its world file), so a mission flown both ways flies the same vehicle.

- Sonars (rangefinders, DISTANCE_SENSOR): a Ping-class one to port (the wall stand-off,
  25 deg beam) and narrow-beam echo sounders forward and aft (the cabin's end walls: the
  along-wall coordinate; 4 deg beam, so that run 0.5 m from a side wall the beam reaches
  an end wall up to about 11 m ahead before it touches the side wall, i.e. over the
  whole cabin; a Ping-class beam there would see the side wall from 2.3 m on). Beams in
  the body frame (FRD); widths are sent in DISTANCE_SENSOR's horizontal/vertical fov.
- Attitude as ArduSub's EKF reports it with its compass: white noise and a slow heading
  random walk (``defaults.AUTOPILOT_HEADING_WALK``, which the navigator assumes too), no
  constant drift rate (a drift rate is the unaided gyro's; the compass removes it, and a
  steady heading error makes every sonar fix a wrong coordinate).
"""

from __future__ import annotations

import math

from rovpilot.defaults import AUTOPILOT_HEADING_WALK
from rovpilot.sensors.attitude import AttitudeConfig
from rovpilot.sensors.rangefinder import PING_BEAM

#: Sonar mountings by name: beam direction in the body frame (FRD).
SONAR_BEAMS: dict[str, tuple[float, float, float]] = {
    "forward": (1.0, 0.0, 0.0),
    "aft": (-1.0, 0.0, 0.0),
    "port": (0.0, -1.0, 0.0),
    "starboard": (0.0, 1.0, 0.0),
}

#: Full beam width (rad) of a narrow-beam echo sounder (altimeter class).
NARROW_BEAM = math.radians(4.0)

#: Full beam width (rad) of each mounting's sonar: narrow on the end walls, Ping-class abeam.
SONAR_WIDTHS: dict[str, float] = {
    "forward": NARROW_BEAM,
    "aft": NARROW_BEAM,
    "port": PING_BEAM,
    "starboard": PING_BEAM,
}

#: The sonars a simulated vehicle carries unless told otherwise (names of ``SONAR_BEAMS``).
DEFAULT_SONARS: tuple[str, ...] = ("port", "forward", "aft")


def autopilot_attitude(heading_walk: float = AUTOPILOT_HEADING_WALK) -> AttitudeConfig:
    """The autopilot's attitude model (see the module docstring); ``heading_walk`` in
    rad/sqrt(s)."""
    return AttitudeConfig(heading_drift_rate=0.0, heading_walk=heading_walk)
