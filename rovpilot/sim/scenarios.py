"""The named scenarios of docs/experiments.md (S1, S5) and the vehicle scenarios, run in
process.

Two kinds. The **paper** scenarios (``paper-table2`` and variants) reproduce the paper's
simulation literally: its analytic helix, ideal unbounded actuation (tau applied as is),
the exact model, the true state and 1 kHz control. They tell how the equations compare,
not how a vehicle would fly. The **vehicle** scenarios (``vehicle-helix``, ``vehicle-lat``
for paper-rov; ``vehicle-helix-bluerov2``, ``vehicle-lat-bluerov2`` for bluerov2-heavy)
fly a mission exactly as ``rovpilot sim`` does (``rovpilot.sim.mission_run.fly_mission``):
50 Hz control, 200 Hz plant, the navigator on simulated sensors, 10 % model error, eight
T200 with lag, slew, integer PWM and the supply-current limit. Their disturbance level
``K`` (see ``vehicle_disturbance``): K < 1 is a slowly varying first-order Gauss-Markov
force/moment with standard deviation K times the vehicle's supply-limited authority per
DOF (``rovpilot.vehicle.performance.axis_authority``); K >= 1 is the paper's K*rand.

The **cabin** scenarios (``cabin-jet``, ``cabin-current``, ``cabin-wall``) are vehicle
scenarios with the loads of a cleaning cabin on top of the Gauss-Markov level K
(``rovpilot.vehicle.disturbance.CabinLoads``, sized in ``cabin_loads``): the cleaning jet's
reaction during the passes, a slowly turning water-exchange current, the vessel's roll and
pitch moving the cabin's water, and the tether's drag; in ``cabin-wall`` (passes on one wall
with the jet on) brief wall contact is reported as contact, and only a penetration deeper
than ``contact.CRASH_DEPTH`` is a crash.

``run_case`` runs one (scenario, controller, K, seed) and returns a JSON-ready dict; it
is a top-level function so worker processes can run cases in parallel.

Decisions (the paper leaves them open): helix a = 0.05 rad/s, b = 0.05 m/s (0.5 m/s
horizontal); K*rand on all six DOF in the body frame, redrawn every plant step; nominal
model = true model (no perturbation) unless a case asks for one; the controller runs at
the plant step (1 kHz) in the 20 s scenarios. paper-longrun: the paper integrates
100,000 s with 1 s steps. A zero-order-hold controller that slow is unstable here: the
model feedforward cancels the roll restoring moment (about 7.2 N m/rad) with one period
of delay, which acts as negative roll damping of about 7.2 N m/rad x T against the
vehicle's 0.5 N m s/rad (unstable already at T = 0.1 s, checked). We run the controller
at 20 Hz (0.05 s) and the plant at 100 Hz (RK4, 0.01 s, K*rand redrawn every plant
step); a 600 s check with these gains gives the same max errors (within 5 %) at 1 ms,
10 ms and 50 ms control periods.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from typing import Any

import numpy as np

from rovpilot.defaults import DEFAULT_VEHICLE
from rovpilot.sim.reference import Helix

PAPER_TABLE2: dict[str, dict[str, tuple[float, float, float]]] = {
    "mdsmac": {"mse": (0.205, 0.063, 0.008), "mae": (0.269, 0.239, 0.087)},
    "atsmc": {"mse": (0.341, 0.256, 0.187), "mae": (0.400, 0.365, 0.411)},
    "ntsmc": {"mse": (5.269, 5.433, 0.137), "mae": (1.805, 1.824, 0.367)},
}


@dataclass(frozen=True)
class Scenario:
    """One named experiment. ``seeds``: held-out seeds reported by ``compare``;
    ``tuning_seeds``: seeds ``tune`` optimises on (disjoint)."""

    name: str
    description: str
    duration: float
    plant_dt: float
    control_period: float
    eta0: tuple[float, ...]
    K_values: tuple[float, ...]
    seeds: tuple[int, ...]
    tuning_seeds: tuple[int, ...]
    actuation: str = "ideal"
    controllers: tuple[str, ...] = ("mdsmac", "atsmc", "ntsmc", "smc", "pid")
    gains_override: dict[str, str] = field(default_factory=dict)
    vehicle: str = DEFAULT_VEHICLE
    bar: bool = True
    monitor_every: int = 0
    default_gains: str = "default"
    tuning_start: str = "default"
    perturbation: tuple[float, float, float] | None = None  # mass, added mass, damping
    noise_eta: tuple[float, float] | None = None  # estimate noise: position m, attitude rad
    noise_nu: tuple[float, float] = (0.0, 0.0)  # linear m/s, angular rad/s
    mission: str | None = None  # vehicle scenario: package mission rovpilot/sim/missions/
    cabin: tuple[str, ...] = ()  # cabin loads on top of K (``cabin_loads``): jet, current, ...
    crash_depth: float | None = None  # m: brief contact allowed (None: contact = collision)


_TABLE2 = dict(duration=20.0, plant_dt=0.001, control_period=0.001,
               eta0=(0.0, 10.0, 0.0, 0.0, 0.0, 0.0), K_values=(1.0, 10.0, 100.0),
               seeds=(101, 102, 103), tuning_seeds=(1, 2))

#: Correlation time (s) of the vehicle scenarios' Gauss-Markov disturbance.
MARKOV_TIME_S = 5.0
#: Model error of the vehicle scenarios: mass and inertia, added mass, damping.
VEHICLE_PERTURBATION = (0.1, 0.1, -0.1)
#: Vehicle scenarios' disturbance levels: Gauss-Markov at 10, 25, 50 % of the authority,
#: then the paper's K*rand at K = 1, 10, 30.
VEHICLE_LEVELS = (0.1, 0.25, 0.5, 1.0, 10.0, 30.0)
#: Start poses of the scenario missions (their [start] tables; the flight starts there).
_HELIX_START = (9.75, 19.25, 1.0, 0.0, 0.0, 0.0)
_LAT_START = (5.0, 5.0, 3.0, 0.0, 0.0, 0.0)


def _vehicle(name: str, mission: str, vehicle: str, gains: str, duration: float,
             eta0: tuple[float, ...], what: str) -> Scenario:
    return Scenario(
        name=name,
        description=f"{what} flown as a vehicle flies it ({vehicle}): 50 Hz control, "
                    "navigator on simulated sensors, 10 % model error, 8 T200 with lag, slew, "
                    "PWM and supply limit; K < 1 Gauss-Markov at K x authority, K >= 1 K*rand",
        duration=duration, plant_dt=0.005, control_period=0.02,
        eta0=eta0, K_values=VEHICLE_LEVELS, seeds=(101, 102, 103), tuning_seeds=(1, 2),
        actuation="thrusters", vehicle=vehicle, bar=False, default_gains=gains,
        tuning_start=gains, perturbation=VEHICLE_PERTURBATION, mission=mission)


#: Cabin scenarios' disturbance levels (Gauss-Markov share of authority under the loads).
CABIN_LEVELS = (0.0, 0.1)
#: All cabin loads (``cabin_loads``).
CABIN_LOADS = ("jet", "current", "tether", "vessel")


def _cabin(name: str, mission: str, loads: tuple[str, ...], duration: float,
           eta0: tuple[float, ...], what: str, crash_depth: float | None = None) -> Scenario:
    base = _vehicle(name, mission, "paper-rov", "vehicle-paper-rov", duration, eta0, what)
    return replace(base, description=f"{what} (paper-rov, as vehicle-lat flies) with the "
                   f"cabin loads {', '.join(loads)} on top of Gauss-Markov K x authority",
                   K_values=CABIN_LEVELS, cabin=loads, crash_depth=crash_depth)


_WALL_START = (1.0, 0.70, 1.0, 0.0, 0.0, -1.5707963267948966)

SCENARIOS: dict[str, Scenario] = {
    "vehicle-helix": _vehicle(
        "vehicle-helix", "helix", "paper-rov", "vehicle-paper-rov", 121.0, _HELIX_START,
        "The paper's helix (radius 8 m, 0.5 m/s, one turn)"),
    "vehicle-lat": _vehicle(
        "vehicle-lat", "line_arc_turn", "paper-rov", "vehicle-paper-rov", 52.0, _LAT_START,
        "Line, arc, turn and line at 0.15 m/s"),
    "vehicle-helix-bluerov2": _vehicle(
        "vehicle-helix-bluerov2", "helix", "bluerov2-heavy", "vehicle-bluerov2-heavy", 121.0,
        _HELIX_START, "The paper's helix (radius 8 m, 0.5 m/s, one turn)"),
    "vehicle-lat-bluerov2": _vehicle(
        "vehicle-lat-bluerov2", "line_arc_turn", "bluerov2-heavy", "vehicle-bluerov2-heavy", 52.0,
        _LAT_START, "Line, arc, turn and line at 0.15 m/s"),
    "cabin-jet": _cabin(
        "cabin-jet", "line_arc_turn", ("jet",), 52.0, _LAT_START,
        "Line, arc, turn and line at 0.15 m/s, jetting ahead on the lines and the arc"),
    "cabin-current": _cabin(
        "cabin-current", "line_arc_turn", ("current", "tether", "vessel"), 52.0, _LAT_START,
        "Line, arc, turn and line at 0.15 m/s in the cabin's current, tether and vessel "
        "motion"),
    "cabin-wall": _cabin(
        "cabin-wall", "wall_passes", CABIN_LOADS, 110.0, _WALL_START,
        "Four vertical passes facing a wall 0.15 m off, jet on during the passes, in the current, "
        "tether and vessel motion; brief contact allowed", crash_depth=0.05),
    "paper-table2": Scenario(
        name="paper-table2",
        description="The paper's Table 2 literally: helix, K*rand, ideal unbounded actuation, "
                    "exact model, true state, 1 kHz (compares equations, not vehicles)",
        default_gains="tuned", tuning_start="ideal-1khz", **_TABLE2),  # type: ignore[arg-type]
    "paper-table2-realistic": Scenario(
        name="paper-table2-realistic",
        description="paper-table2 with model error (mass +10 %, added mass +20 %, damping "
                    "-20 %) and noisy state estimates (2 mm, 0.05 deg, 5 mm/s, 0.2 deg/s)",
        default_gains="tuned-realistic", tuning_start="default", bar=False,
        perturbation=(0.1, 0.2, -0.2), noise_eta=(0.002, 0.000873),
        noise_nu=(0.005, 0.00349), **_TABLE2),  # type: ignore[arg-type]
    "paper-table2-thrusters": Scenario(
        name="paper-table2-thrusters",
        description="paper-table2 through 8-thruster allocation and T200 limits (no bar)",
        actuation="thrusters", bar=False, **_TABLE2),  # type: ignore[arg-type]
    "paper-strong": Scenario(
        name="paper-strong",
        description="Strong disturbance K = 100 from eta0 = [0.1, 1, 0, 0, 0, 0] (paper 3.4)",
        duration=20.0, plant_dt=0.001, control_period=0.001,
        eta0=(0.1, 1.0, 0.0, 0.0, 0.0, 0.0), K_values=(100.0,), seeds=(101, 102, 103),
        tuning_seeds=(1, 2), bar=False, default_gains="default"),
    "paper-longrun": Scenario(
        name="paper-longrun",
        description="100,000 s helix with the paper's long-run MDSMAC gains, K = 1 (paper 3.5)",
        duration=100_000.0, plant_dt=0.01, control_period=0.05,
        eta0=(0.0, 10.0, 0.0, 0.0, 0.0, 0.0), K_values=(1.0,), seeds=(101,),
        tuning_seeds=(1,), controllers=("mdsmac",),
        gains_override={"mdsmac": "paper-longrun"}, bar=False, monitor_every=2000),
}


def get_scenario(name: str) -> Scenario:
    """A scenario by name (ValueError listing the known ones)."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}")
    return SCENARIOS[name]


