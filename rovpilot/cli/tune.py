"""``rovpilot tune``: give every controller the same search budget on the tuning seeds
of a scenario (``rovpilot.sim.tuning``), score the start and the best gains on the held-out
seeds, and write the best gains as a preset: to ``--output`` or to the user's config
directory (``$XDG_CONFIG_HOME/rovpilot/gains/tuned.toml``, ``<vehicle>.toml`` for a scenario
on another vehicle than paper-rov), never into the installed package, whose presets are
read-only. The generations of every controller go to the executor together
(``--workers``, ``--scheduler``)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from rovpilot.cli.common import (
    UserError,
    check_output_file,
    nonnegative_float,
    nonnegative_int,
    positive_float,
    positive_int,
)
from rovpilot.cli.engine import add_engine_arguments, open_engine
from rovpilot.exceptions import ExitCode


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``tune`` sub-command."""
    p = subparsers.add_parser(
        "tune", help="tune every controller with the same search budget",
        description="Same number of closed-loop evaluations, same objective, same tuning "
                    "seeds for every controller; writes a gain preset (TOML).")
    p.add_argument("--scenario", default="paper-table2", help="scenario (default paper-table2)")
    p.add_argument("--controllers", nargs="+", default=None, help="subset of controllers")
    p.add_argument("--budget", type=positive_int, default=120,
                   help="evaluations per controller (default 120)")
    p.add_argument("--budget-per-dim", type=positive_int, default=None, metavar="N",
                   help="instead of --budget: N evaluations per search coordinate, so each "
                        "controller's budget is proportional to its number of tuned gains "
                        "(the study protocol)")
    p.add_argument("--batch", type=positive_int, default=4,
                   help="candidates per generation (default 4)")
    add_engine_arguments(p)
    p.add_argument("--start", default=None, metavar="PRESET",
                   help="gain preset (name or TOML file) the search starts from, or 'derived' "
                        "(the rule for a new vehicle, derive_gains); default: the scenario's "
                        "start, else the vehicle's shipped preset, else 'derived'")
    p.add_argument("--seed", type=nonnegative_int, default=0,
                   help="random seed of the search (default 0)")
    p.add_argument("--duration", type=positive_float, default=None,
                   help="override duration (s)")
    p.add_argument("--K", dest="K", nargs="+", type=nonnegative_float, default=None,
                   help="disturbance levels to tune on, >= 0 (default: the scenario's)")
    p.add_argument("--output", type=Path, default=None,
                   help="TOML to write (default: tuned.toml in the user config directory, "
                        "$XDG_CONFIG_HOME/rovpilot/gains/ or ~/.config/rovpilot/gains/); "
                        "use it with --gains FILE")
    p.add_argument("--force", action="store_true",
                   help="replace an existing --output file (the old one is kept as .bak)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def config_dir() -> Path:
    """The user's rovpilot gain folder: ``$XDG_CONFIG_HOME/rovpilot/gains`` (default
    ``~/.config``)."""
    import os

    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "rovpilot" / "gains"


def default_output(name: str = "tuned") -> Path:
    """Where ``tune`` writes without ``--output``: ``NAME.toml`` in ``config_dir()``
    (``tuned``, or the vehicle's name for a scenario on another vehicle than paper-rov)."""
    return config_dir() / f"{name}.toml"


def package_dir() -> Path:
    """The installed rovpilot package (its presets are read-only)."""
    import rovpilot

    return Path(rovpilot.__file__).resolve().parent


def is_source_checkout() -> bool:
    """Whether rovpilot runs from a source checkout (``pyproject.toml`` beside the package),
    where a maintainer may regenerate a shipped preset."""
    return (package_dir().parent / "pyproject.toml").is_file()


def check_target(path: Path, force: bool) -> Path:
    """Refuse the package's own files (an installed package always; a source checkout
    without ``force``) and existing files without ``force``; create the config folder for
    the default target. Raises ``UserError``."""
    resolved = path.expanduser().resolve()
    if resolved.is_relative_to(package_dir()) and not (force and is_source_checkout()):
        hint = " (in a source checkout, --force regenerates a shipped preset)" \
            if is_source_checkout() else ""
        raise UserError(f"--output {path}: inside the installed rovpilot package; its "
                        f"presets are read-only - write elsewhere and pass --gains FILE{hint}")
    if path.parent == config_dir():
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"cannot create {path.parent}: {exc.strerror or exc}") from None
    check_output_file(path, "--output", ("toml",))
    if path.exists() and not force:
        raise UserError(f"--output {path} exists; --force replaces it (keeping a .bak)")
    return path


def tuning_start(scenario: Any, given: str | None) -> tuple[str, Any]:
    """(label, start) of the search: ``given`` ('derived' or a preset), else the scenario's
    ``tuning_start`` when it is not ``default``, else the vehicle's shipped preset
    (``gains_for_vehicle``; ``default`` for paper-rov), else the derived gains."""
    from rovpilot.control.gains import REFERENCE_VEHICLE, derive_gains, gains_for_vehicle
    from rovpilot.vehicle.loader import load_vehicle

    choice = given or (scenario.tuning_start if scenario.tuning_start != "default" else None)
    if choice is None:
        choice = gains_for_vehicle(scenario.vehicle) or (
            "default" if scenario.vehicle == REFERENCE_VEHICLE else "derived")
    if choice == "derived":
        return "derived", derive_gains(load_vehicle(scenario.vehicle))
    return choice, choice


