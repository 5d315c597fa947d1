"""Thrust allocation: pseudo-inverse, null-space saturation handling, direction-keeping
scaling, flags, bad inputs; attitude first (the moments whole, each force axis on its
own). Oracles: scipy's linprog (largest feasible scale) and SLSQP
(least-effort allocation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog, minimize

from rovpilot.vehicle import VehicleModel, load_preset, t200
from rovpilot.vehicle.allocation import AllocationResult, Allocator
from rovpilot.vehicle.loader import load_vehicle


@pytest.fixture(scope="module", params=["paper-rov", "bluerov2-heavy"])
def allocator(request) -> Allocator:
    return Allocator.from_params(load_preset(request.param))


@pytest.fixture(scope="module")
def paper() -> Allocator:
    return Allocator.from_params(load_preset("paper-rov"))


def largest_scale(alloc: Allocator, tau: np.ndarray) -> float:
    """max s in [0, 1] with B f = s tau, -f_rev <= f <= f_fwd (linprog oracle)."""
    n = alloc.n
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    bounds = [(-r, f) for f, r in zip(alloc.f_max_fwd, alloc.f_max_rev, strict=True)]
    res = linprog(cost, A_eq=np.hstack([alloc.B, -tau[:, None]]), b_eq=np.zeros(6),
                  bounds=[*bounds, (0.0, 1.0)], method="highs")
    assert res.status == 0
    return float(res.x[-1])


def check_limits(alloc: Allocator, res: AllocationResult) -> None:
    assert np.all(res.thrust <= alloc.f_max_fwd)
    assert np.all(res.thrust >= -alloc.f_max_rev)
    tol = 1e-6 * alloc.f_max_fwd.max()
    at_limit = (res.thrust >= alloc.f_max_fwd - tol) | (res.thrust <= -alloc.f_max_rev + tol)
    np.testing.assert_array_equal(res.saturated, at_limit)


def test_pseudo_inverse_and_null_space(allocator: Allocator) -> None:
    np.testing.assert_allclose(allocator.B @ allocator.pinv, np.eye(6), atol=1e-12)
    N = allocator.null_space
    assert N.shape == (8, 2)
    np.testing.assert_allclose(allocator.B @ N, 0.0, atol=1e-12)
    np.testing.assert_allclose(N.T @ N, np.eye(2), atol=1e-12)


def test_limits_from_t200(paper: Allocator) -> None:
    fwd, rev = t200.thrust_limits(16.0)
    assert np.all(paper.f_max_fwd == fwd) and np.all(paper.f_max_rev == rev)
    low = Allocator.from_params(load_preset("paper-rov"), voltage=12.0)
    assert low.f_max_fwd[0] == pytest.approx(t200.thrust_limits(12.0)[0])


def test_accepts_a_vehicle_model() -> None:
    params = load_preset("paper-rov")
    model = VehicleModel(params)
    alloc = Allocator(model, 51.0, 40.0)
    np.testing.assert_allclose(alloc.B, model.B)


def test_small_demand_is_exact(allocator: Allocator) -> None:
    tau = np.array([20.0, -10.0, 5.0, 0.5, -1.0, 2.0])
    res = allocator.allocate(tau)
    assert res.scale == 1.0
    assert not res.saturated.any()
    np.testing.assert_allclose(allocator.B @ res.thrust, tau, atol=1e-9)
    np.testing.assert_allclose(res.thrust, allocator.pinv @ tau)
    np.testing.assert_array_equal(res.tau_achieved, tau)


def test_zero_demand(allocator: Allocator) -> None:
    res = allocator.allocate(np.zeros(6))
    assert res.scale == 1.0 and np.all(res.thrust == 0.0) and not res.saturated.any()


def test_random_feasible_box_is_exact(allocator: Allocator) -> None:
    """tau with sum |tau_i| / a_i <= 1 (a_i the pure-axis authority both ways) is feasible."""
    authority = np.array([min(largest_scale(allocator, s * 1e4 * e) * 1e4 for s in (1.0, -1.0))
                          for e in np.eye(6)])
    rng = np.random.default_rng(7)
    for _ in range(200):
        tau = rng.uniform(-1.0, 1.0, 6) * authority / 6.0
        res = allocator.allocate(tau)
        assert res.scale == 1.0
        np.testing.assert_allclose(allocator.B @ res.thrust, tau, atol=1e-8)
        check_limits(allocator, res)


def test_pure_axis_authority_paper_rov(paper: Allocator) -> None:
    """Spec (pseudo-inverse, 16 V): X 206 N, Y 103 N, Z 103 N, K 12 N m, M 32 N m; the null
    space adds yaw authority beyond the pseudo-inverse's 38 N m."""
    big = 1e4
    got = [paper.allocate(big * e).scale * big for e in np.eye(6)]
    assert got[0] == pytest.approx(205.7, abs=0.5)
    assert got[1] == pytest.approx(102.9, abs=0.5)
    assert got[2] == pytest.approx(102.9, abs=0.5)
    assert got[3] == pytest.approx(12.0, abs=0.1)
    assert got[4] == pytest.approx(31.9, abs=0.1)
    assert got[5] >= 38.0


