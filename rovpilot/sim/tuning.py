"""Fair tuning: every controller gets the same search - the same number of closed-loop
evaluations of the same objective on the same tuning seeds - over its own gains.

Search space: for each tuned gain, two log10 multipliers on the search's starting gains
(``rovpilot tune``: the scenario's ``tuning_start``, else the vehicle's shipped preset, else
``derive_gains`` for a new vehicle), one for the translational DOF (x, y, z) and one for the
rotational DOF (roll, pitch, yaw), each within +-``SPAN_DECADES``. Gains listed as linked
follow their gain's multiplier (e.g. a projection bound scales with its nominal gain).
Every candidate is evaluated with its complete gains (start plus moved ones), which is what
the written preset holds.

Search: a (1, lambda) evolution strategy in that log space with step-size adaptation:
start at the starting gains, each generation draws ``batch`` candidates around the best so
far (normal, sigma decades, clipped to the box), keeps the best; sigma grows by 1.3 after a
generation that improved and shrinks by 0.8 otherwise. Same budget, batch and random
seed for every controller. Tuned on the scenario's tuning seeds; ``rovpilot tune`` also
scores the start and the best on the held-out seeds.

Objective (lower is better): the mean over K values and tuning seeds of J_case = log10(sum_xyz
MSE, m^2) + log10(sum_xyz MAE, m) + log10(max angle error, deg), plus, for a thruster run
(command signal = thrust), W_ENERGY (0.5) x log10(energy, Wh) + W_CHATTER (1.0) x
chatter_rms_N / (CHATTER_MAX_SHARE f_ref). f_max and f_ref are the larger and the smaller
of the T200's forward and reverse thrust at the vehicle preset's nominal voltage
(``Limits.for_vehicle``; 51.4 N and 39.9 N at 16 V). A candidate is feasible when every
case keeps: RMS demanded force <= MAX_RMS_FORCE (200 N) and moment <= MAX_RMS_MOMENT
(200 N m); and, for a thruster run, peak thrust of every thruster <= f_max, saturation_time
(share of control periods with a thruster at a limit or the supply limit scaling) and
supply_limited_time each <= SAT_MAX_SHARE (0.1), RMS thrust <= RMS_MAX_SHARE (0.5) x f_ref,
chatter_rms_N (RMS period-to-period change of a thruster's thrust) <= CHATTER_MAX_SHARE (0.1)
x f_ref and chatter_hf_share (thrust power above 2 Hz) <= HF_MAX_SHARE (0.3); a value a
case does not report, or reports as NaN, is not bounded. An infeasible candidate scores
PENALTY (1000) + the sum over cases and bounds of (value / bound - 1) for each bound
exceeded: every feasible candidate beats every infeasible one, and among infeasible ones
the smaller excess wins, so the search can climb out of an infeasible start. A diverged,
capsized or collided run (``diverged``), a failing case or a non-finite error scores +inf.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

SPAN_DECADES = 2.0
MAX_RMS_FORCE = 200.0  # N
MAX_RMS_MOMENT = 200.0  # N m
SAT_MAX_SHARE = 0.1  # of the control periods at a thrust limit, or supply limited
RMS_MAX_SHARE = 0.5  # RMS thrust per thruster, of f_ref
CHATTER_MAX_SHARE = 0.1  # RMS period-to-period thrust change, of f_ref
HF_MAX_SHARE = 0.3  # share of thrust power above 2 Hz
W_ENERGY = 0.5  # weight of log10(energy, Wh)
W_CHATTER = 1.0  # weight of chatter_rms / (CHATTER_MAX_SHARE f_ref), 0..1 when feasible
PENALTY = 1000.0  # added to an infeasible candidate's summed excess
GROUPS: tuple[tuple[int, ...], tuple[int, ...]] = ((0, 1, 2), (3, 4, 5))


@dataclass(frozen=True)
class TunedGain:
    """A gain the search moves (per DOF group), and gains that scale with it."""

    name: str
    linked: tuple[str, ...] = ()


TUNING_SPACE: dict[str, tuple[TunedGain, ...]] = {
    "mdsmac": (TunedGain("lambda1", ("lambda_d_max",)), TunedGain("lambda2"),
               TunedGain("k1", ("k1_max", "h_beta")), TunedGain("k2", ("k2_max",)),
               TunedGain("eps"), TunedGain("gamma1"), TunedGain("e0"), TunedGain("tau0")),
    "pid": (TunedGain("omega_n"), TunedGain("zeta"), TunedGain("ki_ratio"),
            TunedGain("i_max")),
    "smc": (TunedGain("lambda"), TunedGain("k"), TunedGain("k_sw"), TunedGain("boundary")),
    "ntsmc": (TunedGain("beta"), TunedGain("k_s"), TunedGain("k_sw"), TunedGain("boundary")),
    "atsmc": (TunedGain("beta"), TunedGain("k_s"), TunedGain("boundary"), TunedGain("k_bar"),
              TunedGain("eps_a"), TunedGain("k_max")),
}
# The integral baselines: their law's space plus the disturbance-estimate rate, as MDSMAC
# tunes eps; pid-ff: PID's space.
TUNING_SPACE.update({
    "smc-i": (*TUNING_SPACE["smc"], TunedGain("eps")),
    "ntsmc-i": (*TUNING_SPACE["ntsmc"], TunedGain("eps")),
    "atsmc-i": (*TUNING_SPACE["atsmc"], TunedGain("eps")),
    "pid-ff": TUNING_SPACE["pid"],
})


def dimension(controller: str) -> int:
    """Number of search coordinates of ``controller``."""
    return 2 * len(TUNING_SPACE[controller])


def budget_for(controller: str, budget: int, per_dim: int | None = None) -> int:
    """Evaluations ``controller`` gets: ``per_dim`` x its ``dimension`` when given (a budget
    proportional to the number of tuned gains: the study protocol), else ``budget`` (the
    same count for every controller)."""
    return budget if per_dim is None else per_dim * dimension(controller)


def candidate_gains(controller: str, base: Mapping[str, np.ndarray],
                    theta: np.ndarray) -> dict[str, list[float]]:
    """Gain overrides for log10 multipliers ``theta`` (length ``dimension``)."""
    out: dict[str, list[float]] = {}
    for j, tg in enumerate(TUNING_SPACE[controller]):
        factor = np.empty(6)
        for g, dofs in enumerate(GROUPS):
            factor[list(dofs)] = 10.0 ** float(theta[2 * j + g])
        for key in (tg.name, *tg.linked):
            out[key] = [float(v) for v in np.asarray(base[key]) * factor]
    return out


@dataclass(frozen=True)
class Limits:
    """Thrust limits of one vehicle (N per thruster): ``f_max`` the larger of the forward
    and reverse T200 thrust at the nominal voltage (a peak above it is impossible),
    ``f_ref`` the smaller (what each thruster gives either way)."""

    f_max: float
    f_ref: float

    @classmethod
    def for_vehicle(cls, vehicle: str) -> Limits:
        """Limits of vehicle preset ``vehicle`` (``params.thrusters`` model and voltage)."""
        from rovpilot.vehicle import t200
        from rovpilot.vehicle.loader import load_vehicle

        fwd, rev = t200.thrust_limits(load_vehicle(vehicle).thrusters.voltage)
        return cls(max(fwd, rev), min(fwd, rev))

    def bounds(self) -> dict[str, float]:
        """The bounds the objective holds a case to, by summary key (for the preset)."""
        return {"rms_force": MAX_RMS_FORCE, "rms_moment": MAX_RMS_MOMENT,
                "peak_thrust_N": self.f_max, "rms_thrust_N": RMS_MAX_SHARE * self.f_ref,
                "chatter_rms_N": CHATTER_MAX_SHARE * self.f_ref,
                "chatter_hf_share": HF_MAX_SHARE}


def _reported(case: Mapping[str, Any], key: str) -> float | None:
    """``case[key]`` as a float (the max of a per-thruster list), or None when the case does
    not report it or reports NaN (e.g. a high-frequency share of a run too short)."""
    value = case.get(key)
    if value is None:
        return None
    v = float(max(value)) if isinstance(value, list | tuple) else float(value)
    return v if math.isfinite(v) or v == math.inf else None


def thruster_run(case: Mapping[str, Any], limits: Limits | None) -> bool:
    """Whether the thruster bounds and effort terms apply: ``limits`` given and the run's
    command signal is thrust (not tau with ideal actuation)."""
    return limits is not None and case.get("chatter_signal") == "thrust"


def excess(case: Mapping[str, Any], limits: Limits | None) -> float:
    """Sum of (value / bound - 1) over the bounds ``case`` exceeds (0.0: feasible); the
    thruster bounds apply to a thruster run (``thruster_run``)."""
    bounds = {"rms_force": MAX_RMS_FORCE, "rms_moment": MAX_RMS_MOMENT}
    if limits is not None and thruster_run(case, limits):
        bounds = {**limits.bounds(), "saturation_time": SAT_MAX_SHARE,
                  "supply_limited_time": SAT_MAX_SHARE}
    total = 0.0
    for key, bound in bounds.items():
        value = _reported(case, key)
        if value is not None and value > bound * (1.0 + 1e-9):
            total += value / bound - 1.0
    return total


def case_score(case: Mapping[str, Any], limits: Limits | None) -> float:
    """Tracking, plus for a thruster run the energy and chattering terms, of one case
    (module docstring); +inf for a non-finite or zero error."""
    mse, mae = sum(case["mse"]), sum(case["mae"])
    ang = max(case["max_angle_error_deg"])
    if not all(math.isfinite(v) and v > 0.0 for v in (mse, mae, ang)):
        return math.inf
    score = math.log10(mse) + math.log10(mae) + math.log10(ang)
    if limits is not None and thruster_run(case, limits):
        energy = _reported(case, "energy_Wh")
        chatter = _reported(case, "chatter_rms_N")
        if energy is not None:
            score += W_ENERGY * math.log10(max(energy, 1e-9))
        if chatter is not None:
            score += W_CHATTER * chatter / (CHATTER_MAX_SHARE * limits.f_ref)
    return score


def objective(cases: Iterable[Mapping[str, Any]], limits: Limits | None = None) -> float:
    """Tuning score of a set of run summaries (see the module docstring); ``limits``: the
    vehicle's thrust limits (None: the force / moment bounds only)."""
    scores, over = [], 0.0
    for c in cases:
        if c.get("diverged") or c.get("capsized"):
            return math.inf
        over += excess(c, limits)
        scores.append(case_score(c, limits))
    if not scores or not all(math.isfinite(v) for v in scores):
        return math.inf
    return PENALTY + over if over > 0.0 else float(np.mean(scores))


