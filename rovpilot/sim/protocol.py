"""The study protocol (docs/control.md, "The study"): final seeds no one developed on,
and per-seed statistics of a comparison.

Seeds: ``study_seeds(salt, n)`` derives n seeds from a committed salt (SHA-256 of
``salt/i``), in [SEED_FLOOR, 2^31 - 7920), skipping every development seed and the seeds a case
derives from one (sensors use seed + 1, the noisy-truth estimator seed + 7919). The salt is
fixed before the final tables are run and never used while tuning, so the seeds are
reproducible but were not looked at.

Statistics: ``seed_statistics`` reduces the cases of a comparison to, per (K,
controller), the per-seed score (sum of the x, y, z MSE, m^2; +inf for a diverged,
capsized or crashed run), its median, worst case and mean over seeds, and the number of
seeds on which the controller has the lowest score (wins; a tie gives each a win).

Gains: every controller is tuned per vehicle on the same budget per search coordinate
(``rovpilot tune --budget-per-dim N``, development seeds only), one preset per vehicle and
controller, ``<set>-<vehicle>-<controller>.toml`` beside the other presets (set ``study``).
``gains_for_set`` picks them for a comparison; an ablation takes MDSMAC's (its gain
table), and a controller with no preset in the set keeps the scenario's gains.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

#: The committed salt of the study's final seeds.
STUDY_SALT = "rovpilot-controller-study-1"
#: Number of final seeds of the study (the protocol asks for at least 10).
STUDY_SEEDS = 10
#: Smallest study seed: far above every seed used while developing.
SEED_FLOOR = 100_000
#: Seeds used while developing (tests, docs, presets, tuning, exploration): never final.
DEVELOPMENT_SEEDS: frozenset[int] = frozenset(
    {*range(0, 34), *range(101, 106), *range(211, 214), *range(301, 304)})
#: Offsets at which a case derives further seeds from its seed (sensor suite, estimator).
DERIVED_OFFSETS: tuple[int, ...] = (0, 1, 7919)


#: The gain set of the study's tuned presets (``study-<vehicle>-<controller>.toml``).
STUDY_GAINS_SET = "study"


def gains_set_preset(gains_set: str, vehicle: str, controller: str) -> str:
    """Name of ``controller``'s preset in ``gains_set`` for vehicle preset ``vehicle``
    (an MDSMAC ablation reads MDSMAC's)."""
    from rovpilot.control.gains import gain_table

    return f"{gains_set}-{vehicle}-{gain_table(controller)}"


def gains_for_set(gains_set: str, vehicle: str, controllers: Iterable[str],
                  fallback: str) -> dict[str, str]:
    """Per controller: its preset in ``gains_set`` when shipped, else ``fallback``."""
    from rovpilot.control.gains import list_gain_presets

    shipped = set(list_gain_presets())
    out: dict[str, str] = {}
    for c in controllers:
        name = gains_set_preset(gains_set, vehicle, c)
        out[c] = name if name in shipped else fallback
    return out


def is_development_seed(seed: int) -> bool:
    """Whether ``seed``, or a seed a case derives from it, is a development seed."""
    return any(seed + k in DEVELOPMENT_SEEDS or seed - k in DEVELOPMENT_SEEDS
               for k in DERIVED_OFFSETS)


def study_seeds(salt: str = STUDY_SALT, n: int = STUDY_SEEDS) -> tuple[int, ...]:
    """``n`` distinct seeds derived from ``salt`` (module docstring); ValueError for n < 1."""
    if n < 1:
        raise ValueError(f"need at least one seed, got {n}")
    out: list[int] = []
    i = 0
    span = 2**31 - max(DERIVED_OFFSETS) - 1 - SEED_FLOOR  # derived seeds stay below 2^31
    while len(out) < n:
        digest = hashlib.sha256(f"{salt}/{i}".encode()).digest()
        seed = SEED_FLOOR + int.from_bytes(digest[:8], "big") % span
        i += 1
        if seed not in out and not is_development_seed(seed):
            out.append(seed)
    return tuple(out)


def case_score(case: Mapping[str, Any]) -> float:
    """Per-seed score of one case: sum of the x, y, z MSE (m^2); +inf when the run
    diverged, capsized, crashed or failed."""
    if case.get("diverged") or case.get("capsized") or case.get("collision") or \
            "mse" not in case:
        return math.inf
    value = float(sum(case["mse"]))
    return value if math.isfinite(value) else math.inf


def seed_statistics(cases: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (K, controller): ``scores`` by seed, ``median``, ``worst``, ``mean`` (inf when
    a seed failed), ``wins`` (seeds with the lowest score among the controllers),
    ``failed`` and ``worst_seed``; sorted by K, then median."""
    table: dict[float, dict[str, dict[int, float]]] = {}
    for c in cases:
        table.setdefault(float(c["K"]), {}).setdefault(str(c["controller"]), {})[
            int(c["seed"])] = case_score(c)
    out: list[dict[str, Any]] = []
    for K, by_ctrl in sorted(table.items()):
        seeds = sorted({s for scores in by_ctrl.values() for s in scores})
        best = {s: min(sc.get(s, math.inf) for sc in by_ctrl.values()) for s in seeds}
        rows = []
        for ctrl, scores in by_ctrl.items():
            vals = np.array([scores.get(s, math.inf) for s in seeds])
            worst_i = int(np.argmax(vals))
            rows.append({
                "K": K, "controller": ctrl, "seeds": seeds,
                "scores": [float(v) for v in vals],
                "median": float(np.median(vals)), "worst": float(vals[worst_i]),
                "worst_seed": seeds[worst_i], "mean": float(np.mean(vals)),
                "wins": sum(1 for s in seeds
                            if math.isfinite(best[s]) and scores.get(s, math.inf) <= best[s]),
                "failed": int(np.sum(~np.isfinite(vals))),
            })
        out.extend(sorted(rows, key=lambda r: (r["median"], r["controller"])))
    return out


def _mm2(value: float) -> str:
    return "failed" if not math.isfinite(value) else f"{value * 1e6:.1f}"


def statistics_table(rows: Sequence[Mapping[str, Any]], markdown: bool = False) -> str:
    """``seed_statistics`` rows as a table per K: median, worst (and its seed), mean of the
    per-seed sum of x, y, z MSE in mm^2, wins and failures out of the seeds."""
    lines: list[str] = []
    head = ("controller", "median mm^2", "worst mm^2 (seed)", "mean mm^2", "wins", "failed")
    for K in sorted({float(r["K"]) for r in rows}):
        group = [r for r in rows if float(r["K"]) == K]
        n = len(group[0]["seeds"])
        lines.append(f"K = {K:g}: sum of x, y, z MSE per seed over {n} seeds")
        cells = [(str(r["controller"]), _mm2(r["median"]),
                  f"{_mm2(r['worst'])} ({r['worst_seed']})", _mm2(r["mean"]),
                  f"{r['wins']}/{n}", f"{r['failed']}/{n}") for r in group]
        if markdown:
            lines.append("")  # a markdown table starts after a blank line
            lines.append("| " + " | ".join(head) + " |")
            lines.append("|" + "|".join("---" for _ in head) + "|")
            lines.extend("| " + " | ".join(c) + " |" for c in cells)
        else:
            widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(head)]
            lines.append("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)))
            lines.extend("  ".join(v.ljust(w) for v, w in zip(c, widths, strict=True))
                         for c in cells)
        lines.append("")
    return "\n".join(lines)
