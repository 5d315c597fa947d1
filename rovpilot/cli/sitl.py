"""``rovpilot sitl``: start firmware_sim (a simulated ArduSub) for software-in-the-loop runs.

A thin wrapper over ``python -m firmware_sim`` with the same options.
"""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``sitl`` sub-command."""
    from firmware_sim.cli import add_arguments

    parser = subparsers.add_parser("sitl", help="run firmware_sim, a simulated ArduSub",
                                   description="Run firmware_sim, a simulated ArduSub "
                                               "autopilot speaking MAVLink 2.")
    add_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run firmware_sim; returns its exit code."""
    from firmware_sim.cli import run as run_sim

    return run_sim(args)