Job = tuple[str, str, dict[str, list[float]], tuple[float, ...], tuple[int, ...],
            float | None]


def evaluate(job: Job) -> tuple[float, list[dict[str, Any]]]:
    """Run one candidate - job (scenario, controller, complete gains, K values, seeds,
    duration) - on every (K, seed), stopping at the first failure (+inf); returns
    (objective, summaries). Top-level so worker processes and Dask workers can run it;
    deterministic in the job."""
    return _evaluate(job, stop_at_failure=True)


def evaluate_all(job: Job) -> tuple[float, list[dict[str, Any]]]:
    """Like ``evaluate`` but runs every (K, seed) even after a failure (for the held-out
    report); a case that raises counts as diverged, with its ``error``."""
    return _evaluate(job, stop_at_failure=False)


def _evaluate(job: Job, stop_at_failure: bool) -> tuple[float, list[dict[str, Any]]]:
    from rovpilot.sim.scenarios import get_scenario, run_case

    scenario, controller, gains, K_values, seeds, duration = job
    limits = Limits.for_vehicle(get_scenario(scenario).vehicle)
    cases: list[dict[str, Any]] = []
    for K in K_values:
        for seed in seeds:
            try:
                cases.append(run_case(scenario, controller, K, seed, gains, duration))
            except (ValueError, FloatingPointError) as exc:
                if stop_at_failure:
                    return math.inf, cases
                cases.append({"K": K, "seed": seed, "diverged": True, "error": str(exc)})
            if stop_at_failure and (cases[-1]["diverged"] or cases[-1].get("capsized")):
                return math.inf, cases
    return objective(cases, limits), cases


