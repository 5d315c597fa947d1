"""Read recorded runs straight into numpy arrays, one topic at a time.

``read_topics(paths, topics)`` returns, per topic, ``TopicArrays``: ``log_time`` (ns,
int64) and one float64 array per numeric field (vectors as (n, k) arrays, addressable as
``"eta.0"``; bools and ints as 0/1 and exact floats; strings are skipped - read those small
topics with ``read_messages``). Files are streamed chunk by chunk: each chunk's messages on
one channel are decoded in one msgspec call into a Struct holding only the wanted fields,
and copied into arrays preallocated from the summary's per-channel message counts.

A file without summary (the recorder was killed) is read with ``mcap``'s
``NonSeekingReader`` up to the cut; ``FileReport`` says how many messages were recovered.
Rolled files (``run_0000.mcap``, ``run_0001.mcap``, ...) are read in order as one run.

A long indexed file's chunks can be decoded by worker processes (``workers``): each chunk
is read, decompressed and decoded into arrays in a worker, starting from the columns known
when it was handed out, and the batches come back in file order with the columns the
decoder here would have given them (``_TopicDecoder.adopt``), so a consumer sees the same
batches either way.
"""

from __future__ import annotations

import functools
import itertools
import json
import operator
import os
import struct
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import BrokenExecutor, Executor, Future, ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import IO, Any

import msgspec
import numpy as np
from numpy.typing import NDArray

from rovpilot.defaults import MAX_DECODE_WORKERS, PARALLEL_DECODE_MIN_BYTES
from rovpilot.record.chunks import (
    ChunkError,
    ChunkRef,
    join_payloads,
    message_index,
    message_spans,
    read_chunk,
    read_message_indexes,
    scan_time_span,
    scan_topics,
)
from rovpilot.record.messages import type_for_schema
from rovpilot.typedefs import FloatArray

Progress = Callable[[int], None]
_FALLBACK_BATCH = 4096
#: Chunks handed to a decoding worker at once (one round trip each: about a millisecond
#: of overhead) and such hand-outs in flight per worker (bound the parallel path's memory).
_CHUNKS_PER_TASK = 8
_TASKS_PER_WORKER = 2


MCAP_MAGIC = b"\x89MCAP0\r\n"


class LogReadError(ValueError):
    """A log cannot be read at all (not MCAP, no such file, damaged); names the file."""


def check_magic(path: Path) -> None:
    """Raise ``LogReadError`` unless ``path`` starts with the MCAP magic."""
    try:
        with open(path, "rb") as stream:
            head = stream.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise LogReadError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    if head != MCAP_MAGIC:
        what = "empty" if not head else "not an MCAP file (bad magic)"
        raise LogReadError(f"{path}: {what}")


def _is_empty(path: Path) -> bool:
    try:
        return path.stat().st_size == 0
    except OSError:
        return False


def _damaged(path: Path, exc: BaseException) -> LogReadError:
    text = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    return LogReadError(f"{path}: damaged log ({text[:200]}); see `rovpilot log check`")


def expand_run(paths: Iterable[str | os.PathLike[str]]) -> list[Path]:
    """Files of the run(s) named by ``paths``: a file, a directory (all ``*.mcap`` in it,
    sorted), or a missing ``NAME.mcap`` whose rolled parts ``NAME_NNNN.mcap`` exist."""
    out: list[Path] = []
    for item in paths:
        p = Path(item)
        if p.is_dir():
            found = sorted(p.glob("*.mcap"))
        elif p.exists():
            found = [p]
        else:
            found = sorted(p.parent.glob(f"{p.stem}_[0-9][0-9][0-9][0-9].mcap"))
        if not found:
            raise LogReadError(f"{p}: no MCAP file there")
        out.extend(found)
    return out


@dataclass
class FileReport:
    """How one file was read: with its summary (complete) or recovered up to a cut."""

    path: Path
    has_summary: bool
    messages: int = 0
    error: str | None = None

    @property
    def recovered(self) -> bool:
        return not self.has_summary


