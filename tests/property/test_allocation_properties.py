"""Properties of the allocator over random demands (hypothesis): limits never exceeded,
flags right, demand direction kept, feasible demands met exactly, scale maximal."""

from __future__ import annotations

import functools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from rovpilot.vehicle import load_preset
from rovpilot.vehicle.allocation import Allocator

PRESETS = ("paper-rov", "bluerov2-heavy")


@functools.cache
def allocator(name: str, voltage: float = 16.0) -> Allocator:
    return Allocator.from_params(load_preset(name), voltage=voltage)


@functools.cache
def authority(name: str) -> np.ndarray:
    """Pure-axis authority a_i (the weaker of +e_i and -e_i), N or N m."""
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
    np.testing.assert_allclose(res.tau_achieved, res.scale * tau, atol=1e-8)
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
