"""The closed loop: wiring checks, callback hook, metrics, divergence, allocation path."""

from __future__ import annotations

import numpy as np
import pytest

from rovpilot.control import make_controller
from rovpilot.sim.closed_loop import ClosedLoop, StepRecord
from rovpilot.sim.metrics import TrackingMetrics, accumulate, new_accumulator
from rovpilot.sim.reference import ConstantPose, Helix
from rovpilot.typedefs import Reference, StateEstimate
from rovpilot.vehicle.loader import load_preset
from rovpilot.vehicle.model import VehicleModel
from rovpilot.vehicle.plant import Plant


@pytest.fixture(scope="module")
def model() -> VehicleModel:
    return VehicleModel(load_preset("paper-rov"))


def test_helix_derivatives_are_consistent() -> None:
    h = Helix()
    t, dt = 3.0, 1e-5
    a = h.sample(t - dt).eta.copy()
    b = h.sample(t + dt).eta.copy()
    mid = h.sample(t)
    np.testing.assert_allclose((b - a) / (2 * dt), mid.eta_dot, atol=1e-8)
    va = h.sample(t - dt).eta_dot.copy()
    vb = h.sample(t + dt).eta_dot.copy()
    np.testing.assert_allclose((vb - va) / (2 * dt), h.sample(t).eta_ddot, atol=1e-8)
    assert h.sample(0.0).eta[1] == 10.0
    assert h.speed == pytest.approx(np.hypot(0.5, 0.05))


def test_bad_wiring_is_refused(model: VehicleModel) -> None:
    ctrl = make_controller("pid", model)
    ideal = Plant(model.params, 0.001, actuation="ideal")
    with pytest.raises(ValueError, match="multiple"):
        ClosedLoop(ideal, ctrl, Helix(), control_period=0.0015)
    with pytest.raises(ValueError, match="drop the allocator"):
        ClosedLoop(ideal, ctrl, Helix(), allocator=object())
    thr = Plant(model.params, 0.001, actuation="thrusters")
    with pytest.raises(ValueError, match="needs an allocator"):
        ClosedLoop(thr, ctrl, Helix())
    with pytest.raises(ValueError, match="6 values"):
        ConstantPose((1.0, 2.0))


def test_callback_sees_every_control_step(model: VehicleModel) -> None:
    seen: list[float] = []

    def hook(rec: StepRecord, plant: object, ctrl: object) -> None:
        assert rec.tau.shape == (6,) and rec.command is rec.tau
        seen.append(rec.t)

    plant = Plant(model.params, 0.001, actuation="ideal")
    loop = ClosedLoop(plant, make_controller("smc", model), Helix(), callback=hook,
                      control_period=0.005)
    result = loop.run(0.5, eta0=[0.0, 10.0, 0.0, 0.0, 0.0, 0.0])
    assert len(seen) == 100 and seen[1] == pytest.approx(0.005)
    assert plant.t == pytest.approx(0.5)
    assert result.metrics.samples == 100 and not result.diverged


def test_metrics_accumulate_wrapped_errors() -> None:
    acc = new_accumulator()
    eta = np.zeros(6)
    eta[5] = np.radians(179.0)
    eta_d = np.array([0.1, -0.2, 0.0, 0.0, 0.0, np.radians(-179.0)])
    for _ in range(4):
        accumulate(acc, eta, eta_d, np.full(6, 2.0), True)
    m = TrackingMetrics.from_accumulator(acc, 0.01)
    np.testing.assert_allclose(m.mse[:3], [0.01, 0.04, 0.0])
    np.testing.assert_allclose(m.mae[:2], [0.1, 0.2])
    assert m.max_angle_error_deg[2] == pytest.approx(2.0)
    assert m.rms_force == pytest.approx(np.sqrt(12.0))
    assert m.saturation_time == pytest.approx(0.04)


class _Runaway:
    """A broken controller: full thrust forward, whatever happens."""

    name = "runaway"

    def reset(self) -> None:
        pass

    def step(self, t: float, estimate: StateEstimate, reference: Reference) -> np.ndarray:
        return np.array([5e6, 0.0, 0.0, 0.0, 0.0, 0.0])

    def internal_state(self) -> dict[str, float | list[float]]:
        return {}

    def notify_saturation(self, flags: object) -> None:
        pass


def test_divergence_stops_the_run(model: VehicleModel) -> None:
    plant = Plant(model.params, 0.01, actuation="ideal")
    result = ClosedLoop(plant, _Runaway(), ConstantPose()).run(100.0)
    assert result.diverged and result.diverged_at is not None and result.diverged_at < 100.0


def test_thruster_path_feeds_saturation_back(model: VehicleModel) -> None:
    from rovpilot.vehicle.allocation import Allocator

    plant = Plant(model.params, 0.001, actuation="thrusters")
    ctrl = make_controller("mdsmac", model, "default")
    flags: list[float] = []
    loop = ClosedLoop(plant, ctrl, ConstantPose((3.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
                      allocator=Allocator.from_params(model.params),
                      callback=lambda rec, p, c: flags.append(c.internal_state()["frozen"]),
                      control_period=0.01)
    result = loop.run(2.0)
    assert result.metrics.saturation_time > 0.0  # a 3 m step saturates the surge thrusters
    assert max(flags) == 1.0
    assert plant.eta[0] > 0.3  # and it moves towards the goal


def test_noisy_estimate_is_seeded_and_has_the_requested_spread(model: VehicleModel) -> None:
    from rovpilot.sim.estimators import NoisyTruth

    plant = Plant(model.params, 0.01, actuation="ideal")
    plant.reset([1.0, 2.0, 3.0, 0.1, 0.0, 0.0])
    a = NoisyTruth((0.01, 0.001), (0.1, 0.01), seed=3)
    b = NoisyTruth((0.01, 0.001), (0.1, 0.01), seed=3)
    def draw() -> np.ndarray:
        est = a(0.0, plant)
        return np.concatenate([est.eta, est.nu])

    draws = np.array([draw() for _ in range(3000)])
    first = b(0.0, plant)
    np.testing.assert_allclose(first.eta, draws[0, :6])  # same seed, same sequence
    err = draws - np.concatenate([plant.eta, plant.nu])
    np.testing.assert_allclose(err.std(axis=0)[[0, 3, 6, 9]], [0.01, 0.001, 0.1, 0.01],
                               rtol=0.1)
    with pytest.raises(ValueError, match=">= 0"):
        NoisyTruth((-1.0, 0.0), (0.0, 0.0))


class _Flipper(_Runaway):
    """Rolls and pitches the vehicle over."""

    def step(self, t: float, estimate: StateEstimate, reference: Reference) -> np.ndarray:
        if abs(estimate.eta[4]) > np.radians(80.0):
            from rovpilot.control.base import EstimatePitchError

            raise EstimatePitchError("tipped over")
        return np.array([0.0, 0.0, 0.0, 0.0, 50.0, 0.0])


def test_tipping_over_is_a_diverged_run(model: VehicleModel) -> None:
    plant = Plant(model.params, 0.01, actuation="ideal")
    result = ClosedLoop(plant, _Flipper(), ConstantPose()).run(30.0)
    assert result.diverged and result.diverged_at is not None and result.diverged_at < 30.0
