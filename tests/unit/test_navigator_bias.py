"""The navigator's bias states, its depth/IMU fusion and its forward-range fix, on
constructed data (known truth, known sensor errors, seeded noise)."""

from __future__ import annotations

import math

import numpy as np

from rovpilot.estimation import EstimatorConfig, Navigator
from rovpilot.world import cabin

G = 9.80665
DT = 0.02  # s, the control period: IMU and DVL every period


def _imu(nav: Navigator, t: float, accel_ned: np.ndarray, bias: np.ndarray,
         rng: np.random.Generator, noise: float = 0.02) -> None:
    """Level attitude, heading north: body = NED, specific force a - g plus bias."""
    nav.update_attitude(t, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    f = accel_ned - np.array([0.0, 0.0, G]) + bias + rng.normal(0.0, noise, 3)
    nav.update_imu(t, f)


def test_dvl_scale_and_accel_bias_are_recovered() -> None:
    """Surge back and forth (0.3 m/s, 60 s period) with a DVL reading 1 % fast and a
    biased accelerometer; sonar-like x fixes at 10 Hz and depth hold the position. After
    10 min the scale is known to 0.1 % and the biases to 3 mm/s^2."""
    rng = np.random.default_rng(11)
    scale, bias = 0.01, np.array([0.03, -0.02, 0.025])
    nav = Navigator(EstimatorConfig(velocity_decay=0.0))
    start = np.array([5.0, 3.0, 4.0, 0.0, 0.0, 0.0])
    nav.reset(0.0, start)
    w = 2.0 * math.pi / 60.0
    for k in range(1, int(600.0 / DT) + 1):
        t = k * DT
        x = start[0] + 0.3 / w * (1.0 - math.cos(w * t))
        v = 0.3 * math.sin(w * t)
        a = 0.3 * w * math.cos(w * t)
        _imu(nav, t, np.array([a, 0.0, 0.0]), bias, rng)
        dvl = (1.0 + scale) * np.array([v, 0.0, 0.0]) + rng.normal(0.0, 0.01, 3)
        nav.update_velocity(t, dvl)
        if k % 5 == 0:
            nav.update_position(t, (x + rng.normal(0.0, 0.01), math.nan, math.nan), 0.01)
            nav.update_depth(t, start[2] + rng.normal(0.0, 0.02))
    k_est = nav.axes[0].k
    assert abs(k_est - scale) < 1e-3, k_est
    assert abs(nav.dvl_scale() - scale) < 1e-3
    b_est = nav.accel_bias()
    assert np.all(np.abs(b_est - bias) < 3e-3), b_est
    est = nav.estimate(600.0)
    assert abs(est.nu[0] - 0.3 * math.sin(w * 600.0)) < 0.01


def test_without_bias_states_the_dvl_scale_leaves_a_velocity_bias() -> None:
    """The same DVL at a steady 0.5 m/s: the filter's velocity error is the scale error
    times the speed (2.5 mm/s at +0.5 %) until the scale is learned from position fixes,
    then well under it."""
    rng = np.random.default_rng(3)
    scale = 0.005
    nav = Navigator()
    nav.reset(0.0, [1.0, 5.0, 2.0, 0.0, 0.0, 0.0])
    nav.axes[0].v = 0.5
    errors = []
    for k in range(1, int(120.0 / DT) + 1):
        t = k * DT
        x = 1.0 + 0.5 * t
        _imu(nav, t, np.zeros(3), np.zeros(3), rng)
        nav.update_velocity(t, ((1.0 + scale) * 0.5 + rng.normal(0.0, 0.01), 0.0, 0.0))
        if k % 5 == 0:
            nav.update_position(t, (x + rng.normal(0.0, 0.01), math.nan, math.nan), 0.01)
        errors.append(nav.estimate(t).nu[0] - 0.5)
    late = np.mean(errors[-1500:])  # the last 30 s
    assert abs(late) < 0.5e-3, late
    assert abs(nav.axes[0].k - scale) < 1e-3


def _vertical(depth_sigma: float, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth going 2 m -> 4 m -> 2 m (40 s cosine, up to 0.16 m/s) measured at 10 Hz with
    ``depth_sigma`` noise, accelerometer at 50 Hz with a 0.02 m/s^2 bias. Returns the
    times, true depth rates and estimated depth rates after a 20 s settling time."""
    rng = np.random.default_rng(seed)
    nav = Navigator(EstimatorConfig(depth_sigma=depth_sigma))
    nav.reset(0.0, [5.0, 5.0, 2.0, 0.0, 0.0, 0.0], position_sigma=0.1)
    w = 2.0 * math.pi / 40.0
    ts, true, est = [], [], []
    for k in range(1, int(140.0 / DT) + 1):
        t = k * DT
        z = 2.0 + 1.0 * (1.0 - math.cos(w * t))
        zd = w * math.sin(w * t)
        zdd = w * w * math.cos(w * t)
        _imu(nav, t, np.array([0.0, 0.0, zdd]), np.array([0.0, 0.0, 0.02]), rng)
        if k % 5 == 0:
            nav.update_depth(t, z + rng.normal(0.0, depth_sigma))
        if t > 20.0:
            ts.append(t)
            true.append(zd)
            est.append(nav.estimate(t).nu[2])
    return np.array(ts), np.array(true), np.array(est)


def test_depth_rate_is_quiet_and_without_lag() -> None:
    """With depth noise like ArduSub SITL's (13 cm RMS at 10 Hz: differencing it would
    give 1.8 m/s of depth-rate noise), the fused depth rate is within 2 cm/s RMS of the
    truth and does not lag it: the best-fitting delay is under one period."""
    _, true, est = _vertical(0.13, seed=5)
    err = est - true
    assert math.sqrt(float(np.mean(err**2))) < 0.02
    assert abs(float(np.mean(err))) < 0.005
    lags = np.arange(-25, 26)  # samples of 20 ms: +-0.5 s
    rms = [np.sqrt(np.mean((est[25:-25] - np.roll(true, lag)[25:-25]) ** 2)) for lag in lags]
    best = int(lags[int(np.argmin(rms))])
    assert abs(best) <= 1, best


def test_forward_and_aft_sonar_hold_x_along_the_wall() -> None:
    """Passes along the cabin's y = 0 wall (0.5 m stand-off, 0.15 m/s, heading north,
    alternately forward and backward) with a DVL 1 % fast: the forward and aft echoes
    from the end walls (accepted only near them, where the side wall cannot steal the
    echo) teach the filter the scale, and x stays within 2 cm; the DVL alone drifts."""

    def fly(sonar: bool) -> tuple[float, float]:
        rng = np.random.default_rng(7)
        tank = cabin()
        nav = Navigator(tank=tank)
        x, y, z = 1.25, 0.5, 3.0
        nav.reset(0.0, [x, y, z, 0.0, 0.0, 0.0])
        worst_late = 0.0
        t = 0.0
        for n in range(6):  # six 17 m passes
            sign = 1.0 if n % 2 == 0 else -1.0
            for _ in range(int(17.0 / 0.15 / DT)):
                t += DT
                x += sign * 0.15 * DT
                _imu(nav, t, np.zeros(3), np.array([0.01, 0.0, 0.0]), rng)
                v = (1.01 * sign * 0.15 + rng.normal(0.0, 0.01), rng.normal(0.0, 0.01), 0.0)
                nav.update_velocity(t, v)
                if round(t / DT) % 5 == 0:
                    nav.update_depth(t, z + rng.normal(0.0, 0.002))
                    if sonar:
                        nav.update_range(t, 19.5 - x + rng.normal(0.0, 0.01), (1.0, 0.0, 0.0),
                                         beam_width=math.radians(4.0))
                        nav.update_range(t, x + rng.normal(0.0, 0.01), (-1.0, 0.0, 0.0),
                                         beam_width=math.radians(4.0))
                        nav.update_range(t, y + rng.normal(0.0, 0.01), (0.0, -1.0, 0.0),
                                         beam_width=math.radians(25.0))
                if n >= 2:
                    worst_late = max(worst_late, abs(nav.estimate(t).eta[0] - x))
        return worst_late, nav.axes[0].k

    with_sonar, k = fly(True)
    dvl_only, _ = fly(False)
    assert with_sonar <= 0.02, with_sonar
    assert abs(k - 0.01) < 2e-3, k
    assert dvl_only > 0.1, dvl_only


def _depth_sources(pressure_rms: float, autopilot_rms: float, seed: int = 2
                   ) -> tuple[str, float, dict[str, float | None]]:
    """Hold at 3 m for 60 s with the pressure depth at 10 Hz and the autopilot's
    LOCAL_POSITION_NED z at 10 Hz, each with its own noise; returns the source the feed
    settled on, the depth error RMS over the last 30 s and the measured noises."""
    from rovpilot.estimation.feed import NavigatorFeed
    from rovpilot.samples import AttitudeSample, DepthSample, ImuSample, PositionSample

    rng = np.random.default_rng(seed)
    nav = Navigator(EstimatorConfig(depth_sigma=max(pressure_rms, 0.05)))
    nav.reset(0.0, [5.0, 5.0, 3.0, 0.0, 0.0, 0.0])
    feed = NavigatorFeed(nav)
    errors = []
    for k in range(1, int(60.0 / DT) + 1):
        t = k * DT
        batch: list = [AttitudeSample(t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                       ImuSample(t, (0.0, 0.0, -G + rng.normal(0.0, 0.02)), (0.0, 0.0, 0.0),
                                 "RAW_IMU")]
        if k % 5 == 0:
            batch.append(DepthSample(t, 3.0 + rng.normal(0.0, pressure_rms), 0.0, 15.0))
            batch.append(PositionSample(t, (0.0, 0.0, 3.0 + rng.normal(0.0, autopilot_rms)),
                                        (0.0, 0.0, 0.0)))
        feed.apply_all(batch)
        if t > 30.0:
            errors.append(nav.estimate(t).eta[2] - 3.0)
    return feed.depth_source, math.sqrt(float(np.mean(np.square(errors)))), feed.depth_noise


def test_the_quieter_depth_source_is_chosen_by_its_measured_noise() -> None:
    """A noisy pressure depth (13 cm, as ArduSub SITL's) beside a quieter autopilot
    estimate (2 cm): the feed measures both and fuses the autopilot's; with a quiet
    pressure sensor (3 mm) it keeps the pressure depth."""
    source, rms, noise = _depth_sources(0.13, 0.02)
    assert source == "autopilot"
    assert noise["pressure"] is not None and abs(noise["pressure"] - 0.13) < 0.03
    assert noise["autopilot"] is not None and abs(noise["autopilot"] - 0.02) < 0.006
    kept, rms_kept, _ = _depth_sources(0.003, 0.02)
    assert kept == "pressure"
    assert rms < 0.02 and rms_kept < 0.005


def test_noise_meter_measures_white_noise_on_a_moving_signal() -> None:
    from rovpilot.estimation.noise_meter import NoiseMeter

    rng = np.random.default_rng(4)
    meter = NoiseMeter(window=200)
    assert meter.sigma is None
    for k in range(2000):  # 10 Hz, a 0.5 m swing of 40 s period under 5 cm noise
        meter.add(0.5 * math.sin(2 * math.pi * k / 400.0) + rng.normal(0.0, 0.05))
    assert meter.sigma is not None and abs(meter.sigma - 0.05) < 0.01


def test_an_echo_a_narrower_beam_would_miss_is_ambiguous_not_an_error() -> None:
    """A 4 deg sonar just under the surface, pointing 1.8 deg down: its cone's upper edge
    grazes the surface first, while the same beam narrowed by the heading allowance would
    not reach the surface at all. That echo is ambiguous: rejected, not a crash (it stopped
    a tuning run when a poor candidate flew the vehicle to the surface)."""
    nav = Navigator(tank=cabin())
    nav.reset(0.0, [5.0, 5.0, 0.001, 0.0, 0.0, 0.0])
    tilt = math.radians(1.8)
    assert not nav.update_range(0.1, 14.5, (math.cos(tilt), 0.0, math.sin(tilt)),
                                beam_width=math.radians(4.0))
