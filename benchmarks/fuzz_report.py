"""The report both mutation campaigns (fuzz_missions.py, fuzz_logs.py) end with: their
counts as one JSON object or one sentence, a few bad examples on request, and the exit
status (1 when anything went wrong)."""

from __future__ import annotations

import json
from typing import Any


def report(outcome: Any, wall: float, sentence: str, failures: int, *, as_json: bool,
           show: bool) -> int:
    """Print ``outcome``'s counts (a dataclass with ``examples``) and return the status."""
    counts = {k: v for k, v in vars(outcome).items() if k != "examples"}
    counts["wall_s"] = round(wall, 1)
    print(json.dumps(counts) if as_json else sentence)
    if show:
        for example in outcome.examples:
            print("----", example, sep="\n")
    return 1 if failures else 0
