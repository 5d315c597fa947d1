"""The recorder every producer uses: non-blocking ``write`` into a bounded queue, MCAP
writing (JSON + jsonschema, zstd chunks) in a separate thread.

Producer side (the control loop): ``write(topic, log_time_ns, obj)`` encodes ``obj`` with
msgspec (a snapshot, so the caller may reuse its arrays) and appends one tuple to a bounded
deque: a few microseconds, no lock, no disk. When the queue is full the sample is dropped
and counted (``dropped``); the writer thread reports drops on ``/log`` and in the file's
``rovpilot.recorder`` metadata. ``overflow="block"`` makes ``write`` wait for room instead
(offline simulations that must not lose data and have no deadline).

Writer side: encodes nothing, only appends to the current MCAP file, closes the open chunk
every ``flush_period_s`` of wall time (so a SIGKILL loses at most that much) and rolls to
the next file when the log time has advanced ``roll_period_s`` past the file's first message
or when ``roll()`` is called (e.g. at each mission start). Files of one run are
``<prefix>_0000.mcap``, ``<prefix>_0001.mcap``, ... in one directory.

Time is always given by the caller (log and publish times in ns); the writer thread uses a
monotonic clock only for its flush timer. ``time_offset_ns`` is added to every log and
publish time (and to the stamps the recorder makes): a real-time run on a monotonic clock
passes the epoch's offset so Foxglove shows the real date; 0 keeps the caller's time.

``latch(topic, log_time_ns, obj)`` records a message that every later file repeats at its
start (restamped at that file's first log time): static transforms and the reference path,
so any single file of a run opens on its own.

JSON has no NaN or infinity and msgspec would write them as ``null``, which a ``number``
field does not allow. A message holding one is written by ``finite_json`` instead: +inf
and NaN as ``1e999``, -inf as ``-1e999`` (numbers beyond double range, which JSON parsers
read as +-Infinity and the schema accepts), and the first such message of each topic gets
a warning on ``/log`` naming the topic. ``None`` (an optional field left unset) is omitted.
"""

from __future__ import annotations

import atexit
import collections
import contextlib
import functools
import math
import os
import struct
import threading
import time
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Literal

import msgspec
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType, Writer

from rovpilot.exceptions import RovpilotError
from rovpilot.record.messages import LOG_LEVELS, Log, Message, Time
from rovpilot.record.schema import MESSAGE_ENCODING, SCHEMA_ENCODING, schema_bytes

LOG_TOPIC = "/log"
FORMAT_VERSION = "rovpilot-record/1"
_ROLL = object()  # queue sentinel: roll to the next file
_LATCH = object()  # queue sentinel: (_LATCH, topic, key, log_time, obj or None)
_POS_INF = msgspec.Raw(b"1e999")
_NEG_INF = msgspec.Raw(b"-1e999")
_BATCH = 64  # messages written between voluntary GIL releases (~0.5 ms)


class RecorderError(RovpilotError):
    """The recorder cannot accept or write data (closed, writer failed, bad topic type)."""


def _enc_hook(obj: Any) -> Any:
    tolist = getattr(obj, "tolist", None)  # numpy arrays and scalars
    if tolist is not None:
        return tolist()
    raise NotImplementedError(f"cannot record objects of type {type(obj).__name__}")


def _finite(value: Any) -> tuple[Any, bool]:
    """``value`` (msgspec builtins) with non-finite floats as out-of-range JSON numbers and
    None entries of objects dropped; and whether a non-finite float was found."""
    if isinstance(value, float):
        if math.isfinite(value):
            return value, False
        return (_NEG_INF if value < 0 else _POS_INF), True
    if isinstance(value, list):
        pairs = [_finite(v) for v in value]
        return [v for v, _ in pairs], any(f for _, f in pairs)
    if isinstance(value, dict):
        out, found = {}, False
        for k, v in value.items():
            if v is None:
                continue
            out[k], f = _finite(v)
            found = found or f
        return out, found
    return value, False


def finite_json(obj: Any) -> tuple[bytes, bool]:
    """JSON of ``obj`` valid against its schema whatever floats it holds (module doc), and
    whether it held a NaN or infinity."""
    value, found = _finite(msgspec.to_builtins(obj, enc_hook=_enc_hook))
    return msgspec.json.encode(value), found


