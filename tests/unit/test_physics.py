"""The one copy of the physics (rovpilot.physics): checked against independent textbook
forms, and every user of a formula checked to agree with it, so a second copy that drifts
(or a second wrap convention) fails here."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rovpilot.physics import dynamics, layout, rotation
from rovpilot.physics.constants import GRAVITY, STANDARD_GRAVITY
from rovpilot.vehicle import gnc
from rovpilot.vehicle.loader import load_preset
from rovpilot.vehicle.model import VehicleModel

ROOT = Path(__file__).resolve().parents[2]
angles = st.floats(-3.1, 3.1)
pitch = st.floats(-1.3, 1.3)
vel = st.floats(-2.0, 2.0)


def _elementary(phi: float, theta: float, psi: float) -> np.ndarray:
    """Rz(psi) Ry(theta) Rx(phi), written out independently of the package."""
    c, s = math.cos, math.sin
    Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


@settings(max_examples=60, deadline=None)
@given(phi=angles, theta=pitch, psi=angles)
def test_rotation_is_the_product_of_elementary_rotations(phi, theta, psi):
    R = np.empty((3, 3))
    rotation.rotation_zyx(phi, theta, psi, R)
    np.testing.assert_allclose(R, _elementary(phi, theta, psi), atol=1e-14)
    np.testing.assert_allclose(gnc.Rzyx(phi, theta, psi), R, atol=0)
    down = np.empty(3)
    rotation.down_in_body(phi, theta, down)
    np.testing.assert_allclose(down, R.T @ [0.0, 0.0, 1.0], atol=1e-14)


@settings(max_examples=40, deadline=None)
@given(phi=angles, theta=pitch, psi=angles, nu=st.lists(vel, min_size=6, max_size=6))
def test_J_dot_is_the_time_derivative_of_J(phi, theta, psi, nu):
    eta = np.array([0.0, 0.0, 0.0, phi, theta, psi])
    n = np.array(nu)
    J, Jinv, Jdot = np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6))
    rotation.kinematics(eta, n, J, Jinv, Jdot)
    np.testing.assert_allclose(J @ Jinv, np.eye(6), atol=1e-9)
    h = 1e-6
    eta_rate = J @ n
    plus, minus = gnc.J(eta + h * eta_rate), gnc.J(eta - h * eta_rate)
    np.testing.assert_allclose(Jdot, (plus - minus) / (2 * h), atol=1e-4 * (1 + abs(Jdot).max()))
    e_dot = np.empty(6)
    rotation.eta_dot(eta, n, e_dot)
    np.testing.assert_allclose(e_dot, eta_rate, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(nu=st.lists(vel, min_size=6, max_size=6))
def test_coriolis_is_fossens_m2c_and_skew(nu):
    M = VehicleModel(load_preset("paper-rov")).M
    n = np.array(nu)
    Ms = 0.5 * (M + M.T)
    a = Ms[:3, :3] @ n[:3] + Ms[:3, 3:] @ n[3:]
    b = Ms[3:, :3] @ n[:3] + Ms[3:, 3:] @ n[3:]
    want = np.zeros((6, 6))
    want[:3, 3:] = want[3:, :3] = -gnc.Smtrx(a)
    want[3:, 3:] = -gnc.Smtrx(b)
    C = gnc.m2c(M, n)
    np.testing.assert_allclose(C, want, atol=1e-10)
    np.testing.assert_allclose(C, -C.T, atol=1e-10)


@settings(max_examples=40, deadline=None)
@given(phi=angles, theta=pitch)
def test_restoring_is_weight_and_buoyancy_rotated_into_body(phi, theta):
    p = load_preset("paper-rov")
    R = _elementary(phi, theta, 0.7)
    f_g = R.T @ [0.0, 0.0, p.weight]
    f_b = -(R.T @ [0.0, 0.0, p.buoyancy])
    want = -np.concatenate([f_g + f_b, np.cross(p.r_g, f_g) + np.cross(p.r_b, f_b)])
    g = gnc.gvect(p.weight, p.buoyancy, theta, phi, p.r_g, p.r_b)
    np.testing.assert_allclose(g, want, atol=1e-9)


def test_one_packing_for_plant_and_controllers():
    from rovpilot.control.terms import pack_model as controller_pack
    from rovpilot.vehicle import kernels
    from rovpilot.vehicle.plant import pack_params

    params = load_preset("paper-rov")
    plant_P = pack_params(params)
    ctrl_P = controller_pack(VehicleModel(params))
    assert ctrl_P.size == layout.MODEL_SIZE
    np.testing.assert_array_equal(plant_P[: layout.MODEL_SIZE], ctrl_P)
    assert kernels.O_VC == layout.MODEL_SIZE  # the actuator block follows the model block
    eta = np.array([0.0, 0.0, 1.0, 0.2, -0.3, 1.0])
    g_plant, g_ctrl = np.empty(6), np.empty(6)
    dynamics.restoring(plant_P, eta, g_plant)
    dynamics.restoring(ctrl_P, eta, g_ctrl)
    np.testing.assert_array_equal(g_plant, g_ctrl)


# --- one angle-wrap convention -------------------------------------------------------------
EDGES = [math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 0.0, 1e-300, 2 * math.pi, 7.5, -7.5]


@pytest.mark.parametrize("a", EDGES)
def test_every_wrap_user_agrees_at_the_edges(a):
    from rovpilot.analysis.metrics import wrap_angle as analysis_wrap
    from rovpilot.control.terms import wrap_angle as controller_wrap
    from rovpilot.sensors.attitude import wrap_pi

    ref = rotation.wrap_angle(a)
    assert -math.pi < ref <= math.pi
    assert controller_wrap(a) == ref
    assert gnc.ssa(a) == ref
    assert wrap_pi(a) == ref
    assert analysis_wrap(np.array([a]))[0] == ref


def test_logged_error_is_the_controllers_error_at_pi():
    """The recorder's /control/error and the controller's e agree across the +-pi seam."""
    from rovpilot.control.terms import tracking_state
    from rovpilot.record.loop import error_vectors

    rng = np.random.default_rng(9)
    for yaw_d in (math.pi, -math.pi, math.pi - 1e-12):
        eta = np.array([1.0, 2.0, 3.0, 0.1, -0.2, 0.0])
        eta_d = np.array([1.5, 2.0, 2.0, 0.0, 0.0, yaw_d])
        nu, eta_d_dot = rng.normal(size=6), rng.normal(size=6)
        J, Jinv, Jdot = np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6))
        e, e_dot = np.empty(6), np.empty(6)
        tracking_state(eta, nu, eta_d, eta_d_dot, J, Jinv, Jdot, e, e_dot)
        logged, logged_dot = error_vectors(eta_d, eta_d_dot, eta, nu)
        assert logged == e.tolist()
        np.testing.assert_allclose(logged_dot, e_dot, atol=1e-12)


def test_analysis_rotation_is_the_plants():
    from rovpilot.analysis.metrics import body_to_ned

    rng = np.random.default_rng(4)
    eta = rng.uniform(-1.2, 1.2, size=(50, 6))
    v = rng.normal(size=(50, 3))
    got = body_to_ned(eta, v)
    for k in range(50):
        np.testing.assert_allclose(got[k], gnc.Rzyx(*eta[k, 3:]) @ v[k], atol=1e-14)


# --- gravity -------------------------------------------------------------------------------
def test_one_gravity_for_plant_sensors_and_navigator():
    from rovpilot.estimation.navigator import EstimatorConfig
    from rovpilot.sim.sensor_suite import SensorSuite
    from rovpilot.world import cabin

    params = load_preset("paper-rov")
    assert params.gravity == GRAVITY
    assert EstimatorConfig().gravity == GRAVITY
    suite = SensorSuite(cabin(), np.array([5.0, 5.0, 2.0, 0.0, 0.0, 0.0]))
    assert suite.navigator.config.gravity == suite.gravity == GRAVITY
    assert STANDARD_GRAVITY == 9.80665 and GRAVITY != STANDARD_GRAVITY


@pytest.mark.parametrize("attitude", [(0.0, 0.0, 0.0), (0.3, -0.2, 2.0)])
def test_navigator_sees_no_acceleration_at_rest(attitude):
    """IMU (specific force under the plant's gravity) and navigator (adds it back) agree:
    a vehicle at rest estimates zero NED acceleration, in firmware_sim and in process."""
    from rovpilot.estimation.navigator import Navigator
    from rovpilot.sensors import specific_force_body

    eta = np.array([1.0, 1.0, 1.0, *attitude])
    nav = Navigator()
    nav.update_attitude(0.0, eta[3:], np.zeros(3))
    f = specific_force_body(eta, np.zeros(6), np.zeros(6), load_preset("paper-rov").gravity)
    nav.update_imu(0.0, f)
    np.testing.assert_allclose(nav._accel_ned, 0.0, atol=1e-12)


# --- no second copy ------------------------------------------------------------------------
COPY_PATTERNS = {
    "angle wrap": re.compile(r"%\s*\(\s*2(\.0)?\s*\*\s*(math|np)\.pi\s*\)|remainder\("),
    "rotation matrix": re.compile(r"cpsi \* cth|cp \* ct \* u"),
    "gravity literal": re.compile(r"9\.81\b|9\.80665"),
}
#: The one home of each formula, and files owned by other work (see the report of issue 9).
ALLOWED = {"rovpilot/physics/", "rovpilot/mission/build.py"}


def test_no_copied_physics_outside_rovpilot_physics():
    found = []
    for base in ("rovpilot", "firmware_sim"):
        for path in sorted((ROOT / base).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if any(rel.startswith(a) for a in ALLOWED):
                continue
            for i, line in enumerate(path.read_text().splitlines(), 1):
                for name, pattern in COPY_PATTERNS.items():
                    if pattern.search(line):
                        found.append(f"{rel}:{i}: {name}: {line.strip()}")
    assert not found, "\n".join(found)