@dataclass
class TopicArrays:
    """One topic as arrays: ``log_time`` (ns), ``publish_time`` (ns), ``fields`` by name."""

    topic: str
    schema: str
    log_time: NDArray[np.int64]
    publish_time: NDArray[np.int64]
    fields: dict[str, FloatArray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.log_time.size)

    def __getitem__(self, name: str) -> FloatArray:
        """A field by name; ``"eta.2"`` is column 2 of the vector field ``eta``."""
        if name in self.fields:
            return self.fields[name]
        base, _, idx = name.rpartition(".")
        if base in self.fields and idx.isdigit():
            return self.fields[base][:, int(idx)]
        raise KeyError(f"{self.topic}: no field {name!r} (have {sorted(self.fields)})")

    def __contains__(self, name: str) -> bool:
        try:
            self[name]
        except KeyError:
            return False
        return True

    @property
    def t(self) -> FloatArray:
        """Log time in seconds (float64)."""
        return self.log_time.astype(np.float64) * 1e-9

    def names(self) -> list[str]:
        """Flattened column names (``eta.0`` ... for vectors)."""
        out: list[str] = []
        for k, v in self.fields.items():
            out.extend([k] if v.ndim == 1 else [f"{k}.{i}" for i in range(v.shape[1])])
        return out


# ------------------------------------------------------------------ decoding to columns


#: What a column is, without its getter: (name, path, via_dict, width); a worker
#: process rebuilds the column from it.
ColumnSpec = tuple[str, tuple[Any, ...], bool, int]


@dataclass(frozen=True)
class _Column:
    name: str
    path: tuple[Any, ...]
    via_dict: bool
    width: int  # 0: scalar
    getter: Callable[[Any], Any] = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "getter", _getter(self.path, self.via_dict))

    @property
    def spec(self) -> ColumnSpec:
        return (self.name, self.path, self.via_dict, self.width)

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of one row of the column's array."""
        return () if self.width == 0 else (self.width,)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, str)


def _plan_columns(sample: Any, prefix: tuple[Any, ...] = (),
                  via_dict: bool = False) -> list[_Column]:
    """Numeric columns of one decoded message (Struct or dict), nested names dotted."""
    if isinstance(sample, msgspec.Struct):
        items = [(f, getattr(sample, f)) for f in sample.__struct_fields__]
        is_dict = False
    elif isinstance(sample, dict):
        items = list(sample.items())
        is_dict = True
    else:
        return []
    out: list[_Column] = []
    for key, value in items:
        path = (*prefix, key)
        dicty = via_dict or is_dict
        if _is_number(value):
            out.append(_Column(".".join(map(str, path)), path, dicty, 0))
        elif isinstance(value, (list, tuple)) and value and all(_is_number(v) for v in value):
            out.append(_Column(".".join(map(str, path)), path, dicty, len(value)))
        elif isinstance(value, (msgspec.Struct, dict)):
            out.extend(_plan_columns(value, path, dicty))
    return out


def _plan_batch(rows: Sequence[Any]) -> list[_Column]:
    """Columns of a batch: those of its first row, plus top-level fields that are null or
    empty there but filled in a later row (planned from the first row that has them)."""
    first = rows[0]
    cols = _plan_columns(first)
    if isinstance(first, msgspec.Struct):
        names: Iterable[str] = first.__struct_fields__
        get: Callable[[Any, str], Any] = getattr
    elif isinstance(first, dict):
        names, get = list(first), dict.get
    else:
        return cols
    for name in names:
        value = get(first, name)
        if value is None or (isinstance(value, (list, tuple, dict)) and not value):
            filled = next((r for r in rows if get(r, name)), None)
            if filled is not None:
                cols.extend(c for c in _plan_columns(filled)
                            if c.name == name or c.name.startswith(name + "."))
    return cols


def _getter(path: tuple[Any, ...], via_dict: bool) -> Callable[[Any], Any]:
    if not via_dict:
        return operator.attrgetter(".".join(map(str, path)))

    def get(obj: Any) -> Any:
        for key in path:
            try:
                obj = obj[key] if isinstance(obj, dict) else getattr(obj, key)
            except (KeyError, AttributeError, TypeError):
                return None
        return obj

    return get


def _column_values(rows: Sequence[Any], col: _Column) -> FloatArray:
    values = list(map(col.getter, rows))
    try:
        if col.width == 0:
            arr = np.array(values, dtype=np.float64)
            if arr.shape == (len(rows),):
                return arr
        elif set(map(len, values)) == {col.width}:  # rectangular: one flat C-level pass
            flat = itertools.chain.from_iterable(values)
            return np.fromiter(flat, np.float64, len(rows) * col.width).reshape(-1, col.width)
    except (TypeError, ValueError):
        pass
    shape = (len(rows),) if col.width == 0 else (len(rows), col.width)
    arr = np.full(shape, np.nan)
    for i, v in enumerate(values):  # ragged or missing values: NaN where they do not fit
        if v is None:
            continue
        scalar_fits = col.width == 0 and _is_number(v)
        if scalar_fits or (isinstance(v, (list, tuple)) and len(v) == col.width > 0):
            arr[i] = v
    return arr