def build_loop(scenario: Scenario, controller: str, K: float, seed: int,
               gains: Any = None, callback: Any = None) -> Any:
    """The ``ClosedLoop`` of one case (plant, controller, helix, allocator if needed)."""
    from rovpilot.pilot.stack import build_stack
    from rovpilot.sim.closed_loop import ClosedLoop
    from rovpilot.vehicle.disturbance import DisturbanceConfig, PerturbationConfig
    from rovpilot.vehicle.loader import load_preset
    from rovpilot.vehicle.plant import Plant

    params = load_preset(scenario.vehicle)
    perturbation = None
    if scenario.perturbation is not None:
        perturbation = PerturbationConfig(*scenario.perturbation)
    plant = Plant(params, scenario.plant_dt, actuation=scenario.actuation,
                  disturbance=DisturbanceConfig.paper(K), perturbation=perturbation, seed=seed)
    estimator = None
    if scenario.noise_eta is not None:
        from rovpilot.sim.estimators import NoisyTruth

        estimator = NoisyTruth(scenario.noise_eta, scenario.noise_nu, seed=seed + 7919)
    stack = build_stack(params, controller, scenario.gains_override.get(controller, gains),
                        ideal=scenario.actuation != "thrusters", vehicle_gains=False)
    return ClosedLoop(plant, stack.controller, Helix(), allocator=stack.allocator,
                      callback=callback,
                      estimator=estimator,
                      control_period=scenario.control_period,
                      monitor_every=scenario.monitor_every)


