"""Steady-speed feasibility limits (thrust and supply current) of the presets."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rovpilot.vehicle import VehicleModel, load_preset, t200
from rovpilot.vehicle.allocation import Allocator
from rovpilot.vehicle.performance import SpeedLimit, max_steady_speed, speed_table


def with_limit(name: str, amps: float):
    params = load_preset(name)
    return dataclasses.replace(
        params, thrusters=dataclasses.replace(params.thrusters, supply_current_limit=amps))


@pytest.fixture(scope="module")
def paper():
    return load_preset("paper-rov")


def test_paper_rov_pattern(paper) -> None:
    """The paper's tank runs: X 0.65 m/s and Y 0.5 m/s holdable, X 1.0 and Z 1.0 m/s not."""
    assert max_steady_speed(paper, "x").speed_mps >= 0.65  # both directions
    assert max_steady_speed(paper, "y", direction="+").speed_mps >= 0.5
    assert max_steady_speed(paper, "x", direction="+").speed_mps < 1.0
    assert max_steady_speed(paper, "z", direction="+").speed_mps < 1.0
    assert max_steady_speed(paper, "z", direction="-").speed_mps < 1.0
    # 0.5 m/s in Z is one of the paper's holdable runs too
    assert max_steady_speed(paper, "z").speed_mps >= 0.5


def test_calibration_window_of_the_supply_limit() -> None:
    """Sway at -0.5 m/s (reverse thrust) needs about 26.4 A; surge at 1.0 m/s about 50.5 A."""
    assert max_steady_speed(with_limit("paper-rov", 26.5), "y").speed_mps >= 0.5
    assert max_steady_speed(with_limit("paper-rov", 26.3), "y").speed_mps < 0.5
    assert max_steady_speed(with_limit("paper-rov", 50.0), "x").speed_mps < 1.0
    assert max_steady_speed(with_limit("paper-rov", 51.0), "x", direction="+").speed_mps >= 1.0
    # heave at 1.0 m/s is beyond the two heave thrusters whatever the supply
    z = max_steady_speed(with_limit("paper-rov", 1e3), "z")
    assert z.speed_mps < 1.0 and z.limited_by == "thrust"


@pytest.mark.parametrize("name", ["paper-rov", "bluerov2-heavy"])
def test_limit_is_a_balance(name: str) -> None:
    """At the reported speed the thrusters just manage (current within the limit, no
    thruster scaled); 1e-4 m/s faster, the bound that ``limited_by`` names is broken."""
    params = load_preset(name)
    model = VehicleModel(params)
    alloc = Allocator.from_params(params)
    limit = params.thrusters.supply_current_limit

    def demand(lim: SpeedLimit, speed: float) -> tuple[np.ndarray, float, float]:
        nu = np.zeros(6)
        nu["xyz".index(lim.axis)] = (1.0 if lim.direction == "+" else -1.0) * speed
        tau = model.coriolis(nu) @ nu + model.damping(nu) @ nu + model.restoring(np.zeros(6))
        res = alloc.allocate(tau)
        return tau, res.scale, float(np.sum(t200.current_from_thrust(res.thrust, 16.0)))

    for lim in speed_table(params):
        tau, scale, current = demand(lim, lim.speed_mps)
        assert scale == 1.0
        assert current <= limit + 1e-3
        assert current == pytest.approx(lim.current_a, rel=1e-9)
        assert lim.thrust_n == pytest.approx(abs(tau["xyz".index(lim.axis)]), rel=1e-9)
        _, scale_up, current_up = demand(lim, lim.speed_mps + 1e-4)
        if lim.limited_by == "current":
            assert current == pytest.approx(limit, abs=1e-3)
            assert current_up > limit
        else:
            assert lim.limited_by == "thrust"
            assert scale_up < 1.0


def test_heave_down_pays_the_net_buoyancy() -> None:
    """Moving down (+z) the thrusters overcome drag plus B - W = 7.69 N; moving up, drag
    minus it. Unlimited supply: both are thrust-limited by the two heave thrusters."""
    params = with_limit("paper-rov", 1e3)
    f_fwd, f_rev = t200.thrust_limits(16.0)
    down = max_steady_speed(params, "z", direction="+")
    up = max_steady_speed(params, "z", direction="-")
    dl, dq = params.linear_damping[2], params.quadratic_damping[2]
    net = params.buoyancy - params.weight
    assert net == pytest.approx(7.69)
    v = down.speed_mps
    assert dl * v + dq * v * v + net == pytest.approx(2.0 * f_fwd, abs=1e-3)
    v = up.speed_mps
    assert dl * v + dq * v * v - net == pytest.approx(2.0 * f_rev, abs=1e-3)


def test_both_directions_reports_the_slower(paper) -> None:
    both = max_steady_speed(paper, "y")
    plus = max_steady_speed(paper, "y", direction="+")
    minus = max_steady_speed(paper, "y", direction="-")
    assert both.speed_mps == min(plus.speed_mps, minus.speed_mps)
    assert minus.speed_mps < plus.speed_mps  # T7/T8 push +y: -y runs on weaker reverse thrust


def test_bluerov2_heavy_limits() -> None:
    params = load_preset("bluerov2-heavy")
    table = {(s.axis, s.direction): s for s in speed_table(params)}
    assert set(table) == {(a, d) for a in "xyz" for d in "+-"}
    for lim in table.values():
        assert 0.5 < lim.speed_mps < 1.5
        assert lim.limited_by in ("thrust", "current")
        assert lim.current_a <= params.thrusters.supply_current_limit + 1e-3
    assert table["x", "+"].speed_mps == pytest.approx(table["x", "-"].speed_mps, rel=1e-3)


def test_lower_voltage_is_slower(paper) -> None:
    assert (max_steady_speed(paper, "x", voltage=12.0).speed_mps
            < max_steady_speed(paper, "x", voltage=16.0).speed_mps)


def test_zero_supply_cannot_move() -> None:
    lim = max_steady_speed(with_limit("paper-rov", 1e-3), "x")
    assert lim.speed_mps == 0.0 and lim.limited_by == "current"


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"axis": "w"}, "axis must be one of"),
    ({"axis": "x", "direction": "up"}, "direction must be one of"),
    ({"axis": "x", "voltage": float("nan")}, "voltage must be finite"),
    ({"axis": "x", "voltage": -3.0}, "voltage must be finite and > 0"),
])
def test_bad_arguments(paper, kwargs, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        max_steady_speed(paper, **kwargs)
