"""``python -m firmware_sim``: a simulated ArduSub speaking MAVLink 2."""

from __future__ import annotations

import argparse
import sys

from firmware_sim.cli import add_arguments, run


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the simulator."""
    parser = argparse.ArgumentParser(prog="python -m firmware_sim",
                                     description="Simulated ArduSub autopilot for SITL tests.")
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
