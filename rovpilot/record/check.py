"""Verify an MCAP log: summary, statistics against counted messages, CRCs, schemas,
monotonic log time per channel; recover a truncated file and say how much survived.

The indexed check reads every chunk (decompressing it and checking its CRC) and walks each
channel's message index against the message records; ``deep=True`` additionally re-reads
the whole file with ``mcap``'s own streaming reader (CRC-validating) as a second opinion.
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import msgspec
import numpy as np

from rovpilot.record.chunks import (
    ChunkError,
    ChunkRef,
    message_index,
    message_spans,
    read_chunk,
    read_message_indexes,
)
from rovpilot.record.schema import MESSAGE_ENCODING, SCHEMA_ENCODING

MAGIC = b"\x89MCAP0\r\n"
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4


@dataclass
class Finding:
    """One result line: level is "error", "warning" or "info"."""

    level: str
    text: str


@dataclass
class CheckReport:
    """Everything found about one file."""

    path: Path
    findings: list[Finding] = field(default_factory=list)
    messages: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    has_summary: bool = False

    @property
    def ok(self) -> bool:
        return not any(f.level == "error" for f in self.findings)

    def add(self, level: str, text: str) -> None:
        self.findings.append(Finding(level, text))

    def to_dict(self) -> dict[str, Any]:
        return {
            "path": str(self.path), "ok": self.ok, "has_summary": self.has_summary,
            "messages": self.messages, "per_topic": self.per_topic,
            "findings": [{"level": f.level, "text": f.text} for f in self.findings],
        }


def check_file(path: str | os.PathLike[str], deep: bool = False) -> CheckReport:
    """Check one file; never raises for a bad file (the report says what is wrong)."""
    from rovpilot.record.reader import _summary

    report = CheckReport(Path(path))
    try:
        with open(path, "rb") as stream:
            head = stream.read(8)
            if head != MAGIC:
                report.add("error", "empty file" if not head else "not an MCAP file (bad magic)")
                return report
            summary = _summary(Path(path))
            if summary is None:
                report.add("error", "no summary section: the file was cut short (crash) or "
                           "not closed, or its footer or summary is damaged")
                _guarded(report, "recovery scan", _recover, stream, report)
                return report
            report.has_summary = True
            _guarded(report, "summary CRC", _check_summary_crc, stream, report)
            _guarded(report, "index walk", _check_indexed, stream, summary, report)
            _guarded(report, "metadata", _check_metadata, path, report)
    except OSError as exc:
        report.add("error", f"cannot read: {exc.strerror or exc}")
        return report
    if deep:
        _guarded(report, "streaming re-read", _check_streaming, Path(path), report)
    return report


def _guarded(report: CheckReport, stage: str, check: Any, *args: Any) -> None:
    """Run one stage; damage it trips on becomes an error finding, never a traceback."""
    try:
        check(*args)
    except Exception as exc:
        text = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        report.add("error", f"{stage} failed on damaged data: {text[:300]}")


def _check_summary_crc(stream: IO[bytes], report: CheckReport) -> None:
    size = stream.seek(0, os.SEEK_END)
    stream.seek(size - 8 - _FOOTER_SIZE)
    footer = stream.read(_FOOTER_SIZE)
    if stream.read(8) != MAGIC:
        report.add("error", "bad magic at the end of the file")
        return
    _op, _len, summary_start, _offsets, crc = struct.unpack("<BQQQI", footer)
    if crc == 0 or summary_start == 0:
        return
    stream.seek(summary_start)
    body = stream.read(size - 8 - 4 - summary_start)
    if zlib.crc32(body) != crc:
        report.add("error", "summary CRC mismatch")


def _chunk_refs(summary: Any) -> Iterator[ChunkRef]:
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        yield ChunkRef(ci.chunk_start_offset, ci.chunk_length, ci.message_start_time,
                       ci.message_end_time, ci.message_index_offsets, ci.message_index_length,
                       ci.compression, ci.uncompressed_size)


def _check_indexed(stream: IO[bytes], summary: Any, report: CheckReport) -> None:
    stats = summary.statistics
    if stats is None:
        report.add("error", "summary has no statistics record")
    for cid, ch in summary.channels.items():
        if ch.message_encoding != MESSAGE_ENCODING:
            report.add("warning", f"{ch.topic}: message encoding {ch.message_encoding!r}")
        schema = summary.schemas.get(ch.schema_id)
        if ch.schema_id == 0 or schema is None:
            report.add("error", f"{ch.topic} (channel {cid}): schema missing")
            continue
        if schema.encoding != SCHEMA_ENCODING:
            report.add("warning", f"{ch.topic}: schema encoding {schema.encoding!r}")
        try:
            json.loads(schema.data)
        except ValueError:
            report.add("error", f"{ch.topic}: schema {schema.name} is not valid JSON")
    counts: dict[int, int] = {}
    last_time: dict[int, int] = {}
    decoded_first: set[int] = set()
    bad_order: set[int] = set()
    t_min, t_max = None, None
    for ref in _chunk_refs(summary):
        try:
            records = read_chunk(stream, ref, validate_crc=True)
            indexes = read_message_indexes(stream, ref)
            for cid in ref.message_index_offsets:
                index = message_index(indexes, ref, cid)
                spans = message_spans(records, index, cid, ref.offset)
                if not spans.log_time.size:
                    continue
                if np.any(spans.log_time != index["log_time"].astype(np.int64)):
                    report.add("error", f"chunk at byte {ref.offset}: message index times "
                               "disagree with the messages")
                lt = spans.log_time
                prev = last_time.get(cid)
                if (np.any(np.diff(lt) < 0) or (prev is not None and lt[0] < prev)) \
                        and cid not in bad_order:
                    bad_order.add(cid)
                last_time[cid] = int(lt[-1])
                counts[cid] = counts.get(cid, 0) + int(lt.size)
                lo, hi = int(lt.min()), int(lt.max())
                if lo < ref.start_time or hi > ref.end_time:
                    report.add("error", f"chunk at byte {ref.offset}: messages outside the "
                               "chunk's time range")
                t_min = lo if t_min is None else min(t_min, lo)
                t_max = hi if t_max is None else max(t_max, hi)
                if cid not in decoded_first:
                    decoded_first.add(cid)
                    s, n = int(spans.data_start[0]), int(spans.data_length[0])
                    try:
                        msgspec.json.decode(records[s:s + n])
                    except msgspec.DecodeError as exc:
                        topic = summary.channels[cid].topic if cid in summary.channels else cid
                        report.add("error", f"{topic}: first message is not valid JSON: {exc}")
        except ChunkError as exc:
            report.add("error", str(exc))
        except Exception as exc:  # damage outside what read_chunk checks
            report.add("error", f"chunk at byte {ref.offset}: unreadable ({type(exc).__name__}:"
                       f" {str(exc)[:200]})")
    for cid in sorted(bad_order):
        topic = summary.channels[cid].topic if cid in summary.channels else f"channel {cid}"
        report.add("error", f"{topic}: log time goes backwards")
    report.messages = sum(counts.values())
    report.per_topic = {}
    for cid, n in counts.items():
        ch = summary.channels.get(cid)
        if ch is None:
            report.add("error", f"messages on channel {cid}, which the summary does not list")
            continue
        report.per_topic[ch.topic] = report.per_topic.get(ch.topic, 0) + n
    if stats is None:
        return
    if stats.message_count != report.messages:
        report.add("error", f"statistics say {stats.message_count} messages, counted "
                   f"{report.messages}")
    for cid, n in stats.channel_message_counts.items():
        if counts.get(cid, 0) != n:
            topic = summary.channels[cid].topic if cid in summary.channels else f"channel {cid}"
            report.add("error", f"{topic}: statistics say {n} messages, counted "
                       f"{counts.get(cid, 0)}")
    if stats.chunk_count != len(summary.chunk_indexes):
        report.add("error", f"statistics say {stats.chunk_count} chunks, index lists "
                   f"{len(summary.chunk_indexes)}")
    if t_min is not None and (stats.message_start_time != t_min or stats.message_end_time != t_max):
        report.add("error", "statistics time range differs from the messages'")
    report.add("info", f"{report.messages} messages on {len(report.per_topic)} topics in "
               f"{len(summary.chunk_indexes)} chunks")


def _check_metadata(path: str | os.PathLike[str], report: CheckReport) -> None:
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        for meta in make_reader(stream).iter_metadata():
            if meta.name == "rovpilot.recorder":
                text = meta.metadata.get("dropped_total", "0") or "0"
                if not text.isdigit():
                    report.add("error", f"recorder metadata: dropped_total is {text[:40]!r}, "
                               "not a count")
                    continue
                dropped = int(text)
                if dropped:
                    report.add("warning", f"the recorder dropped {dropped} samples "
                               "(queue full)")


def _scan(stream: IO[bytes], report: CheckReport, validate: bool) -> tuple[int, str | None]:
    """Stream every message with mcap's NonSeekingReader; (messages, error at the cut)."""
    from mcap.reader import NonSeekingReader

    stream.seek(0)
    counts: dict[str, int] = {}
    last: dict[str, int] = {}
    backwards: set[str] = set()
    error = None
    try:
        for _schema, channel, msg in NonSeekingReader(stream, validate_crcs=validate) \
                .iter_messages(log_time_order=False):
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            if msg.log_time < last.get(topic, msg.log_time):
                backwards.add(topic)
            last[topic] = msg.log_time
    except Exception as exc:
        error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    for topic in sorted(backwards):
        report.add("error", f"{topic}: log time goes backwards")
    report.per_topic = counts
    return sum(counts.values()), error


def _recover(stream: IO[bytes], report: CheckReport) -> None:
    n, error = _scan(stream, report, validate=True)
    report.messages = n
    size = stream.seek(0, os.SEEK_END)
    where = f"stopped at: {error}" if error else "no footer"
    topics = ", ".join(f"{t} {c}" for t, c in sorted(report.per_topic.items()))
    report.add("warning", f"recovered {n} messages from {size} bytes ({where}); {topics}")


def _check_streaming(path: Path, report: CheckReport) -> None:
    per_topic = dict(report.per_topic)
    with open(path, "rb") as stream:
        n, error = _scan(stream, report, validate=True)
    if error:
        report.add("error", f"mcap streaming reader failed: {error}")
    elif n != report.messages or report.per_topic != per_topic:
        report.add("error", f"mcap streaming reader counted {n} messages, index check "
                   f"{report.messages}")
    report.per_topic = per_topic