def command_line(args: argparse.Namespace, scenario: str) -> str:
    """The ``rovpilot tune`` command that reproduces this search (engine options left out:
    they do not change the result)."""
    budget = (f"--budget-per-dim {args.budget_per_dim}" if args.budget_per_dim
              else f"--budget {args.budget}")
    parts = ["rovpilot tune", f"--scenario {scenario}", budget,
             f"--batch {args.batch}", f"--seed {args.seed}"]
    if args.controllers:
        parts.append("--controllers " + " ".join(args.controllers))
    if args.K:
        parts.append("--K " + " ".join(f"{k:g}" for k in args.K))
    if args.duration is not None:
        parts.append(f"--duration {args.duration:g}")
    if args.start:
        parts.append(f"--start {args.start}")
    return " ".join(parts)


def run(args: argparse.Namespace) -> int:
    """Tune, score on held-out seeds, write the preset, print a summary; 0 on success, 2 on
    bad arguments."""
    import numpy as np
    from tqdm import tqdm

    from rovpilot.control import CONTROLLER_NAMES
    from rovpilot.control.gains import REFERENCE_VEHICLE, GainConfigError
    from rovpilot.sim import tuning
    from rovpilot.sim.scenarios import get_scenario

    try:
        scenario = get_scenario(args.scenario)
    except ValueError as exc:
        print(f"rovpilot tune: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    controllers = tuple(args.controllers or CONTROLLER_NAMES)
    unknown = [c for c in controllers if c not in CONTROLLER_NAMES]
    if unknown:
        raise UserError(f"unknown controllers {', '.join(unknown)}; known: "
                        f"{', '.join(CONTROLLER_NAMES)}")
    name = "tuned" if scenario.vehicle == REFERENCE_VEHICLE else scenario.vehicle
    out_path = check_target(args.output or default_output(name), args.force)
    label, start_at = tuning_start(scenario, args.start)
    K_values = tuple(args.K or scenario.K_values)
    budgets = {c: tuning.budget_for(c, args.budget, args.budget_per_dim) for c in controllers}
    try:
        searches = [tuning.Search(c, budgets[c], scenario=scenario.name,
                                  K_values=K_values, seeds=scenario.tuning_seeds,
                                  batch=args.batch, rng_seed=args.seed,
                                  duration=args.duration, start=start_at)
                    for c in controllers]
    except GainConfigError as exc:
        raise UserError(f"--start {label}: {exc}") from None
    held_out = tuple(scenario.seeds)
    total = sum(b + 2 for b in budgets.values())
    begin = time.perf_counter()
    with open_engine(args) as ex, tqdm(total=total, desc="tune", file=sys.stderr,
                                       disable=args.no_progress) as bar:
        def run_batch(jobs: list[Any]) -> list[tuple[float, list[dict[str, Any]]]]:
            return ex.map(tuning.evaluate, jobs, on_done=bar.update)

        results = tuning.search_all(searches, run_batch)
        checks = ex.map(tuning.evaluate_all,
                        [job for s, r in zip(searches, results, strict=True)
                         for job in (s.job(np.zeros_like(s.best_theta), held_out),
                                     s.job(np.asarray(r.best_theta), held_out))],
                        on_done=bar.update)
    wall = time.perf_counter() - begin
    limits = tuning.Limits.for_vehicle(scenario.vehicle)
    held = {r.controller: (tuning.HeldOut.of(checks[2 * i][1], limits),
                           tuning.HeldOut.of(checks[2 * i + 1][1], limits))
            for i, r in enumerate(results)}
    command = command_line(args, scenario.name)
    text = tuning.gain_file(results, held, name=out_path.stem, command=command,
                            scenario=scenario, start=label, budget=args.budget,
                            batch=args.batch, search_seed=args.seed, K_values=K_values,
                            limits=limits, budget_per_dim=args.budget_per_dim)
    if out_path.exists():
        backup = out_path.with_suffix(out_path.suffix + ".bak")
        out_path.replace(backup)
        print(f"kept the previous {out_path.name} as {backup}", file=sys.stderr)
    out_path.write_text(text, encoding="utf-8")
    print(f"objective (lower is better) on tuning seeds "
          f"{' '.join(map(str, scenario.tuning_seeds))} and held-out seeds "
          f"{' '.join(map(str, held_out))}; start: {label}")
    for r in results:
        h0, h1 = held[r.controller]
        print(f"{r.controller:7s} {r.evaluations:4d} evaluations  tuning {r.start_score:9.3f} "
              f"-> {r.best_score:9.3f}   held-out {h0.text()} -> {h1.text()}")
    print(f"wrote {out_path} in {wall:.0f} s; use it with --gains {out_path}")
    return ExitCode.OK
