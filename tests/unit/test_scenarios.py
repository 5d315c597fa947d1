"""Named scenarios, aggregation, the bar, and the compare / tune command lines."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from rovpilot.cli import main
from rovpilot.sim import report
from rovpilot.sim.scenarios import SCENARIOS, aggregate, get_scenario, run_case
from rovpilot.sim.tuning import PENALTY, candidate_gains, dimension, objective


def _documented_scenarios() -> dict[str, list[str]]:
    """Rows of the scenario table in docs/experiments.md: name -> cells."""
    text = (Path(__file__).resolve().parents[2] / "docs" / "experiments.md").read_text()
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| `") and len(cells) == 12:
            rows[cells[0].strip("`")] = cells
    return rows


def _numbers(cell: str) -> tuple[float, ...]:
    return tuple(float(v) for v in cell.replace(",", " ").split())


def test_scenarios_match_docs_experiments() -> None:
    """docs/experiments.md's scenario table is what SCENARIOS runs, cell by cell."""
    rows = _documented_scenarios()
    assert set(rows) == set(SCENARIOS)
    for name, cells in rows.items():
        sc = SCENARIOS[name]
        (_, _, duration, plant_dt, period, eta0, K, seeds, tuning, actuation, gains, bar) = cells
        assert _numbers(duration) == (sc.duration,), name
        assert _numbers(plant_dt) == (sc.plant_dt,) and _numbers(period) == (sc.control_period,)
        assert _numbers(eta0) == sc.eta0 and _numbers(K) == sc.K_values, name
        assert _numbers(seeds) == sc.seeds and _numbers(tuning) == sc.tuning_seeds, name
        assert not set(sc.seeds) & set(sc.tuning_seeds)  # held-out seeds
        assert actuation == sc.actuation, name
        assert gains.strip("`") == sc.gains_override.get("mdsmac", sc.default_gains), name
        assert bar == ("yes" if sc.bar else "no"), name
    with pytest.raises(ValueError, match="known"):
        get_scenario("nope")


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_runs_briefly(name: str) -> None:
    out = run_case(name, "mdsmac", get_scenario(name).K_values[-1], 9, "default", 0.2)
    assert out["scenario"] == name and not out["diverged"]
    assert len(out["mse"]) == 3 and all(math.isfinite(v) for v in out["mse"])


def test_aggregate_and_bar() -> None:
    def case(ctrl: str, seed: int, scale: float) -> dict:
        return {"controller": ctrl, "K": 10.0, "seed": seed, "mse": [scale] * 3,
                "mae": [scale] * 3, "max_angle_error_deg": [0.1 * scale] * 3,
                "max_abs_error": [scale] * 6, "rms_force": 1.0, "rms_moment": 1.0,
                "saturation_time": 0.0, "diverged": False}

    cases = [case("mdsmac", 1, 0.001), case("mdsmac", 2, 0.003), case("atsmc", 1, 0.1),
             case("ntsmc", 1, 1.0)]
    results = aggregate(cases)
    md = next(r for r in results if r["controller"] == "mdsmac")
    assert md["mse"] == pytest.approx([0.002] * 3) and md["seeds"] == [1, 2]
    checks = report.check_bar(results)
    assert checks and all(c.passed for c in checks), report.bar_text(checks)
    worse = aggregate([case("mdsmac", 1, 0.5), case("atsmc", 1, 0.1), case("ntsmc", 1, 1.0)])
    failed = [c.claim for c in report.check_bar(worse) if not c.passed]
    assert "K=10: MDSMAC lowest MSE x" in failed
    assert "K=10: MDSMAC MSE at or below the paper's (0.205, 0.063, 0.008)" in failed
    assert "paper mdsmac" in report.text_table(results)
    assert report.markdown_table(results).count("| mdsmac |") == 1


def test_tuning_space_and_objective() -> None:
    import numpy as np

    from rovpilot.control.gains import load_gains

    base = load_gains("mdsmac", "ideal-1khz")
    theta = np.zeros(dimension("mdsmac"))
    theta[4] = 1.0  # k1, translational group: x10
    g = candidate_gains("mdsmac", base, theta)
    assert g["k1"][0] == pytest.approx(10 * base["k1"][0])
    assert g["k1"][3] == pytest.approx(base["k1"][3])
    assert g["k1_max"][0] == pytest.approx(10 * base["k1_max"][0])  # linked bound follows
    ok = {"diverged": False, "rms_force": 10.0, "rms_moment": 1.0, "mse": [1e-4] * 3,
          "mae": [1e-2] * 3, "max_angle_error_deg": [0.1, 0.0, 0.0]}
    assert objective([ok]) == pytest.approx(math.log10(3e-4) + math.log10(3e-2) - 1.0)
    assert objective([{**ok, "rms_force": 1e4}]) >= PENALTY  # infeasible, ordered by excess
    assert objective([{**ok, "diverged": True}]) == math.inf


def test_compare_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["compare", "paper-table2", "--json", "--duration", "0.3", "--seeds", "5",
                 "--controllers", "mdsmac", "pid", "--K", "1", "10", "--workers", "2",
                 "--no-progress"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scenario"] == "paper-table2" and out["seeds"] == [5]
    assert len(out["results"]) == 4
    for r in out["results"]:
        assert {"controller", "K", "mse", "mae", "max_angle_error_deg"} <= set(r)
        assert len(r["mse"]) == 3 and len(r["mae"]) == 3
    assert isinstance(out["bar"], list) and out["bar"]


def test_compare_cli_text_and_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "paper-strong", "--duration", "0.2", "--seeds", "3",
                 "--controllers", "smc", "--workers", "1", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "K = 100" in text and "smc" in text
    assert main(["compare", "no-such-scenario"]) == 2
    assert main(["compare", "paper-table2", "--controllers", "lqr"]) == 2


def test_tune_cli_writes_a_loadable_preset(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    from rovpilot.control.gains import load_gains

    out = tmp_path / "t.toml"
    assert main(["tune", "--budget", "3", "--batch", "2", "--duration", "0.2",
                 "--controllers", "pid", "smc", "--output", str(out), "--workers", "2",
                 "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "wrote" in text and "held-out" in text
    gains = load_gains("pid", out)
    assert gains["omega_n"].shape == (6,)
    import tomllib

    doc = tomllib.loads(out.read_text(encoding="utf-8"))
    assert doc["tuning"]["held_out_seeds"] == list(get_scenario("paper-table2").seeds)
    assert set(doc["tuning"]["scores"]["pid"]) >= {"start", "best", "held_out_start",
                                                   "held_out_best"}
    assert doc["tuning"]["scores"]["pid"]["best"] <= doc["tuning"]["scores"]["pid"]["start"]
    assert "PENALTY" in doc["tuning"]["objective"] and doc["tuning"]["command"].startswith(
        "rovpilot tune --scenario paper-table2")