def vehicle_disturbance(level: float, params: Any) -> Any:
    """The disturbance of a vehicle scenario at ``level``: K*rand with K = level when
    level >= 1; else a first-order Gauss-Markov force/moment (body frame, zero mean,
    correlation time ``MARKOV_TIME_S``) with per-DOF standard deviation level x the
    supply-limited authority of ``params`` (``performance.axis_authority``)."""
    from rovpilot.vehicle.disturbance import DisturbanceConfig
    from rovpilot.vehicle.performance import axis_authority

    if level < 0.0:
        raise ValueError(f"disturbance level must be >= 0, got {level!r}")
    if level >= 1.0:
        return DisturbanceConfig.paper(level)
    if level == 0.0:
        return DisturbanceConfig()
    sigma = tuple(float(v) for v in level * axis_authority(params))
    return DisturbanceConfig(mode="markov", sigma=sigma, hold_time=MARKOV_TIME_S)


#: Cabin loads of the scenarios (docs/control.md, "Cabin loads"): exchange current between
#: these speeds (m/s), its speed cycling in CURRENT_PERIOD_S and its direction turning once
#: in CURRENT_TURN_S; tether drag 0.5 rho C_d d (N/(m (m/s)^2)) for an 8 mm tether at
#: C_d 1.2, anchored at the cabin's surface corner; vessel roll and pitch (deg, s), water
#: moving at LEVER_ARM_M x the angular rate.
CURRENT_RANGE = (0.05, 0.2)
CURRENT_PERIOD_S = 120.0
CURRENT_TURN_S = 600.0
TETHER_DRAG = 0.5 * 1000.0 * 1.2 * 0.008
TETHER_ANCHOR = (0.5, 0.5, 0.0)
VESSEL_ROLL = (3.0, 10.0)
VESSEL_PITCH = (2.0, 8.0)
LEVER_ARM_M = 2.0
#: Segment kinds the jet runs on (the passes: moving along the surface it cleans), and the
#: body-frame direction of its reaction: the nozzle points ahead, the reaction astern, where
#: the paper's X thrusters balance it.
JET_KINDS = ("line", "arc", "depth", "pass")
JET_REACTION_DIRECTION = (-1.0, 0.0, 0.0)


