"""The compiled model terms and kinematics agree with VehicleModel / gnc."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rovpilot.control import terms
from rovpilot.vehicle import gnc
from rovpilot.vehicle.loader import load_preset
from rovpilot.vehicle.model import VehicleModel


@pytest.fixture(scope="module")
def model() -> VehicleModel:
    return VehicleModel(load_preset("paper-rov"))


angles = st.floats(-3.0, 3.0)
pitch = st.floats(-1.3, 1.3)
vel = st.floats(-2.0, 2.0)


@settings(max_examples=60, deadline=None)
@given(phi=angles, theta=pitch, psi=angles, nu=st.lists(vel, min_size=6, max_size=6))
def test_kinematics_match_gnc(phi: float, theta: float, psi: float, nu: list[float]) -> None:
    eta = np.array([1.0, 2.0, 3.0, phi, theta, psi])
    n = np.array(nu)
    J, Jinv, Jdot = np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6))
    terms.kinematics(eta, n, J, Jinv, Jdot)
    np.testing.assert_allclose(J, gnc.J(eta), atol=1e-12)
    np.testing.assert_allclose(Jinv, gnc.J_inv(eta), atol=1e-10)
    np.testing.assert_allclose(Jdot, gnc.J_dot(eta, n), atol=1e-10)


@settings(max_examples=60, deadline=None)
@given(phi=angles, theta=pitch, nu=st.lists(vel, min_size=6, max_size=6),
       x=st.lists(vel, min_size=6, max_size=6))
def test_model_terms_match_vehicle_model(phi: float, theta: float, nu: list[float],
                                         x: list[float]) -> None:
    m = VehicleModel(load_preset("paper-rov"))
    P = terms.pack_model(m)
    n, xv = np.array(nu), np.array(x)
    out = np.empty(6)
    terms.coriolis_times(P, 0, n, xv, out)
    np.testing.assert_allclose(out, m.coriolis(n) @ xv, atol=1e-10)
    eta = np.array([0.0, 0.0, 0.0, phi, theta, 0.3])
    terms.restoring(P, eta, out)
    np.testing.assert_allclose(out, m.restoring(eta), atol=1e-10)


def test_reference_velocity_tau_is_the_textbook_formula(model: VehicleModel) -> None:
    rng = np.random.default_rng(3)
    P = terms.pack_model(model)
    for _ in range(20):
        eta = np.concatenate([rng.normal(size=3), rng.uniform(-0.8, 0.8, size=3)])
        nu, eta_r_dot, a_r, ned = (rng.normal(size=6) for _ in range(4))
        J, Jinv, Jdot = np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6))
        terms.kinematics(eta, nu, J, Jinv, Jdot)
        tau = np.empty(6)
        terms.reference_velocity_tau(P, eta, nu, eta_r_dot, a_r, ned, J, Jinv, Jdot, tau)
        v_r = gnc.J_inv(eta) @ eta_r_dot
        v_r_dot = gnc.J_inv(eta) @ (a_r - gnc.J_dot(eta, nu) @ v_r)
        want = (model.M @ v_r_dot + model.coriolis(nu) @ v_r + model.damping(nu) @ v_r
                + model.restoring(eta) + gnc.J(eta).T @ ned)
        np.testing.assert_allclose(tau, want, rtol=1e-10, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(a=st.floats(-50.0, 50.0))
def test_wrap_angle_matches_ssa(a: float) -> None:
    w = terms.wrap_angle(a)
    assert -np.pi < w <= np.pi + 1e-12
    assert w == pytest.approx(gnc.ssa(a), abs=1e-12)


def test_tracking_error_wraps_angles_only() -> None:
    e = np.empty(6)
    eta = np.array([0.0, 0.0, 0.0, 0.0, 0.0, np.radians(179.0)])
    eta_d = np.array([7.0, 0.0, 0.0, 0.0, 0.0, np.radians(-179.0)])
    terms.tracking_error(eta, eta_d, e)
    assert e[0] == 7.0
    assert e[5] == pytest.approx(np.radians(2.0))
