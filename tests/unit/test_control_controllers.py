"""Every controller: stabilizes a step in each DOF, restoring signs, angle wrap, refusal
near pitch +-90 deg, neutral output on an invalid estimate, bad gains refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rovpilot.control import CONTROLLER_NAMES, PitchSingularityError, make_controller
from rovpilot.control.gains import GainConfigError, load_gains
from rovpilot.sim.closed_loop import ClosedLoop
from rovpilot.sim.reference import ConstantPose
from rovpilot.typedefs import Reference, StateEstimate
from rovpilot.vehicle.loader import load_preset
from rovpilot.vehicle.model import VehicleModel
from rovpilot.vehicle.plant import Plant

STEP = (0.2, 0.2, 0.2, 0.1, 0.1, 0.1)  # m, m, m, rad, rad, rad


@pytest.fixture(scope="module")
def model() -> VehicleModel:
    return VehicleModel(load_preset("paper-rov"))


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
@pytest.mark.parametrize("dof", range(6))
def test_controller_stabilizes_a_step(model: VehicleModel, name: str, dof: int) -> None:
    pose = [0.0] * 6
    pose[dof] = STEP[dof]
    plant = Plant(model.params, 0.002, actuation="ideal")
    ctrl = make_controller(name, model, "default")
    loop = ClosedLoop(plant, ctrl, ConstantPose(tuple(pose)))
    result = loop.run(12.0)
    assert not result.diverged
    err = np.array(pose) - plant.eta
    assert abs(err[dof]) < 0.02 * STEP[dof], (name, dof, err)
    assert np.all(np.abs(err) < 0.05 * max(STEP)), (name, dof, err)
    assert np.all(np.abs(plant.nu) < 1e-2)


def _tau(ctrl, eta, eta_d) -> np.ndarray:  # type: ignore[no-untyped-def]
    ctrl.reset()
    est = StateEstimate(eta=np.asarray(eta, dtype=float), nu=np.zeros(6))
    return ctrl.step(0.0, est, Reference(eta=np.asarray(eta_d, dtype=float)))


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_positive_error_gives_restoring_demand(model: VehicleModel, name: str) -> None:
    ctrl = make_controller(name, model, "default")
    base = _tau(ctrl, np.zeros(6), np.zeros(6))
    for dof in range(6):
        d = np.zeros(6)
        d[dof] = 0.05
        up = _tau(ctrl, np.zeros(6), d) - base
        down = _tau(ctrl, np.zeros(6), -d) - base
        assert up[dof] > 0.0, (name, dof, up)
        assert down[dof] < 0.0, (name, dof, down)
        # vehicle displaced by +d from the set point: pushed back (negative)
        back = _tau(ctrl, d, np.zeros(6)) - _tau(ctrl, d, d)
        assert back[dof] < 0.0, (name, dof, back)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_angle_error_wraps_across_pi(model: VehicleModel, name: str) -> None:
    ctrl = make_controller(name, model, "default")
    across = _tau(ctrl, [0, 0, 0, 0, 0, math.radians(179.0)],
                  [0, 0, 0, 0, 0, math.radians(-179.0)])
    plain = _tau(ctrl, np.zeros(6), [0, 0, 0, 0, 0, math.radians(2.0)])
    assert across[5] > 0.0  # short way round: +2 deg, not -358 deg
    np.testing.assert_allclose(across[3:], plain[3:], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_refuses_references_near_pitch_90(model: VehicleModel, name: str) -> None:
    ctrl = make_controller(name, model, "default")
    est = StateEstimate(eta=np.zeros(6), nu=np.zeros(6))
    with pytest.raises(PitchSingularityError, match="pitch"):
        ctrl.step(0.0, est, Reference(eta=np.array([0, 0, 0, 0, math.radians(85.0), 0])))
    with pytest.raises(PitchSingularityError, match="estimated pitch"):
        ctrl.step(0.0, StateEstimate(eta=np.array([0, 0, 0, 0, -1.5, 0.0])), Reference())


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_invalid_estimate_gives_neutral_demand(model: VehicleModel, name: str) -> None:
    ctrl = make_controller(name, model, "default")
    est = StateEstimate(eta=np.ones(6), nu=np.ones(6), valid=False)
    assert np.all(ctrl.step(0.0, est, Reference()) == 0.0)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_internal_state_is_floats_and_time_must_not_go_back(model: VehicleModel,
                                                            name: str) -> None:
    ctrl = make_controller(name, model)
    est = StateEstimate(eta=np.zeros(6), nu=np.zeros(6))
    ctrl.step(1.0, est, Reference(eta=np.full(6, 0.01)))
    state = ctrl.internal_state()
    for value in state.values():
        assert isinstance(value, float) or all(isinstance(v, float) for v in value)
    with pytest.raises(ValueError, match="backwards"):
        ctrl.step(0.5, est, Reference())


def test_unknown_controller_and_bad_gains(model: VehicleModel, tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("lqr", model)
    with pytest.raises(GainConfigError, match="unknown gain"):
        make_controller("pid", model, {"kp": 3.0})
    with pytest.raises(ValueError, match="boundary"):
        make_controller("smc", model, {"boundary": 0.0})
    with pytest.raises(ValueError, match="gamma"):
        make_controller("ntsmc", model, {"gamma": 2.5})
    with pytest.raises(ValueError, match="t_alpha"):
        make_controller("mdsmac", model, {"t_alpha": 0.1})
    with pytest.raises(GainConfigError, match="unknown gain preset"):
        load_gains("pid", "no-such-preset")
    bad = tmp_path / "bad.toml"
    bad.write_text('format = 1\n[pid]\nomega_n = [1.0, 2.0]\n', encoding="utf-8")
    with pytest.raises(GainConfigError) as info:
        load_gains("pid", bad)
    assert info.value.field == "pid.omega_n" and str(bad) in str(info.value)
    bad.write_text('format = 1\n[lqr]\nq = 1.0\n', encoding="utf-8")
    with pytest.raises(GainConfigError, match="unknown controller"):
        load_gains("pid", bad)
    bad.write_text('format = 1\n[pid\n', encoding="utf-8")
    with pytest.raises(GainConfigError, match="toml"):
        load_gains("pid", bad)


def test_presets_load_for_every_controller() -> None:
    from rovpilot.control.gains import list_gain_presets

    for preset in list_gain_presets():
        for name in CONTROLLER_NAMES:
            gains = load_gains(name, preset)
            assert all(v.shape == (6,) for v in gains.values())
    paper = load_gains("mdsmac", "paper")
    assert paper["lambda1"][0] == 5.0 and paper["lambda2"][0] == 0.05
    assert paper["eps"][0] == 50.0 and paper["gamma1"][0] == 50.0
    longrun = load_gains("mdsmac", "paper-longrun")
    assert longrun["lambda1"][0] == 0.05 and longrun["eps"][0] == 0.02
    assert longrun["boundary"][0] == 0.1
