"""Chunks decoded by worker processes give the same batches, arrays, analysis and errors
as decoding in the calling process (``LogReader(workers=...)``)."""

from __future__ import annotations

from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from rovpilot.analysis.run import analyze_run
from rovpilot.record import LogReader, Recorder, TopicArrays
from rovpilot.record import messages as m
from rovpilot.record import reader as reader_module
from rovpilot.record import topics as tp

from tools.synthetic_run import damage_chunk, write_synthetic_run

MS = 1_000_000
TOPICS = [tp.REFERENCE, tp.ESTIMATE, tp.TRUTH, tp.CONTROL_INTERNAL, tp.THRUSTER_COMMAND,
          tp.TIMING]


class CountingPool(ProcessPoolExecutor):
    """The reader's pool, counting the chunks it was given (in this process)."""

    submitted = 0

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future[Any]:
        CountingPool.submitted += len(args[0])  # a hand-out of several chunks
        return super().submit(fn, *args, **kwargs)


@pytest.fixture
def counting_pool(monkeypatch: pytest.MonkeyPatch) -> type[CountingPool]:
    CountingPool.submitted = 0
    monkeypatch.setattr(reader_module, "ProcessPoolExecutor", CountingPool)
    return CountingPool


def _awkward_run(directory: Path) -> list[Path]:
    """A run in small chunks whose columns change along the way: the covariance appears
    after 300 samples and is gone again after 700, the sliding surface is ragged in one
    stretch, an extra internal shows up for three samples (a column planned while the
    chunks after it are already out), /timing starts late; then the same file cut in the
    middle (no summary)."""
    with Recorder(directory / "whole", chunk_size=4096) as rec:
        for i in range(1000):
            t_ns = i * 20 * MS
            t = t_ns * 1e-9
            eta = [0.1 * t, 0.2 * np.sin(t), 1.0, 0.0, 0.01 * i % 3, 0.02]
            rec.write(tp.REFERENCE, t_ns, m.Reference(t, eta, [0.1, 0, 0, 0, 0, 0],
                                                      [0.0] * 6, i // 250))
            cov = [float(i)] * 12 if 300 <= i < 700 else None
            rec.write(tp.ESTIMATE, t_ns, m.State(t, [e - 0.01 for e in eta], [0.1] * 6,
                                                 cov=cov, valid=i % 5 != 0))
            rec.write(tp.TRUTH, t_ns, m.State(t, [e - 0.02 for e in eta], [0.1] * 6))
            s = [0.01 * i] * (7 if 400 <= i < 450 else 6)
            rec.write(tp.CONTROL_INTERNAL, t_ns, m.ControllerState(
                t, "mdsmac", s=s, K1=[1.0 + i] * 6, saturated=[i % 4 == 0] + [False] * 7,
                extra={"blend": 0.5 * i} if 100 <= i < 103 else {}))
            rec.write(tp.THRUSTER_COMMAND, t_ns, m.Thrusters(
                t, [0.1 * i] * 8, [1500.0 + i % 9] * 8, [i % 4 == 0] + [False] * 7))
            if i >= 500:
                rec.write(tp.TIMING, t_ns, m.LoopTiming(t, 0.02, 0.001, 0.004, 0.002))
    whole = sorted((directory / "whole").glob("*.mcap"))
    cut = directory / "cut" / "run_0000.mcap"
    cut.parent.mkdir()
    data = whole[0].read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    return [*whole, cut]


def _batches(paths: list[Path], workers: int) -> list[TopicArrays]:
    return list(LogReader(paths, workers=workers, parallel_min_bytes=0).iter_batches(TOPICS))


def _assert_same(a: TopicArrays, b: TopicArrays) -> None:
    assert (a.topic, a.schema) == (b.topic, b.schema)
    assert np.array_equal(a.log_time, b.log_time)
    assert np.array_equal(a.publish_time, b.publish_time)
    assert list(a.fields) == list(b.fields)  # the same columns, in the same order
    for name in a.fields:
        assert a.fields[name].shape == b.fields[name].shape, name
        assert np.array_equal(a.fields[name], b.fields[name], equal_nan=True), name


def test_workers_give_the_same_batches(tmp_path: Path, counting_pool: type[CountingPool],
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    paths = _awkward_run(tmp_path)
    here = _batches(paths, workers=1)
    assert counting_pool.submitted == 0
    adopt = reader_module._TopicDecoder.adopt
    refused = []

    def counted(self: Any, *args: Any) -> Any:
        out = adopt(self, *args)
        refused.append(out is None)
        return out

    monkeypatch.setattr(reader_module._TopicDecoder, "adopt", counted)
    there = _batches(paths, workers=2)
    assert any(refused)  # chunks handed out before the extra internal showed up
    with open(paths[0], "rb") as f:
        chunks = len(make_reader(f).get_summary().chunk_indexes)
    assert counting_pool.submitted >= chunks - 2 > 10  # the indexed file went to the pool
    assert len(here) == len(there) > 2 * chunks
    for a, b in zip(here, there, strict=True):
        _assert_same(a, b)
    # the columns really did change along the run: the covariance came and went
    estimate = [b for b in here if b.topic == tp.ESTIMATE]
    filled = ["cov" in b.fields and not np.isnan(b.fields["cov"]).all() for b in estimate]
    assert "cov" not in estimate[0].fields
    first = filled.index(True)
    assert "cov" in estimate[first + filled[first:].index(False)].fields


def test_workers_give_the_same_arrays(tmp_path: Path) -> None:
    paths = _awkward_run(tmp_path)[:1]
    here = LogReader(paths, workers=1).read_topics(TOPICS)
    there = LogReader(paths, workers=2, parallel_min_bytes=0).read_topics(TOPICS)
    assert list(here) == list(there)
    for topic in here:
        _assert_same(here[topic], there[topic])


def test_analysis_is_the_same_with_workers(tmp_path: Path, counting_pool: type[CountingPool],
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "run.mcap"
    write_synthetic_run(path, 0.25, chunk_size=16384)
    alone, _ = analyze_run([path], workers=1)
    assert counting_pool.submitted == 0
    monkeypatch.setattr(reader_module, "PARALLEL_DECODE_MIN_BYTES", 0)
    shared, _ = analyze_run([path], workers=2)
    assert counting_pool.submitted > 10  # the workers decoded it
    assert shared == alone and alone["samples"] > 1000


def test_a_damaged_chunk_is_the_same_named_error(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_synthetic_run(path, 0.05, chunk_size=16384)
    offset = damage_chunk(path, 2)
    errors = []
    for workers in (1, 2):
        reader = LogReader([path], workers=workers, parallel_min_bytes=0)
        with pytest.raises(reader_module.LogReadError) as caught:
            reader.read_topics([tp.REFERENCE, tp.ESTIMATE])
        errors.append(str(caught.value))
    assert errors[0] == errors[1]
    assert str(path) in errors[1] and f"chunk at byte {offset}" in errors[1]


def test_short_logs_stay_in_this_process(tmp_path: Path,
                                         counting_pool: type[CountingPool]) -> None:
    paths = _awkward_run(tmp_path)[:1]
    LogReader(paths, workers=4).read_topics(TOPICS)  # a few hundred kB: below the bar
    assert counting_pool.submitted == 0
