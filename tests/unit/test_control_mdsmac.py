"""MDSMAC: the compiled law equals the numpy reference; the disturbance estimate
converges; adaptation stays bounded (and off its limits) in long runs; saturation
freezes adaptation."""

from __future__ import annotations

import numpy as np
import pytest

from rovpilot.control import make_controller
from rovpilot.control.gains import load_gains
from rovpilot.control.reference_mdsmac import ReferenceMDSMAC
from rovpilot.sim.closed_loop import ClosedLoop
from rovpilot.sim.reference import ConstantPose, Helix
from rovpilot.typedefs import Reference, StateEstimate
from rovpilot.vehicle.disturbance import DisturbanceConfig
from rovpilot.vehicle.loader import load_preset
from rovpilot.vehicle.model import VehicleModel
from rovpilot.vehicle.plant import Plant


@pytest.fixture(scope="module")
def model() -> VehicleModel:
    return VehicleModel(load_preset("paper-rov"))


@pytest.mark.parametrize("preset", ["default", "paper", "paper-longrun", "s-filtered"])
def test_fast_mdsmac_matches_numpy_reference(model: VehicleModel, preset: str) -> None:
    if preset == "s-filtered":  # the low-pass on s, with the frozen / restart cases below
        over = {"s_filter": [0.05, 0.02, 0.1, 0.0, 0.03, 0.05],
                "boundary_follows_k2": [1, 0, 1, 1, 1, 0], "gamma2": 500.0}
        gains = load_gains("mdsmac", "default", overrides=over)
        fast = make_controller("mdsmac", model, over)
    else:
        gains = load_gains("mdsmac", preset)
        fast = make_controller("mdsmac", model, preset)
    ref = ReferenceMDSMAC(model, gains)
    plant = Plant(model.params, 0.001, actuation="ideal",
                  disturbance=DisturbanceConfig.paper(30.0), seed=4)
    plant.reset(np.array([0.3, 9.0, -0.2, 0.1, -0.2, 3.0]), np.array([0.1, 0, 0, 0.2, 0, 0]))
    helix = Helix()
    for k in range(600):
        t = k * 0.001
        r = helix.sample(t)
        r.eta[3:] = [0.05 * np.sin(t), -0.1, -3.1]  # yaw reference across +-pi
        est = StateEstimate(t=t, eta=plant.eta.copy(), nu=plant.nu.copy())
        frozen = (k // 100) % 3 == 2
        fast.notify_saturation(frozen)
        ref.notify_saturation(np.array([frozen, False]))
        tau_fast = fast.step(t, est, r)
        tau_ref = ref.step(t, est, r)
        np.testing.assert_allclose(tau_fast, tau_ref, rtol=1e-9, atol=1e-9)
        for key, value in ref.state.items():
            np.testing.assert_allclose(fast.state_row(key), value, rtol=1e-9, atol=1e-12,
                                       err_msg=f"{preset} step {k} state {key}")
        plant.step(tau_fast)


def test_disturbance_estimate_converges_to_constant_disturbance(model: VehicleModel) -> None:
    d = (12.0, -8.0, 6.0, 1.5, -2.0, 2.5)
    plant = Plant(model.params, 0.001, actuation="ideal",
                  disturbance=DisturbanceConfig(mode="gaussian", mean=d, sigma=0.0,
                                                hold_time=1.0))
    ctrl = make_controller("mdsmac", model, "default")
    loop = ClosedLoop(plant, ctrl, ConstantPose())
    result = loop.run(8.0)
    assert not result.diverged
    # body frame = NED frame at zero attitude: tau_d_hat estimates d
    np.testing.assert_allclose(ctrl.state_row("tau_d_hat"), d, rtol=0.05, atol=0.05)
    assert np.all(np.abs(plant.eta) < 1e-3)


def test_long_run_adaptation_stays_bounded_and_off_the_limits(model: VehicleModel) -> None:
    """paper-longrun gains under the biased K*rand (mean 0.5 N / N m), shortened."""
    gains = load_gains("mdsmac", "paper-longrun")
    plant = Plant(model.params, 0.01, actuation="ideal",
                  disturbance=DisturbanceConfig.paper(1.0), seed=7)
    ctrl = make_controller("mdsmac", model, "paper-longrun")
    loop = ClosedLoop(plant, ctrl, Helix(), control_period=0.05, monitor_every=100)
    result = loop.run(3000.0, eta0=np.array([0.0, 10.0, 0.0, 0.0, 0.0, 0.0]))
    assert not result.diverged
    ext = result.state_extremes
    bounds = {"lambda_d": (0.0, gains["lambda_d_max"]), "K1": (gains["k1"], gains["k1_max"]),
              "K2": (gains["k2"], gains["k2_max"]), "h": (-gains["h_max"], gains["h_max"]),
              "tau_d_hat": (-gains["tau_max"], gains["tau_max"])}
    for key, (lo, hi) in bounds.items():
        smin, smax = np.array(ext[key][0]), np.array(ext[key][1])
        assert np.all(np.isfinite(smin)) and np.all(np.isfinite(smax)), key
        assert np.all(smin >= lo) and np.all(smax <= hi), key
        span = hi - lo
        assert np.all(smax < hi - 0.1 * span), f"{key} sits near its upper limit: {smax}"
        if key in ("h", "tau_d_hat"):
            assert np.all(smin > lo + 0.1 * span), f"{key} near its lower limit: {smin}"
    # still on the path: the paper's weak long-run gains keep it within about half a metre
    assert np.all(result.metrics.max_abs[:3] < 1.0)
    assert np.all(result.metrics.max_abs[3:] < 0.5)


def test_saturation_freezes_adaptation(model: VehicleModel) -> None:
    ctrl = make_controller("mdsmac", model, "default")
    est = StateEstimate(eta=np.zeros(6), nu=np.zeros(6))
    ref = Reference(eta=np.array([0.5, 0.5, 0.5, 0.1, 0.1, 0.1]))
    ctrl.step(0.0, est, ref)
    ctrl.notify_saturation(np.array([False, True, False]))
    before = {k: ctrl.state_row(k) for k in ("lambda_d", "K1", "K2", "tau_d_hat")}
    for k in range(1, 20):
        ctrl.step(0.001 * k, est, ref)
    for key, value in before.items():
        np.testing.assert_array_equal(ctrl.state_row(key), value, err_msg=key)
    assert ctrl.internal_state()["frozen"] == 1.0
    ctrl.notify_saturation(False)
    ctrl.step(0.02, est, ref)
    ctrl.step(0.021, est, ref)
    assert np.any(ctrl.state_row("tau_d_hat") != before["tau_d_hat"])
    assert np.all(ctrl.state_row("K1") > before["K1"])


def test_blend_moves_to_small_scale_when_errors_vanish(model: VehicleModel) -> None:
    ctrl = make_controller("mdsmac", model, "default")
    est = StateEstimate(eta=np.zeros(6), nu=np.zeros(6))
    for k in range(3000):
        ctrl.step(0.001 * k, est, Reference())
    alpha1 = ctrl.state_row("alpha1")
    assert np.all(alpha1 < 0.01)  # filter time constant 0.5 s, 3 s of zero error
    np.testing.assert_allclose(ctrl.state_row("lambda_eff"),
                               load_gains("mdsmac", "default")["lambda2"], rtol=0.02)
