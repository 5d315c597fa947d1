"""rovpilot.sim.executor: the same results in process, on a process pool and on a Dask
cluster; failures name their job; engines are closed; compare --scheduler end to end."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest

from rovpilot.cli import main
from rovpilot.sim.executor import Executor, JobError, check_scheduler, run_case_job, run_jobs

distributed = pytest.importorskip("distributed")

#: Short thruster-actuated cases: four seeds, two controllers (0.3 s of vehicle time each).
JOBS = [("paper-table2-thrusters", c, 10.0, s, "default", 0.3)
        for c in ("mdsmac", "pid") for s in (11, 12)]


def canon(results: Any) -> str:
    """Results as exact text (floats round-trip, NaN equals NaN)."""
    return json.dumps(results, sort_keys=True)


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    """A two-process LocalCluster on 127.0.0.1, closed by the fixture."""
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  host="127.0.0.1", dashboard_address=":0") as c:
        yield c


def test_same_results_in_process_on_a_pool_and_on_a_cluster(cluster: Any) -> None:
    serial = run_jobs(run_case_job, JOBS, workers=1)
    pool = run_jobs(run_case_job, JOBS, workers=2)
    dask = run_jobs(run_case_job, JOBS, scheduler=cluster.scheduler_address)
    assert [(r["controller"], r["seed"]) for r in serial] == [(j[1], j[3]) for j in JOBS]
    assert canon(serial) == canon(pool) == canon(dask)  # bit for bit, in job order
    assert serial[0]["mse"] != serial[1]["mse"]  # the seed matters: not one case copied


@pytest.mark.parametrize("engine", ["serial", "pool", "cluster"])
def test_a_failing_job_is_named(engine: str, cluster: Any) -> None:
    workers, scheduler = {"serial": (1, None), "pool": (2, None),
                          "cluster": (1, cluster.scheduler_address)}[engine]
    bad = ("no-such-scenario", "pid", 1.0, 7, None, 0.1)
    with pytest.raises(JobError) as info:
        run_jobs(run_case_job, [JOBS[0], bad], workers=workers, scheduler=scheduler)
    err = info.value
    assert err.index == 1 and err.job == bad
    assert "job 2 of 2" in str(err) and "no-such-scenario" in str(err)
    assert "ValueError: unknown scenario" in str(err)
    assert "Traceback" in err.remote_traceback


def test_engines_are_closed_on_exit_and_on_interrupt() -> None:
    done: list[int] = []
    with Executor(2) as ex:
        assert ex.kind == "pool"
        assert ex.map(run_case_job, JOBS[:2], on_done=done.append) is not None
    assert ex._pool is None and done == [1, 1]
    with pytest.raises(KeyboardInterrupt), Executor(2) as ex:
        raise KeyboardInterrupt
    assert ex._pool is None
    with Executor(1, "local") as ex:
        cluster = ex._cluster
        assert ex.kind == "local-cluster" and cluster is not None
        assert canon(ex.map(run_case_job, JOBS[:1])) == canon(run_jobs(run_case_job, JOBS[:1]))
    assert ex._client is None and ex._cluster is None
    assert cluster.status.name == "closed"


def test_scheduler_addresses() -> None:
    assert check_scheduler(None) is None and check_scheduler("local") == "local"
    assert check_scheduler("tcp://10.0.0.5:8786") == "tcp://10.0.0.5:8786"
    for bad in ("10.0.0.5:8786", "tcp://host", "tcp://:8786", "cluster"):
        with pytest.raises(ValueError, match="tcp://host:8786"):
            check_scheduler(bad)
    assert Executor(3, None).describe() == "3 worker(s), pool"
    assert Executor(1, "tcp://h:1").kind == "remote-cluster"


def test_compare_on_a_local_cluster_equals_one_worker(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["compare", "paper-table2-thrusters", "--json", "--duration", "0.3", "--seeds", "5",
            "--controllers", "mdsmac", "smc", "--K", "10", "--no-progress"]
    assert main([*args, "--workers", "1"]) == 0
    one = json.loads(capsys.readouterr().out)
    assert main([*args, "--workers", "2", "--scheduler", "local"]) == 0
    dask = json.loads(capsys.readouterr().out)
    assert canon(one["cases"]) == canon(dask["cases"])
    assert canon(one["results"]) == canon(dask["results"])
    assert len(one["cases"]) == 2


def test_compare_refuses_a_bad_scheduler(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["compare", "paper-table2", "--scheduler", "somewhere"])
    assert info.value.code == 2
    assert "tcp://host:8786" in capsys.readouterr().err


def test_tune_on_a_cluster_writes_the_same_preset(tmp_path: Any, cluster: Any,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    args = ["tune", "--budget", "3", "--batch", "2", "--duration", "0.2", "--controllers",
            "pid", "--K", "10", "--no-progress", "--force"]
    one, dask = tmp_path / "one.toml", tmp_path / "dask.toml"
    assert main([*args, "--workers", "1", "--output", str(one)]) == 0
    assert main([*args, "--scheduler", cluster.scheduler_address, "--output", str(dask)]) == 0
    capsys.readouterr()
    assert one.read_text(encoding="utf-8").replace('name = "one"', "") == \
        dask.read_text(encoding="utf-8").replace('name = "dask"', "")