@dataclass(frozen=True)
class HeldOut:
    """Score of gains on held-out seeds: ``score`` the objective over every case (+inf when
    one failed), ``failed`` of ``total`` cases diverged, capsized or collided, and
    ``survivors`` the objective over the others (how the rest flew)."""

    score: float
    failed: int
    total: int
    survivors: float

    @classmethod
    def of(cls, cases: list[dict[str, Any]], limits: Limits | None) -> HeldOut:
        """From ``evaluate_all``'s cases."""
        bad = [bool(c.get("diverged") or c.get("capsized")) for c in cases]
        ok = [c for c, b in zip(cases, bad, strict=True) if not b]
        return cls(objective(cases, limits), sum(bad), len(cases), objective(ok, limits))

    def text(self) -> str:
        """E.g. ``-3.21 (0/9 failed)`` or ``inf (2/9 failed; others -3.02)``."""
        if not self.failed:
            return f"{self.score:.3f} (0/{self.total} failed)"
        return f"inf ({self.failed}/{self.total} failed; others {self.survivors:.3f})"


Start = str | Mapping[str, Mapping[str, Any]]


def start_gains(controller: str, start: Start) -> dict[str, np.ndarray]:
    """Complete gains of ``controller`` at the search's start: a preset name or TOML path,
    or a mapping controller -> gains (e.g. ``derive_gains(params)``)."""
    from rovpilot.control.gains import load_gains

    if isinstance(start, str):
        return load_gains(controller, start)
    return load_gains(controller, "default", overrides=start[controller])