def cabin_loads(loads: tuple[str, ...], mission: Any) -> Any:
    """The ``CabinLoads`` of ``loads`` (a subset of ``CABIN_LOADS``) for ``mission``: the
    jet on during its spans of ``JET_KINDS`` (labels ``shift`` excepted: moving between
    passes), sized by ``disturbance.jet_reaction`` from the study's jet (200 bar, 15 L/min)."""
    from rovpilot.vehicle.disturbance import (
        JET_FLOW_M3_S,
        JET_PRESSURE_PA,
        CabinLoads,
        jet_reaction,
    )

    unknown = sorted(set(loads) - set(CABIN_LOADS))
    if unknown:
        raise ValueError(f"unknown cabin loads {unknown}; known: {', '.join(CABIN_LOADS)}")
    kw: dict[str, Any] = {}
    if "jet" in loads:
        windows = tuple((s.start, s.end) for s in mission.trajectory.segment_spans()
                        if s.kind in JET_KINDS and s.label != "shift")
        kw.update(jet_force=jet_reaction(JET_PRESSURE_PA, JET_FLOW_M3_S),
                  jet_direction=JET_REACTION_DIRECTION, jet_windows=windows)
    if "current" in loads:
        kw.update(current_min=CURRENT_RANGE[0], current_max=CURRENT_RANGE[1],
                  current_period=CURRENT_PERIOD_S, current_turn_period=CURRENT_TURN_S)
    if "tether" in loads:
        kw.update(tether_drag=TETHER_DRAG, tether_anchor=TETHER_ANCHOR)
    if "vessel" in loads:
        kw.update(roll_deg=VESSEL_ROLL[0], roll_period=VESSEL_ROLL[1],
                  pitch_deg=VESSEL_PITCH[0], pitch_period=VESSEL_PITCH[1],
                  lever_arm=LEVER_ARM_M)
    return CabinLoads(**kw)


