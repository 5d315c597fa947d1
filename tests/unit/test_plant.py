"""The plant integrator: energy, damping, terminal velocity, agreement with scipy, the
compiled kernel against the numpy reference, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rovpilot.vehicle import VehicleModel, load_preset
from rovpilot.vehicle.disturbance import DisturbanceConfig, DisturbanceGenerator
from rovpilot.vehicle.params import frozen_array
from rovpilot.vehicle.plant import Plant, ReferencePlant


def _conservative(name: str) -> object:
    """The preset with no damping and no restoring forces (W = B, CG = CB)."""
    p = load_preset(name)
    return dataclasses.replace(
        p, buoyancy=p.weight, r_b=p.r_g,
        linear_damping=frozen_array(np.zeros(6), (6,)),
        quadratic_damping=frozen_array(np.zeros(6), (6,)),
    )


@pytest.mark.parametrize("name", ["paper-rov", "bluerov2-heavy"])
def test_kinetic_energy_conserved_without_damping(name: str) -> None:
    params = _conservative(name)
    plant = Plant(params, 0.01, actuation="ideal")
    nu0 = np.array([0.5, -0.3, 0.2, 0.4, -0.2, 0.6])
    plant.reset(nu0=nu0)
    model = VehicleModel(params)
    e0 = model.kinetic_energy(nu0)
    plant.advance(np.zeros(6), 60.0)
    assert plant.t == pytest.approx(60.0)
    e1 = model.kinetic_energy(plant.nu)
    assert abs(e1 - e0) / e0 < 1e-6, (e0, e1)


def test_kinetic_energy_never_increases_with_damping() -> None:
    params = load_preset("paper-rov")
    params = dataclasses.replace(params, buoyancy=params.weight, r_b=params.r_g)
    model = VehicleModel(params)
    plant = Plant(params, 0.01, actuation="ideal")
    plant.reset(nu0=[1.0, -0.5, 0.4, 0.8, -0.5, 1.0])
    last = model.kinetic_energy(plant.nu)
    for _ in range(2000):
        plant.step(np.zeros(6))
        e = model.kinetic_energy(plant.nu)
        assert e <= last + 1e-12
        last = e
    assert last < 1e-3


@pytest.mark.parametrize("name", ["paper-rov", "bluerov2-heavy"])
def test_heave_terminal_velocity(name: str) -> None:
    """Under net buoyancy alone the vehicle rises at the speed where drag balances it:
    D_l w + D_q w^2 = B - W (for B > W; sinks for B < W)."""
    params = load_preset(name)
    net = params.buoyancy - params.weight
    dl, dq = params.linear_damping[2], params.quadratic_damping[2]
    w_term = (-dl + np.sqrt(dl * dl + 4 * dq * abs(net))) / (2 * dq)
    plant = Plant(params, 0.01, actuation="ideal")
    plant.reset()
    plant.advance(np.zeros(6), 30.0)
    assert plant.nu[2] == pytest.approx(-np.sign(net) * w_term, rel=0.01)
    assert np.allclose(plant.nu[[0, 1, 3, 4, 5]], 0.0, atol=1e-9)


@pytest.mark.slow
def test_agrees_with_scipy_radau() -> None:
    """RK4 (5 ms) with thruster lag and slew against Radau (rtol 1e-9) over a 10 s
    manoeuvre of piecewise-constant thrust commands."""
    params = load_preset("paper-rov")
    dt = 0.005
    plant = Plant(params, dt)
    ref = ReferencePlant(params, dt)
    plant.reset()
    rng = np.random.default_rng(3)
    commands = [rng.uniform(-15.0, 25.0, 8) for _ in range(10)]
    x = plant.x.copy()
    for cmd in commands:
        plant.advance(cmd, 1.0)
        f_target, _ = ref.thrust_target(cmd)

        def rhs(_t: float, y: np.ndarray, f_target: np.ndarray = f_target) -> np.ndarray:
            return ref.derivative(y, f_target, np.zeros(6))[0]

        sol = solve_ivp(rhs, (0.0, 1.0), x, method="Radau", rtol=1e-9, atol=1e-11)
        x = sol.y[:, -1]
    assert np.abs(plant.x - x).max() < 1e-5, np.abs(plant.x - x).max()
    assert np.abs(plant.eta[:3]).max() > 0.3  # the manoeuvre really moved the vehicle


@pytest.mark.parametrize("actuation", ["ideal", "thrusters"])
def test_kernel_matches_reference(actuation: str) -> None:
    params = load_preset("paper-rov")
    dist = DisturbanceConfig(mode="gaussian", mean=(1, 0, 0, 0, 0, 0.1), sigma=3.0,
                             hold_time=0.05, current_ned=(0.1, -0.05, 0.0))
    kw = dict(actuation=actuation, disturbance=dist, seed=7)
    fast, ref = Plant(params, 0.005, **kw), ReferencePlant(params, 0.005, **kw)
    cmd = np.array([30, -5, 40, 50, 20, -30, 10, 25.0]) if actuation == "thrusters" else \
        np.array([20, -5, 8, 1, -2, 3.0])
    for plant in (fast, ref):
        plant.reset(eta0=[1, 2, 3, 0.1, -0.1, 0.5])
        for _ in range(200):
            plant.step(cmd)
    assert np.allclose(fast.x, ref.x, rtol=0, atol=1e-10)
    assert np.allclose(fast.nu_dot, ref.nu_dot, atol=1e-9)
    assert np.allclose(fast.tau_applied, ref.tau_applied, atol=1e-9)
    assert fast.current == pytest.approx(ref.current, rel=1e-9, abs=1e-12)


def test_supply_limit_scales_thrust() -> None:
    params = load_preset("paper-rov")
    plant = Plant(params, 0.005)
    plant.reset()
    plant.advance(np.full(8, 50.0), 2.0)
    assert plant.supply_scale < 1.0
    assert plant.current == pytest.approx(params.thrusters.supply_current_limit, rel=1e-6)
    assert np.allclose(plant.thrust, plant.thrust[0])  # one common factor


def test_deterministic_for_seed() -> None:
    params = load_preset("paper-rov")

    def run(seed: int) -> np.ndarray:
        plant = Plant(params, 0.001, actuation="ideal",
                      disturbance=DisturbanceConfig.paper(10.0), seed=seed)
        plant.reset()
        plant.advance(np.zeros(6), 1.0)
        return plant.x.copy()

    assert np.array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))


def test_step_and_advance_agree() -> None:
    params = load_preset("paper-rov")
    a = Plant(params, 0.001, actuation="ideal", disturbance=DisturbanceConfig.paper(5), seed=2)
    b = Plant(params, 0.001, actuation="ideal", disturbance=DisturbanceConfig.paper(5), seed=2)
    a.reset()
    b.reset()
    tau = np.array([5, 1, 0, 0, 0, 0.2])
    for _ in range(500):
        a.step(tau)
    b.advance(tau, 0.5)
    assert np.array_equal(a.x, b.x)


def test_disturbance_statistics() -> None:
    paper = DisturbanceGenerator(DisturbanceConfig.paper(10.0), 0.001, seed=0)
    rows = np.array([paper.next().copy() for _ in range(20000)])
    assert rows.min() >= 0.0 and rows.max() < 10.0
    assert np.allclose(rows.mean(axis=0), 5.0, atol=0.1)
    held = DisturbanceGenerator(
        DisturbanceConfig(mode="gaussian", mean=2.0, sigma=1.0, hold_time=0.01), 0.001, seed=0)
    rows = np.array([held.next().copy() for _ in range(20000)])
    # each value is held for 10 steps
    assert np.all(rows[:10, 0] == rows[0, 0]) and rows[10, 0] != rows[9, 0]
    assert rows[:, 0].mean() == pytest.approx(2.0, abs=0.1)


def test_bad_commands_rejected() -> None:
    plant = Plant(load_preset("paper-rov"), 0.01, actuation="ideal")
    with pytest.raises(ValueError, match="tau"):
        plant.step(np.zeros(8))
    with pytest.raises(ValueError):
        Plant(load_preset("paper-rov"), 0.0)
    with pytest.raises(ValueError, match="mode"):
        DisturbanceConfig(mode="storm")  # type: ignore[arg-type]
