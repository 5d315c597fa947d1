"""The navigator against plant truth with synthetic, seeded sensor noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rovpilot.defaults import START_PLACEMENT_SIGMA
from rovpilot.estimation import EstimatorConfig, Navigator
from rovpilot.estimation.axis_filter import AxisFilter
from rovpilot.vehicle import load_preset
from rovpilot.vehicle.gnc import Rzyx
from rovpilot.vehicle.plant import Plant
from rovpilot.world import pool

NARROW = math.radians(4.0)  # rad, a narrow-beam echo sounder's full beam width

G = 9.80665


def _specific_force(plant: Plant) -> np.ndarray:
    """What an ideal accelerometer reads: R^T (a_ned - g_ned), a_ned from the plant."""
    R = Rzyx(*plant.eta[3:])
    nu = plant.nu
    # a_body = nu_dot(lin) + omega x v
    a_body = plant.nu_dot[:3] + np.cross(nu[3:], nu[:3])
    return a_body - R.T @ np.array([0.0, 0.0, G])


def _fly(use_range: bool, seconds: float = 60.0, accel_bias: float = 0.02) -> float:
    """Fly a slow sway/surge manoeuvre in the pool; return the max |y error| (m)."""
    rng = np.random.default_rng(0)
    tank = pool()
    plant = Plant(load_preset("paper-rov"), 0.005)
    eta0 = np.array([10.0, 1.0, 1.5, 0.0, 0.0, 0.0])
    plant.reset(eta0=eta0)
    nav = Navigator(EstimatorConfig(), tank=tank)
    nav.reset(0.0, eta0)
    cmd = np.array([0.0, 0.0, 0.0, 0.0, 3.85, 3.85, 1.5, 1.5])
    worst = 0.0
    for k in range(int(seconds / 0.02)):
        plant.advance(cmd, 0.02)
        t = plant.t
        nav.update_attitude(t, plant.eta[3:] + rng.normal(0, 0.002, 3), plant.nu[3:])
        nav.update_imu(t, _specific_force(plant) + accel_bias + rng.normal(0, 0.02, 3))
        if k % 5 == 0:
            nav.update_depth(t, plant.eta[2] + rng.normal(0, 0.05))
        if use_range and k % 5 == 0:
            d = tank.ray_distance(plant.eta[:3], Rzyx(*plant.eta[3:]) @ [0.0, 1.0, 0.0])
            nav.update_range(t, d + rng.normal(0, 0.01), (0.0, 1.0, 0.0), beam_width=NARROW)
        est = nav.estimate(t)
        assert est.valid
        worst = max(worst, abs(est.eta[1] - plant.eta[1]))
        assert abs(est.eta[2] - plant.eta[2]) < 0.1
    assert plant.eta[1] - eta0[1] > 3.0  # it really moved sideways
    return worst


def test_rangefinder_bounds_cross_wall_error() -> None:
    with_range = _fly(use_range=True)
    without = _fly(use_range=False)
    assert with_range < 0.05, with_range
    assert without > 3 * with_range  # dead reckoning alone drifts


def test_depth_converges_when_stationary() -> None:
    rng = np.random.default_rng(1)
    nav = Navigator()
    nav.reset(0.0, [1.0, 1.0, 4.0, 0, 0, 0], position_sigma=1.0)
    for k in range(1, 501):
        t = k * 0.02
        nav.update_attitude(t, [0, 0, 0], [0, 0, 0])
        nav.update_imu(t, [0.0, 0.0, -G])
        nav.update_depth(t, 5.0 + rng.normal(0, 0.05))
    est = nav.estimate(10.0)
    assert est.eta[2] == pytest.approx(5.0, abs=0.03)
    assert np.allclose(est.eta[:2], [1.0, 1.0], atol=1e-9)


def test_outlier_echo_rejected() -> None:
    nav = Navigator(tank=pool())
    nav.reset(0.0, [10.0, 2.0, 1.0, 0, 0, 0])
    nav.update_attitude(0.01, [0, 0, 0], [0, 0, 0])
    # y = 6 - 4 = 2: consistent
    assert nav.update_range(0.01, 4.0, (0.0, 1.0, 0.0), beam_width=NARROW)
    # a fish, not the wall
    assert not nav.update_range(0.02, 0.5, (0.0, 1.0, 0.0), beam_width=NARROW)
    assert nav.rejected == 1
    # too oblique to trust
    assert not nav.update_range(0.03, 3.0, (0.7, 0.7, 0.0), beam_width=NARROW)


def test_stale_attitude_and_nan_make_estimate_invalid() -> None:
    nav = Navigator()
    nav.reset(0.0, np.zeros(6))
    nav.update_attitude(0.0, [0, 0, 0], [0, 0, 0])
    assert nav.estimate(0.5).valid
    assert not nav.estimate(5.0).valid
    nav.update_attitude(5.0, [math.nan, 0, 0], [0, 0, 0])
    assert not nav.estimate(5.0).valid


def test_axis_filter_velocity_update() -> None:
    f = AxisFilter(accel_noise=0.1)
    f.reset(0.0, 0.0, 1.0, 1.0)
    for _ in range(50):
        f.predict(0.1, 0.0)
        f.update_velocity(0.5, 0.01**2)
    assert f.v == pytest.approx(0.5, abs=0.01)
    assert f.P00 > 0 and f.P11 > 0 and f.P[0, 1] ** 2 <= f.P00 * f.P11


def test_echo_is_attributed_to_the_face_the_beam_hits_first() -> None:
    """Heading 40 deg near the x = 19.5 wall of the cabin: the port-forward diagonal beam
    hits the x wall, not the y = 0 wall its larger component points at."""
    from rovpilot.world import cabin

    nav = Navigator(tank=cabin())
    nav.reset(0.0, [17.0, 5.0, 3.0, 0, 0, 0])
    yaw = math.radians(40.0)
    nav.update_attitude(0.01, [0, 0, yaw], [0, 0, 0])
    beam = (0.0, -1.0, 0.0)  # port: NED direction (sin 40, -cos 40)
    d = (19.5 - 17.0) / math.sin(yaw)  # the echo from the x wall
    before = [a.p for a in nav.axes]
    assert not nav.update_range(0.02, d, beam, beam_width=NARROW)  # |b_x| = 0.64 < 0.7: too oblique
    assert [a.p for a in nav.axes] == pytest.approx(before, abs=1e-6)
    yaw = math.radians(55.0)  # now the x component dominates and the x wall is hit first
    nav.update_attitude(0.03, [0, 0, yaw], [0, 0, 0])
    d = (19.5 - 17.1) / math.sin(yaw)  # truly 0.1 m further along x
    assert nav.update_range(0.04, d, beam, beam_width=NARROW)
    assert nav.axes[0].p > 17.0 and nav.axes[1].p == pytest.approx(5.0, abs=1e-3)


def test_heading_uncertainty_grows_since_the_reset_up_to_its_bound() -> None:
    c = EstimatorConfig(heading_sigma=0.0035, heading_walk=1e-4, heading_sigma_max=0.035)
    nav = Navigator(c)
    nav.reset(100.0, [0.0] * 6)
    assert nav.heading_sigma(100.0) == pytest.approx(0.0035)
    assert nav.heading_sigma(100.0 + 3600.0) == pytest.approx(math.hypot(0.0035, 6e-3))
    assert nav.heading_sigma(100.0 + 86400.0) == pytest.approx(math.hypot(0.0035, 0.0294),
                                                               rel=1e-3)
    assert nav.heading_sigma(100.0 + 1e6) == 0.035


def test_end_wall_echo_mid_cabin_is_trusted_less_as_the_heading_wanders() -> None:
    """0.5 m from the y = 0 wall, 8 m from the x = 19.5 end wall: right after the reset the
    narrow forward beam (4 deg) could not reach the side wall first (2.6 deg widened), a
    day later (heading sigma 1.7 deg, widened to 7.1 deg) it could: the echo no longer
    fixes x (on a long run the autopilot's heading wandered by 1.6 deg and such echoes,
    from the side wall, dragged x by 0.8 m)."""
    from rovpilot.world import cabin

    for t, fused in ((0.0, True), (86400.0, False)):
        nav = Navigator(tank=cabin())
        nav.reset(0.0, [11.5, 0.5, 3.0, 0, 0, 0])
        nav.update_attitude(t, [0, 0, 0.0], [0, 0, 0])
        assert nav.update_range(t, 8.0, (1.0, 0.0, 0.0), beam_width=NARROW) is fused


def test_echo_far_off_a_well_known_position_is_refused() -> None:
    """The innovation gate is the filter's: 0.3 m off a position known to a centimetre is
    another face's echo, not a fix (the gate used to be a metre)."""
    from rovpilot.world import cabin

    nav = Navigator(tank=cabin())
    nav.reset(0.0, [15.0, 0.5, 3.0, 0, 0, 0])
    nav.update_attitude(0.01, [0, 0, 0.0], [0, 0, 0])
    assert not nav.update_range(0.02, 4.8, (1.0, 0.0, 0.0), beam_width=NARROW)
    assert nav.rejected == 1
    assert nav.update_range(0.03, 4.53, (1.0, 0.0, 0.0), beam_width=NARROW)  # 3 cm: a fix


