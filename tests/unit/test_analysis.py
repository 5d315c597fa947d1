"""``rovpilot analyze``: metrics against hand-computed values on synthetic logs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rovpilot.analysis.run import (
    AnalysisError,
    NothingTrackedError,
    analyze_flight,
    analyze_run,
    checkpoint_offsets,
)
from rovpilot.analysis.table import format_table
from rovpilot.cli import main
from rovpilot.record import Recorder
from rovpilot.record import messages as m
from rovpilot.record import topics as tp

from tools.synthetic_run import damage_chunk, write_synthetic_run

MS = 1_000_000


def test_constant_offset_gives_known_mse_mae(tmp_path: Path) -> None:
    path = tmp_path / "offset.mcap"
    write_synthetic_run(path, 0.05, offset=(0.1, -0.2, 0.05))
    r, _ = analyze_run([path])
    np.testing.assert_allclose(r["mse"], [0.01, 0.04, 0.0025], rtol=1e-9)
    np.testing.assert_allclose(r["mae"], [0.1, 0.2, 0.05], rtol=1e-9)
    np.testing.assert_allclose(r["max_deviation"], [0.1, 0.2, 0.05], rtol=1e-9)
    assert r["actual_topic"] == tp.TRUTH and r["samples"] == 9001
    # path along +-x: along-track error is the x offset, cross-track the y-z distance
    np.testing.assert_allclose(r["along_track"]["rms"], 0.1, rtol=1e-9)
    np.testing.assert_allclose(r["cross_track"]["rms"], np.hypot(0.2, 0.05), rtol=1e-9)


def test_ramp_gives_known_checkpoint_maxima(tmp_path: Path) -> None:
    path = tmp_path / "ramp.mcap"
    write_synthetic_run(path, 0.1, ramp=(0.0, 1e-3, -2e-3))  # 360 s run
    r, _ = analyze_run([path])
    hours = [c["hour"] for c in r["checkpoints"]]
    # a 0.1 h run: the default hours 1..24 scaled to the same fractions of 360 s
    np.testing.assert_allclose(hours, np.array([1, 3, 6, 12, 18, 24]) * 0.1 / 24)
    for c in r["checkpoints"]:
        t = c["hour"] * 3600
        np.testing.assert_allclose(c["max_deviation"], [0.0, 1e-3 * t, 2e-3 * t], atol=1e-12)
        assert c["reached"]
    # explicit checkpoints beyond the run are flagged
    r2, _ = analyze_run([path], checkpoint_hours=[0.05, 1.0])
    assert [c["reached"] for c in r2["checkpoints"]] == [True, False]
    np.testing.assert_allclose(r2["checkpoints"][0]["max_deviation"][1], 0.18, rtol=1e-9)


def test_checkpoint_offsets_full_day_uses_absolute_hours() -> None:
    assert checkpoint_offsets(86400.0, None) == [h * 3600.0 for h in (1, 3, 6, 12, 18, 24)]
    assert checkpoint_offsets(100000.0, None)[-1] == 86400.0
    assert checkpoint_offsets(2400.0, None)[0] == pytest.approx(100.0)


def test_speed_error_on_cruise(tmp_path: Path) -> None:
    path = tmp_path / "slow.mcap"
    write_synthetic_run(path, 0.05, speed=0.5, speed_scale=0.96)
    r, _ = analyze_run([path])
    (row,) = r["speed"]
    assert row["kind"] == "line" and row["v_set"] == 0.5
    np.testing.assert_allclose(row["v_mean"], 0.48, rtol=1e-9)
    np.testing.assert_allclose(row["speed_error"], 0.04, rtol=1e-9)
    assert row["segments"] == len(r["speed_segments"]) > 1


def _loop_log(directory: Path) -> Path:
    """A log as a closed loop would write it, through the Recorder."""
    with Recorder(directory) as rec:
        for i in range(1000):
            t_ns = i * 20 * MS
            t = t_ns * 1e-9
            ref = [0.1 * t, 0.0, 1.0, 0.0, 0.0, 0.0]
            truth = [0.1 * t - 0.01, 0.0, 1.0, 0.0, 0.0, 0.02]
            est = [0.1 * t - 0.03, 0.0, 1.0, 0.0, 0.0, 0.02]
            rec.write(tp.REFERENCE, t_ns, m.Reference(t, ref, [0.1, 0, 0, 0, 0, 0], [0.0] * 6, 0))
            rec.write(tp.TRUTH, t_ns, m.State(t, truth, [0.1, 0, 0, 0, 0, 0]))
            rec.write(tp.ESTIMATE, t_ns, m.State(t, est, [0.1, 0, 0, 0, 0, 0]))
            sat = [i % 4 == 0] + [False] * 7
            rec.write(tp.CONTROL_INTERNAL, t_ns,
                      m.ControllerState(t, "mdsmac", s=[0.01] * 6, saturated=sat))
            rec.write(tp.THRUSTER_COMMAND, t_ns,
                      m.Thrusters(t, [0.0] * 8, [1500.0 + i % 7] * 8, sat))
            rec.write(tp.TIMING, t_ns, m.LoopTiming(t, 0.02, 0.001, 0.004, 0.002))
            if i in (100, 900):
                rec.write(tp.EVENTS, t_ns, m.Event(t, "failsafe", "depth sensor timeout"))
        rec.write(tp.EVENTS, 999 * 20 * MS, m.Event(19.98, "mission_end"))
    return directory


def test_full_loop_log(tmp_path: Path) -> None:
    r, series = analyze_run([_loop_log(tmp_path)], keep_series=True)
    np.testing.assert_allclose(r["mae"], [0.01, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(r["mae_angles"], [0.0, 0.0, 0.02], atol=1e-12)
    np.testing.assert_allclose(r["max_angle_error_deg"], np.degrees(0.02))
    assert r["saturation"]["fraction"] == pytest.approx(0.25)
    assert r["saturation"]["source"] == "/control/internal.saturated"
    assert r["events"]["counts"] == {"failsafe": 2, "mission_end": 1}
    assert [e["t"] for e in r["events"]["failsafe"]] == pytest.approx([2.0, 18.0])
    assert r["timing"]["compute"]["mean"] == pytest.approx(0.002)
    assert r["timing"]["compute"]["p99"] == pytest.approx(0.002, rel=0.03)
    np.testing.assert_allclose(r["estimate_error"]["mae"][:3], [0.02, 0.0, 0.0], atol=1e-12)
    # no /mission/segments: cruise is where the reference speed is constant; the body
    # velocity 0.1 m/s at yaw 0.02 rad projects to 0.1 cos(0.02) along the path
    assert r["speed"][0]["v_set"] == pytest.approx(0.1)
    assert r["speed"][0]["speed_error"] == pytest.approx(1 - np.cos(0.02), rel=1e-9)
    assert series.tracking["e"].shape[1] == 6 and "pwm" in series.thrusters
    from rovpilot.analysis.plots import write_plots

    written = write_plots(series, r, tmp_path / "plots")
    assert sorted(p.name for p in written) == ["error.png", "internals.png", "path.png",
                                               "pwm.png", "speed.png"]
    assert all(p.stat().st_size > 10_000 for p in written)


def test_estimate_only_log_says_so(tmp_path: Path) -> None:
    with Recorder(tmp_path) as rec:
        for i in range(100):
            t_ns = i * 20 * MS
            rec.write(tp.REFERENCE, t_ns, m.Reference(i * 0.02, [1.0] * 6, [0.0] * 6, [0.0] * 6))
            rec.write(tp.ESTIMATE, t_ns, m.State(i * 0.02, [0.9] + [1.0] * 5, [0.0] * 6))
    r, _ = analyze_run([tmp_path])
    assert r["actual_topic"] == tp.ESTIMATE and r["estimate_error"] is None
    np.testing.assert_allclose(r["mse"], [0.01, 0.0, 0.0], atol=1e-12)


def test_rolled_and_truncated_run(tmp_path: Path) -> None:
    """Rolled parts are one run; a cut last part is recovered and reported."""
    with Recorder(tmp_path, roll_period_s=5.0, chunk_size=2048) as rec:
        for i in range(1000):
            t_ns = i * 20 * MS
            rec.write(tp.REFERENCE, t_ns, m.Reference(i * 0.02, [0.0] * 6, [0.0] * 6, [0.0] * 6))
            rec.write(tp.TRUTH, t_ns, m.State(i * 0.02, [0.1] * 3 + [0.0] * 3, [0.0] * 6))
    assert len(rec.paths) == 4
    last = rec.paths[-1]
    last.write_bytes(last.read_bytes()[: last.stat().st_size // 2])
    r, _ = analyze_run([tmp_path])
    assert 750 < r["samples"] < 1000
    assert r["recovered"] and r["recovered"][0]["path"] == str(last)
    np.testing.assert_allclose(r["mae"], [0.1, 0.1, 0.1], rtol=1e-9)


def test_missing_reference_is_named(tmp_path: Path) -> None:
    with Recorder(tmp_path) as rec:
        rec.write(tp.TRUTH, 0, m.State(0.0, [0.0] * 6, [0.0] * 6))
    with pytest.raises(AnalysisError, match="/reference/state"):
        analyze_run([tmp_path])


def test_a_flight_that_never_tracked_says_what_it_has(tmp_path: Path) -> None:
    """A flight stopped during start-up: ``analyze_run`` refuses it, ``analyze_flight``
    (what the daemon reports) gives its time and events, and the table says how it ended."""
    with Recorder(tmp_path) as rec:
        rec.write(tp.TELEMETRY_DEPTH, 0, m.Depth(0.0, 1.0, 111e3))
        rec.write(tp.EVENTS, 500 * MS, m.Event(0.5, "failsafe", "collision: Collision: y = 0 "
                                               "wall, clearance -0.003 m"))
        rec.write(tp.TELEMETRY_DEPTH, 2000 * MS, m.Depth(2.0, 1.0, 111e3))
    with pytest.raises(NothingTrackedError, match="/reference/state"):
        analyze_run([tmp_path])
    r = analyze_flight([tmp_path])
    assert r["tracked"] is False and "/reference/state" in r["reason"]
    assert r["duration_s"] == pytest.approx(2.0)
    assert r["events"]["counts"] == {"failsafe": 1}
    table = format_table(r)
    assert "the mission was not flown" in table and "2.0 s of vehicle time" in table
    assert "failsafe at 0.5 s: collision: Collision: y = 0 wall" in table
    write_synthetic_run(tmp_path / "ok.mcap", 0.01)
    full = analyze_flight([tmp_path / "ok.mcap"])
    assert full["tracked"] is True and full["samples"] > 0


def test_clearance_to_the_wall_the_mission_works_near(tmp_path: Path) -> None:
    """Hull clearance by world.face_gaps with the logged mission's tank and vehicle: the
    closest approach, the reference's own, and the largest error towards the wall."""
    text = (Path(__file__).resolve().parents[2] / "mission_files" /
            "wall_lawnmower.toml").read_text()
    with Recorder(tmp_path) as rec:
        rec.write(tp.MISSION, 0, m.Mission("wall-lawnmower", text, "-"))
        for k in range(201):
            t = 0.02 * k
            ref = [1.0, 0.5, 1.0 + 0.1 * t, 0.0, 0.0, 0.0]
            act = list(ref)
            act[1] -= 0.03 if k == 100 else 0.0  # 3 cm towards the y = 0 wall once
            act[5] = 0.2 if k == 150 else 0.0  # yawed: the hull reaches further out
            rec.write(tp.REFERENCE, round(t * 1e9), m.Reference(t, ref, [0.0] * 6, [0.0] * 6))
            rec.write(tp.TRUTH, round(t * 1e9), m.State(t, act, [0.0] * 6))
    r, _ = analyze_run([tmp_path])
    c = r["clearance"]
    assert c["hull"] == "paper-rov" and c["size"] == [1.1, 0.4, 0.6]
    faces = {f["face"]: f for f in c["faces"]}
    assert set(faces) == {"x = 0 wall", "y = 0 wall"}  # the faces within 2 m of the path
    y0 = faces["y = 0 wall"]
    yawed = 0.5 - (0.55 * np.sin(0.2) + 0.2 * np.cos(0.2))  # |R| (L/2, W/2) along y
    assert y0["min_reference"] == pytest.approx(0.3)
    assert y0["min_clearance"] == pytest.approx(min(0.27, yawed))
    assert y0["max_towards"] == pytest.approx(0.3 - min(0.27, yawed))
    table = format_table(r)
    assert "hull clearance (m), paper-rov" in table and "y = 0 wall" in table


