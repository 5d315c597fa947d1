"""Defaults shared across rovpilot, in one place (a light module: nothing heavy imported)."""

from __future__ import annotations

#: The vehicle preset a mission, the simulator, firmware_sim and the benches use when none
#: is named.
DEFAULT_VEHICLE = "paper-rov"

#: Processes that decode a long log's chunks for `rovpilot analyze` at most (each takes one
#: CPU; the analysis itself runs in the calling process).
MAX_DECODE_WORKERS = 4
#: Below this many bytes of wanted chunks a log is decoded in the calling process (starting
#: the decoding processes costs about half a second).
PARALLEL_DECODE_MIN_BYTES = 32 * 1024 * 1024

#: Random walk of the heading error in the autopilot's attitude (rad/sqrt(s)): what the
#: simulated autopilots report (``sensors.carried``) and what the navigator assumes unless
#: told otherwise (``EstimatorConfig.heading_walk``).
AUTOPILOT_HEADING_WALK = 1e-4

#: How well a vehicle is placed at a mission's start pose when that pose defines the tank
#: frame (anchor = "start"; m, one sigma of x and y): the navigator starts this unsure, so
#: the first sonar echoes may move it to where the cabin's walls say it is.
START_PLACEMENT_SIGMA = 0.25
#: The navigator's start sigma (m) when its start position is measured (a position source,
#: the simulator's truth).
MEASURED_START_SIGMA = 0.01
