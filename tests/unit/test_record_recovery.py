"""Crash behaviour: truncated files are recovered up to the cut; a SIGKILLed recorder
loses at most about one flush period."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from rovpilot.record import LogReader, Recorder
from rovpilot.record import messages as m
from rovpilot.record import topics as tp

MS = 1_000_000


@pytest.fixture(scope="module")
def chunked_file(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    """A finished file with many small chunks (tiny chunk size)."""
    directory = tmp_path_factory.mktemp("chunked")
    rec = Recorder(directory, chunk_size=4096)
    n = 3000
    for i in range(n):
        rec.write(tp.TRUTH, i * 20 * MS, m.State(i * 0.02, [i * 0.001] * 6, [0.0] * 6))
    rec.close()
    return rec.paths[0], n


@pytest.mark.parametrize("fraction", [0.05, 0.3, 0.5, 0.77, 0.99])
def test_truncated_file_recovers_prefix(chunked_file: tuple[Path, int], tmp_path: Path,
                                        fraction: float) -> None:
    path, n = chunked_file
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    reader = LogReader(cut)
    got = reader.read_topics([tp.TRUTH]).get(tp.TRUTH)
    report = reader.reports[0]
    assert report.recovered and report.error
    k = 0 if got is None else len(got)
    assert report.messages == k
    # at most the tail chunk (~4 KiB, < 40 messages) plus the summary is lost
    assert k >= n * fraction - 200 if fraction < 0.99 else k >= n - 200
    if got is not None:  # what was recovered is exactly the first k samples
        np.testing.assert_allclose(got["eta.0"], np.arange(k) * 0.001)


def test_recovered_counts_grow_with_the_cut(chunked_file: tuple[Path, int],
                                            tmp_path: Path) -> None:
    path, _ = chunked_file
    data = path.read_bytes()
    counts = []
    for i, fraction in enumerate(np.linspace(0.1, 0.95, 6)):
        cut = tmp_path / f"cut{i}.mcap"
        cut.write_bytes(data[: int(len(data) * fraction)])
        reader = LogReader(cut)
        reader.read_topics([tp.TRUTH])
        counts.append(reader.reports[0].messages)
    assert counts == sorted(counts) and counts[-1] > counts[0]


_CHILD = textwrap.dedent("""
    import sys, time
    from rovpilot.record import Recorder
    from rovpilot.record import messages as m
    rec = Recorder(sys.argv[1], flush_period_s=1.0)
    start = time.monotonic()
    i = 0
    while True:
        while time.monotonic() < start + i * 0.005:  # 200 Hz
            time.sleep(0.001)
        rec.write("/sim/truth", i * 5_000_000, m.State(i * 0.005, [float(i)] * 6, [0.0] * 6))
        if i % 20 == 0:
            print(i, flush=True)
        i += 1
""")


def test_sigkill_loses_at_most_about_a_second(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    child = subprocess.Popen([sys.executable, "-c", _CHILD, str(tmp_path)],
                             stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert child.stdout is not None
        last = 0
        deadline = time.monotonic() + 60
        while last < 700 and time.monotonic() < deadline:  # 3.5 s of data
            line = child.stdout.readline()
            if not line:
                break
            last = int(line)
        os.kill(child.pid, signal.SIGKILL)
        child.wait(10)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert last >= 700, "the recording child did not get going"
    reader = LogReader(tmp_path)
    got = reader.read_topics([tp.TRUTH])[tp.TRUTH]
    assert reader.reports[0].recovered
    # written before the kill: at least `last` + 1 samples; lost: at most ~1 s (200)
    # plus scheduling slack on a shared machine
    assert len(got) >= last + 1 - 200 * 1.5
    np.testing.assert_array_equal(got["eta.0"], np.arange(len(got)))
