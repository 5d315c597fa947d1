"""``rovpilot sim``: a mission flown in process, recorded, checked and analysed; and the
bad paths (collision, invalid mission)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest

from rovpilot.cli import main
from rovpilot.mission import load_mission
from rovpilot.record.check import check_file
from rovpilot.sim.mission_run import FlightOptions, fly_mission, wall_contact
from rovpilot.vehicle.disturbance import DisturbanceConfig
from rovpilot.world import cabin


@pytest.fixture()
def short_line(tmp_path: Path, line_mission) -> Path:
    path = tmp_path / "short_line.toml"
    path.write_text(line_mission(to=(10.0, 2.0), accel=0.2, hold=3))
    return path


def test_sim_cli_flies_records_and_analyses(short_line: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "log"
    code = main(["sim", str(short_line), "--log", str(log), "--json", "--no-progress",
                 "--seed", "3"])
    out = capsys.readouterr()
    assert code == 0, out.err
    result = json.loads(out.out)
    assert result["actual_topic"] == "/sim/truth"
    assert max(result["mae"]) < 0.05, result["mae"]
    assert max(result["mse"]) < 0.01, result["mse"]
    speeds = result["speed"]
    assert speeds and speeds[0]["speed_error"] < 0.05, speeds
    files = sorted(log.glob("*.mcap"))
    assert files
    for f in files:
        report = check_file(f, deep=True)
        assert report.ok, report.findings


def test_collision_ends_run_and_log_still_opens(short_line: Path, tmp_path: Path) -> None:
    """A 1 m/s current towards the y = 0 wall pushes the vehicle (2 m away) into it."""
    mission = load_mission(short_line)
    options = FlightOptions(estimator="truth",
                            disturbance=DisturbanceConfig(current_ned=(0.0, -1.2, 0.0)),
                            perturbation=None)
    flight = fly_mission(mission, options, tmp_path / "crash")
    assert flight.collision is not None
    assert "y = 0 wall" in flight.collision.detail
    (path,) = flight.log_paths
    report = check_file(path, deep=True)
    assert report.ok, report.findings
    from rovpilot.analysis.run import analyze_run

    result, _ = analyze_run(flight.log_paths)
    assert result["events"]["counts"]["collision"] == 1


def test_invalid_mission_exits_nonzero(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                       line_mission: Callable[..., str]
                                       ) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(line_mission(to=(10.0, 2.0), accel=0.2, hold=3, speed=3.0))
    assert main(["sim", str(bad), "--log", "none", "--no-progress"]) == 2  # bad input
    err = capsys.readouterr().err
    assert "bad.toml" in err and "speed" in err


def test_wall_contact_geometry() -> None:
    tank = cabin()
    size = (1.1, 0.4, 0.6)
    assert wall_contact(tank, [5.0, 5.0, 5.0, 0, 0, 0], size) is None
    assert "y = 0 wall" in (wall_contact(tank, [5.0, 0.19, 5.0, 0, 0, 0], size) or "")
    # yawed 90 degrees the long side faces the wall: 0.3 m is no longer enough
    assert wall_contact(tank, [5.0, 0.3, 5.0, 0, 0, 0], size) is None
    assert "y = 0 wall" in (wall_contact(tank, [5.0, 0.3, 5.0, 0, 0, 1.5708], size) or "")
    assert "floor" in (wall_contact(tank, [5.0, 5.0, 14.3, 0, 0, 0], size) or "")
    assert wall_contact(tank, [5.0, 5.0, -0.5, 0, 0, 0], size) is None  # surfaced


def test_sim_without_log_prints_the_same_analysis(short_line: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["sim", str(short_line), "--log", "none", "--json", "--no-progress",
                 "--disturbance", "paper", "--K", "5", "--estimator", "truth",
                 "--perturb", "0", "--sonars", "none"])
    out = capsys.readouterr()
    assert code == 0, out.err
    summary = json.loads(out.out)  # the analysis of `rovpilot analyze`, from a scratch log
    assert {"checkpoints", "mse", "mae", "speed"} <= set(summary)
    assert max(summary["mae"]) < 0.05, summary
    assert "log:" not in out.err  # nothing kept


def test_bad_options_are_reported(short_line: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", str(short_line), "--log", "none", "--sonars", "upward"]) == 2
    assert "unknown sonar mounting 'upward'" in capsys.readouterr().err