def test_asymmetric_limits(paper: Allocator) -> None:
    fwd = paper.allocate(np.array([1e3, 0, 0, 0, 0, 0]))
    rev = paper.allocate(np.array([-1e3, 0, 0, 0, 0, 0]))
    fmax, rmax = t200.thrust_limits(16.0)
    np.testing.assert_allclose(fwd.thrust[:4], fmax)
    np.testing.assert_allclose(rev.thrust[:4], -rmax)
    assert rev.scale * 1e3 == pytest.approx(4.0 * rmax)
    assert fwd.saturated[:4].all() and rev.saturated[:4].all()
    assert not fwd.saturated[4:].any()
    roll = paper.allocate(np.array([0, 0, 0, 100.0, 0, 0]))  # T5 forward, T6 reverse
    assert roll.thrust[4] == pytest.approx(rmax) and roll.thrust[5] == pytest.approx(-rmax)
    assert not roll.saturated[4] and roll.saturated[5]


def test_null_space_keeps_tau_when_it_can(paper: Allocator) -> None:
    tau = np.array([150.0, 20.0, 10.0, 1.0, 2.0, 30.0])
    f0 = paper.pinv @ tau
    assert f0.max() > paper.f_max_fwd[0]  # the plain pseudo-inverse would saturate
    res = paper.allocate(tau)
    assert res.scale == 1.0
    np.testing.assert_allclose(paper.B @ res.thrust, tau, atol=1e-9)
    np.testing.assert_allclose(res.tau_achieved, paper.B @ res.thrust, atol=1e-12)
    check_limits(paper, res)
    assert res.saturated.any()
    # least effort: SLSQP on the same problem finds no smaller sum of squares
    bounds = list(zip(-paper.f_max_rev, paper.f_max_fwd, strict=True))
    qp = minimize(lambda f: f @ f, f0.clip(-39.0, 51.0), jac=lambda f: 2 * f, bounds=bounds,
                  constraints=[{"type": "eq", "fun": lambda f: paper.B @ f - tau,
                                "jac": lambda f: paper.B}], method="SLSQP",
                  options={"ftol": 1e-12, "maxiter": 500})
    assert qp.success
    assert res.thrust @ res.thrust <= qp.fun + 1e-6


def test_infeasible_demand_is_scaled_along_itself(allocator: Allocator) -> None:
    rng = np.random.default_rng(3)
    for _ in range(40):
        tau = rng.normal(size=6) * np.array([400.0, 300.0, 300.0, 40.0, 60.0, 80.0])
        res = allocator.allocate(tau)
        s_lp = largest_scale(allocator, tau)
        assert res.scale == pytest.approx(s_lp, abs=1e-9)
        if s_lp < 1.0:
            assert 0.0 < res.scale < 1.0
            assert res.saturated.any()
        np.testing.assert_allclose(res.tau_achieved, res.scale * tau, atol=1e-8)
        np.testing.assert_allclose(allocator.B @ res.thrust, res.tau_achieved, atol=1e-9)
        check_limits(allocator, res)


