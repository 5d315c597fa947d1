"""``rovpilot tune``: give every controller the same search budget on the tuning seeds
of a scenario (``rovpilot.sim.tuning``) and write the best gains as a preset: to ``--output``
or to the user's config directory (``$XDG_CONFIG_HOME/rovpilot/gains/tuned.toml``), never
into the installed package, whose presets are read-only."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from rovpilot.cli.common import (
    UserError,
    check_output_file,
    nonnegative_int,
    positive_float,
    positive_int,
)


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``tune`` sub-command."""
    p = subparsers.add_parser(
        "tune", help="tune every controller with the same search budget",
        description="Same number of closed-loop evaluations, same objective, same tuning "
                    "seeds for every controller; writes a gain preset (TOML).")
    p.add_argument("--scenario", default="paper-table2", help="scenario (default paper-table2)")
    p.add_argument("--controllers", nargs="+", default=None, help="subset of controllers")
    p.add_argument("--budget", type=positive_int, default=120,
                   help="evaluations per controller (default 120)")
    p.add_argument("--batch", type=positive_int, default=4,
                   help="candidates per generation (default 4)")
    p.add_argument("--workers", type=positive_int, default=2,
                   help="worker processes (default 2)")
    p.add_argument("--seed", type=nonnegative_int, default=0,
                   help="random seed of the search (default 0)")
    p.add_argument("--duration", type=positive_float, default=None,
                   help="override duration (s)")
    p.add_argument("--output", type=Path, default=None,
                   help="TOML to write (default: tuned.toml in the user config directory, "
                        "$XDG_CONFIG_HOME/rovpilot/gains/ or ~/.config/rovpilot/gains/); "
                        "use it with --gains FILE")
    p.add_argument("--force", action="store_true",
                   help="replace an existing --output file (the old one is kept as .bak)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _evaluate(job: tuple[Any, ...]) -> tuple[float, list[dict[str, Any]]]:
    from rovpilot.sim.tuning import evaluate

    return evaluate(job)


def config_dir() -> Path:
    """The user's rovpilot gain folder: ``$XDG_CONFIG_HOME/rovpilot/gains`` (default
    ``~/.config``)."""
    import os

    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "rovpilot" / "gains"


def default_output() -> Path:
    """Where ``tune`` writes without ``--output``: ``tuned.toml`` in ``config_dir()``."""
    return config_dir() / "tuned.toml"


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
    if path == default_output():
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"cannot create {path.parent}: {exc.strerror or exc}") from None
    check_output_file(path, "--output", ("toml",))
    if path.exists() and not force:
        raise UserError(f"--output {path} exists; --force replaces it (keeping a .bak)")
    return path


def run(args: argparse.Namespace) -> int:
    """Tune, write the preset, print a summary; 0 on success, 2 on bad arguments."""
    import multiprocessing as mp

    import numpy as np
    import tomli_w
    from tqdm import tqdm

    from rovpilot.control import CONTROLLER_NAMES
    from rovpilot.control.gains import gains_to_toml_table
    from rovpilot.sim import tuning
    from rovpilot.sim.scenarios import get_scenario

    try:
        scenario = get_scenario(args.scenario)
    except ValueError as exc:
        print(f"rovpilot tune: {exc}", file=sys.stderr)
        return 2
    controllers = tuple(args.controllers or CONTROLLER_NAMES)
    unknown = [c for c in controllers if c not in CONTROLLER_NAMES]
    if unknown:
        raise UserError(f"unknown controllers {', '.join(unknown)}; known: "
                        f"{', '.join(CONTROLLER_NAMES)}")
    out_path = check_target(args.output or default_output(), args.force)
    total = args.budget * len(controllers)
    bar = tqdm(total=total, desc="tune", file=sys.stderr, disable=args.no_progress)
    start = time.perf_counter()
    results = []
    with mp.get_context("fork").Pool(max(1, args.workers)) as pool:
        def run_batch(jobs: list[Any]) -> list[tuple[float, list[dict[str, Any]]]]:
            return pool.map(_evaluate, jobs, chunksize=1)

        for name in controllers:
            bar.set_postfix_str(name)
            res = tuning.search(name, args.budget, run_batch, scenario=scenario.name,
                                K_values=scenario.K_values, seeds=scenario.tuning_seeds,
                                batch=args.batch, rng_seed=args.seed, duration=args.duration,
                                start=scenario.tuning_start,
                                on_evaluation=bar.update)
            results.append(res)
    bar.close()
    wall = time.perf_counter() - start
    doc: dict[str, Any] = {
        "format": 1,
        "name": out_path.stem,
        "description": (f"Gains from `rovpilot tune --scenario {scenario.name} --budget "
                        f"{args.budget} --seed {args.seed}`: same search for every "
                        "controller, tuning seeds "
                        + " ".join(map(str, scenario.tuning_seeds))),
        "extends": scenario.tuning_start,
        "tuning": {
            "scenario": scenario.name, "budget": args.budget, "batch": args.batch,
            "search_seed": args.seed, "tuning_seeds": list(scenario.tuning_seeds),
            "K": list(scenario.K_values), "objective": tuning.__doc__.split("Objective")[1]
            .split("\n\n")[0].strip().replace("\n", " ") if tuning.__doc__ else "",
            "scores": {r.controller: {"start": r.start_score, "best": r.best_score,
                                      "evaluations": r.evaluations} for r in results},
        },
    }
    for r in results:
        doc[r.controller] = gains_to_toml_table(
            {k: np.asarray(v) for k, v in r.best_gains.items()})
    header = ("# Written by `rovpilot tune` - regenerate, do not edit by hand.\n"
              f"# Multipliers searched in log space on {scenario.tuning_start}.toml; "
              "see rovpilot/sim/tuning.py.\n")
    if out_path.exists():
        backup = out_path.with_suffix(out_path.suffix + ".bak")
        out_path.replace(backup)
        print(f"kept the previous {out_path.name} as {backup}", file=sys.stderr)
    out_path.write_text(header + tomli_w.dumps(doc), encoding="utf-8")
    for r in results:
        print(f"{r.controller:7s} {r.evaluations:4d} evaluations  objective "
              f"{r.start_score:8.3f} -> {r.best_score:8.3f}")
    print(f"wrote {out_path} in {wall:.0f} s; use it with --gains {out_path}")
    return 0