@dataclass
class SearchResult:
    """Outcome of one controller's search: scores on the tuning seeds, the best multipliers
    and the complete best gains."""

    controller: str
    evaluations: int
    start_score: float
    best_score: float
    best_theta: list[float]
    best_gains: dict[str, list[float]]
    history: list[float]


class Search:
    """One controller's (1, lambda)-ES (module docstring) as ask / tell, so the tuner can
    send the generations of every controller to the executor together: ``ask()`` gives
    the next jobs for ``evaluate`` ([] when the budget is spent), ``tell(scores)`` their
    objectives. The sequence of candidates depends only on the scores told."""

    def __init__(self, controller: str, budget: int, *, scenario: str,
                 K_values: tuple[float, ...], seeds: tuple[int, ...], batch: int = 4,
                 sigma0: float = 0.4, rng_seed: int = 0, duration: float | None = None,
                 start: Start = "default") -> None:
        if budget < 1:
            raise ValueError("tuning budget must be >= 1 evaluation")
        self.controller, self.budget, self.batch = controller, budget, batch
        self.scenario, self.K_values, self.seeds = scenario, tuple(K_values), tuple(seeds)
        self.duration = duration
        self.base = start_gains(controller, start)
        self.rng = np.random.default_rng(rng_seed)
        self.sigma = sigma0
        self.used = 0
        self.best = math.inf
        self.start_score = math.inf
        self.best_theta = np.zeros(dimension(controller))
        self.history: list[float] = []
        self._pending: list[np.ndarray] = []

    def gains(self, theta: np.ndarray) -> dict[str, list[float]]:
        """Complete gains at multipliers ``theta`` (the start's, tuned ones moved)."""
        out = {k: [float(v) for v in np.asarray(a)] for k, a in self.base.items()}
        out.update(candidate_gains(self.controller, self.base, theta))
        return out

    def job(self, theta: np.ndarray, seeds: tuple[int, ...] | None = None) -> Job:
        """The ``evaluate`` job of ``theta`` (on the tuning seeds unless ``seeds``)."""
        return (self.scenario, self.controller, self.gains(theta), self.K_values,
                self.seeds if seeds is None else tuple(seeds), self.duration)

    @property
    def done(self) -> bool:
        """Whether the budget is spent."""
        return self.used >= self.budget and not self._pending

    def ask(self) -> list[Job]:
        """Jobs of the next generation (the start alone first); [] when done."""
        if self._pending:
            raise RuntimeError("tell() the scores of the last ask() first")
        if self.used >= self.budget:
            return []
        if self.used == 0:
            self._pending = [self.best_theta.copy()]
        else:
            n = min(self.batch, self.budget - self.used)
            dim = len(self.best_theta)
            self._pending = [np.clip(self.best_theta + self.sigma * self.rng.standard_normal(
                dim), -SPAN_DECADES, SPAN_DECADES) for _ in range(n)]
        return [self.job(t) for t in self._pending]

    def tell(self, scores: list[float]) -> None:
        """Objectives of the last ``ask()``'s jobs, in order."""
        thetas, self._pending = self._pending, []
        if len(scores) != len(thetas):
            raise ValueError(f"expected {len(thetas)} scores, got {len(scores)}")
        first = self.used == 0
        self.used += len(thetas)
        k = int(np.argmin(scores))
        if first:
            self.best = self.start_score = float(scores[0])
        elif scores[k] < self.best:
            self.best, self.best_theta = float(scores[k]), thetas[k]
            self.sigma = min(self.sigma * 1.3, 1.0)
        else:
            self.sigma = max(self.sigma * 0.8, 0.02)
        self.history.append(self.best)

    def result(self) -> SearchResult:
        """The outcome so far."""
        return SearchResult(self.controller, self.used, self.start_score, self.best,
                            [float(v) for v in self.best_theta], self.gains(self.best_theta),
                            list(self.history))