def decode_json(data: bytes, message_type: Any = None) -> Any:
    """Decode one JSON payload (as ``message_type`` when given). The recorder writes NaN and
    infinity as +-1e999, beyond msgspec's range: such payloads are parsed by ``json``
    (which reads them as +-inf) and then converted."""
    try:
        return (msgspec.json.decode(data, type=message_type) if message_type is not None
                else msgspec.json.decode(data))
    except msgspec.ValidationError as exc:
        if "out of range" not in str(exc):
            raise
    value = json.loads(data)
    return value if message_type is None else msgspec.convert(value, message_type)


class _TopicDecoder:
    """Decodes batches of one topic's JSON payloads into column arrays."""

    def __init__(self, topic: str, schema: str, wanted: Sequence[str] | None,
                 known: Sequence[ColumnSpec] = ()) -> None:
        self.topic = topic
        self.schema = schema
        cls = type_for_schema(schema)
        self.wanted = None if wanted is None else tuple(w.split(".")[0] for w in wanted)
        self.full_names = None if wanted is None else tuple(wanted)
        row_type: Any = dict[str, Any]
        if cls is not None:
            row_type = _restricted_struct(cls, self.wanted)
        self.row_type = row_type
        self.decoder = msgspec.json.Decoder(list[row_type])
        self.columns: list[_Column] | None = [_Column(*c) for c in known] or None

    def decode(self, payload: bytes) -> dict[str, FloatArray]:
        try:
            rows = self.decoder.decode(payload)
        except msgspec.ValidationError:  # +-1e999 (a recorded NaN/inf): the slow way
            rows = decode_json(payload, list[self.row_type])
        if not rows:
            return {}
        # columns come from the first row of each batch (a field empty or null at first,
        # such as a covariance, joins when it shows up; the store fills NaN before that)
        known = {c.name for c in self.columns} if self.columns is not None else set()
        self.columns = [*(self.columns or []), *(
            c for c in _plan_batch(rows) if c.name not in known and self._wanted(c.name))]
        return {c.name: _column_values(rows, c) for c in self.columns}

    def known(self) -> tuple[ColumnSpec, ...]:
        """The columns planned so far (what a worker's decoder starts from)."""
        return tuple(c.spec for c in self.columns or ())

    def adopt(self, n: int, fields: dict[str, FloatArray], hint: Sequence[ColumnSpec],
              used: Sequence[ColumnSpec]) -> dict[str, FloatArray] | None:
        """A batch of ``n`` rows that a worker decoded starting from ``hint`` (an earlier
        ``known()``; its columns then ``used``) as this decoder would decode it now, with
        the new columns planned. None when that is not certain: a column planned since
        ``hint`` differs from the worker's or the worker did not plan it (the batch is then
        decoded again from ``known()``)."""
        mine = {c.name: c for c in self.columns or ()}
        theirs = {spec[0]: spec for spec in used}
        hinted = {spec[0] for spec in hint}
        for name, column in mine.items():
            if name not in hinted and theirs.get(name) != column.spec:
                return None
        if any(name in mine and mine[name].spec != spec for name, spec in theirs.items()):
            return None
        out = {name: fields[name] if name in fields else np.full((n, *c.shape), np.nan)
               for name, c in mine.items()}
        added = [_Column(*spec) for spec in used if spec[0] not in mine]
        self.columns = [*(self.columns or []), *added]
        out.update((c.name, fields[c.name]) for c in added)
        return out

    def _wanted(self, name: str) -> bool:
        return self.full_names is None or any(
            name == w or name.startswith(w + ".") for w in self.full_names)


def _restricted_struct(cls: type[msgspec.Struct], wanted: Sequence[str] | None) -> Any:
    """A Struct type decoding only ``wanted`` fields of ``cls`` (all when None)."""
    if wanted is None:
        return cls
    return _restricted(cls, tuple(wanted))


