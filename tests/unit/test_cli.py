"""The command dispatcher registers every listed command and benchmark."""

from __future__ import annotations

import pytest

from rovpilot.bench import BENCHMARKS
from rovpilot.cli import COMMAND_MODULES, build_parser, main


def test_every_command_and_benchmark_is_registered() -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) == set(COMMAND_MODULES)  # type: ignore[attr-defined]
    bench = sub.choices["bench"]  # type: ignore[attr-defined]
    inner = next(a for a in bench._actions if a.dest == "bench")
    assert set(inner.choices) == set(BENCHMARKS)


def test_no_command_prints_help_and_fails(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    assert "usage: rovpilot" in capsys.readouterr().out