def _restamp(obj: Message, log_time_ns: int) -> Message:
    """``obj`` with its Foxglove ``timestamp`` (if any) set to ``log_time_ns``."""
    if isinstance(getattr(obj, "timestamp", None), Time):
        return msgspec.structs.replace(obj, timestamp=Time.from_ns(log_time_ns))
    return obj


def _close_at_exit(ref: weakref.ref[Recorder]) -> None:
    recorder = ref()
    if recorder is not None:
        with contextlib.suppress(RecorderError):
            recorder.close(timeout=10.0)


@dataclass
class _OpenFile:
    path: Path
    stream: IO[bytes]
    writer: Writer
    first_log_time: int | None = None
    channels: dict[str, int] = field(default_factory=dict)
    sequences: dict[int, int] = field(default_factory=dict)
    written: int = 0
    append: Any = None  # _MessageAppender, or None: the writer's own add_message


#: An MCAP Message record's opcode, length, channel, sequence, log and publish time.
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")


class _MessageAppender:
    """``Writer.add_message`` for a chunked writer in one pack and two buffer writes: the
    same records, statistics and message index bytes as the library's per-field writes
    (tests compare the files), at a fraction of its cost per message. Built only when the
    writer has the parts it updates (``for_writer``), else the library's method is used."""

    def __init__(self, writer: Writer) -> None:
        self._stats = writer._Writer__statistics  # type: ignore[attr-defined]
        self._chunk = writer._Writer__chunk_builder  # type: ignore[attr-defined]
        self._finalize = writer._Writer__maybe_finalize_chunk  # type: ignore[attr-defined]
        self._records = self._chunk.record_writer

    @classmethod
    def for_writer(cls, writer: Writer) -> _MessageAppender | None:
        try:
            appender = cls(writer)
            stats, chunk = appender._stats, appender._chunk
            if chunk is None or not all(hasattr(stats, a) for a in (
                    "message_count", "message_start_time", "message_end_time",
                    "channel_message_counts")) or not all(hasattr(chunk, a) for a in (
                    "message_indices", "message_start_time", "message_end_time",
                    "num_messages")) or not hasattr(appender._records, "_buffer"):
                return None
        except AttributeError:
            return None
        return appender

    def __call__(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                 sequence: int) -> None:
        stats, chunk = self._stats, self._chunk
        if stats.message_count == 0:
            stats.message_start_time = log_time
        else:
            stats.message_start_time = min(log_time, stats.message_start_time)
        stats.message_end_time = max(log_time, stats.message_end_time)
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        if chunk.num_messages == 0:
            chunk.message_start_time = log_time
        else:
            chunk.message_start_time = min(chunk.message_start_time, log_time)
        chunk.message_end_time = max(chunk.message_end_time, log_time)
        index = chunk.message_indices.get(channel_id)
        if not index:
            index = chunk.message_indices[channel_id] = MessageIndex(channel_id=channel_id,
                                                                     records=[])
        buffer = self._records._buffer  # replaced by a new one at every chunk's end
        index.records.append((log_time, buffer.tell()))
        chunk.num_messages += 1
        buffer.write(_MESSAGE_HEAD.pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence,
                                        log_time, publish_time))
        buffer.write(data)
        self._finalize()