def test_cli_json_and_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "run.mcap"
    write_synthetic_run(path, 0.02, offset=(0.1, 0.1, 0.1))
    plots = tmp_path / "plots"
    assert main(["analyze", str(path), "--json", "--no-progress", "--plot", str(plots)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"checkpoints", "mse", "mae"} <= set(out)
    assert len(out["checkpoints"][0]["max_deviation"]) == 3
    assert sorted(p.name for p in plots.iterdir()) == ["error.png", "path.png", "speed.png"]
    assert main(["analyze", str(tmp_path / "nothing.mcap"), "--no-progress"]) == 2


def test_cli_table_subprocess(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_synthetic_run(path, 0.01, offset=(0.1, 0.0, 0.0))
    proc = subprocess.run([sys.executable, "-m", "rovpilot", "analyze", str(path)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "MSE (m^2)" in proc.stdout and "0.0100" in proc.stdout
    assert "analyze" in proc.stderr  # the progress bar went to stderr


def test_corrupted_chunk_is_a_named_error(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "run.mcap"
    write_synthetic_run(path, 0.05, chunk_size=16384)
    offset = damage_chunk(path, 2)
    assert main(["analyze", str(path), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert str(path) in err and f"chunk at byte {offset}" in err


def test_parallel_producers_files_interleave(tmp_path: Path) -> None:
    """The daemon's log and firmware_sim's truth log, each rolled, analyse as one run."""
    from rovpilot.record import LogReader

    daemon = Recorder(tmp_path, prefix="daemon", roll_period_s=5.0)
    truth = Recorder(tmp_path, prefix="truth", roll_period_s=5.0)
    for i in range(1000):
        t_ns = i * 20 * MS
        daemon.write(tp.REFERENCE, t_ns, m.Reference(i * 0.02, [0.0] * 6, [0.0] * 6, [0.0] * 6))
        truth.write(tp.TRUTH, t_ns, m.State(i * 0.02, [0.0, 0.3] + [0.0] * 4, [0.0] * 6))
    daemon.close()
    truth.close()
    order = [p.name for p in LogReader(tmp_path).paths]
    assert order[:4] == ["daemon_0000.mcap", "truth_0000.mcap", "daemon_0001.mcap",
                         "truth_0001.mcap"]
    r, _ = analyze_run([tmp_path])
    assert r["samples"] == 1000
    np.testing.assert_allclose(r["mae"], [0.0, 0.3, 0.0], atol=1e-12)


def test_truncated_estimate_only_log(tmp_path: Path) -> None:
    """A daemon log (no truth) cut by a crash: actual = estimate, found without a summary."""
    with Recorder(tmp_path, chunk_size=4096) as rec:
        for i in range(2000):
            t_ns = i * 20 * MS
            rec.write(tp.REFERENCE, t_ns, m.Reference(i * 0.02, [0.0] * 6, [0.0] * 6, [0.0] * 6))
            rec.write(tp.ESTIMATE, t_ns, m.State(i * 0.02, [0.05] + [0.0] * 5, [0.0] * 6))
    (path,) = rec.paths
    path.write_bytes(path.read_bytes()[: path.stat().st_size * 3 // 4])
    r, _ = analyze_run([path])
    assert r["actual_topic"] == tp.ESTIMATE and r["recovered"]
    assert 1000 < r["samples"] < 2000
    np.testing.assert_allclose(r["mae"], [0.05, 0.0, 0.0], atol=1e-12)


def test_log_without_timing_reports_not_measured(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """No /timing topic (e.g. an in-process run): "not measured", never zeros or a crash."""
    path = tmp_path / "no_timing.mcap"
    write_synthetic_run(path, 0.01)
    r, _ = analyze_run([path])
    assert r["timing"] is None
    assert main(["analyze", str(path), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "timing: not measured" in out
    assert main(["analyze", str(path), "--no-progress", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["timing"] is None


def test_mission_track_leaves_out_the_go_to_start(tmp_path: Path) -> None:
    """A flight whose first 200 samples are the go-to-start transit (reference segment -1,
    0.05 m behind) and then the mission (segment 0, 0.01 m behind): the whole flight's
    along-track RMS mixes both, the mission's own is the mission's error alone."""
    with Recorder(tmp_path / "flight") as rec:
        for i in range(1000):
            t_ns = i * 20 * MS
            t = t_ns * 1e-9
            seg, lag = (-1, 0.05) if i < 200 else (0, 0.01)
            ref = [0.1 * t, 0.0, 1.0, 0.0, 0.0, 0.0]
            truth = [0.1 * t - lag, 0.0, 1.0, 0.0, 0.0, 0.0]
            rec.write(tp.REFERENCE, t_ns,
                      m.Reference(t, ref, [0.1, 0, 0, 0, 0, 0], [0.0] * 6, seg))
            rec.write(tp.TRUTH, t_ns, m.State(t, truth, [0.1, 0, 0, 0, 0, 0]))
    r, _ = analyze_run([tmp_path / "flight"])
    whole = np.sqrt((200 * 0.05**2 + 800 * 0.01**2) / 1000)
    np.testing.assert_allclose(r["along_track"]["rms"], whole, rtol=1e-9)
    own = r["mission_track"]["along_track"]
    np.testing.assert_allclose(own["rms"], 0.01, rtol=1e-9)
    assert own["samples"] == 800
    assert "the mission's segments only" in format_table(r)