def disturbance_label(scenario: Scenario, K: float) -> str:
    """How a table names disturbance level ``K`` of ``scenario``."""
    if scenario.mission is None or K >= 1.0:
        return f"K*rand, K = {K:g}"
    loads = ", ".join(scenario.cabin)
    if K == 0.0:
        return f"cabin {loads}" if loads else "no disturbance"
    base = f"Gauss-Markov {100.0 * K:g} % of authority"
    return f"{base} + cabin {loads}" if loads else base


def load_scenario_mission(scenario: Scenario) -> Any:
    """The ``Mission`` a vehicle scenario flies, for its vehicle preset."""
    from rovpilot.mission import loads_mission

    if scenario.mission is None:
        raise ValueError(f"scenario {scenario.name!r} flies no mission")
    resource = resources.files("rovpilot.sim") / "missions" / f"{scenario.mission}.toml"
    text = resource.read_text(encoding="utf-8").replace(
        'vehicle = "paper-rov"', f'vehicle = "{scenario.vehicle}"')
    return loads_mission(text, source=f"scenario:{scenario.name}")


def fly_case(scenario: Scenario, controller: str, K: float, seed: int, gains: Any = None,
             duration: float | None = None) -> dict[str, Any]:
    """One case of a vehicle scenario through ``fly_mission`` (no log): its summary,
    failed (diverged) on a wall collision, with ``collision`` naming it, and the contact
    figures of a scenario that allows contact (``contacts``, ``contact_time_s``,
    ``max_penetration_m``). ``gains``: a
    preset name or file, or a mapping of gains overriding the scenario's own preset
    (``default_gains``: the vehicle's)."""
    from rovpilot.sim.mission_run import FlightOptions, fly_mission
    from rovpilot.vehicle.disturbance import PerturbationConfig
    from rovpilot.vehicle.loader import load_preset

    params = load_preset(scenario.vehicle)
    if isinstance(gains, Mapping):  # overrides of the scenario's preset, not of `default`
        from rovpilot.control.gains import load_gains

        gains = load_gains(controller, scenario.default_gains, overrides=gains)
    mission = load_scenario_mission(scenario)
    disturbance = vehicle_disturbance(K, params)
    if scenario.cabin:
        disturbance = replace(disturbance, cabin=cabin_loads(scenario.cabin, mission))
    options = FlightOptions(
        controller=controller, gains=gains, vehicle=scenario.vehicle, seed=seed,
        control_rate=1.0 / scenario.control_period, plant_rate=1.0 / scenario.plant_dt,
        disturbance=disturbance,
        perturbation=PerturbationConfig(*(scenario.perturbation or (0.0, 0.0, 0.0))),
        duration=scenario.duration if duration is None else duration,
        crash_depth=scenario.crash_depth)
    flight = fly_mission(mission, options, None)
    result = flight.run if flight.run is not None else flight.partial
    assert result is not None  # fly_mission returns one or the other
    out = result.summary()
    out["collision"] = None if flight.collision is None else flight.collision.detail
    if flight.contact is not None:
        out.update(flight.contact)
    return out


