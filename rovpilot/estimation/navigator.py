"""The navigator: fuses what an ArduSub companion receives into one ``StateEstimate``.

- Attitude and body rates come from the autopilot's own estimate (ATTITUDE), which
  already fuses its IMU; the navigator takes them as they are.
- Translation is three ``AxisFilter`` s in NED, propagated with the accelerometer
  (specific force rotated to NED plus gravity, RAW_IMU / SCALED_IMU2) and corrected by
  depth (from pressure), by an optional position/velocity source (a DVL's
  LOCAL_POSITION_NED) and by optional rangefinders (DISTANCE_SENSOR) whose echo from a
  known tank face fixes the coordinate normal to that face (a forward or aft sonar the
  along-wall coordinate from the cabin's end walls, a sideways one the stand-off).
- Each axis also estimates the accelerometer's bias on it and the DVL's scale error, so
  neither leaves a velocity bias behind: the fixes (depth, sonar) tell the filter how far
  the vehicle really went while the DVL said how fast. The scale error is one physical
  number; each axis estimates it from its own motion (``dvl_scale`` reports the axis
  that has seen most).
- Depth is fused with the IMU's vertical acceleration in the same filter: the
  accelerometer carries the fast part (no lag), the depth fixes the slow part, and the
  depth noise reaches the velocity only through the filter's low gain on it.

Every method takes the vehicle time ``t`` (s) of its sample: no clocks, no I/O. Frames:
NED world with the tank's corner as origin, FRD body, SI units, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rovpilot.defaults import AUTOPILOT_HEADING_WALK, MEASURED_START_SIGMA
from rovpilot.estimation.axis_filter import AxisFilter
from rovpilot.physics.constants import GRAVITY
from rovpilot.typedefs import StateEstimate
from rovpilot.vehicle.gnc import Rzyx, ssa
from rovpilot.world import Tank


@dataclass(frozen=True)
class EstimatorConfig:
    """Noise levels (standard deviations) the filters assume, and health limits."""

    accel_noise: float = 0.02  # m/s^2/sqrt(Hz), north/east process noise: accelerometer
    # noise plus g times the attitude's noise (the bias is a state)
    accel_noise_down: float = 0.01  # m/s^2/sqrt(Hz), down: no tilt term (cos ~ 1)
    velocity_decay: float = 0.0  # 1/s, see AxisFilter (0: velocity held between fixes)
    accel_bias_sigma: float = 0.02  # m/s^2, prior std of the accel bias per axis (calibrated IMU)
    accel_bias_walk: float = 2e-3  # m/s^2/sqrt(s), north/east: drift + a body bias turning
    accel_bias_walk_down: float = 5e-4  # m/s^2/sqrt(s), down: drift only (yaw leaves it)
    dvl_scale_sigma: float = 0.02  # prior std of the DVL's relative scale error
    dvl_scale_walk: float = 1e-6  # 1/sqrt(s)
    depth_sigma: float = 0.05  # m
    position_sigma: float = 0.05  # m (DVL-like position)
    velocity_sigma: float = 0.02  # m/s (DVL-like velocity)
    range_sigma: float = 0.02  # m
    range_min_cosine: float = 0.7  # beam must be this close to a face's normal
    range_gate: float = 0.05  # m, plus range_gate_sigmas innovation sigmas: larger
    # innovations are rejected as outliers (a fish, an echo of another face)
    range_gate_sigmas: float = 4.0
    heading_sigma: float = 0.0035  # rad (0.2 deg), std of the attitude's heading error at
    # the reset; it grows by heading_walk (rad/sqrt(s)) up to heading_sigma_max (nothing
    # the navigator sees tells it the heading: the autopilot's error wanders)
    heading_walk: float = AUTOPILOT_HEADING_WALK
    heading_sigma_max: float = 0.035  # rad (2 deg): a compass-aided heading's error bound
    range_heading_sigmas: float = 3.0  # heading sigmas a sonar's beam is widened by
    range_unknown_beam: float = 0.52  # rad (30 deg), full beam width assumed when a
    # DISTANCE_SENSOR does not report its fov (the widest Ping-class beam)
    max_position_sigma: float = 50.0  # m, beyond this the estimate is invalid
    stale_after: float = 1.0  # s without attitude makes the estimate invalid
    gravity: float = GRAVITY  # m/s^2, local gravity (the plant's) added back to f


class Navigator:
    """State estimator for one vehicle; see the module docstring."""

    def __init__(self, config: EstimatorConfig | None = None, tank: Tank | None = None) -> None:
        self.config = config or EstimatorConfig()
        self.tank = tank
        c = self.config
        self.axes = [AxisFilter(q, c.velocity_decay, walk, c.dvl_scale_walk)
                     for q, walk in ((c.accel_noise, c.accel_bias_walk),
                                     (c.accel_noise, c.accel_bias_walk),
                                     (c.accel_noise_down, c.accel_bias_walk_down))]
        self.attitude = np.zeros(3)
        self._R = np.eye(3)  # body -> NED rotation of ``attitude`` (set with it)
        self.rates = np.zeros(3)
        self._accel_ned = np.zeros(3)
        self._t = 0.0
        self._t_reset = 0.0
        self._t_attitude = -math.inf
        self.rejected = 0
        self._estimate = StateEstimate()

    def reset(self, t: float, eta0: ArrayLike,
              position_sigma: float = MEASURED_START_SIGMA) -> None:
        """Start at time ``t`` (s) from the pose ``eta0`` (e.g. the mission's start), its
        position known to ``position_sigma`` (m, one sigma)."""
        e = np.asarray(eta0, dtype=float)
        c = self.config
        for i, axis in enumerate(self.axes):
            axis.reset(float(e[i]), 0.0, position_sigma**2, 1e-4, c.accel_bias_sigma**2,
                       c.dvl_scale_sigma**2)
        self.attitude[:] = e[3:6]
        self._R = Rzyx(*self.attitude)
        self.rates[:] = 0.0
        self._accel_ned[:] = 0.0
        self._t = t
        self._t_reset = t
        self._t_attitude = t
        self.rejected = 0

    # --- propagation ----------------------------------------------------------------------
    def predict(self, t: float) -> None:
        """Propagate the translational filters to time ``t`` (s) with the last acceleration."""
        dt = t - self._t
        if dt <= 0.0:
            return
        for i, axis in enumerate(self.axes):
            axis.predict(dt, float(self._accel_ned[i]))
        self._t = t

    # --- measurements ---------------------------------------------------------------------
    def update_attitude(self, t: float, rpy: ArrayLike, rates: ArrayLike) -> None:
        """The autopilot's attitude (rad, NED zyx Euler) and body rates (rad/s)."""
        self.predict(t)
        self.attitude[:] = np.asarray(rpy, dtype=float)
        self._R = Rzyx(*self.attitude)  # once per attitude: IMU, sonars and output use it
        self.rates[:] = np.asarray(rates, dtype=float)
        self._t_attitude = t

    def update_imu(self, t: float, specific_force_body: ArrayLike) -> None:
        """Accelerometer specific force (m/s^2, body FRD; reads (0, 0, -g) at rest)."""
        self.predict(t)
        f = np.asarray(specific_force_body, dtype=float)
        self._accel_ned[:] = self._R @ f
        self._accel_ned[2] += self.config.gravity

    def update_depth(self, t: float, depth: float, sigma: float | None = None) -> None:
        """Depth below the surface (m, positive down) from the pressure sensor, or from
        another source with its own standard deviation ``sigma`` (m)."""
        self.predict(t)
        s = self.config.depth_sigma if sigma is None else sigma
        self.axes[2].update_position(depth, s * s)

    def update_position(self, t: float, position_ned: ArrayLike,
                        sigma: float | None = None) -> None:
        """A NED position fix (m) from a DVL-like source (LOCAL_POSITION_NED)."""
        self.predict(t)
        var = (self.config.position_sigma if sigma is None else sigma) ** 2
        p = np.asarray(position_ned, dtype=float)
        for i in range(3):
            if math.isfinite(p[i]):
                self.axes[i].update_position(float(p[i]), var)

    def update_velocity(self, t: float, velocity_ned: ArrayLike, scaled: bool = True) -> None:
        """A NED velocity (m/s) from a DVL-like source; ``scaled``: it carries the DVL's
        scale error (which the filter then estimates)."""
        self.predict(t)
        v = np.asarray(velocity_ned, dtype=float)
        for i in range(3):
            if math.isfinite(v[i]):
                self.axes[i].update_velocity(float(v[i]), self.config.velocity_sigma**2,
                                             scaled)

    def update_range(self, t: float, distance: float, beam_body: ArrayLike,
                     offset_body: ArrayLike = (0.0, 0.0, 0.0), beam_width: float = 0.0
                     ) -> bool:
        """A rangefinder echo ``distance`` (m) from a sensor mounted at ``offset_body`` whose
        beam is a cone of full width ``beam_width`` (rad; 0: not known, then
        ``range_unknown_beam``) about ``beam_body`` (body frame). The echo is the nearest
        return within the cone; if that is unambiguously one tank face (see ``_face_hit``)
        and the beam is close enough to its normal, it fixes the coordinate normal to that
        face. Returns True if fused."""
        if self.tank is None or not math.isfinite(distance):
            return False
        self.predict(t)
        c = self.config
        R = self._R
        b = R @ np.asarray(beam_body, dtype=float)
        b /= np.linalg.norm(b)
        origin_offset = R @ np.asarray(offset_body, dtype=float)
        origin = np.array([a.p for a in self.axes]) + origin_offset
        half = 0.5 * (beam_width if beam_width > 0.0 else c.range_unknown_beam)
        hit = self._face_hit(origin, b, half, self.heading_sigma(t))
        if hit is None:
            return False
        axis, face = hit
        if abs(b[axis]) < c.range_min_cosine:
            return False
        sign = 1.0 if face > 0.0 else -1.0  # outward normal of the face along ``axis``
        off = max(0.0, math.acos(min(1.0, sign * float(b[axis]))) - half)
        measured = face - sign * distance * math.cos(off) - origin_offset[axis]
        f = self.axes[axis]
        gate = c.range_gate + c.range_gate_sigmas * math.sqrt(f.P00 + c.range_sigma**2)
        if abs(measured - f.p) > gate:
            self.rejected += 1
            return False
        f.update_position(measured, c.range_sigma**2)
        return True

    def heading_sigma(self, t: float) -> float:
        """The std (rad) of the attitude's heading error assumed at time ``t`` (s): the
        reset's ``heading_sigma`` grown by ``heading_walk`` since, at most
        ``heading_sigma_max``."""
        c = self.config
        grown = c.heading_sigma**2 + c.heading_walk**2 * max(0.0, t - self._t_reset)
        return min(math.sqrt(grown), max(c.heading_sigma, c.heading_sigma_max))

    def _face_hit(self, origin: np.ndarray, beam: np.ndarray, half: float,
                  heading_sigma: float) -> tuple[int, float] | None:
        """(axis, coordinate) of the tank face whose return comes first within a beam of
        half-width ``half`` (rad) from ``origin`` (NED), or None when the echo is ambiguous:
        with the beam's direction off by ``range_heading_sigmas`` times ``heading_sigma``
        (rad), another face could return first (corners, and a beam run along a wall it
        grazes)."""
        assert self.tank is not None
        c = self.config
        faces = self.tank.face_distances(origin, beam, half)
        if not faces:
            return None
        _, axis, face = min(faces)
        allow = c.range_heading_sigmas * heading_sigma
        farthest = next((d for d, a, f in self.tank.face_distances(
            origin, beam, max(half - allow, 0.0)) if a == axis and f == face), None)
        if farthest is None:  # a beam that far off would miss this face: ambiguous
            return None
        nearest_other = min((d for d, a, f in self.tank.face_distances(origin, beam, half + allow)
                             if (a, f) != (axis, face)), default=math.inf)
        if nearest_other <= farthest + 3.0 * c.range_sigma:
            return None
        return axis, face

    # --- output ---------------------------------------------------------------------------
    def estimate(self, t: float) -> StateEstimate:
        """The state at time ``t`` (s); the returned object is reused between calls."""
        self.predict(t)
        est = self._estimate
        est.t = t
        for i, axis in enumerate(self.axes):
            est.eta[i] = axis.p
        est.eta[3] = self.attitude[0]
        est.eta[4] = self.attitude[1]
        est.eta[5] = ssa(self.attitude[2])
        v_ned = np.array([a.v for a in self.axes])
        est.nu[0:3] = self._R.T @ v_ned
        est.nu[3:6] = self.rates
        sigma = max(math.sqrt(a.P00) for a in self.axes)
        est.valid = bool(
            all(map(math.isfinite, est.eta.tolist())) and all(map(math.isfinite, est.nu.tolist()))
            and sigma < self.config.max_position_sigma
            and t - self._t_attitude <= self.config.stale_after
        )
        return est

    def accel_bias(self) -> np.ndarray:
        """Estimated accelerometer bias per NED axis (m/s^2)."""
        return np.array([a.b for a in self.axes])

    def dvl_scale(self) -> float:
        """Estimated DVL scale error (relative) from the axis whose estimate is surest."""
        best = min(self.axes, key=lambda a: float(a.P[3, 3]))
        return float(best.k)

    def position_sigma(self) -> np.ndarray:
        """Standard deviation of the position estimate per NED axis (m)."""
        return np.array([math.sqrt(max(a.P00, 0.0)) for a in self.axes])
