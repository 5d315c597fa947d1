"""Properties of the allocator over random demands (hypothesis): limits never exceeded,
flags right, demand direction kept, feasible demands met exactly, scale maximal; and of the
prioritised (attitude first) allocation: the unconstrained solution within the limits, the
moments whole when they fit alone, each force axis scaled on its own and no more than it
has to be (scipy's linprog as the oracle)."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from rovpilot.vehicle import load_preset
from rovpilot.vehicle.allocation import Allocator
from rovpilot.vehicle.loader import load_vehicle

PRESETS = ("paper-rov", "bluerov2-heavy")
#: the prioritised allocation also on the preset identified against ArduSub's SITL (its
#: horizontal units level with the origin: surge and sway make no roll or pitch there)
FITTED = str(Path(__file__).resolve().parents[1] / "data" / "sitl" / "ardusub-fitted.toml")
VEHICLES = (*PRESETS, FITTED)


@functools.cache
def allocator(name: str, voltage: float = 16.0, attitude_first: bool = False) -> Allocator:
    params = load_preset(name) if name in PRESETS else load_vehicle(name)
    return Allocator.from_params(params, voltage=voltage, attitude_first=attitude_first)


@functools.cache
def authority(name: str) -> np.ndarray:
    """Pure-axis authority a_i (the weaker of +e_i and -e_i), N or N m (the same with
    either allocation: a pure axis has no other axis to give way to)."""
    alloc = allocator(name)
    return np.array([min(alloc.allocate(s * 1e4 * e).scale * 1e4 for s in (1.0, -1.0))
                     for e in np.eye(6)])


def largest_scale(alloc: Allocator, tau: np.ndarray) -> float:
    cost = np.zeros(alloc.n + 1)
    cost[-1] = -1.0
    bounds = [(-r, f) for f, r in zip(alloc.f_max_fwd, alloc.f_max_rev, strict=True)]
    res = linprog(cost, A_eq=np.hstack([alloc.B, -tau[:, None]]), b_eq=np.zeros(6),
                  bounds=[*bounds, (0.0, 1.0)], method="highs")
    return float(res.x[-1])


unit_vectors = st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6).map(np.array)
magnitudes = st.floats(1e-3, 6.0)


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(PRESETS), u=unit_vectors, k=magnitudes)
def test_limits_flags_and_direction(name: str, u: np.ndarray, k: float) -> None:
    alloc = allocator(name)
    tau = k * u * authority(name)
    res = alloc.allocate(tau)
    # never beyond the (asymmetric) limits
    assert np.all(res.thrust <= alloc.f_max_fwd)
    assert np.all(res.thrust >= -alloc.f_max_rev)
    # flags are exactly the thrusters at a limit
    tol = 1e-6 * alloc.f_max_fwd.max()
    at_limit = (res.thrust >= alloc.f_max_fwd - tol) | (res.thrust <= -alloc.f_max_rev + tol)
    np.testing.assert_array_equal(res.saturated, at_limit)
    # achieved = B f = scale * tau: same direction, same sense, never amplified
    np.testing.assert_allclose(res.tau_achieved, alloc.B @ res.thrust, atol=1e-9)
    # (to round-off at the limits' tolerance, 1e-9 of full thrust per thruster)
    np.testing.assert_allclose(res.tau_achieved, res.scale * tau, atol=1e-6)
    if np.any(tau != 0.0):
        assert 0.0 < res.scale <= 1.0
    if res.scale < 1.0:
        assert res.saturated.any()


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(PRESETS), u=unit_vectors, k=st.floats(0.0, 1.0))
def test_feasible_box_met_exactly(name: str, u: np.ndarray, k: float) -> None:
    """sum |tau_i| / a_i <= 1 lies in the convex hull of the pure-axis limits: feasible."""
    alloc = allocator(name)
    weights = np.abs(u)
    total = weights.sum()
    tau = k * u * authority(name) / total if total > 0.0 else np.zeros(6)
    res = alloc.allocate(tau)
    assert res.scale == 1.0
    np.testing.assert_allclose(alloc.B @ res.thrust, tau, atol=1e-8)


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(PRESETS), u=unit_vectors, k=st.floats(0.3, 6.0),
       voltage=st.floats(10.0, 20.0))
def test_scale_is_the_largest_feasible(name: str, u: np.ndarray, k: float,
                                       voltage: float) -> None:
    alloc = allocator(name, round(voltage, 1))
    tau = k * u * authority(name)
    res = alloc.allocate(tau)
    assert abs(res.scale - largest_scale(alloc, tau)) <= 1e-7
    assert np.all(res.thrust <= alloc.f_max_fwd) and np.all(res.thrust >= -alloc.f_max_rev)


# --- prioritised: attitude first, each force axis on its own -------------------------------

def fit_fraction(alloc: Allocator, fixed: np.ndarray, free: np.ndarray) -> float:
    """max k in [0, 1] with B f = fixed + k free for some f within the limits (linprog)."""
    cost = np.zeros(alloc.n + 1)
    cost[-1] = -1.0
    bounds = [(-r, f) for f, r in zip(alloc.f_max_fwd, alloc.f_max_rev, strict=True)]
    res = linprog(cost, A_eq=np.hstack([alloc.B, -free[:, None]]), b_eq=fixed,
                  bounds=[*bounds, (0.0, 1.0)], method="highs",
                  options={"primal_feasibility_tolerance": 1e-10})  # default 1e-7 N
    assert res.status == 0, res.message  # k = 0 fits in every call below
    return float(res.x[-1])


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(VEHICLES), u=unit_vectors, k=st.floats(0.0, 1.0))
def test_prioritised_within_limits_is_the_unconstrained_solution(name: str, u: np.ndarray,
                                                                 k: float) -> None:
    first, plain = allocator(name, attitude_first=True), allocator(name)
    weights = np.abs(u)
    total = weights.sum()
    tau = k * u * authority(name) / total if total > 0.0 else np.zeros(6)
    res = first.allocate(tau)
    assert res.scale == 1.0
    np.testing.assert_array_equal(res.thrust, plain.allocate(tau).thrust)
    np.testing.assert_allclose(res.tau_achieved, tau, atol=1e-8)


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(VEHICLES), u=unit_vectors, k=st.floats(0.5, 6.0),
       moment_share=st.floats(0.0, 1.5))
def test_prioritised_beyond_limits(name: str, u: np.ndarray, k: float,
                                   moment_share: float) -> None:
    first = allocator(name, attitude_first=True)
    tau = k * u * authority(name)
    tau[3:] *= moment_share  # from moments well inside their authority to beyond it
    res = first.allocate(tau)
    assert np.all(res.thrust <= first.f_max_fwd) and np.all(res.thrust >= -first.f_max_rev)
    tol = 1e-6 * first.f_max_fwd.max()
    at_limit = (res.thrust >= first.f_max_fwd - tol) | (res.thrust <= -first.f_max_rev + tol)
    np.testing.assert_array_equal(res.saturated, at_limit)
    np.testing.assert_allclose(res.tau_achieved, first.B @ res.thrust, atol=1e-6)
    moments = np.concatenate([np.zeros(3), tau[3:]])
    forces = np.concatenate([tau[:3], np.zeros(3)])
    if fit_fraction(first, np.zeros(6), tau) >= 1.0 - 1e-9:  # it fits after all
        np.testing.assert_allclose(res.tau_achieved, tau, atol=1e-6)
        return
    if fit_fraction(first, np.zeros(6), moments) < 1.0 - 1e-9:
        # the moments alone do not fit: they are scaled as far as they go, no force
        np.testing.assert_allclose(res.tau_achieved[:3], 0.0, atol=1e-6)
        np.testing.assert_allclose(res.tau_achieved[3:], res.scale * tau[3:], atol=1e-6)
        assert abs(res.scale - fit_fraction(first, np.zeros(6), moments)) <= 1e-7
        return
    # the moments whole; each force axis i at k_i tau_i with k_i in [0, 1] (its own sign)
    np.testing.assert_allclose(res.tau_achieved[3:], tau[3:], atol=1e-6)
    # each force between zero and its demand (N; round-off allowed) ...
    got = res.tau_achieved[:3]
    assert np.all(got >= np.minimum(tau[:3], 0.0) - 1e-6), (got, tau)
    assert np.all(got <= np.maximum(tau[:3], 0.0) + 1e-6), (got, tau)
    # ... as a fraction k_i of it where the fraction means something
    real = np.abs(tau[:3]) > 1e-3
    ki = np.ones(3)
    ki[real] = got[real] / tau[:3][real]
    if real.any() and (real | (tau[:3] == 0.0)).all():
        assert res.scale == pytest.approx(ki[real].min(), abs=1e-6)
    # every axis at least the common share of what it could have alone with the moments
    # (c_i): no axis is held back for the sake of another that cannot have its demand ...
    alone = np.zeros(6)
    for i in range(3):
        axis = np.zeros(6)
        axis[i] = tau[i]
        alone[i] = fit_fraction(first, moments, axis) if real[i] else 0.0
    share = fit_fraction(first, moments, alone * forces)
    some = real & (alone[:3] > 1e-6)
    assert np.all(ki[some] >= share * alone[:3][some] - 1e-6), (ki, share, alone[:3])
    # ... and no axis scaled more than it has to be: with the moments and the other force
    # axes as they are, no more of axis i fits
    for i in range(3):
        if real[i] and ki[i] < 1.0 - 1e-6:
            others = res.tau_achieved.copy()
            others[i] = 0.0
            axis = np.zeros(6)
            axis[i] = tau[i]
            assert fit_fraction(first, others, axis) <= ki[i] + 1e-5, (i, ki)
