"""Recorder: round trip, standard MCAP, rolling, drops, blocking mode, bad uses."""

from __future__ import annotations

import json
from pathlib import Path

import msgspec
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from mcap.reader import make_reader

from rovpilot.record import LogReader, Recorder, RecorderError, viz
from rovpilot.record import messages as m
from rovpilot.record import topics as tp
from rovpilot.record.schema import json_schema

MS = 1_000_000


def _record_run(directory: Path, n: int, **kwargs: object) -> Recorder:
    rec = Recorder(directory, **kwargs)  # type: ignore[arg-type]
    eta = np.zeros(6)
    for i in range(n):
        eta[0] = 0.01 * i  # the same array mutated: the recorder must snapshot it
        t_ns = i * 20 * MS
        rec.write(tp.REFERENCE, t_ns, m.Reference(t_ns * 1e-9, eta, eta, [0.0] * 6, i // 100))
        rec.write(tp.TRUTH, t_ns, m.State(t_ns * 1e-9, eta, eta), publish_time_ns=t_ns + 5)
    rec.close()
    return rec


def test_round_trip_arrays(tmp_path: Path) -> None:
    rec = _record_run(tmp_path, 1000)
    assert rec.dropped == 0 and rec.written == 2000
    data = LogReader(tmp_path).read_topics([tp.REFERENCE, tp.TRUTH])
    ref, truth = data[tp.REFERENCE], data[tp.TRUTH]
    assert len(ref) == len(truth) == 1000
    np.testing.assert_allclose(ref["eta.0"], 0.01 * np.arange(1000))
    np.testing.assert_array_equal(ref.log_time, np.arange(1000) * 20 * MS)
    np.testing.assert_array_equal(truth.publish_time, np.arange(1000) * 20 * MS + 5)
    assert ref.fields["eta"].shape == (1000, 6)
    np.testing.assert_array_equal(ref["segment"], np.arange(1000) // 100)
    assert truth["valid"].tolist() == [1.0] * 1000


def test_files_are_standard_mcap(tmp_path: Path) -> None:
    """The plain mcap reader (no decoder factory) reads every message; payloads are JSON
    objects; schemas are jsonschema named as the Struct says."""
    rec = Recorder(tmp_path)
    rec.write(tp.VEHICLE_POSE, 5 * MS, viz.vehicle_pose(5 * MS, [1, 2, 3, 0.1, 0.2, 0.3]))
    rec.write(tp.TF, 5 * MS, viz.ned_in_world(5 * MS))
    rec.log("warning", "battery low", 6 * MS)
    rec.close()
    with open(rec.paths[0], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        got = {ch.topic: (schema.name, schema.encoding, ch.message_encoding, json.loads(msg.data))
               for schema, ch, msg in reader.iter_messages()}
    assert summary is not None and summary.statistics.message_count == 3
    name, enc, menc, pose = got[tp.VEHICLE_POSE]
    assert (name, enc, menc) == ("foxglove.PoseInFrame", "jsonschema", "json")
    assert pose["frame_id"] == "ned" and pose["timestamp"] == {"sec": 0, "nsec": 5 * MS}
    q = pose["pose"]["orientation"]
    assert abs(q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2 - 1) < 1e-12
    assert got[tp.LOG][3]["level"] == 3 and got[tp.LOG][3]["message"] == "battery low"
    for schema in summary.schemas.values():
        body = json.loads(schema.data)
        assert body["title"] == schema.name and body["type"] == "object"


def test_schema_is_inlined() -> None:
    body = json_schema(m.PoseInFrame)
    assert "$ref" not in json.dumps(body)
    assert body["properties"]["pose"]["properties"]["orientation"]["required"] == [
        "x", "y", "z", "w"]


@given(st.floats(-np.pi, np.pi), st.floats(-1.5, 1.5), st.floats(-np.pi, np.pi))
def test_quaternion_matches_rotation_matrix(roll: float, pitch: float, yaw: float) -> None:
    from rovpilot.vehicle.gnc import Rzyx

    q = viz.quaternion_from_euler(roll, pitch, yaw)
    x, y, z, w = q.x, q.y, q.z, q.w
    R = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    np.testing.assert_allclose(R, Rzyx(roll, pitch, yaw), atol=1e-12)


def test_rolls_on_log_time_and_on_request(tmp_path: Path) -> None:
    rec = Recorder(tmp_path, roll_period_s=10.0)
    for i in range(250):  # 25 s at 10 Hz -> parts starting at 0, 10, 20 s
        rec.write(tp.TIMING, i * 100 * MS, m.LoopTiming(i * 0.1, 0.1, 0.0, 0.0, 0.0))
        if i == 225:
            rec.roll()  # e.g. a mission start
    rec.close()
    assert [p.name for p in rec.paths] == [f"run_{k:04d}.mcap" for k in range(4)]
    per_file = [len(LogReader(p).read_topics([tp.TIMING])[tp.TIMING]) for p in rec.paths]
    assert per_file == [100, 100, 26, 24]
    whole = LogReader(tmp_path).read_topics([tp.TIMING])[tp.TIMING]
    np.testing.assert_allclose(whole["t"], np.arange(250) * 0.1)


def test_name_stem_and_no_overwrite(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "dive.mcap")
    rec.write(tp.EVENTS, 0, m.Event(0.0, "mission_start", "x"))
    rec.close()
    assert rec.paths == [tmp_path / "dive_0000.mcap"]
    assert LogReader(tmp_path / "dive.mcap").read_messages(tp.EVENTS)[0][1].kind == "mission_start"
    with pytest.raises(FileExistsError, match=r"dive_0000\.mcap"):
        Recorder(tmp_path / "dive.mcap")


def test_full_queue_drops_and_counts(tmp_path: Path) -> None:
    rec = Recorder(tmp_path, queue_size=1)
    n = 5000
    accepted = sum(rec.write(tp.TIMING, i * MS, m.LoopTiming(i * 1e-3, 1e-3, 0, 0, 0))
                   for i in range(n))
    rec.close()
    assert rec.dropped > 0 and accepted + rec.dropped == n
    reader = LogReader(tmp_path)
    assert len(reader.read_topics([tp.TIMING])[tp.TIMING]) == accepted
    logs = [msg.message for _, msg in reader.read_messages(tp.LOG)]
    assert any("dropped" in text for text in logs)
    assert sum(int(t.split("dropped ")[1].split()[0]) for t in logs) == rec.dropped
    with open(rec.paths[-1], "rb") as f:
        meta = {md.name: md.metadata for md in make_reader(f).iter_metadata()}
    assert meta["rovpilot.recorder"]["dropped_total"] == str(rec.dropped)


def test_block_mode_loses_nothing(tmp_path: Path) -> None:
    rec = Recorder(tmp_path, queue_size=4, overflow="block")
    for i in range(3000):
        assert rec.write(tp.TIMING, i * MS, m.LoopTiming(i * 1e-3, 1e-3, 0, 0, 0))
    rec.close()
    assert rec.dropped == 0
    assert len(LogReader(tmp_path).read_topics([tp.TIMING])[tp.TIMING]) == 3000


def test_pre_encoded_bytes(tmp_path: Path) -> None:
    rec = Recorder(tmp_path)
    rec.register(tp.TIMING, m.LoopTiming)
    rec.write(tp.TIMING, 7, msgspec.json.encode(m.LoopTiming(1.0, 0.02, 0.001, 0.002, 0.003)))
    rec.close()
    got = LogReader(tmp_path).read_topics([tp.TIMING])[tp.TIMING]
    assert got["compute"].tolist() == [0.003] and got.log_time.tolist() == [7]


def test_bad_uses_are_named(tmp_path: Path) -> None:
    rec = Recorder(tmp_path)
    with pytest.raises(RecorderError, match="register"):
        rec.write("/raw", 0, b"{}")
    rec.write(tp.TRUTH, 0, m.State(0.0, [0.0] * 6, [0.0] * 6))
    with pytest.raises(RecorderError, match=r"rovpilot\.State"):
        rec.write(tp.TRUTH, 1, m.Reference(0.0, [0.0] * 6, [0.0] * 6, [0.0] * 6))
    rec.close()
    rec.close()  # idempotent
    with pytest.raises(RecorderError, match="closed"):
        rec.write(tp.TRUTH, 2, m.State(0.0, [0.0] * 6, [0.0] * 6))
    with pytest.raises(ValueError, match="log level 'loud'"):
        Recorder(tmp_path / "third").log("loud", "x", 0)
    with pytest.raises(ValueError, match="overflow"):
        Recorder(tmp_path / "other", overflow="wait")  # type: ignore[arg-type]


def test_context_manager_and_controller_state(tmp_path: Path) -> None:
    with Recorder(tmp_path) as rec:
        cs = m.ControllerState.from_internal(
            0.5, "mdsmac", {"s": [0.1] * 6, "K1": 2.0, "gamma": 0.3}, saturated=[False, True])
        rec.write(tp.CONTROL_INTERNAL, 500 * MS, cs)
    got = LogReader(tmp_path).read_topics([tp.CONTROL_INTERNAL])[tp.CONTROL_INTERNAL]
    assert got["K1.0"].tolist() == [2.0]
    assert got["extra.gamma"].tolist() == [0.3]
    assert got["saturated"].tolist() == [[0.0, 1.0]]


def test_foxglove_layout_refers_to_contract_topics_and_fields() -> None:
    import re

    layout = json.loads((Path(__file__).resolve().parents[2] / "docs" /
                         "foxglove-layout.json").read_text())
    types = dict(tp.TOPIC_TYPES)
    paths = [p["value"] for cfg in layout["configById"].values() for p in cfg.get("paths", [])]
    assert any(p.startswith(tp.ERROR) for p in paths) and any("pwm" in p for p in paths)
    for value in paths:
        match = re.fullmatch(r"(/[\w/]+)\.(\w+)(\[\d+\])?", value)
        assert match, value
        topic, name = match.group(1), match.group(2)
        assert topic in types, value
        assert name in types[topic].__struct_fields__, value
    three_d = next(c for k, c in layout["configById"].items() if k.startswith("3D!"))
    assert set(three_d["topics"]) <= set(types)


def test_forgotten_close_still_finishes_the_file(tmp_path: Path) -> None:
    import subprocess
    import sys

    code = ("import sys\nfrom rovpilot.record import Recorder, messages as m\n"
            "rec = Recorder(sys.argv[1])\n"
            "for i in range(100):\n"
            "    rec.write('/timing', i, m.LoopTiming(i * 1e-9, 0.02, 0, 0, 0))\n")
    subprocess.run([sys.executable, "-c", code, str(tmp_path)], check=True, timeout=60)
    reader = LogReader(tmp_path)
    assert len(reader.read_topics([tp.TIMING])[tp.TIMING]) == 100
    assert not reader.reports[0].recovered


def test_message_appender_writes_the_library_s_bytes() -> None:
    """The recorder's fast ``add_message`` gives the same file, byte for byte, as the mcap
    library's own: records, chunk boundaries, message indexes and summary statistics."""
    import io

    from mcap.writer import CompressionType, Writer

    from rovpilot.record.recorder import _MessageAppender

    files = []
    for fast in (False, True):
        stream = io.BytesIO()
        writer = Writer(stream, chunk_size=4096, compression=CompressionType.ZSTD)
        writer.start(profile="", library="test")
        schema = writer.register_schema("s", "jsonschema", b"{}")
        channels = [writer.register_channel(f"/c{i}", "json", schema) for i in range(3)]
        append = _MessageAppender.for_writer(writer) if fast else writer.add_message
        assert append is not None
        for k in range(2000):  # several chunks; log times out of order within a chunk
            t = 1_000_000 * k + (7919 * k) % 1_000_003
            append(channels[k % 3], t, json.dumps({"k": k}).encode() * (k % 5 + 1),
                   t + 17, k // 3)
        writer.finish()
        files.append(stream.getvalue())
    assert files[0] == files[1]
    summary = make_reader(io.BytesIO(files[1])).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == 2000
    assert len(summary.chunk_indexes) > 3