@functools.lru_cache(maxsize=256)
def _restricted(cls: type[msgspec.Struct], wanted: tuple[str, ...]) -> Any:
    """``_restricted_struct``'s type, made once per process (a worker decodes every chunk
    with a decoder of its own)."""
    fields = []
    for info in msgspec.structs.fields(cls):
        if info.name not in wanted:
            continue
        if info.default is not msgspec.NODEFAULT:
            fields.append((info.name, info.type, info.default))
        elif info.default_factory is not msgspec.NODEFAULT:
            fields.append((info.name, info.type, msgspec.field(
                default_factory=info.default_factory)))
        else:
            fields.append((info.name, info.type))
    fields.sort(key=lambda f: len(f) > 2)  # required fields first
    return msgspec.defstruct(f"{cls.__name__}Columns", fields, gc=False)


@dataclass(frozen=True)
class _ChunkTask:
    """One chunk of one file to decode in a worker: its wanted channels as (channel id,
    topic, schema name, the topic decoder's columns when the chunk was handed out), in
    channel order."""

    path: str
    ref: ChunkRef
    channels: tuple[tuple[int, str, str, tuple[ColumnSpec, ...]], ...]
    fields: dict[str, Sequence[str]] | None
    validate_crcs: bool


@dataclass(frozen=True)
class _Decoded:
    """One channel of a chunk decoded by a worker, with the columns its decoder used."""

    channel: int
    topic: str
    schema: str
    log_time: NDArray[np.int64]
    publish_time: NDArray[np.int64]
    fields: dict[str, FloatArray]
    used: tuple[ColumnSpec, ...]


def _decode_chunk(task: _ChunkTask) -> list[_Decoded]:
    """A worker's job: the chunk's wanted channels, each decoded by a decoder that starts
    from the columns the task carries."""
    out: list[_Decoded] = []
    with open(task.path, "rb") as stream:
        records = read_chunk(stream, task.ref, task.validate_crcs)
        indexes = read_message_indexes(stream, task.ref)
    for cid, topic, schema, known in task.channels:
        index = message_index(indexes, task.ref, cid)
        if index.size == 0:
            continue
        spans = message_spans(records, index, cid, task.ref.offset)
        wanted = None if task.fields is None else task.fields.get(topic)
        decoder = _TopicDecoder(topic, schema, wanted, known)
        fields = decoder.decode(join_payloads(records, spans))
        out.append(_Decoded(cid, topic, schema, spans.log_time, spans.publish_time, fields,
                            decoder.known()))
    return out


