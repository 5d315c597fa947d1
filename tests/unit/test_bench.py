"""Every ``rovpilot bench`` sub-command runs at tiny sizes and reports its figures: the
JSON fields README quotes exist and are positive, so a benchmark cannot rot unnoticed."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from rovpilot.bench import BENCHMARKS
from rovpilot.cli import main

ROOT = Path(__file__).resolve().parents[2]

#: Tiny arguments and the figures (JSON keys) that must be positive numbers.
CASES: dict[str, tuple[list[str], list[str]]] = {
    "plant": (["--steps", "300", "--reference-steps", "20"],
              ["us_per_step", "reference_us_per_step", "speedup", "batch_us_per_step"]),
    "controller": (["--steps", "300", "--reference-steps", "20", "--component-calls", "50"],
                   ["mdsmac_us_per_step", "mdsmac_reference_us_per_step", "mdsmac_speedup",
                    "internal_state_us_p50", "allocate_us_p50", "allocate_saturated_us_p50",
                    "allocate_saturated_us_p99", "allocate_attitude_first_saturated_us_p50",
                    "allocate_attitude_first_heave_beyond_us_p50",
                    "allocate_attitude_first_heave_beyond_scale", "pwm_from_thrust_us_p50",
                    "direction_hold_us_p50", "direction_hold_handoff_us_p50",
                    "direction_hold_handoff_fraction",
                    "navigator_period_us_p50"]),
    "flight": (["--duration", "2"],
               ["recorded_realtime_factor", "recorded_cpu_realtime_factor",
                "recorded_cpu_us_per_period", "unrecorded_cpu_realtime_factor",
                "log_mb_per_vehicle_hour"]),
    "lockstep": (["--steps", "100"],
                 ["realtime_factor", "us_per_step", "sim_seconds", "wall_seconds"]),
    "record": (["--steps", "300", "--rate", "0"],
               ["loop_step_us_p50", "loop_step_us_p99", "loop_step_us_max", "loop_messages",
                "write_us_p50", "write_us_p99", "writer_msgs_per_s", "bytes_per_message"]),
    "analyze": (["--duration", "3"],  # run outside a checkout: the packaged mission
                ["analyze_s", "analyze_us_per_sample", "samples_per_topic", "messages",
                 "messages_per_s", "analyze_peak_rss_mb", "fly_s", "file_mb", "one_process_s",
                 "workers_speedup", "workers"]),
    "daemon": (["--mission", str(ROOT / "tests" / "data" / "sitl" / "speed_z_0.15.toml"),
                "--realtime-s", "3"],
               ["lockstep_period_total_p50_ms", "lockstep_period_total_p99_ms",
                "lockstep_realtime_factor", "realtime_jitter_p99_ms",
                "realtime_latency_median_ms", "realtime_periods"]),
}
SLOW = {"flight", "lockstep", "analyze", "daemon"}


def test_every_benchmark_has_a_smoke_case() -> None:
    assert set(CASES) == set(BENCHMARKS)


def _run(name: str, capsys: pytest.CaptureFixture[str]) -> dict:
    argv, _ = CASES[name]
    assert main(["bench", name, "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)


def _check(result: dict, keys: list[str]) -> None:
    for key in keys:
        assert key in result, key
        value = result[key]
        assert isinstance(value, int | float) and not isinstance(value, bool), (key, value)
        assert math.isfinite(value) and value > 0, (key, value)


@pytest.mark.parametrize("name", [n for n in CASES if n not in SLOW])
def test_benchmark_smoke(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    _check(_run(name, capsys), CASES[name][1])


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SLOW))
def test_slow_benchmark_smoke(name: str, capsys: pytest.CaptureFixture[str],
                              tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # no mission_files/ here: defaults come from the package
    result = _run(name, capsys)
    _check(result, CASES[name][1])
    if name == "analyze":  # a real sim log: every topic analyze reads is in it
        for topic in ("/reference/state", "/sim/truth", "/estimate/state",
                      "/control/internal", "/thrusters/command"):
            assert result["message_counts"].get(topic, 0) > 0, topic
        assert result["within_bar"] is None  # far fewer samples than the 24 h bar
        assert result["log"] == "flown: line_arc_turn.toml"  # outside a checkout


def test_record_reports_the_per_period_cost_above_one_write(
        capsys: pytest.CaptureFixture[str]) -> None:
    """A control period records ~9 topics: its LoopRecorder.step cannot be cheaper than one
    Recorder.write of a prebuilt message (the figure README used to quote)."""
    result = _run("record", capsys)
    assert result["loop_step_us_p50"] > result["write_us_p50"]
    assert result["loop_messages"] >= 8 * result["loop_steps"]
