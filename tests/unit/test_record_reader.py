"""Reader properties: exact round trip of arbitrary values, field selection, ragged data,
and agreement with the plain ``mcap`` reader."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from rovpilot.record import LogReader, Recorder
from rovpilot.record import messages as m
from rovpilot.record import topics as tp

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
vec6 = st.lists(finite, min_size=6, max_size=6)
samples = st.lists(st.tuples(st.integers(0, 10**9), vec6, vec6, st.booleans()),
                   min_size=1, max_size=120)


@settings(max_examples=25, deadline=None)
@given(samples, st.sampled_from([512, 4096, 1 << 20]))
def test_values_round_trip_exactly(rows: list[tuple[int, list[float], list[float], bool]],
                                   chunk_size: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        rec = Recorder(tmp, chunk_size=chunk_size)
        t_ns = 0
        times = []
        for dt, eta, nu, valid in rows:
            t_ns += dt
            times.append(t_ns)
            rec.write(tp.ESTIMATE, t_ns, m.State(t_ns * 1e-9, eta, nu, valid=valid))
        rec.close()
        got = LogReader(tmp).read_topics([tp.ESTIMATE])[tp.ESTIMATE]
        assert got.log_time.tolist() == times
        assert got.fields["eta"].tolist() == [r[1] for r in rows]
        assert got.fields["nu"].tolist() == [r[2] for r in rows]
        assert got["valid"].tolist() == [float(r[3]) for r in rows]
        with open(rec.paths[0], "rb") as f:  # the plain mcap reader sees the same
            plain = [json.loads(msg.data)["eta"] for _, _, msg in make_reader(f).iter_messages()]
        assert plain == [r[1] for r in rows]


def test_field_selection(tmp_path: Path) -> None:
    with Recorder(tmp_path) as rec:
        for i in range(10):
            rec.write(tp.REFERENCE, i, m.Reference(i, [i] * 6, [0.0] * 6, [0.0] * 6, i))
    got = LogReader(tmp_path).read_topics([tp.REFERENCE],
                                          fields={tp.REFERENCE: ["eta", "segment"]})
    assert sorted(got[tp.REFERENCE].fields) == ["eta", "segment"]
    assert got[tp.REFERENCE].names()[:2] == ["eta.0", "eta.1"]


def test_ragged_vectors_become_nan(tmp_path: Path) -> None:
    with Recorder(tmp_path) as rec:
        rec.write(tp.CONTROL_INTERNAL, 0, m.ControllerState(0.0, s=[1.0, 2.0]))
        rec.write(tp.CONTROL_INTERNAL, 1, m.ControllerState(0.0, s=[1.0, 2.0, 3.0]))
        rec.write(tp.CONTROL_INTERNAL, 2, m.ControllerState(0.0, s=[4.0, 5.0]))
    s = LogReader(tmp_path).read_topics([tp.CONTROL_INTERNAL])[tp.CONTROL_INTERNAL]["s"]
    assert s.shape == (3, 2)
    assert s[0].tolist() == [1.0, 2.0] and np.isnan(s[1]).all() and s[2].tolist() == [4.0, 5.0]


def test_unknown_schema_decodes_as_dicts(tmp_path: Path) -> None:
    from mcap.writer import Writer

    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("acme.Thing", "jsonschema", b"{}")
        ch = w.register_channel("/thing", "json", sid)
        for i in range(5):
            w.add_message(ch, i, json.dumps({"a": i, "v": [i, 2 * i], "n": {"b": 0.5},
                                             "s": "x"}).encode(), i)
        w.finish()
    got = LogReader(path).read_topics(["/thing"])["/thing"]
    assert got["a"].tolist() == [0, 1, 2, 3, 4]
    assert got["v.1"].tolist() == [0, 2, 4, 6, 8]
    assert got["n.b"].tolist() == [0.5] * 5 and "s" not in got.fields


def test_field_appearing_later_is_nan_before(tmp_path: Path) -> None:
    with Recorder(tmp_path, chunk_size=600) as rec:
        for i in range(40):
            cov = None if i < 20 else [float(i)] * 12
            rec.write(tp.ESTIMATE, i, m.State(0.0, [0.0] * 6, [0.0] * 6, cov=cov))
    got = LogReader(tmp_path).read_topics([tp.ESTIMATE])[tp.ESTIMATE]
    cov = got.fields["cov"]
    assert cov.shape == (40, 12)
    assert np.isnan(cov[:20]).all() and cov[20:, 0].tolist() == list(map(float, range(20, 40)))