def run_case(scenario_name: str, controller: str, K: float, seed: int,
             gains: Any = None, duration: float | None = None) -> dict[str, Any]:
    """Run one case; the result summary plus its identifiers. ``gains``: preset name,
    path or mapping (None: the scenario's default preset); ``duration`` overrides the
    scenario's."""
    scenario = get_scenario(scenario_name)
    head = {"scenario": scenario.name, "controller": controller, "K": K, "seed": seed,
            "disturbance": disturbance_label(scenario, K)}
    if scenario.mission is not None:
        head.update(fly_case(scenario, controller, K, seed,
                             scenario.default_gains if gains is None else gains, duration))
        return head
    loop = build_loop(scenario, controller, K, seed, gains)
    result = loop.run(scenario.duration if duration is None else duration,
                      eta0=np.asarray(scenario.eta0))
    out = head
    out.update(result.summary())
    if scenario.monitor_every:
        out["final_state"] = result.final_state
    return out


def aggregate(cases: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean over seeds per (controller, K) of the metrics; max over seeds of the max
    errors and the worst divergence flag."""
    groups: dict[tuple[str, float], list[dict[str, Any]]] = {}
    for c in cases:
        groups.setdefault((c["controller"], c["K"]), []).append(c)
    out = []
    for (ctrl, K), items in groups.items():
        def mean(key: str, items: list[dict[str, Any]] = items) -> list[float]:
            return [float(v) for v in np.mean([i[key] for i in items], axis=0)]

        def worst(key: str, items: list[dict[str, Any]] = items) -> list[float]:
            return [float(v) for v in np.max([i[key] for i in items], axis=0)]

        out.append({
            "controller": ctrl, "K": K, "seeds": sorted(i["seed"] for i in items),
            "mse": mean("mse"), "mae": mean("mae"),
            "max_angle_error_deg": worst("max_angle_error_deg"),
            "max_abs_error": worst("max_abs_error"),
            "rms_force": float(np.mean([i["rms_force"] for i in items])),
            "rms_moment": float(np.mean([i["rms_moment"] for i in items])),
            "saturation_time": float(np.mean([i["saturation_time"] for i in items])),
            "diverged": any(i["diverged"] for i in items),
            **_effort_aggregate(items),
        })
    return out


#: Effort keys of a case summary: averaged over seeds (NaN-aware).
_MEAN_KEYS = ("chatter_rms_N", "chatter_hf_share", "energy_Wh", "charge_Ah", "rms_thrust_N",
              "supply_limited_time")


def _effort_aggregate(items: list[dict[str, Any]]) -> dict[str, Any]:
    """Seed aggregate of the effort keys (mean; max for peaks; any for flags), for the
    cases that have them."""
    out: dict[str, Any] = {}
    for key in _MEAN_KEYS:
        vals = [i[key] for i in items if key in i]
        if vals:
            arr = np.asarray(vals, dtype=float)
            out[key] = float(np.nanmean(arr)) if np.isfinite(arr).any() else float("nan")
    flips = [i["direction_changes_per_s"] for i in items if "direction_changes_per_s" in i]
    if flips:
        out["direction_changes_per_s"] = [float(v) for v in np.mean(flips, axis=0)]
    peaks = [i["peak_thrust_N"] for i in items if "peak_thrust_N" in i]
    if peaks:
        out["peak_thrust_N"] = [float(v) for v in np.max(peaks, axis=0)]
    out["capsized"] = any(bool(i.get("capsized", False)) for i in items)
    if "contacts" in items[0]:
        out["contacts"] = int(sum(int(i.get("contacts", 0)) for i in items))
        out["contact_time_s"] = float(np.mean([i.get("contact_time_s", 0.0) for i in items]))
        out["max_penetration_m"] = float(max(i.get("max_penetration_m", 0.0) for i in items))
    out["collided"] = any(i.get("collision") is not None for i in items)
    if "disturbance" in items[0]:
        out["disturbance"] = items[0]["disturbance"]
    for key in ("chatter_signal", "energy_kind"):
        if key in items[0]:
            out[key] = items[0][key]
    return out
