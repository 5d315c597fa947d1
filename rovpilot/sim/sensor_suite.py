"""Simulated sensors feeding the navigator: the in-process stand-in for the telemetry the
daemon gets over MAVLink (autopilot attitude, IMU, pressure depth, sonars, optional DVL).

``SensorSuite(...)(t, plant)`` is an estimator callable for ``ClosedLoop``: it samples every
sensor model of ``rovpilot.sensors`` at the plant's true state, builds the MAVLink messages
ArduSub would send (``rovpilot.link.encode``: ATTITUDE, RAW_IMU, SCALED_PRESSURE2,
LOCAL_POSITION_NED, DISTANCE_SENSOR), decodes them with the daemon's decoder and feeds the
samples to the navigator through the daemon's ``NavigatorFeed``, then returns the estimate.
The in-process and the MAVLink paths therefore share units, quantisation and time stamps.
Seeded; no clocks, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from rovpilot.defaults import AUTOPILOT_HEADING_WALK
from rovpilot.estimation import EstimatorConfig, Navigator
from rovpilot.estimation.feed import NavigatorFeed
from rovpilot.link import encode
from rovpilot.link.decode import TelemetryDecoder
from rovpilot.link.timesync import TimeBase
from rovpilot.physics.constants import GRAVITY
from rovpilot.samples import Sample
from rovpilot.sensors import (
    AttitudeSensor,
    Dvl,
    Imu,
    PressureSensor,
    Rangefinder,
    RangefinderConfig,
    ardusub_spec_grav,
    specific_force_body,
)
from rovpilot.sensors.carried import (
    DEFAULT_SONARS,
    SONAR_BEAMS,
    SONAR_WIDTHS,
    autopilot_attitude,
)
from rovpilot.typedefs import StateEstimate
from rovpilot.world import Tank


@dataclass(frozen=True)
class SensorSetup:
    """Which sensors the vehicle carries and how often each reports (Hz).

    ``sonars``: names from ``SONAR_BEAMS`` (Ping-class rangefinders); ``dvl``: a DVL-like
    velocity source. ``heading_walk`` (rad/sqrt(s)) is the autopilot's heading error random
    walk. The defaults are the vehicle the built-in firmware_sim of ``rovpilot run``
    simulates too (``rovpilot.sensors.carried``).
    """

    depth_rate: float = 10.0
    sonar_rate: float = 10.0
    sonars: tuple[str, ...] = DEFAULT_SONARS
    dvl: bool = True
    heading_walk: float = AUTOPILOT_HEADING_WALK

    def __post_init__(self) -> None:
        unknown = [s for s in self.sonars if s not in SONAR_BEAMS]
        if unknown:
            raise ValueError(f"unknown sonar mounting {unknown[0]!r}; known: "
                             f"{', '.join(SONAR_BEAMS)}")
        if not self.depth_rate > 0.0 or not self.sonar_rate > 0.0:
            raise ValueError("sensor rates must be > 0 Hz")


class SensorSuite:
    """Sensors + navigator as a ``ClosedLoop`` estimator (see the module docstring)."""

    def __init__(self, tank: Tank, start: ArrayLike, setup: SensorSetup | None = None, *,
                 density: float = 997.0, gravity: float = GRAVITY, seed: int = 0,
                 estimator: EstimatorConfig | None = None) -> None:
        self.setup = setup or SensorSetup()
        self.tank = tank
        self.start = np.asarray(start, dtype=float).copy()
        seeds = np.random.SeedSequence(seed).generate_state(8)
        self.imu = Imu(seed=int(seeds[0]))
        self.attitude = AttitudeSensor(autopilot_attitude(self.setup.heading_walk),
                                       seed=int(seeds[1]))
        self.pressure = PressureSensor(density, gravity, seed=int(seeds[2]))
        self.ground_pressure = self.pressure.config.surface_pressure
        self.spec_grav = ardusub_spec_grav(density, gravity)
        self.sonars = [
            (SONAR_BEAMS[name],
             Rangefinder(tank, RangefinderConfig(direction=SONAR_BEAMS[name],
                                                 beam_width=SONAR_WIDTHS[name]),
                         seed=int(seeds[3 + i])))
            for i, name in enumerate(self.setup.sonars[:4])
        ]
        self.dvl = Dvl(self.start, seed=int(seeds[7])) if self.setup.dvl else None
        self.gravity = gravity
        self.navigator = Navigator(replace(estimator or EstimatorConfig(), gravity=gravity),
                                   tank=tank)
        self.feed = NavigatorFeed(self.navigator)
        self.decoder = self._new_decoder()
        self._batch: list[Sample] = []
        self._last_t = 0.0
        self._next_depth = 0.0
        self._next_sonar = 0.0
        self.last_range: list[float | None] = [None] * len(self.sonars)
        self.reset()

    def _new_decoder(self) -> TelemetryDecoder:
        return TelemetryDecoder(TimeBase.vehicle_time(), ground_pressure=self.ground_pressure,
                                spec_grav=self.spec_grav)

    def reset(self) -> None:
        """Start over at the start pose (the navigator is told where the vehicle is)."""
        self.navigator.reset(0.0, self.start)
        self.decoder = self._new_decoder()
        self._last_t = 0.0
        self._next_depth = 0.0
        self._next_sonar = 0.0

    def __call__(self, t: float, plant: object) -> StateEstimate:
        """Sample the sensors at the plant's state at time ``t`` (s); return the estimate."""
        if t <= 0.0:
            self.reset()
        eta, nu, nu_dot = plant.eta, plant.nu, plant.nu_dot  # type: ignore[attr-defined]
        dt = t - self._last_t
        self._last_t = t
        self.imu.step(dt)
        self.attitude.step(dt)
        self._emit(t, encode.attitude(t, self.attitude.measure(eta, nu)))
        self._emit(t, encode.raw_imu(t, self.imu.measure(
            specific_force_body(eta, nu, nu_dot, self.gravity), nu[3:])))
        if t >= self._next_depth:
            self._next_depth = t + 1.0 / self.setup.depth_rate
            self._emit(t, encode.scaled_pressure2(t, self.pressure.measure(float(eta[2]))))
        if self.dvl is not None:
            self.dvl.step(dt, eta, nu)
            fix = self.dvl.sample()
            self._emit(t, encode.local_position_ned(t, fix.position.tolist(),
                                                    fix.velocity.tolist()))
        if t >= self._next_sonar:
            self._next_sonar = t + 1.0 / self.setup.sonar_rate
            for i, (beam, sonar) in enumerate(self.sonars):
                d = sonar.measure(eta)
                self.last_range[i] = d
                c = sonar.config
                self._emit(t, encode.distance_sensor(t, d, c.min_range, c.max_range,
                                                     encode.sensor_orientation(beam), i,
                                                     c.beam_width))
        self.feed.apply_all(self._batch)  # in the daemon's canonical order
        self._batch.clear()
        return self.navigator.estimate(t)

    def _emit(self, t: float, msg: object) -> None:
        """Decode one built message as the daemon would; fed at the end of the period."""
        sample = self.decoder.decode(msg, t)
        if sample is not None:
            self._batch.append(sample)
