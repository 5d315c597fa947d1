"""Synthetic runs with known errors, written fast (pre-encoded JSON straight into mcap's
Writer): for tests with hand-computable metrics and for the analysis benchmark.

The reference is a back-and-forth wall pass along x at ``speed`` (m/s) over ``leg`` m at
y = 0.5 m, z = 2 m; the actual state is reference - error with error(t) = ``offset`` +
``ramp`` * (t - t_start) on x, y, z (m, m/s), and its velocity is the reference's times
``speed_scale``. Every sample is at ``rate_hz`` exactly.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import msgspec
import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from rovpilot.record import topics as tp
from rovpilot.record.messages import MissionSegments, Reference, SegmentInfo, State
from rovpilot.record.schema import MESSAGE_ENCODING, SCHEMA_ENCODING, schema_bytes

START_NS = 1_000_000_000
_BLOCK = 50_000


def wall_reference(t: np.ndarray, speed: float, leg: float) -> tuple[np.ndarray, ...]:
    """(eta, eta_dot, eta_ddot, segment) of the back-and-forth pass at times ``t`` (s)."""
    period = 2.0 * leg / speed
    phase = np.mod(t, period)
    forward = phase < period / 2
    n = t.size
    eta = np.zeros((n, 6))
    eta_dot = np.zeros((n, 6))
    eta[:, 0] = np.where(forward, speed * phase, leg - speed * (phase - period / 2))
    eta[:, 1] = 0.5
    eta[:, 2] = 2.0
    eta_dot[:, 0] = np.where(forward, speed, -speed)
    segment = (np.floor(t / (period / 2))).astype(np.int64)
    return eta, eta_dot, np.zeros((n, 6)), segment


def write_synthetic_run(
    path: str | os.PathLike[str], hours: float, rate_hz: float = 50.0, *,
    offset: Sequence[float] = (0.0, 0.0, 0.0), ramp: Sequence[float] = (0.0, 0.0, 0.0),
    speed: float = 0.15, leg: float = 10.0, speed_scale: float = 1.0,
    estimate: bool = False, segments: bool = True,
    progress: Callable[[int], None] | None = None, chunk_size: int = 4 * 1024 * 1024,
) -> int:
    """Write /reference/state and /sim/truth (and /estimate/state = truth if ``estimate``)
    for ``hours`` of vehicle time into ``path``; returns the number of samples per topic."""
    n_total = round(hours * 3600.0 * rate_hz) + 1
    dt = 1.0 / rate_hz
    enc = msgspec.json.Encoder()
    with open(Path(path), "wb") as stream:
        writer = Writer(stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        writer.start(profile="", library="rovpilot-synthetic")
        channels = {}
        topic_types = [(tp.REFERENCE, Reference), (tp.TRUTH, State)]
        if estimate:
            topic_types.append((tp.ESTIMATE, State))
        if segments:
            topic_types.append((tp.MISSION_SEGMENTS, MissionSegments))
        for topic, cls in topic_types:
            sid = writer.register_schema(cls.schema_name, SCHEMA_ENCODING, schema_bytes(cls))
            channels[topic] = writer.register_channel(topic, MESSAGE_ENCODING, sid)
        if segments:
            half = leg / speed
            n_seg = int(np.ceil(hours * 3600.0 / half)) + 1
            segs = [SegmentInfo(i, "line", speed, i * half, (i + 1) * half,
                                i * half, (i + 1) * half) for i in range(n_seg)]
            start_s = START_NS * 1e-9
            for s in segs:  # segment times on the vehicle clock
                s.start += start_s
                s.end += start_s
                s.cruise_start += start_s
                s.cruise_end += start_s
            writer.add_message(channels[tp.MISSION_SEGMENTS], START_NS,
                               enc.encode(MissionSegments(start_s, "synthetic", segs)), START_NS)
        off = np.asarray(offset, float)
        rmp = np.asarray(ramp, float)
        add = writer.add_message
        ch_ref, ch_truth = channels[tp.REFERENCE], channels[tp.TRUTH]
        ch_est = channels.get(tp.ESTIMATE)
        for b0 in range(0, n_total, _BLOCK):
            idx = np.arange(b0, min(b0 + _BLOCK, n_total))
            tr = idx * dt  # run time (s)
            eta, eta_dot, eta_ddot, seg = wall_reference(tr, speed, leg)
            err = off + rmp * tr[:, None]
            act = eta.copy()
            act[:, :3] -= err
            nu = eta_dot * speed_scale  # yaw 0: body velocity = NED velocity
            t_abs = (START_NS * 1e-9 + tr).tolist()
            log = (START_NS + np.round(tr * 1e9).astype(np.int64)).tolist()
            etal, etadl, etaddl, segl = eta.tolist(), eta_dot.tolist(), eta_ddot.tolist(), \
                seg.tolist()
            actl, nul = act.tolist(), nu.tolist()
            for i in range(idx.size):
                t, lt = t_abs[i], log[i]
                add(ch_ref, lt, enc.encode(Reference(t, etal[i], etadl[i], etaddl[i], segl[i])),
                    lt)
                data = enc.encode(State(t, actl[i], nul[i]))
                add(ch_truth, lt, data, lt)
                if ch_est is not None:
                    add(ch_est, lt, data, lt)
            if progress is not None:
                progress(int(idx.size))
        writer.finish()
    return n_total


def damage_chunk(path: Path, index: int) -> int:
    """Flip one byte in the middle of the ``index``-th chunk of the MCAP file ``path`` (so
    its CRC no longer matches); returns the chunk's start offset (bytes)."""
    with open(path, "rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[index]
    data = bytearray(path.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    return int(chunk.chunk_start_offset)
