"""Properties of the model terms that must hold for any state (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from rovpilot.vehicle import VehicleModel, gnc, load_preset

PRESETS = ["paper-rov", "bluerov2-heavy"]
velocities = arrays(np.float64, 6, elements=st.floats(-3.0, 3.0, allow_nan=False))
poses = st.tuples(
    st.floats(-50, 50), st.floats(-50, 50), st.floats(0, 20),
    st.floats(-np.pi, np.pi), st.floats(-1.3, 1.3), st.floats(-np.pi, np.pi),
).map(np.array)


@pytest.fixture(scope="module", params=PRESETS)
def model(request: pytest.FixtureRequest) -> VehicleModel:
    return VehicleModel(load_preset(request.param))


def test_mass_matrix_spd(model: VehicleModel) -> None:
    M = model.mass_matrix()
    assert np.allclose(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0.0


@given(nu=velocities)
def test_coriolis_does_no_work(model: VehicleModel, nu: np.ndarray) -> None:
    C = model.coriolis(nu)
    assert np.allclose(C, -C.T)
    assert abs(nu @ C @ nu) <= 1e-9 * (1.0 + float(nu @ model.M @ nu))


@given(nu=velocities)
def test_damping_dissipates(model: VehicleModel, nu: np.ndarray) -> None:
    assert nu @ model.damping(nu) @ nu >= 0.0


@given(eta=poses, nu=velocities)
def test_J_inverse(eta: np.ndarray, nu: np.ndarray) -> None:
    assert np.allclose(gnc.J_inv(eta) @ gnc.J(eta), np.eye(6), atol=1e-9)


@given(eta=poses, nu=velocities)
def test_J_dot_matches_finite_difference(eta: np.ndarray, nu: np.ndarray) -> None:
    h = 1e-6
    eta_dot = gnc.J(eta) @ nu
    fd = (gnc.J(eta + h * eta_dot) - gnc.J(eta - h * eta_dot)) / (2 * h)
    assert np.allclose(gnc.J_dot(eta, nu), fd, atol=1e-5)


@given(eta=poses, nu=velocities)
def test_Tzyx_matches_rotation_kinematics(eta: np.ndarray, nu: np.ndarray) -> None:
    """d/dt R(Theta) = R S(omega) when Theta_dot = T(Theta) omega (finite differences)."""
    phi, theta, psi = eta[3:]
    omega = nu[3:]
    theta_dot = gnc.Tzyx(phi, theta) @ omega
    h = 1e-6
    Rp = gnc.Rzyx(*(eta[3:] + h * theta_dot))
    Rm = gnc.Rzyx(*(eta[3:] - h * theta_dot))
    R = gnc.Rzyx(phi, theta, psi)
    assert np.allclose((Rp - Rm) / (2 * h), R @ gnc.Smtrx(omega), atol=1e-6)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)


@given(a=st.floats(-100, 100))
def test_ssa_range(a: float) -> None:
    w = gnc.ssa(a)
    assert -np.pi < w <= np.pi
    assert np.isclose(np.cos(w), np.cos(a), atol=1e-9) and np.isclose(np.sin(w), np.sin(a),
                                                                        atol=1e-9)


def test_restoring_is_net_buoyancy_upright() -> None:
    m = VehicleModel(load_preset("paper-rov"))
    g = m.restoring(np.zeros(6))
    assert g[2] == pytest.approx(358.18 - 350.49)  # moves the vehicle up (negative z)
    assert np.allclose(g[[0, 1, 3, 4, 5]], 0.0)
    # CB above CG: a roll angle produces a restoring (opposing) moment
    assert m.restoring([0, 0, 0, 0.2, 0, 0])[3] > 0.0
    assert m.restoring([0, 0, 0, 0, 0.2, 0])[4] > 0.0


def test_Tzyx_refuses_singularity() -> None:
    with pytest.raises(ValueError, match="singular"):
        gnc.Tzyx(0.0, np.pi / 2)
