"""What the commands print (issue 12): one table whatever ``--log`` says, the log size,
durations as h:mm, plurals, degrees, checked numbers, and the long-run recording rate."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from rovpilot.analysis.table import hms
from rovpilot.cli import main
from rovpilot.cli.bench import first_sentence, format_value
from rovpilot.cli.common import number, plural
from rovpilot.cli.sim import LONG_RUN_RECORD_EVERY, record_every_for


@pytest.fixture()
def short(tmp_path: Path, line_mission) -> Path:
    path = tmp_path / "short.toml"
    path.write_text(line_mission())
    return path


def test_durations_plurals_and_numbers() -> None:
    assert hms(42.04) == "42.0 s"
    assert hms(127.2) == "2:07 min"
    assert hms(23 * 3600 + 58 * 60 + 10) == "23:58 h"
    assert plural(1, "segment") == "1 segment" and plural(3, "segment") == "3 segments"
    parse = number(float, min_value=0.0, min_inclusive=False)
    assert parse("2.5") == 2.5
    for bad in ("0", "-1", "inf", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(bad)


def test_long_runs_record_at_a_lower_rate_unless_told() -> None:
    assert record_every_for(3000.0, None) == 1
    assert record_every_for(24 * 3600.0, None) == LONG_RUN_RECORD_EVERY
    assert record_every_for(24 * 3600.0, 1) == 1


def test_bench_text() -> None:
    assert first_sentence("Recorder benchmark: what one ``step`` costs.") == "Recorder benchmark"
    assert format_value("us_per_step", 14.3) == "14.3 µs per step"
    assert format_value("messages_per_s", 10.0) == "10 per s"
    assert format_value("within_bar", None) == "-"


def test_sim_log_none_prints_the_same_table(short: Path, capsys: pytest.CaptureFixture[str]
                                            ) -> None:
    assert main(["sim", str(short), "--log", "none", "--no-progress"]) == 0
    out = capsys.readouterr()
    assert "tracking error (ref - actual)" in out.out
    assert "MAE (deg)" in out.out and "(rad)" not in out.out
    assert "log:" not in out.err and "log size" not in out.err


def test_sim_says_where_the_log_goes_and_its_size(short: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", str(short), "--log", str(tmp_path / "flight.mcap"),
                 "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert f"recording to {tmp_path / 'flight_NNNN.mcap'}" in err
    assert f"log: {tmp_path / 'flight_0000.mcap'}" in err
    assert "MB per hour of vehicle time" in err


def test_mission_validate_counts_in_words(capsys: pytest.CaptureFixture[str]) -> None:
    root = Path(__file__).resolve().parents[2] / "mission_files"
    assert main(["mission", "validate", str(root / "wall_lawnmower.toml"),
                 str(root / "wall_run_24h.toml")]) == 0
    out = capsys.readouterr().out
    assert "1 segment," in out and "1 segments" not in out
    assert "23:58 h" in out and "0 warnings" in out


def test_plots_of_a_flown_run(short: Path, tmp_path: Path,
                              capsys: pytest.CaptureFixture[str]) -> None:
    """All five plots and the report page from a real in-process flight."""
    log = tmp_path / "log"
    assert main(["sim", str(short), "--log", str(log), "--no-progress"]) == 0
    plots = tmp_path / "plots"
    report = tmp_path / "report.png"
    assert main(["analyze", str(log), "--no-progress", "--plot", str(plots),
                 "--report", str(report)]) == 0
    assert sorted(p.name for p in plots.iterdir()) == [
        "error.png", "internals.png", "path.png", "pwm.png", "speed.png"]
    assert report.read_bytes()[:4] == b"\x89PNG"
    out = capsys.readouterr().out
    assert "reversals/s" in out  # chattering in the table too


def test_first_run_says_it_compiles(monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    import sys

    from rovpilot.cli import COMPILING_COMMANDS, common

    assert {"run", "sim"} <= COMPILING_COMMANDS
    monkeypatch.setattr(common, "kernels_cached", lambda: False)
    common.announce_compile(sys.stderr)
    assert "compiling kernels (first run only" in capsys.readouterr().err
    monkeypatch.setattr(common, "kernels_cached", lambda: True)
    common.announce_compile(sys.stderr)
    assert capsys.readouterr().err == ""