def default_workers() -> int:
    """Decoding processes for a long log: the CPUs this process may run on, at most
    ``MAX_DECODE_WORKERS``."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(MAX_DECODE_WORKERS, cpus))


def _decode_chunks(tasks: Sequence[_ChunkTask]) -> list[list[_Decoded]]:
    """``_decode_chunk`` of each task: one worker round trip for several chunks."""
    return [_decode_chunk(task) for task in tasks]


def _in_order(executor: Executor, tasks: Iterator[_ChunkTask | LogReadError],
              workers: int) -> Iterator[tuple[_ChunkTask, list[_Decoded]]]:
    """(task, ``_decode_chunk`` result) over ``tasks`` in their order, handed out
    ``_CHUNKS_PER_TASK`` at a time with ``_TASKS_PER_WORKER`` hand-outs per worker in
    flight (the next is drawn only after a result was taken, so it sees the state that
    result left); an error in the task stream is raised when its turn comes."""
    pending: deque[tuple[list[_ChunkTask], Future[list[list[_Decoded]]]] | LogReadError] \
        = deque()
    exhausted = False

    def top_up() -> None:
        nonlocal exhausted
        while not exhausted and len(pending) < _TASKS_PER_WORKER * workers:
            group: list[_ChunkTask] = []
            error = None
            while len(group) < _CHUNKS_PER_TASK:
                task = next(tasks, None)
                if task is None or isinstance(task, LogReadError):
                    exhausted, error = True, task
                    break
                group.append(task)
            if group:
                pending.append((group, executor.submit(_decode_chunks, group)))
            if error is not None:
                pending.append(error)

    top_up()
    try:
        while pending:
            head = pending.popleft()
            if isinstance(head, LogReadError):
                raise head
            group, future = head
            yield from zip(group, future.result(), strict=True)
            top_up()
    finally:
        for item in pending:
            if not isinstance(item, LogReadError):
                item[1].cancel()


# ------------------------------------------------------------------ accumulation


class _Store:
    """Growing column arrays for one topic, preallocated to the expected count."""

    def __init__(self, capacity: int) -> None:
        self.capacity = max(int(capacity), 16)
        self.n = 0
        self.log_time = np.empty(self.capacity, np.int64)
        self.publish_time = np.empty(self.capacity, np.int64)
        self.fields: dict[str, FloatArray] = {}

    def append(self, batch: TopicArrays) -> None:
        m = len(batch)
        if self.n + m > self.capacity:
            self._grow(max(self.n + m, int(self.capacity * 1.5)))
        sl = slice(self.n, self.n + m)
        self.log_time[sl] = batch.log_time
        self.publish_time[sl] = batch.publish_time
        for name, arr in batch.fields.items():
            dest = self.fields.get(name)
            if dest is None:
                dest = np.full((self.capacity, *arr.shape[1:]), np.nan)
                self.fields[name] = dest
            if dest.shape[1:] == arr.shape[1:]:
                dest[sl] = arr
        self.n += m

    def _grow(self, capacity: int) -> None:
        def grow(a: np.ndarray, fill: float | int) -> np.ndarray:
            b = np.full((capacity, *a.shape[1:]), fill, dtype=a.dtype)
            b[: self.n] = a[: self.n]
            return b

        self.log_time = grow(self.log_time, 0)
        self.publish_time = grow(self.publish_time, 0)
        self.fields = {k: grow(v, np.nan) for k, v in self.fields.items()}
        self.capacity = capacity

    def result(self, topic: str, schema: str) -> TopicArrays:
        n = self.n
        return TopicArrays(topic, schema, self.log_time[:n], self.publish_time[:n],
                           {k: v[:n] for k, v in self.fields.items()})


# ------------------------------------------------------------------ files


class LogReader:
    """A run of one or more MCAP files (in the given order) read topic-wise into arrays.

    ``reports`` fills in as files are read (one ``FileReport`` per file). Chunk CRCs are
    checked while reading unless ``validate_crcs`` is False (about 10 % faster). With
    ``workers`` > 1 (e.g. ``default_workers()``), that many processes decode the chunks of
    indexed files when the wanted chunks come to at least ``parallel_min_bytes``
    (compressed; default ``PARALLEL_DECODE_MIN_BYTES``); the default 1 decodes everything
    in this process. Worker processes start as multiprocessing's do (forkserver, else
    spawn): a script that asks for them keeps its own work under
    ``if __name__ == "__main__":``.
    """

    def __init__(self, paths: Iterable[str | os.PathLike[str]] | str | os.PathLike[str],
                 *, validate_crcs: bool = True, workers: int = 1,
                 parallel_min_bytes: int | None = None) -> None:
        if isinstance(paths, (str, os.PathLike)):
            paths = [paths]
        paths = list(paths)
        self.validate_crcs = validate_crcs
        self.workers = max(1, int(workers))
        self.parallel_min_bytes = (PARALLEL_DECODE_MIN_BYTES if parallel_min_bytes is None
                                   else parallel_min_bytes)
        self.reports: list[FileReport] = []
        self._summaries: dict[Path, Any] = {}
        found = expand_run(paths)
        readable = [p for p in found if not _is_empty(p)]  # a part cut before any byte
        for path in readable or found[:1]:
            check_magic(path)
        # files from parallel producers (daemon, firmware_sim truth) interleave in time, so
        # a one-pass consumer only ever buffers about one file's worth of a topic
        self.paths = sorted(readable, key=self._start_time)

    def summary(self, path: Path) -> Any:
        """The mcap Summary of ``path`` (None for a file without one), read once."""
        if path not in self._summaries:
            self._summaries[path] = _summary(path)
        return self._summaries[path]

    def _start_time(self, path: Path) -> int:
        span = self._file_span(path)
        return -1 if span is None else span[0]

    def _file_span(self, path: Path) -> tuple[int, int] | None:
        s = self.summary(path)
        if s is not None and s.statistics is not None:
            st = s.statistics
            return (st.message_start_time, st.message_end_time) if st.message_count else None
        with open(path, "rb") as stream:
            return scan_time_span(stream)

    def summaries(self) -> list[Any]:
        """Each file's mcap Summary (None for a file without one)."""
        return [self.summary(p) for p in self.paths]

    def message_counts(self) -> dict[str, int]:
        """Messages per topic over the files that have a summary."""
        counts: dict[str, int] = {}
        for summary in self.summaries():
            if summary is None or summary.statistics is None:
                continue
            for cid, n in summary.statistics.channel_message_counts.items():
                ch = summary.channels.get(cid)
                if ch is not None:
                    counts[ch.topic] = counts.get(ch.topic, 0) + n
        return counts

    def present(self, candidates: Iterable[str]) -> set[str]:
        """Which ``candidates`` topics the run has: from the summaries, and for files without
        one from the Channel records in their complete chunks."""
        candidates = set(candidates)
        found: set[str] = set()
        for path in self.paths:
            s = self.summary(path)
            if s is not None:
                found |= {ch.topic for ch in s.channels.values()} & candidates
            else:
                with open(path, "rb") as stream:
                    found |= scan_topics(stream, candidates - found)
        return found

    def time_span(self) -> tuple[int, int] | None:
        """(first, last) message log time (ns) of the run; files without summary are
        measured from their complete chunks' headers."""
        spans = [span for span in map(self._file_span, self.paths) if span is not None]
        if not spans:
            return None
        return min(a for a, _ in spans), max(b for _, b in spans)

    def iter_batches(
        self, topics: Iterable[str], fields: dict[str, Sequence[str]] | None = None,
        progress: Progress | None = None,
    ) -> Iterator[TopicArrays]:
        """Batches (one per chunk and topic, in file order) of the wanted topics."""
        wanted = set(topics)
        executor = None
        if self.workers > 1 and self._wanted_chunk_bytes(wanted) >= self.parallel_min_bytes:
            import multiprocessing

            # not fork: the caller may have threads (a progress bar, a recorder's writer)
            method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() \
                else "spawn"
            executor = ProcessPoolExecutor(
                self.workers, mp_context=multiprocessing.get_context(method))
        try:
            yield from self._batches(wanted, fields, progress, executor)
        finally:
            if executor is not None:
                executor.shutdown(wait=True, cancel_futures=True)

    def _wanted_chunk_bytes(self, wanted: set[str]) -> int:
        """Compressed bytes of the indexed chunks that hold a wanted topic."""
        total = 0
        for path in self.paths:
            s = self.summary(path)
            if s is None or not s.chunk_indexes:
                continue
            ids = {cid for cid, ch in s.channels.items() if ch.topic in wanted}
            total += sum(ci.chunk_length for ci in s.chunk_indexes
                         if ids.intersection(ci.message_index_offsets))
        return total

    def _batches(self, wanted: set[str], fields: dict[str, Sequence[str]] | None,
                 progress: Progress | None, executor: Executor | None,
                 ) -> Iterator[TopicArrays]:
        decoders: dict[str, _TopicDecoder] = {}
        self.reports = []
        for path in self.paths:
            summary = self.summary(path)
            report = FileReport(path, has_summary=summary is not None)
            self.reports.append(report)
            read: dict[str, int] = {}
            with open(path, "rb") as stream:
                if summary is not None and summary.chunk_indexes and executor is not None:
                    batches = self._indexed_parallel(path, summary, wanted, fields, decoders,
                                                     executor)
                elif summary is not None and summary.chunk_indexes:
                    batches = self._indexed(stream, summary, wanted, fields, decoders)
                elif summary is not None and summary.statistics is not None \
                        and not summary.statistics.message_count:
                    continue  # a complete file without messages
                else:  # no summary (cut), or messages outside chunks: stream it
                    batches = self._recover(stream, wanted, fields, decoders, report)
                try:
                    for batch in batches:
                        report.messages += len(batch)
                        read[batch.topic] = read.get(batch.topic, 0) + len(batch)
                        if progress is not None:
                            progress(len(batch))
                        yield batch
                except (ChunkError, msgspec.DecodeError) as exc:
                    raise LogReadError(f"{path}: {exc} (see `rovpilot log check`)") from exc
                except (LogReadError, BrokenExecutor):  # the latter: a worker died
                    raise
                except Exception as exc:  # any other damage the index walk trips on
                    raise _damaged(path, exc) from exc
            if summary is not None and summary.chunk_indexes:
                _check_counts(path, summary, wanted, read)

    def read_topics(self, topics: Iterable[str], fields: dict[str, Sequence[str]] | None = None,
                    progress: Progress | None = None) -> dict[str, TopicArrays]:
        """Every wanted topic as whole arrays (topics absent from the log are left out)."""
        topics = list(topics)
        counts = self.message_counts()
        stores: dict[str, _Store] = {}
        schemas: dict[str, str] = {}
        for batch in self.iter_batches(topics, fields, progress):
            store = stores.get(batch.topic)
            if store is None:
                store = stores[batch.topic] = _Store(counts.get(batch.topic, 1024))
                schemas[batch.topic] = batch.schema
            store.append(batch)
        return {t: s.result(t, schemas[t]) for t, s in stores.items()}

    def read_messages(self, topic: str, message_type: type | None = None) -> list[tuple[int, Any]]:
        """(log_time ns, decoded message) of a small topic (events, mission, segments, log)."""
        from mcap.reader import NonSeekingReader, make_reader

        out: list[tuple[int, Any]] = []
        for path in self.paths:
            with open(path, "rb") as stream:
                has_summary = self.summary(path) is not None
                reader = make_reader(stream) if has_summary else NonSeekingReader(stream)
                try:
                    for schema, _ch, msg in reader.iter_messages(
                            topics=[topic], log_time_order=False):
                        cls = message_type or (type_for_schema(schema.name) if schema else None)
                        obj = decode_json(msg.data, cls)
                        out.append((msg.log_time, obj))
                except Exception as exc:  # a truncated file: keep what came before the cut
                    if has_summary:
                        raise _damaged(path, exc) from exc
        return out

    # ------------------------------------------------------------------ internals

    def _indexed(self, stream: IO[bytes], summary: Any, wanted: set[str],
                 fields: dict[str, Sequence[str]] | None,
                 decoders: dict[str, _TopicDecoder]) -> Iterator[TopicArrays]:
        channels = {cid: ch for cid, ch in summary.channels.items() if ch.topic in wanted}
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            present = [cid for cid in ci.message_index_offsets if cid in channels]
            if not present:
                continue
            ref = ChunkRef(ci.chunk_start_offset, ci.chunk_length, ci.message_start_time,
                           ci.message_end_time, ci.message_index_offsets,
                           ci.message_index_length, ci.compression, ci.uncompressed_size)
            records = read_chunk(stream, ref, self.validate_crcs)
            indexes = read_message_indexes(stream, ref)
            for cid in sorted(present):
                ch = channels[cid]
                index = message_index(indexes, ref, cid)
                if index.size == 0:
                    continue
                spans = message_spans(records, index, cid, ref.offset)
                if ch.schema_id and ch.schema_id not in summary.schemas:
                    raise LogReadError(f"channel {cid} ({ch.topic}) refers to schema "
                                       f"{ch.schema_id}, which the file does not have "
                                       "(damaged summary; see `rovpilot log check`)")
                schema = summary.schemas[ch.schema_id].name if ch.schema_id else ""
                dec = _decoder_for(decoders, ch.topic, schema, fields)
                yield TopicArrays(ch.topic, schema, spans.log_time, spans.publish_time,
                                  dec.decode(join_payloads(records, spans)))

    def _indexed_parallel(self, path: Path, summary: Any, wanted: set[str],
                          fields: dict[str, Sequence[str]] | None,
                          decoders: dict[str, _TopicDecoder], executor: Executor,
                          ) -> Iterator[TopicArrays]:
        """``_indexed`` with the chunks decoded by ``executor``'s workers, in order, and
        each batch made what ``decoders`` would have made of it (``_TopicDecoder.adopt``;
        decoded again here in the rare case a column changed while the chunk was out)."""
        channels = {cid: ch for cid, ch in summary.channels.items() if ch.topic in wanted}

        def tasks() -> Iterator[_ChunkTask | LogReadError]:
            for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                present = sorted(cid for cid in ci.message_index_offsets if cid in channels)
                if not present:
                    continue
                todo = []
                for cid in present:
                    ch = channels[cid]
                    if ch.schema_id and ch.schema_id not in summary.schemas:
                        yield LogReadError(
                            f"channel {cid} ({ch.topic}) refers to schema {ch.schema_id}, "
                            "which the file does not have (damaged summary; see "
                            "`rovpilot log check`)")
                        return
                    schema = summary.schemas[ch.schema_id].name if ch.schema_id else ""
                    known = _decoder_for(decoders, ch.topic, schema, fields).known()
                    todo.append((cid, ch.topic, schema, known))
                ref = ChunkRef(ci.chunk_start_offset, ci.chunk_length, ci.message_start_time,
                               ci.message_end_time, dict(ci.message_index_offsets),
                               ci.message_index_length, ci.compression, ci.uncompressed_size)
                yield _ChunkTask(str(path), ref, tuple(todo), fields, self.validate_crcs)

        for task, decoded in _in_order(executor, tasks(), self.workers):
            hints = {cid: known for cid, _, _, known in task.channels}
            for d in decoded:
                decoder = decoders[d.topic]
                columns = decoder.adopt(len(d.log_time), d.fields, hints[d.channel], d.used)
                if columns is None:  # decode this channel again, as of now
                    again = replace(task, channels=tuple(
                        (cid, topic, schema, decoder.known())
                        for cid, topic, schema, _ in task.channels if cid == d.channel))
                    (d,) = _decode_chunk(again)
                    columns = decoder.adopt(len(d.log_time), d.fields, decoder.known(), d.used)
                    assert columns is not None  # decoded from the decoder's own columns
                yield TopicArrays(d.topic, d.schema, d.log_time, d.publish_time, columns)

    def _recover(self, stream: IO[bytes], wanted: set[str],
                 fields: dict[str, Sequence[str]] | None, decoders: dict[str, _TopicDecoder],
                 report: FileReport) -> Iterator[TopicArrays]:
        from mcap.reader import NonSeekingReader

        pending: dict[str, tuple[str, list[int], list[int], list[bytes]]] = {}

        def flush(topic: str) -> TopicArrays:
            schema, logs, pubs, datas = pending.pop(topic)
            dec = _decoder_for(decoders, topic, schema, fields)
            return TopicArrays(topic, schema, np.array(logs, np.int64), np.array(pubs, np.int64),
                               dec.decode(b"[" + b",".join(datas) + b"]"))

        try:
            for schema, channel, msg in NonSeekingReader(stream).iter_messages(
                    topics=list(wanted), log_time_order=False):
                entry = pending.get(channel.topic)
                if entry is None:
                    entry = pending[channel.topic] = (schema.name if schema else "", [], [], [])
                entry[1].append(msg.log_time)
                entry[2].append(msg.publish_time)
                entry[3].append(msg.data)
                if len(entry[1]) >= _FALLBACK_BATCH:
                    yield flush(channel.topic)
        except Exception as exc:  # the cut: a partial record, a bad chunk, no footer
            report.error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        else:
            if not report.has_summary:
                report.error = "no summary section"
        for topic in list(pending):
            yield flush(topic)