def test_six_thrusters_square_b() -> None:
    """n = 6: no null space, the scaling alone must still be exact and feasible."""
    rng = np.random.default_rng(11)
    B = rng.normal(size=(6, 6)) + 3.0 * np.eye(6)
    alloc = Allocator(B, 50.0, 40.0)
    assert alloc.null_space.shape == (6, 0)
    for _ in range(30):
        tau = rng.normal(size=6) * 300.0
        res = alloc.allocate(tau)
        assert res.scale == pytest.approx(largest_scale(alloc, tau), abs=1e-9)
        np.testing.assert_allclose(res.tau_achieved, res.scale * tau, atol=1e-8)
        check_limits(alloc, res)


def test_weights_shift_effort() -> None:
    params = load_preset("bluerov2-heavy")
    plain = Allocator.from_params(params)
    weights = np.array([10.0, 1, 1, 1, 1, 1, 1, 1])
    heavy = Allocator.from_params(params, weights=weights)
    tau = np.array([30.0, 10.0, 0.0, 0.0, 0.0, 2.0])
    a, b = plain.allocate(tau), heavy.allocate(tau)
    np.testing.assert_allclose(heavy.B @ b.thrust, tau, atol=1e-9)
    assert abs(b.thrust[0]) < abs(a.thrust[0])
    assert weights @ b.thrust**2 < weights @ a.thrust**2  # least weighted effort
    np.testing.assert_allclose(heavy.null_space.T @ np.diag(weights) @ heavy.null_space,
                               np.eye(2), atol=1e-12)


def test_results_do_not_alias(paper: Allocator) -> None:
    first = paper.allocate(np.array([10.0, 0, 0, 0, 0, 0]))
    kept = first.thrust.copy()
    paper.allocate(np.array([-10.0, 5, 0, 0, 0, 0]))
    np.testing.assert_array_equal(first.thrust, kept)


