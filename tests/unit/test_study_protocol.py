"""The study protocol: final seeds from the committed salt, reproducible, distinct and
disjoint from every development seed; per-seed statistics (wins, median, worst case)."""

from __future__ import annotations

import math

import pytest

from rovpilot.sim import protocol


def test_study_seeds_are_reproducible_distinct_and_unseen() -> None:
    seeds = protocol.study_seeds(protocol.STUDY_SALT, 12)
    assert seeds == protocol.study_seeds(protocol.STUDY_SALT, 12)
    assert len(set(seeds)) == 12
    assert seeds[:10] == protocol.study_seeds()  # the default: the committed salt, 10 seeds
    for s in seeds:
        assert protocol.SEED_FLOOR <= s < 2**31 - 7919
        assert not protocol.is_development_seed(s)
    for dev in (1, 2, 7, 101, 102, 103, 211, 212, 213, 301, 302, 303):
        assert protocol.is_development_seed(dev)
    assert protocol.study_seeds("another salt", 10) != seeds[:10]
    with pytest.raises(ValueError):
        protocol.study_seeds(protocol.STUDY_SALT, 0)


def _case(ctrl: str, seed: int, mse: float, **extra: object) -> dict[str, object]:
    return {"controller": ctrl, "K": 0.1, "seed": seed, "mse": [mse, 0.0, 0.0],
            "diverged": False, **extra}


def test_seed_statistics_wins_median_worst() -> None:
    cases = [_case("a", 1, 1e-6), _case("a", 2, 5e-6), _case("a", 3, 2e-6),
             _case("b", 1, 2e-6), _case("b", 2, 1e-6), _case("b", 3, 9e-6),
             _case("c", 1, 1e-6), _case("c", 2, 1e-6, collision="wall"), _case("c", 3, 1e-6)]
    rows = {r["controller"]: r for r in protocol.seed_statistics(cases)}
    assert rows["a"]["median"] == pytest.approx(2e-6)
    assert rows["a"]["worst"] == pytest.approx(5e-6) and rows["a"]["worst_seed"] == 2
    assert rows["b"]["wins"] == 1  # seed 2; seed 1 goes to a and c (tie), seed 3 to c
    assert rows["a"]["wins"] == 1 and rows["c"]["wins"] == 2
    assert rows["c"]["failed"] == 1 and math.isinf(rows["c"]["worst"])
    assert rows["c"]["worst_seed"] == 2
    text = protocol.statistics_table(list(rows.values()), markdown=True)
    assert "| c | 1.0 | failed (2) | failed | 2/3 | 1/3 |" in text


def test_a_tuned_gain_file_extends_its_start_and_records_the_budget_per_dim() -> None:
    import tomllib

    from rovpilot.sim import tuning
    from rovpilot.sim.scenarios import get_scenario

    scenario = get_scenario("vehicle-lat")
    s = tuning.Search("pid-ff", 2, scenario=scenario.name, K_values=(0.1,),
                      seeds=scenario.tuning_seeds, start="vehicle-paper-rov")
    result = s.result()
    held = tuning.HeldOut(1.0, 0, 3, 1.0)
    limits = tuning.Limits.for_vehicle(scenario.vehicle)
    for start, parent in (("vehicle-paper-rov", "vehicle-paper-rov"),
                          ("derived", "default")):
        text = tuning.gain_file([result], {"pid-ff": (held, held)}, name="x", command="c",
                                scenario=scenario, start=start, budget=120, batch=4,
                                search_seed=0, K_values=(0.1,), limits=limits,
                                budget_per_dim=4)
        doc = tomllib.loads(text)
        # a controller without a table here keeps the start's gains, not default's
        assert doc["extends"] == parent
        assert doc["tuning"]["budget_per_dim"] == 4 and "budget" not in doc["tuning"]


def test_gains_set_picks_each_controllers_preset_and_mdsmacs_for_an_ablation() -> None:
    from rovpilot.control.gains import list_gain_presets

    shipped = set(list_gain_presets())
    picked = protocol.gains_for_set(protocol.STUDY_GAINS_SET, "paper-rov",
                                    ("mdsmac", "mdsmac-no-h", "no-such-law"),
                                    "vehicle-paper-rov")
    mdsmac = protocol.gains_set_preset(protocol.STUDY_GAINS_SET, "paper-rov", "mdsmac")
    assert mdsmac == "study-paper-rov-mdsmac"
    expected = mdsmac if mdsmac in shipped else "vehicle-paper-rov"
    assert picked == {"mdsmac": expected, "mdsmac-no-h": expected,
                      "no-such-law": "vehicle-paper-rov"}


def test_study_presets_share_one_budget_per_dim_and_never_saw_a_study_seed() -> None:
    # like with like: every shipped study preset of a vehicle comes from the same search
    # (budget per coordinate, batch, search seed, K, tuning seeds), for its own controller
    # and vehicle, tuned on development seeds only
    import tomllib
    from importlib import resources

    from rovpilot.control.gains import list_gain_presets

    folder = resources.files("rovpilot.control") / "presets"
    final = set(protocol.study_seeds())
    by_vehicle: dict[str, set[tuple[object, ...]]] = {}
    names = [n for n in list_gain_presets() if n.startswith(protocol.STUDY_GAINS_SET + "-")]
    for name in names:
        doc = tomllib.loads((folder / f"{name}.toml").read_text(encoding="utf-8"))
        t = doc["tuning"]
        controllers = [k for k in doc if k not in ("format", "name", "description",
                                                   "extends", "tuning", "notes")]
        assert len(controllers) == 1
        assert name == protocol.gains_set_preset(protocol.STUDY_GAINS_SET, t["vehicle"],
                                                 controllers[0])
        assert "budget_per_dim" in t and "--budget-per-dim" in t["command"]
        assert not final & {*t["tuning_seeds"], *t["held_out_seeds"]}
        assert all(protocol.is_development_seed(s) for s in t["tuning_seeds"])
        by_vehicle.setdefault(t["vehicle"], set()).add(
            (t["budget_per_dim"], t["batch"], t["search_seed"], tuple(t["K"]),
             tuple(t["tuning_seeds"]), t["scenario"], t["start"]))
    assert all(len(v) == 1 for v in by_vehicle.values()), by_vehicle


def test_compare_flies_each_controller_on_its_gains_set_preset(
        capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from rovpilot.cli import main

    controllers = ("mdsmac", "mdsmac-no-h", "smc")
    code = main(["compare", "vehicle-lat", "--gains-set", protocol.STUDY_GAINS_SET,
                 "--controllers", *controllers, "--K", "0.1", "--seeds", "7",
                 "--duration", "0.2", "--workers", "1", "--no-progress", "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["gains"] == protocol.gains_for_set(protocol.STUDY_GAINS_SET, "paper-rov",
                                                  controllers, "vehicle-paper-rov")
    assert {r["controller"] for r in out["results"]} == set(controllers)
    with pytest.raises(SystemExit):  # one gain choice at a time
        main(["compare", "vehicle-lat", "--gains", "default", "--gains-set", "study"])
