"""Run a list of picklable jobs - ``fn(job)`` for each job - in this process, on a local
process pool, or on a Dask ``distributed`` cluster, and return the results in job order.

Engines (``Executor(workers, scheduler)``):

- ``scheduler=None``, ``workers <= 1``: in this process, one job after the other;
- ``scheduler=None``, ``workers > 1``: a ``multiprocessing`` pool of ``workers`` forked
  processes;
- ``scheduler="local"``: a ``distributed.LocalCluster`` of ``workers`` single-threaded
  worker processes bound to 127.0.0.1 (status page on a free port), started on entry and
  closed on exit;
- ``scheduler="tcp://host:port"`` (any ``scheme://host:port``): the running Dask scheduler
  at that address; its workers must import the same rovpilot version.

A job carries everything its result depends on (scenario, controller, K, seed, gains), so
the results are the same, bit for bit, whatever the engine and however many workers: no
engine draws random numbers or shares state between jobs. A job that raises surfaces as a
``JobError`` naming the job (its index and its arguments) with the worker's traceback. The
pool or the Dask client and cluster are closed on exit, on an error and on Ctrl-C.

``distributed`` is an optional dependency (``pip install 'rovpilot[cluster]'``), imported
only when a scheduler is asked for.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable, Sequence
from types import TracebackType
from typing import Any

#: ``--scheduler`` value that starts a ``LocalCluster`` on this machine.
LOCAL = "local"

Outcome = tuple[int, bool, Any]  # (job index, succeeded, result or traceback text)


class JobError(RuntimeError):
    """A job raised; ``index`` (0-based), ``job`` (its arguments) and the worker's
    ``remote_traceback`` say which and why."""

    def __init__(self, index: int, total: int, job: Any, remote_traceback: str) -> None:
        last = remote_traceback.strip().splitlines()[-1] if remote_traceback.strip() else "?"
        super().__init__(f"job {index + 1} of {total} {describe(job)} failed: {last}")
        self.index = index
        self.job = job
        self.remote_traceback = remote_traceback


def describe(job: Any, limit: int = 200) -> str:
    """A short text naming ``job`` (its repr, cut to ``limit`` characters)."""
    text = repr(job)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def check_scheduler(scheduler: str | None) -> str | None:
    """``scheduler`` if it is None, ``"local"`` or an address ``scheme://host:port``; else
    ValueError."""
    if scheduler is None or scheduler == LOCAL:
        return scheduler
    scheme, sep, rest = scheduler.partition("://")
    host, colon, port = rest.rpartition(":")
    if not (sep and scheme and host and colon and port.isdigit()):
        raise ValueError(f"--scheduler {scheduler!r}: expected 'local' or an address like "
                         "tcp://host:8786")
    return scheduler


def _call(fn: Callable[[Any], Any], index: int, job: Any) -> Outcome:
    """Run one job where it lands; an exception comes back as its traceback text (the
    parent raises ``JobError`` with the job's identity)."""
    try:
        return index, True, fn(job)
    except Exception:  # every job failure is reported, with its identity, by the parent
        return index, False, traceback.format_exc()


def _call_packed(args: tuple[Callable[[Any], Any], int, Any]) -> Outcome:
    return _call(*args)


class Executor:
    """One engine for many ``map`` calls (a tuner maps one generation at a time); use it as
    a context manager. ``workers``: processes (pool) or Dask workers of a LocalCluster
    (ignored for a remote scheduler); ``scheduler``: None, ``"local"`` or an address."""

    def __init__(self, workers: int = 1, scheduler: str | None = None) -> None:
        self.workers = max(1, int(workers))
        self.scheduler = check_scheduler(scheduler)
        self._pool: Any = None
        self._client: Any = None
        self._cluster: Any = None

    @property
    def kind(self) -> str:
        """``"serial"``, ``"pool"``, ``"local-cluster"`` or ``"remote-cluster"``."""
        if self.scheduler == LOCAL:
            return "local-cluster"
        if self.scheduler is not None:
            return "remote-cluster"
        return "pool" if self.workers > 1 else "serial"

    def describe(self) -> str:
        """Engine and size, for a summary line (e.g. ``"2 worker(s), local-cluster"``)."""
        if self.kind == "remote-cluster":
            return f"Dask scheduler {self.scheduler}"
        return f"{self.workers} worker(s), {self.kind}"

    def __enter__(self) -> Executor:
        kind = self.kind
        if kind == "pool":
            import multiprocessing as mp

            self._pool = mp.get_context("fork").Pool(self.workers)
        elif kind in ("local-cluster", "remote-cluster"):
            try:
                from distributed import Client, LocalCluster
            except ImportError as exc:
                raise RuntimeError("--scheduler needs Dask distributed: pip install "
                                   "'rovpilot[cluster]' (or 'distributed>=2024.1')") from exc
            try:
                if kind == "local-cluster":
                    self._cluster = LocalCluster(
                        n_workers=self.workers, threads_per_worker=1, processes=True,
                        host="127.0.0.1", dashboard_address=":0")
                    self._client = Client(self._cluster)
                else:
                    self._client = Client(self.scheduler, timeout=30)
            except BaseException:
                self.close()
                raise
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close(terminate=exc_type is not None)

    def close(self, terminate: bool = False) -> None:
        """Stop the pool (``terminate``: without waiting for running jobs), close the Dask
        client and the LocalCluster; idempotent."""
        pool, self._pool = self._pool, None
        if pool is not None:
            if terminate:
                pool.terminate()
            else:
                pool.close()
            pool.join()
        client, self._client = self._client, None
        cluster, self._cluster = self._cluster, None
        try:
            if client is not None:
                client.close()
        finally:
            if cluster is not None:
                cluster.close()

    def map(self, fn: Callable[[Any], Any], jobs: Sequence[Any],
            on_done: Callable[[int], object] | None = None) -> list[Any]:
        """``[fn(job) for job in jobs]`` on this engine, in job order; ``on_done(1)`` after
        each finished job (e.g. a tqdm bar's ``update``). ``fn`` must be a top-level
        function. Raises ``JobError`` for the first failed job found."""
        n = len(jobs)
        results: list[Any] = [None] * n
        kind = self.kind
        if kind == "serial":
            outcomes: Any = (_call(fn, i, job) for i, job in enumerate(jobs))
        elif kind == "pool":
            if self._pool is None:
                raise RuntimeError("Executor.map outside its with-block")
            outcomes = self._pool.imap_unordered(
                _call_packed, [(fn, i, job) for i, job in enumerate(jobs)], chunksize=1)
        else:
            outcomes = self._dask_outcomes(fn, jobs)
        try:
            for index, ok, value in outcomes:
                if not ok:
                    raise JobError(index, n, jobs[index], value)
                results[index] = value
                if on_done is not None:
                    on_done(1)
        finally:
            close = getattr(outcomes, "close", None)
            if close is not None:  # a generator: cancel what is still queued
                close()
        return results

    def _dask_outcomes(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Any:
        from distributed import as_completed

        if self._client is None:
            raise RuntimeError("Executor.map outside its with-block")
        futures = [self._client.submit(_call, fn, i, job, pure=False)
                   for i, job in enumerate(jobs)]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            self._client.cancel([f for f in futures if not f.done()])


def run_jobs(fn: Callable[[Any], Any], jobs: Sequence[Any], *, workers: int = 1,
             scheduler: str | None = None, progress: bool = False,
             desc: str = "") -> list[Any]:
    """Open an ``Executor``, map ``fn`` over ``jobs`` with a tqdm bar on stderr (when
    ``progress``), close it; results in job order."""
    from tqdm import tqdm

    with Executor(workers, scheduler) as ex, tqdm(total=len(jobs), desc=desc, file=sys.stderr,
                                                 disable=not progress) as bar:
        return ex.map(fn, jobs, on_done=bar.update)


def run_case_job(job: tuple[Any, ...]) -> dict[str, Any]:
    """``compare``'s job: ``run_case(*job)``, (scenario, controller, K, seed, gains,
    duration)."""
    from rovpilot.sim.scenarios import run_case

    return run_case(*job)