def test_a_start_placed_by_hand_is_corrected_by_the_first_echoes() -> None:
    """anchor = "start": the vehicle was put 0.4 m from where the mission starts; started
    as unsure as such a placement (0.25 m) the navigator takes the wall's word for it."""
    from rovpilot.world import cabin

    for sigma, fused in ((0.01, False), (START_PLACEMENT_SIGMA, True)):
        nav = Navigator(tank=cabin())
        nav.reset(0.0, [15.0, 0.5, 3.0, 0, 0, 0], sigma)
        nav.update_attitude(0.01, [0, 0, 0.0], [0, 0, 0])
        assert nav.update_range(0.02, 4.1, (1.0, 0.0, 0.0), beam_width=NARROW) is fused
        if fused:
            assert nav.axes[0].p == pytest.approx(15.4, abs=0.01)


def test_corner_echo_is_skipped() -> None:
    from rovpilot.world import cabin

    nav = Navigator(tank=cabin())
    nav.reset(0.0, [18.5, 1.0, 3.0, 0, 0, 0])
    nav.update_attitude(0.01, [0, 0, math.radians(45.0)], [0, 0, 0])  # port beam -> corner
    assert not nav.update_range(0.02, 1.41, (0.0, -1.0, 0.0), beam_width=NARROW)


