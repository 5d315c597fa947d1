"""``rovpilot compare SCENARIO``: run a named scenario (docs/experiments.md S1, S5) for every
controller, K and held-out seed on worker processes or a Dask cluster
(``rovpilot.sim.executor``); print the tables beside the paper's Table 2 and the bar (or
one JSON object with ``--json``)."""

from __future__ import annotations

import argparse
import json
import sys
import time

from rovpilot.cli.common import (
    nonnegative_float,
    nonnegative_int,
    positive_float,
    positive_int,
)
from rovpilot.cli.engine import add_engine_arguments, engine_text, run_on_engine
from rovpilot.exceptions import ExitCode


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``compare`` sub-command."""
    from rovpilot.sim.scenarios import SCENARIOS

    p = subparsers.add_parser(
        "compare", help="compare controllers on a named scenario (paper Table 2, ...)",
        description="Run a scenario for each controller, disturbance K and held-out seed; "
                    f"scenarios: {', '.join(SCENARIOS)}.")
    p.add_argument("scenario", help="scenario name")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--markdown", action="store_true", help="print markdown tables")
    add_engine_arguments(p)
    which = p.add_mutually_exclusive_group()
    which.add_argument("--gains", default=None,
                       help="gain preset name or TOML file (default: the scenario's, e.g. "
                            "tuned for paper-table2)")
    which.add_argument("--gains-set", default=None, metavar="SET",
                       help="per-controller presets SET-<vehicle>-<controller> (e.g. study: "
                            "each controller tuned per vehicle on the same budget per gain); "
                            "an ablation takes MDSMAC's, a controller without one the "
                            "scenario's gains")
    p.add_argument("--controllers", nargs="+", default=None, help="subset of controllers")
    p.add_argument("--K", dest="K", nargs="+", type=nonnegative_float, default=None,
                   help="disturbance levels, >= 0 (default: the scenario's)")
    p.add_argument("--seeds", nargs="+", type=nonnegative_int, default=None,
                   help="seeds (default: the scenario's held-out seeds)")
    p.add_argument("--protocol", choices=("study",), default=None,
                   help="study: the final seeds of the controller study (derived from the "
                        "committed salt, never used in development; overrides --seeds) and "
                        "per-seed wins, median and worst case beside the means")
    p.add_argument("--study-seeds", type=positive_int, default=None, metavar="N",
                   help="number of study seeds (default 10)")
    p.add_argument("--duration", type=positive_float, default=None,
                   help="override duration (s of vehicle time, > 0)")
    p.add_argument("--strict", action="store_true", help="exit 1 when the bar is missed")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _scenario_gains(name: str) -> str:
    from rovpilot.control.gains import list_gain_presets

    return name if name in list_gain_presets() else "default"


def run(args: argparse.Namespace) -> int:
    """Run the comparison; returns 0 (1 with --strict when the bar misses, 2 on bad
    arguments)."""
    from rovpilot.control import ALL_CONTROLLERS
    from rovpilot.sim import protocol, report
    from rovpilot.sim.executor import run_case_job
    from rovpilot.sim.scenarios import aggregate, get_scenario

    try:
        scenario = get_scenario(args.scenario)
    except ValueError as exc:
        print(f"rovpilot compare: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    controllers = tuple(args.controllers or scenario.controllers)
    unknown = [c for c in controllers if c not in ALL_CONTROLLERS]
    if unknown:
        print(f"rovpilot compare: unknown controllers {unknown}; known: "
              f"{', '.join(ALL_CONTROLLERS)}", file=sys.stderr)
        return ExitCode.USAGE
    gains = args.gains or _scenario_gains(scenario.default_gains)
    Ks = tuple(args.K or scenario.K_values)
    seeds = tuple(args.seeds or scenario.seeds)
    if args.protocol == "study":
        seeds = protocol.study_seeds(protocol.STUDY_SALT,
                                     args.study_seeds or protocol.STUDY_SEEDS)
    per_controller = (protocol.gains_for_set(args.gains_set, scenario.vehicle, controllers,
                                             str(gains))
                      if args.gains_set else {c: str(gains) for c in controllers})
    jobs = [(scenario.name, c, K, s, per_controller[c], args.duration)
            for c in controllers for K in Ks for s in seeds]
    start = time.perf_counter()
    cases = run_on_engine(args, run_case_job, jobs, scenario.name)
    wall = time.perf_counter() - start
    order = {c: i for i, c in enumerate(controllers)}
    results = sorted(aggregate(cases), key=lambda r: (r["K"], order[r["controller"]]))
    checks = report.check_bar(results) if scenario.bar else []
    missed = any(not c.passed for c in checks)
    gains_used = {c: scenario.gains_override.get(c, per_controller[c]) for c in controllers}
    stats = protocol.seed_statistics(cases) if args.protocol else []
    if args.json:
        out = {"scenario": scenario.name, "description": scenario.description,
               "duration": args.duration or scenario.duration, "plant_dt": scenario.plant_dt,
               "control_period": scenario.control_period, "actuation": scenario.actuation,
               "seeds": list(seeds), "gains": gains_used, "wall_time_s": wall,
               "results": results, "bar": [c.as_dict() for c in checks],
               "bar_passed": not missed if checks else None,
               "protocol": args.protocol, "salt": protocol.STUDY_SALT if args.protocol
               else None, "seed_statistics": stats,
               "cases": sorted(cases, key=lambda c: (c["K"], order[c["controller"]],
                                                     c["seed"]))}
        print(json.dumps(out))
    else:
        print(f"{scenario.name}: {scenario.description}")
        print(f"duration {args.duration or scenario.duration:g} s, plant step "
              f"{scenario.plant_dt:g} s, control period {scenario.control_period:g} s, "
              f"actuation {scenario.actuation}, seeds {' '.join(map(str, seeds))}, gains "
              + ", ".join(f"{c}={g}" for c, g in gains_used.items()))
        paper_rows = scenario.mission is None  # the paper's rows beside its own helix only
        print(report.markdown_table(results, paper_rows) if args.markdown
              else report.text_table(results, paper_rows))
        if scenario.crash_depth is not None:
            print(f"wall contact (penetration up to {scenario.crash_depth:g} m is contact, "
                  "deeper a crash):")
            item = "- " if args.markdown else "  "
            if args.markdown:
                print()  # a markdown list starts after a blank line
            for r in results:
                print(f"{item}K = {r['K']:g} {r['controller']}: {r.get('contacts', 0)} contacts, "
                      f"{r.get('contact_time_s', 0.0):.2f} s in contact per run, deepest "
                      f"{1000.0 * r.get('max_penetration_m', 0.0):.1f} mm, crashed: "
                      f"{'yes' if r.get('collided') else 'no'}")
            print()
        if stats:
            print(protocol.statistics_table(stats, args.markdown))
        if scenario.monitor_every:
            for c in sorted(cases, key=lambda c: c["seed"]):
                print(f"{c['controller']} seed {c['seed']}: adaptive-state extremes")
                for key, ext in c["state_extremes"].items():
                    if key in ("s", "e", "frozen"):
                        continue
                    print(f"  {key:10s} min {', '.join(f'{v:.4g}' for v in ext['min'])}")
                    print(f"  {'':10s} max {', '.join(f'{v:.4g}' for v in ext['max'])}")
        if checks:
            print(report.bar_text(checks))
        print(f"wall time {wall:.1f} s on {engine_text(args)}")
    return ExitCode.FAILED if (args.strict and missed) else ExitCode.OK