class Recorder:
    """Record typed messages to rolling MCAP files without blocking the producer.

    ``path_or_dir``: a directory (files ``<prefix>_NNNN.mcap`` inside it) or a file name
    ``NAME.mcap`` (files ``NAME_NNNN.mcap`` beside it). Existing files are never overwritten
    (``FileExistsError`` names the file). ``roll_period_s`` of log time per file (None: no
    time-based roll); ``flush_period_s`` of wall time between chunk flushes; ``queue_size``
    samples of buffering; ``time_offset_ns`` added to every log and publish time (e.g.
    ``time.time_ns() - time.monotonic_ns()`` for a loop timed by the monotonic clock);
    ``live``: a ``rovpilot.record.live.LiveServer`` that gets every message written (from
    the writer thread) and the latched ones again every flush period.
    """

    def __init__(
        self,
        path_or_dir: str | os.PathLike[str],
        *,
        roll_period_s: float | None = 3600.0,
        flush_period_s: float = 1.0,
        queue_size: int = 65536,
        overflow: Literal["drop", "block"] = "drop",
        prefix: str = "run",
        metadata: dict[str, str] | None = None,
        chunk_size: int = 1024 * 1024,
        time_offset_ns: int = 0,
        live: Any = None,
    ) -> None:
        target = Path(path_or_dir)
        if target.suffix == ".mcap":
            self.directory, self.prefix = target.parent, target.stem
        else:
            self.directory, self.prefix = target, prefix
        if overflow not in ("drop", "block"):
            raise ValueError(f"overflow: expected 'drop' or 'block', got {overflow!r}")
        if queue_size < 1:
            raise ValueError(f"queue_size: must be >= 1, got {queue_size}")
        self.directory.mkdir(parents=True, exist_ok=True)
        self._roll_ns = None if roll_period_s is None else int(roll_period_s * 1e9)
        self._flush_period = float(flush_period_s)
        self._queue_size = int(queue_size)
        self._block = overflow == "block"
        self._metadata = dict(metadata or {})
        self._chunk_size = int(chunk_size)
        self.time_offset_ns = int(time_offset_ns)
        self._latched: dict[tuple[str, str], Message] = {}  # writer thread only
        self._nonfinite_topics: set[str] = set()
        self.live = live
        self.live_errors = 0
        self._last_line_ns = -(2**62)  # newest /log line written by log()
        self._encoder = msgspec.json.Encoder(enc_hook=_enc_hook)
        self._queue: collections.deque[tuple[Any, ...]] = collections.deque()
        self._types: dict[str, type[Message]] = {}
        self._wake = threading.Event()
        self._room = threading.Event()
        self._closing = False
        self._closed = False
        self.dropped = 0
        self.written = 0
        self.paths: list[Path] = []
        self.error: BaseException | None = None
        self._file: _OpenFile | None = None
        self._last_log_time = 0
        self._reported_dropped = 0
        self._check_free(0)
        self._thread = threading.Thread(target=self._run, name="rovpilot-recorder", daemon=True)
        self._thread.start()
        # finish the file if the owner forgets close() (a crash still leaves a readable file)
        self._at_exit = functools.partial(_close_at_exit, weakref.ref(self))
        atexit.register(self._at_exit)

    # ------------------------------------------------------------------ producer API

    def register(self, topic: str, message_type: type[Message]) -> None:
        """Declare the type of ``topic`` ahead of use (needed to write pre-encoded bytes)."""
        known = self._types.get(topic)
        if known is not None and known is not message_type:
            raise RecorderError(
                f"topic {topic}: already recorded as {known.schema_name}, "
                f"not {message_type.schema_name}"
            )
        if not getattr(message_type, "schema_name", ""):
            raise RecorderError(f"topic {topic}: {message_type!r} has no schema_name")
        self._types[topic] = message_type

    def write(
        self, topic: str, log_time_ns: int, obj: Message | bytes,
        publish_time_ns: int | None = None,
    ) -> bool:
        """Queue one message; returns False when it was dropped (queue full or writer down).

        ``obj`` is a message Struct, or its JSON bytes for a topic declared by ``register``.
        Times are ns on the vehicle's clock (log) and the producer's clock (publish; defaults
        to the log time).
        """
        if self._closing:
            raise RecorderError(f"topic {topic}: recorder is closed")
        if type(obj) is bytes:
            if topic not in self._types:
                raise RecorderError(f"topic {topic}: register() the type before writing bytes")
            data = obj
        else:
            cls = type(obj)
            if self._types.get(topic) is not cls:
                self.register(topic, cls)
            data = self._encoder.encode(obj)
            if b"null" in data:  # a NaN/inf written as null, or an unset optional field
                data = self._finite(topic, log_time_ns, obj)
        log_time_ns += self.time_offset_ns
        if (len(self._queue) >= self._queue_size and not self._wait_for_room()) \
                or self.error is not None:
            self.dropped += 1
            return False
        self._queue.append((topic, log_time_ns, log_time_ns if publish_time_ns is None
                            else publish_time_ns + self.time_offset_ns, data))
        return True

    def _finite(self, topic: str, log_time_ns: int, obj: Message) -> bytes:
        data, found = finite_json(obj)
        if found and topic not in self._nonfinite_topics and topic != LOG_TOPIC:
            self._nonfinite_topics.add(topic)
            self.log("warning", f"{topic}: non-finite values (NaN or infinity) recorded as "
                     "+-1e999 from here on", log_time_ns)
        return data

    def latch(self, topic: str, log_time_ns: int, obj: Message) -> None:
        """Write ``obj`` now and again at the start of every later file (restamped), until
        another message with the same topic and ``child_frame_id`` (or ``unlatch``)."""
        if self._closing:
            raise RecorderError(f"topic {topic}: recorder is closed")
        if self._types.get(topic) is not type(obj):
            self.register(topic, type(obj))
        key = (topic, str(getattr(obj, "child_frame_id", "")))
        self._queue.append((_LATCH, key, log_time_ns + self.time_offset_ns, obj))
        self._wake.set()

    def unlatch(self, topic: str) -> None:
        """Stop repeating every latched message of ``topic`` in later files."""
        self._queue.append((_LATCH, (topic, None), 0, None))

    def log(self, level: int | str, text: str, log_time_ns: int) -> bool:
        """Record a line on ``/log`` (foxglove.Log); level 1..5 or its name ("warning").

        Lines keep their order in time: one stamped before the previous line (an event of a
        clock that lags another's) is stamped at the previous line's time."""
        if isinstance(level, str):
            if level.lower() not in LOG_LEVELS[1:]:
                raise ValueError(f"log level {level!r}: expected one of {LOG_LEVELS[1:]}")
            number = LOG_LEVELS.index(level.lower())
        else:
            number = int(level)
        log_time_ns = max(int(log_time_ns), self._last_line_ns)
        self._last_line_ns = log_time_ns
        stamp = Time.from_ns(log_time_ns + self.time_offset_ns)
        return self.write(LOG_TOPIC, log_time_ns, Log(stamp, number, text))

    def roll(self) -> None:
        """Close the current file and continue in the next one (e.g. at a mission start)."""
        if self._closing:
            raise RecorderError("roll: recorder is closed")
        self._queue.append((_ROLL,))
        self._wake.set()

    def close(self, timeout: float | None = None) -> None:
        """Write everything queued, finish the file (summary, metadata) and stop the thread.

        Idempotent. Raises ``RecorderError`` if the writer thread failed.
        """
        if not self._closed:
            self._closing = True
            self._wake.set()
            self._thread.join(timeout)
            self._closed = not self._thread.is_alive()
            if self._closed:
                atexit.unregister(self._at_exit)
        if self.error is not None:
            raise RecorderError(f"{self.directory}: writer failed: {self.error}") from self.error

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def queued(self) -> int:
        """Samples waiting for the writer thread."""
        return len(self._queue)

    def _wait_for_room(self) -> bool:
        if not self._block or self.error is not None:
            return False
        while len(self._queue) >= self._queue_size:
            if self.error is not None or not self._thread.is_alive():
                return False
            self._room.clear()
            self._wake.set()
            self._room.wait(0.1)
        return True

    # ------------------------------------------------------------------ writer thread

    def _run(self) -> None:
        next_flush = time.monotonic() + self._flush_period
        try:
            while True:
                if not self._queue:
                    if self._closing:
                        break
                    self._room.set()
                    self._wake.wait(min(0.02, self._flush_period))
                    self._wake.clear()
                else:
                    self._drain_batch()
                now = time.monotonic()
                if now >= next_flush:
                    self._report_drops()
                    if self._file is not None:
                        self._file.writer.flush()
                    self._republish_latched()
                    next_flush = now + self._flush_period
            self._report_drops()
            self._finish_file("close")
        except BaseException as exc:  # the producer sees it via .error and close()
            self.error = exc
            self._queue.clear()
            self._room.set()
            self._abandon_file()

    def _drain_batch(self) -> None:
        queue = self._queue
        for _ in range(_BATCH):
            if not queue:
                break
            item = queue.popleft()
            if item[0] is _ROLL:
                self._finish_file("roll")
            elif item[0] is _LATCH:
                self._latch_item(*item[1:])
            else:
                self._write_item(*item)
        self._room.set()
        time.sleep(0)  # hand the GIL to the control loop between batches

    def _latch_item(self, key: tuple[str, str | None], log_time: int,
                    obj: Message | None) -> None:
        topic = key[0]
        if obj is None:  # unlatch the topic
            for k in [k for k in self._latched if k[0] == topic]:
                del self._latched[k]
            return
        data, _ = finite_json(obj)
        self._write_item(topic, log_time, log_time, data)  # before storing: no repeat
        self._latched[(topic, str(key[1]))] = obj

    def _write_item(self, topic: str, log_time: int, publish_time: int, data: bytes) -> None:
        f = self._file
        if f is None or (self._roll_ns is not None and f.first_log_time is not None
                         and log_time - f.first_log_time >= self._roll_ns):
            if f is not None:
                self._finish_file("roll")
            f = self._open_next()
            f.first_log_time = log_time
            for (latched_topic, _), obj in self._latched.items():  # the file opens alone
                self._add(f, latched_topic, log_time, log_time,
                          finite_json(_restamp(obj, log_time))[0])
        if f.first_log_time is None:
            f.first_log_time = log_time
        self._add(f, topic, log_time, publish_time, data)

    def _add(self, f: _OpenFile, topic: str, log_time: int, publish_time: int,
             data: bytes) -> None:
        channel = f.channels.get(topic)
        if channel is None:
            cls = self._types[topic]
            schema_id = f.writer.register_schema(
                cls.schema_name, SCHEMA_ENCODING, schema_bytes(cls)
            )
            channel = f.writer.register_channel(topic, MESSAGE_ENCODING, schema_id)
            f.channels[topic] = channel
        seq = f.sequences.get(channel, 0)
        f.sequences[channel] = seq + 1
        if f.append is not None:
            f.append(channel, log_time, data, publish_time, seq)
        else:
            f.writer.add_message(channel, log_time, data, publish_time, seq)
        if self.live is not None:
            self._publish(topic, log_time, data)
        f.written += 1
        self.written += 1
        self._last_log_time = log_time

    def _publish(self, topic: str, log_time: int, data: bytes) -> None:
        try:
            self.live.publish(topic, self._types[topic], log_time, data)
        except Exception:  # a viewer's trouble never stops the recording
            self.live_errors += 1

    def _republish_latched(self) -> None:
        """Latched messages again for viewers that connected late (live only)."""
        if self.live is None or not self._latched:
            return
        t = self._last_log_time
        for (topic, _), obj in self._latched.items():
            self._publish(topic, t, finite_json(_restamp(obj, t))[0])

    def _report_drops(self) -> None:
        dropped = self.dropped
        if dropped == self._reported_dropped:
            return
        new = dropped - self._reported_dropped
        self._reported_dropped = dropped
        if LOG_TOPIC not in self._types:
            self._types[LOG_TOPIC] = Log
        t = self._last_log_time  # the newest written sample's time keeps /log in order
        text = f"recorder queue full: dropped {new} samples ({dropped} in total)"
        self._write_item(LOG_TOPIC, t, t, self._encoder.encode(Log(Time.from_ns(t), 3, text)))

    def _check_free(self, index: int) -> Path:
        path = self.directory / f"{self.prefix}_{index:04d}.mcap"
        if path.exists():
            raise FileExistsError(f"{path}: log file exists; choose another directory or prefix")
        return path

    def _open_next(self) -> _OpenFile:
        index = len(self.paths)
        path = self._check_free(index)
        stream = open(path, "wb")  # noqa: SIM115 - closed in _finish_file
        writer = Writer(stream, chunk_size=self._chunk_size, compression=CompressionType.ZSTD)
        writer.start(profile="", library=FORMAT_VERSION)
        writer.add_metadata("rovpilot.run", {
            "format": FORMAT_VERSION, "prefix": self.prefix, "part": str(index),
            **self._metadata,
        })
        self.paths.append(path)
        self._file = _OpenFile(path, stream, writer, append=_MessageAppender.for_writer(writer))
        return self._file

    def _finish_file(self, reason: str) -> None:
        f = self._file
        if f is None:
            return
        self._file = None
        f.writer.add_metadata("rovpilot.recorder", {
            "written": str(f.written), "dropped_total": str(self.dropped),
            "closed_by": reason,
        })
        f.writer.finish()
        f.stream.close()

    def _abandon_file(self) -> None:
        f, self._file = self._file, None
        if f is not None:
            with contextlib.suppress(OSError):
                f.stream.close()