def test_beam_grazing_the_wall_alongside_is_skipped() -> None:
    """0.5 m from the y = 0 wall, a forward sonar's 18 m echo from the end wall could as
    well come from the side wall with a few degrees of heading error: it must not fix x."""
    from rovpilot.world import cabin

    nav = Navigator(tank=cabin())
    nav.reset(0.0, [1.2, 0.5, 13.0, 0, 0, 0])
    nav.update_attitude(0.01, [0, 0, 0.0], [0, 0, 0])
    # truly the side wall
    assert not nav.update_range(0.02, 17.6, (1.0, 0.0, 0.0), beam_width=NARROW)
    assert nav.axes[0].p == pytest.approx(1.2, abs=1e-6)
    nav.reset(0.0, [15.5, 0.5, 13.0, 0, 0, 0])  # 4 m from the end wall: unambiguous
    nav.update_attitude(0.01, [0, 0, 0.0], [0, 0, 0])
    assert nav.update_range(0.02, 3.95, (1.0, 0.0, 0.0), beam_width=NARROW)
    assert 15.505 < nav.axes[0].p < 15.55  # pulled towards 19.5 - 3.95 = 15.55


def test_the_beam_width_decides_how_far_an_end_wall_echo_is_trusted() -> None:
    """0.5 m from the y = 0 wall, heading along it: with a 4 deg beam (half-width 2 deg plus
    3 heading sigmas of 0.2 deg) the side wall is first heard at 0.5 / sin(2.6 deg) = 11 m,
    so an end wall 9 m ahead fixes x; a Ping-class 25 deg beam hears the side wall from
    2.2 m on, so the same echo (and one 4 m ahead) is refused; a sonar that does not report
    its width is taken as 30 deg wide."""
    from rovpilot.world import cabin

    ping = math.radians(25.0)
    for width, at_9m, at_4m in ((NARROW, True, True), (ping, False, False),
                                (0.0, False, False)):
        nav = Navigator(tank=cabin())
        nav.reset(0.0, [10.5, 0.5, 6.0, 0, 0, 0])
        nav.update_attitude(0.01, [0, 0, 0.0], [0, 0, 0])
        assert nav.update_range(0.02, 9.0, (1.0, 0.0, 0.0), beam_width=width) is at_9m
        nav.reset(0.0, [15.5, 0.5, 6.0, 0, 0, 0])
        nav.update_attitude(0.01, [0, 0, 0.0], [0, 0, 0])
        assert nav.update_range(0.02, 4.0, (1.0, 0.0, 0.0), beam_width=width) is at_4m
    # the port Ping-class sonar still fixes the stand-off: the wall's normal is in its beam
    nav = Navigator(tank=cabin())
    nav.reset(0.0, [10.5, 0.52, 6.0, 0, 0, 0])
    nav.update_attitude(0.01, [0, 0, math.radians(5.0)], [0, 0, 0])  # normal 5 deg off
    assert nav.update_range(0.02, 0.5, (0.0, -1.0, 0.0), beam_width=ping)
    assert 0.5 < nav.axes[1].p < 0.52  # 0.5 m is the perpendicular gap, not along the beam
