"""Sliding-mode pieces: sat, sig and the bounded adaptation law."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rovpilot.control.sliding import BoundedAdaptation, as_dof_vector, projected_rate, sat, sig


def test_sat_and_sig() -> None:
    assert sat(0.3) == 0.3
    assert sat(5.0) == 1.0
    assert sat(-5.0) == -1.0
    assert sig(-8.0, 1.0 / 3.0) == pytest.approx(-2.0)
    assert sig(4.0, 1.5) == pytest.approx(8.0)
    assert sig(0.0, 0.5) == 0.0


def test_dead_zone_leakage_freeze_and_projection() -> None:
    law = BoundedAdaptation(gain=2.0, leak=0.5, nominal=1.0, lower=1.0, upper=3.0,
                            dead_zone=0.1)
    # inside the dead-zone only the leakage acts
    assert law.rate(2.0, drive=4.0, signal=0.05) == pytest.approx(-0.5)
    # outside it the drive acts
    assert law.rate(2.0, drive=4.0, signal=0.5) == pytest.approx(8.0 - 0.5)
    # frozen while saturated
    assert law.rate(2.0, drive=4.0, signal=0.5, frozen=True) == 0.0
    # projection at the upper bound
    assert law.rate(3.0, drive=4.0, signal=0.5) == 0.0
    assert law.step(2.9, drive=100.0, signal=1.0, dt=1.0) == 3.0
    # leakage back towards the nominal value, never below the lower bound
    assert law.step(1.01, drive=0.0, signal=0.0, dt=10.0) == 1.0


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-5.0, 5.0), drive=st.floats(-1e6, 1e6), signal=st.floats(-10.0, 10.0),
       dt=st.floats(0.0, 10.0))
def test_bounded_state_never_leaves_its_bounds(x: float, drive: float, signal: float,
                                               dt: float) -> None:
    law = BoundedAdaptation(gain=10.0, leak=0.1, nominal=0.0, lower=-2.0, upper=2.0)
    y = law.step(min(max(x, -2.0), 2.0), drive, signal, dt)
    assert -2.0 <= y <= 2.0


def test_rate_is_zero_when_pushing_past_lower_bound() -> None:
    assert projected_rate(-1.0, -5.0, 1.0, 0.0, 1.0, 0.0, 0.0, -1.0, 1.0, False) == 0.0


@pytest.mark.parametrize("kwargs", [
    {"gain": -1.0, "leak": 0.0, "nominal": 0.0, "lower": 0.0, "upper": 1.0},
    {"gain": 1.0, "leak": 0.0, "nominal": 2.0, "lower": 0.0, "upper": 1.0},
    {"gain": float("nan"), "leak": 0.0, "nominal": 0.0, "lower": 0.0, "upper": 1.0},
])
def test_bad_adaptation_parameters_are_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        BoundedAdaptation(**kwargs)


def test_as_dof_vector() -> None:
    assert list(as_dof_vector(2.0, "k")) == [2.0] * 6
    with pytest.raises(ValueError, match="'k'"):
        as_dof_vector([1.0, 2.0], "k")
