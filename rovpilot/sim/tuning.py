"""Fair tuning: every controller gets the same search - the same number of closed-loop
evaluations of the same objective on the same tuning seeds - over its own gains.

Search space: for each tuned gain, two log10 multipliers on the scenario's starting preset
(``Scenario.tuning_start``, e.g. ``ideal-1khz``),
one for the translational DOF (x, y, z) and one for the rotational DOF (roll, pitch,
yaw), each within +-``SPAN_DECADES``. Gains listed as linked follow their gain's
multiplier (e.g. a projection bound scales with its nominal gain).

Search: a (1, lambda) evolution strategy in that log space with step-size adaptation:
start at the defaults, each generation draws ``batch`` candidates around the best so far
(normal, sigma decades, clipped to the box), keeps the best; sigma grows by 1.3 after a
generation that improved and shrinks by 0.8 otherwise. Same budget, batch and random
seed for every controller.

Objective (lower is better), mean over K values and tuning seeds of
    log10(sum_xyz MSE) + log10(sum_xyz MAE) + log10(max angle error, deg),
with +inf for a diverged run or one whose RMS demanded force exceeds ``MAX_RMS_FORCE``
or moment ``MAX_RMS_MOMENT`` in any case: 200 N is about what the paper-rov thrusters
deliver in surge, and about twice what cancelling the K = 100 disturbance takes (its RMS
is K / sqrt(3) per DOF), so no controller wins by chattering with unbounded effort.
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


def dimension(controller: str) -> int:
    """Number of search coordinates of ``controller``."""
    return 2 * len(TUNING_SPACE[controller])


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


def objective(cases: Iterable[Mapping[str, Any]]) -> float:
    """Tuning score of a set of run summaries (see the module docstring)."""
    scores = []
    for c in cases:
        if c["diverged"] or c["rms_force"] > MAX_RMS_FORCE or c["rms_moment"] > MAX_RMS_MOMENT:
            return math.inf
        mse, mae = sum(c["mse"]), sum(c["mae"])
        ang = max(c["max_angle_error_deg"])
        if not all(math.isfinite(v) and v > 0.0 for v in (mse, mae, ang)):
            return math.inf
        scores.append(math.log10(mse) + math.log10(mae) + math.log10(ang))
    return float(np.mean(scores)) if scores else math.inf


def evaluate(job: tuple[str, str, dict[str, list[float]], tuple[float, ...], tuple[int, ...],
                        float | None]) -> tuple[float, list[dict[str, Any]]]:
    """Run one candidate on every (K, seed); returns (objective, summaries).
    Top-level so worker processes can run it."""
    from rovpilot.sim.scenarios import run_case

    scenario, controller, overrides, K_values, seeds, duration = job
    cases = []
    for K in K_values:
        for seed in seeds:
            try:
                cases.append(run_case(scenario, controller, K, seed, overrides, duration))
            except (ValueError, FloatingPointError):
                return math.inf, cases
            if cases[-1]["diverged"]:
                return math.inf, cases
    return objective(cases), cases


@dataclass
class SearchResult:
    """Outcome of one controller's search."""

    controller: str
    evaluations: int
    start_score: float
    best_score: float
    best_theta: list[float]
    best_gains: dict[str, list[float]]
    history: list[float]


def search(controller: str, budget: int, run_batch: Callable[[list[Any]], list[tuple[float,
           list[dict[str, Any]]]]], *, scenario: str, K_values: tuple[float, ...],
           seeds: tuple[int, ...], batch: int = 4, sigma0: float = 0.4, rng_seed: int = 0,
           duration: float | None = None, start: str = "default",
           on_evaluation: Callable[[int], None] | None = None) -> SearchResult:
    """Tune ``controller`` with ``budget`` evaluations; ``run_batch`` maps a list of
    ``evaluate`` jobs to their results (serially or on a process pool); ``start`` is the
    gain preset the multipliers apply to."""
    from rovpilot.control.gains import load_gains

    if budget < 1:
        raise ValueError("tuning budget must be >= 1 evaluation")
    base = load_gains(controller, start)
    dim = dimension(controller)
    rng = np.random.default_rng(rng_seed)

    def job(theta: np.ndarray) -> tuple[Any, ...]:
        return (scenario, controller, candidate_gains(controller, base, theta), K_values,
                seeds, duration)

    best_theta = np.zeros(dim)
    best = run_batch([job(best_theta)])[0][0]
    start = best
    used = 1
    history = [best]
    if on_evaluation:
        on_evaluation(1)
    sigma = sigma0
    while used < budget:
        n = min(batch, budget - used)
        thetas = [np.clip(best_theta + sigma * rng.standard_normal(dim), -SPAN_DECADES,
                          SPAN_DECADES) for _ in range(n)]
        results = run_batch([job(t) for t in thetas])
        used += n
        if on_evaluation:
            on_evaluation(n)
        scores = [r[0] for r in results]
        k = int(np.argmin(scores))
        if scores[k] < best:
            best, best_theta = scores[k], thetas[k]
            sigma = min(sigma * 1.3, 1.0)
        else:
            sigma = max(sigma * 0.8, 0.02)
        history.append(best)
    return SearchResult(controller, used, start, best, [float(v) for v in best_theta],
                        candidate_gains(controller, base, best_theta), history)