def _check_counts(path: Path, summary: Any, wanted: set[str], read: dict[str, int]) -> None:
    """The messages read per wanted topic must be what the statistics say: otherwise the
    chunk index skipped some (a damaged summary) and the run would be silently short."""
    stats = summary.statistics
    if stats is None:
        return
    expected: dict[str, int] = {}
    for cid, n in stats.channel_message_counts.items():
        ch = summary.channels.get(cid)
        if ch is not None and ch.topic in wanted:
            expected[ch.topic] = expected.get(ch.topic, 0) + n
    for topic, n in sorted(expected.items()):
        if read.get(topic, 0) != n:
            raise LogReadError(f"{path}: the statistics list {n} messages on {topic} but the "
                               f"chunk index leads to {read.get(topic, 0)}: damaged summary "
                               "(see `rovpilot log check`)")


def _decoder_for(decoders: dict[str, _TopicDecoder], topic: str, schema: str,
                 fields: dict[str, Sequence[str]] | None) -> _TopicDecoder:
    dec = decoders.get(topic)
    if dec is None:
        wanted = None if fields is None else fields.get(topic)
        dec = decoders[topic] = _TopicDecoder(topic, schema, wanted)
    return dec


def _summary(path: Path) -> Any:
    """The file's mcap Summary, or None when it has none (truncated or unfinished)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as stream:
            return make_reader(stream).get_summary()
    except FileNotFoundError as exc:
        raise LogReadError(f"{path}: no such file") from exc
    except (McapError, OSError, ValueError, EOFError, KeyError, IndexError, struct.error,
            OverflowError, MemoryError, AttributeError, TypeError):
        # a cut or damaged footer/summary; a file that is not MCAP fails again when read
        return None


def read_topics(paths: Iterable[str | os.PathLike[str]] | str | os.PathLike[str],
                topics: Iterable[str], fields: dict[str, Sequence[str]] | None = None,
                ) -> dict[str, TopicArrays]:
    """Convenience: ``LogReader(paths).read_topics(topics, fields)``."""
    return LogReader(paths).read_topics(topics, fields)
