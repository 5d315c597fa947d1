"""A MEMS IMU like the paper's (MPU-6050 class): accelerometer +-2 g at 16384 LSB/g and
gyroscope +-2000 deg/s at 16.4 LSB/(deg/s), with white noise, a random-walk bias and
quantization to the ADC counts (saturating at the range).

Body frame FRD. The accelerometer measures specific force f = a - g (m/s^2): at rest and
level it reads (0, 0, -g). The gyroscope measures the body rates (p, q, r) in rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rovpilot.physics.constants import GRAVITY, STANDARD_GRAVITY
from rovpilot.physics.rotation import down_in_body
from rovpilot.sensors.noise import GaussianBlock
from rovpilot.typedefs import FloatArray

IntArray = NDArray[np.int64]



@dataclass(frozen=True)
class ImuConfig:
    """IMU noise and scale. Noise values are standard deviations per sample; bias walks
    are random-walk intensities (unit / sqrt(s)); initial biases are drawn once with the
    ``*_bias_initial`` standard deviation."""

    accel_range_g: float = 2.0
    accel_lsb_per_g: float = 16384.0
    gyro_range_dps: float = 2000.0
    gyro_lsb_per_dps: float = 16.4
    accel_noise: float = 0.02  # m/s^2
    gyro_noise: float = 0.002  # rad/s
    accel_bias_initial: float = 0.02  # m/s^2
    gyro_bias_initial: float = 0.002  # rad/s
    accel_bias_walk: float = 5e-4  # m/s^2/sqrt(s)
    gyro_bias_walk: float = 5e-5  # rad/s/sqrt(s)

    def __post_init__(self) -> None:
        for name in ("accel_range_g", "accel_lsb_per_g", "gyro_range_dps", "gyro_lsb_per_dps"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"imu {name} must be > 0, got {getattr(self, name)!r}")
        for name in ("accel_noise", "gyro_noise", "accel_bias_initial", "gyro_bias_initial",
                     "accel_bias_walk", "gyro_bias_walk"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"imu {name} must be >= 0, got {getattr(self, name)!r}")

    @property
    def accel_lsb(self) -> float:
        """Accelerometer resolution (m/s^2 per count)."""
        return STANDARD_GRAVITY / self.accel_lsb_per_g

    @property
    def gyro_lsb(self) -> float:
        """Gyroscope resolution (rad/s per count)."""
        return math.radians(1.0 / self.gyro_lsb_per_dps)

    @property
    def accel_max_counts(self) -> int:
        """Largest accelerometer reading in counts (saturation, int16-limited)."""
        return min(int(self.accel_range_g * self.accel_lsb_per_g), 32767)

    @property
    def gyro_max_counts(self) -> int:
        """Largest gyroscope reading in counts (saturation, int16-limited)."""
        return min(int(self.gyro_range_dps * self.gyro_lsb_per_dps), 32767)


@dataclass(frozen=True)
class ImuSample:
    """One IMU reading: raw ADC counts and the same values in SI (body frame FRD)."""

    accel_counts: IntArray
    gyro_counts: IntArray
    accel: FloatArray  # m/s^2, quantized specific force
    gyro: FloatArray  # rad/s, quantized body rates

    @property
    def accel_mg(self) -> FloatArray:
        """Acceleration in milli-g (MAVLink RAW_IMU / SCALED_IMU units)."""
        return self.accel / STANDARD_GRAVITY * 1000.0

    @property
    def gyro_mrad(self) -> FloatArray:
        """Body rates in mrad/s (MAVLink RAW_IMU / SCALED_IMU units)."""
        return self.gyro * 1000.0


def specific_force_body(
    eta: ArrayLike, nu: ArrayLike, nu_dot: ArrayLike, gravity: float = GRAVITY
) -> FloatArray:
    """Specific force f = a - g in body frame (m/s^2) from the NED pose ``eta``, body
    velocity ``nu`` and its derivative ``nu_dot``: a = v_dot + omega x v. ``gravity``
    (m/s^2) is the local gravity of the world the vehicle is in (the plant's)."""
    e = np.asarray(eta, dtype=float)
    u, v, w, p, q, r = np.asarray(nu, dtype=float)[:6].tolist()
    du, dv, dw = np.asarray(nu_dot, dtype=float)[:3].tolist()
    down = np.empty(3)  # gravity in body frame: R^T [0, 0, g] = g R^T e_z
    down_in_body(float(e[3]), float(e[4]), down)
    return np.array([
        du + q * w - r * v - gravity * down[0],
        dv + r * u - p * w - gravity * down[1],
        dw + p * v - q * u - gravity * down[2],
    ])


class Imu:
    """Seeded IMU model. Call ``step(dt)`` to let the biases drift, ``measure`` to read."""

    def __init__(self, config: ImuConfig | None = None, seed: int = 0) -> None:
        self.config = config or ImuConfig()
        self._noise = GaussianBlock(seed)
        c = self.config
        self.accel_bias: FloatArray = c.accel_bias_initial * self._noise.take(3)
        self.gyro_bias: FloatArray = c.gyro_bias_initial * self._noise.take(3)

    def step(self, dt: float) -> None:
        """Advance the bias random walks by ``dt`` seconds."""
        if dt <= 0.0:
            return
        c = self.config
        root = math.sqrt(dt)
        z = self._noise.take(6)
        self.accel_bias = self.accel_bias + (c.accel_bias_walk * root) * z[:3]
        self.gyro_bias = self.gyro_bias + (c.gyro_bias_walk * root) * z[3:]

    def measure(self, specific_force: ArrayLike, omega: ArrayLike) -> ImuSample:
        """Read the IMU given the true specific force (m/s^2) and body rates (rad/s)."""
        c = self.config
        f = np.asarray(specific_force, dtype=float)[:3].tolist()
        w = np.asarray(omega, dtype=float)[:3].tolist()
        z = self._noise.take(6)
        zl = z.tolist()
        a_lsb, g_lsb = c.accel_lsb, c.gyro_lsb
        a_max, g_max = c.accel_max_counts, c.gyro_max_counts
        # per element in plain floats: the numpy form's operations in its order, so the
        # same bits, without eight-element numpy calls' overhead (this runs every period)
        an, gn = c.accel_noise, c.gyro_noise
        a_scaled = [(x + b + an * n) / a_lsb
                    for x, b, n in zip(f, self.accel_bias.tolist(), zl[:3], strict=True)]
        g_scaled = [(x + b + gn * n) / g_lsb
                    for x, b, n in zip(w, self.gyro_bias.tolist(), zl[3:], strict=True)]
        if not all(abs(v) < _EXACT for v in a_scaled + g_scaled):  # non-finite or huge
            a_counts = _quantize(np.asarray(f) + self.accel_bias + an * z[:3], a_lsb, a_max)
            g_counts = _quantize(np.asarray(w) + self.gyro_bias + gn * z[3:], g_lsb, g_max)
        else:
            a_counts = np.array([min(max(round(v), -a_max), a_max) for v in a_scaled],
                                dtype=np.int64)
            g_counts = np.array([min(max(round(v), -g_max), g_max) for v in g_scaled],
                                dtype=np.int64)
        return ImuSample(
            accel_counts=a_counts,
            gyro_counts=g_counts,
            accel=a_counts * a_lsb,
            gyro=g_counts * g_lsb,
        )


#: Below this magnitude a reading rounds to the same count in plain Python as in numpy.
_EXACT = 2.0**62


def _quantize(values: FloatArray, lsb: float, max_counts: int) -> IntArray:
    """Round to ADC counts and saturate at +-max_counts."""
    scaled = values / lsb
    if not np.isfinite(scaled).all():  # rare: nan_to_num's checks cost more than the rest
        scaled = np.nan_to_num(scaled)
    counts = np.rint(scaled).astype(np.int64)
    # np.minimum/np.maximum: np.clip's result, without its wrapper's per-call cost
    return np.minimum(np.maximum(counts, -max_counts, out=counts), max_counts, out=counts)