@pytest.mark.parametrize(("tau", "match"), [
    ([np.nan, 0, 0, 0, 0, 0], "tau must be finite"),
    ([np.inf, 0, 0, 0, 0, 0], "tau must be finite"),
    ([1.0, 2.0, 3.0], r"tau must have shape \(6,\)"),
    (np.zeros((6, 1)), r"tau must have shape \(6,\)"),
])
def test_bad_tau(paper: Allocator, tau, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        paper.allocate(tau)


def test_bad_construction() -> None:
    B = VehicleModel(load_preset("paper-rov")).B
    with pytest.raises(ValueError, match=r"B must be 6 x n"):
        Allocator(B[:5], 50.0, 40.0)
    with pytest.raises(ValueError, match=r"rank\(B\) = 5"):
        Allocator(np.hstack([B[:, :1]] * 2 + [B[:, 2:]]) * np.r_[1, 1, 1, 1, 1, 0][:, None],
                  50.0, 40.0)
    with pytest.raises(ValueError, match="f_max_rev must be finite and > 0"):
        Allocator(B, 50.0, -1.0)
    with pytest.raises(ValueError, match="f_max_fwd must be a number or 8 numbers"):
        Allocator(B, [50.0] * 7, 40.0)
    with pytest.raises(ValueError, match="weights must be 8 finite positive"):
        Allocator(B, 50.0, 40.0, weights=[1.0] * 7)
    with pytest.raises(ValueError, match="B must be finite"):
        Allocator(np.full((6, 8), np.nan), 50.0, 40.0)


# --- attitude first -----------------------------------------------------------------------------

FITTED = str(Path(__file__).resolve().parents[1] / "data" / "sitl" / "ardusub-fitted.toml")


@pytest.mark.parametrize("name", ["paper-rov", "bluerov2-heavy", FITTED])
def test_attitude_first_keeps_the_moments_and_scales_each_force_axis(name: str) -> None:
    params = load_preset(name) if name != FITTED else load_vehicle(name)
    first = Allocator.from_params(params, attitude_first=True)
    plain = Allocator.from_params(params)
    tau = np.array([400.0, -150.0, 120.0, 2.0, -3.0, 4.0])  # far beyond the thrusters
    res = first.allocate(tau)
    check_limits(first, res)
    assert 0.0 < res.scale < 1.0
    np.testing.assert_allclose(res.tau_achieved[3:], tau[3:], atol=1e-6)  # moments whole
    k = res.tau_achieved[:3] / tau[:3]  # each force axis by its own fraction, sign kept
    assert np.all(k > 0.0) and np.all(k <= 1.0 + 1e-9)
    assert res.scale == pytest.approx(k.min())
    assert res.saturated.any()
    # no axis can have more with the others as they are (oracle: linprog)
    for i in range(3):
        if k[i] < 1.0 - 1e-6:
            more = res.tau_achieved.copy()
            more[i] += 1e-4 * tau[i]
            assert largest_scale(first, more) < 1.0
    # the plain allocator scales the whole demand, moments too
    old = plain.allocate(tau)
    assert np.abs(old.tau_achieved[3:]).max() < np.abs(tau[3:]).max() * 0.999
    # inside the limits both agree exactly
    small = np.array([5.0, -2.0, 3.0, 0.1, -0.2, 0.3])
    np.testing.assert_allclose(first.allocate(small).thrust, plain.allocate(small).thrust)


def test_attitude_first_heave_beyond_the_vertical_thrusters_leaves_surge_whole() -> None:
    """Issue 19's case on the preset identified against ArduSub's SITL: a heave demand
    beyond the four vertical units (depth noise through a stiff depth loop) with a
    cruising surge and sway: surge and sway are met, heave takes what is left; scaled as
    one vector (the plain allocator) surge lost half."""
    params = load_vehicle(FITTED)
    first = Allocator.from_params(params, attitude_first=True)
    plain = Allocator.from_params(params)
    tau = np.array([40.0, 10.0, -300.0, 1.0, -1.5, 2.0])
    res = first.allocate(tau)
    check_limits(first, res)
    np.testing.assert_allclose(res.tau_achieved[[0, 1, 3, 4, 5]], tau[[0, 1, 3, 4, 5]],
                               rtol=1e-3)
    heave = res.tau_achieved[2] / tau[2]
    assert 0.3 < heave < 0.7 and res.scale == pytest.approx(heave, rel=1e-3)
    old = plain.allocate(tau)
    assert old.tau_achieved[0] < 0.6 * tau[0]  # surge went with heave


def test_attitude_first_with_moments_beyond_the_thrusters() -> None:
    first = Allocator.from_params(load_preset("paper-rov"), attitude_first=True)
    tau = np.array([50.0, 0.0, 0.0, 0.0, 0.0, 500.0])  # the yaw moment alone cannot fit
    res = first.allocate(tau)
    assert 0.0 < res.scale < 1.0
    np.testing.assert_allclose(res.tau_achieved[:3], 0.0, atol=1e-6)  # no force left
    np.testing.assert_allclose(res.tau_achieved[3:], res.scale * tau[3:], atol=1e-6)


def test_the_flight_stack_allocates_attitude_first() -> None:
    """The default of every flight (daemon, sim, replay): prioritised, also after the
    supply voltage moved enough to rebuild the allocator's limits."""
    from rovpilot.pilot.stack import build_stack

    stack = build_stack(load_preset("bluerov2-heavy"), vehicle_gains=False)
    assert stack.allocator is not None and stack.allocator.attitude_first
    supply = stack.supply()
    supply.voltage = 12.0
    assert supply.reallocations == 1 and supply.allocator.attitude_first
    plain = build_stack(load_preset("bluerov2-heavy"), vehicle_gains=False,
                        attitude_first=False)
    assert not plain.allocator.attitude_first and not plain.supply(12.0).allocator.attitude_first