def search_all(searches: list[Search],
               run_batch: Callable[[list[Job]], list[tuple[float, list[dict[str, Any]]]]],
               on_evaluation: Callable[[int], object] | None = None) -> list[SearchResult]:
    """Run ``searches`` to their budgets, each generation of every search in one
    ``run_batch`` call (the executor's ``map`` of ``evaluate``); the same results as running
    them one after the other."""
    while not all(s.done for s in searches):
        asked = [(s, s.ask()) for s in searches if not s.done]
        flat = [job for _, jobs in asked for job in jobs]
        results = run_batch(flat)
        i = 0
        for s, jobs in asked:
            s.tell([r[0] for r in results[i:i + len(jobs)]])
            i += len(jobs)
        if on_evaluation:
            on_evaluation(len(flat))
    return [s.result() for s in searches]


def search(controller: str, budget: int,
           run_batch: Callable[[list[Job]], list[tuple[float, list[dict[str, Any]]]]], *,
           scenario: str, K_values: tuple[float, ...], seeds: tuple[int, ...], batch: int = 4,
           sigma0: float = 0.4, rng_seed: int = 0, duration: float | None = None,
           start: Start = "default",
           on_evaluation: Callable[[int], object] | None = None) -> SearchResult:
    """Tune ``controller`` with ``budget`` evaluations; ``run_batch`` maps a list of
    ``evaluate`` jobs to their results; ``start`` is the gain preset (or derived gains)
    the multipliers apply to."""
    s = Search(controller, budget, scenario=scenario, K_values=K_values, seeds=seeds,
               batch=batch, sigma0=sigma0, rng_seed=rng_seed, duration=duration, start=start)
    return search_all([s], run_batch, on_evaluation)[0]


def objective_text() -> str:
    """The objective paragraph of this module's docstring, on one line (for gain files)."""
    doc = __doc__ or ""
    return " ".join(doc.split("Objective")[1].split("\n\n")[0].split()) if doc else ""


def gain_file(results: list[SearchResult], held: Mapping[str, tuple[HeldOut, HeldOut]], *,
              name: str, command: str, scenario: Any, start: str, budget: int, batch: int,
              search_seed: int, K_values: Iterable[float], limits: Limits,
              budget_per_dim: int | None = None) -> str:
    """The gain preset file (TOML text) of a finished tuning run: one complete, unrounded
    gain table per controller (exactly the gains evaluated), and a ``[tuning]`` table with
    how they were found (``command``, ``scenario``, the ``start`` gains, search budget and
    seeds), the objective, bounds, weights and the scores (tuning and ``held``-out seeds,
    start and best). The file extends the ``start`` preset when that is a shipped preset
    name (so a controller it has no table for keeps the start's gains), else ``default``."""
    import tomli_w

    from rovpilot.control.gains import gains_to_toml_table, list_gain_presets

    held_out = tuple(scenario.seeds)
    budget_text: dict[str, int] = ({"budget": budget} if budget_per_dim is None
                                   else {"budget_per_dim": budget_per_dim})
    doc: dict[str, Any] = {
        "format": 1,
        "name": name,
        "description": (f"Gains from `{command}`: same search for every controller, tuning "
                        "seeds " + " ".join(map(str, scenario.tuning_seeds)) + ", held-out "
                        "seeds " + " ".join(map(str, held_out))),
        "extends": start if start in list_gain_presets() else "default",
        "tuning": {
            "command": command, "scenario": scenario.name, "vehicle": scenario.vehicle,
            "start": start, **budget_text, "batch": batch,
            "search_seed": search_seed, "tuning_seeds": list(scenario.tuning_seeds),
            "held_out_seeds": list(held_out), "K": list(K_values),
            "objective": objective_text(),
            "bounds": {**limits.bounds(), "saturation_share": SAT_MAX_SHARE,
                       "supply_limited_share": SAT_MAX_SHARE},
            "weights": {"energy": W_ENERGY, "chatter": W_CHATTER, "penalty": PENALTY},
            "scores": {r.controller: {
                "start": r.start_score, "best": r.best_score, "evaluations": r.evaluations,
                **{f"held_out_{which}{key}": value
                   for which, h in zip(("start", "best"), held[r.controller], strict=True)
                   for key, value in (("", h.score), ("_failed", h.failed),
                                      ("_cases", h.total), ("_others", h.survivors))}}
                for r in results},
        },
    }
    for r in results:  # complete, unrounded tables: exactly the gains evaluated
        doc[r.controller] = gains_to_toml_table(
            {k: np.asarray(v) for k, v in r.best_gains.items()}, digits=None)
    header = (f"# Written by `{command}` - regenerate, do not edit by hand.\n"
              f"# Multipliers searched in log space on the {start} gains; complete tables, "
              "objective and scores below; see rovpilot/sim/tuning.py.\n")
    return header + tomli_w.dumps(doc)
