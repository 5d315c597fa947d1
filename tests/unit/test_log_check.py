"""``rovpilot log check``: good files pass; truncated, corrupted and disordered files fail
with the reason named."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from rovpilot.cli import main
from rovpilot.record import Recorder
from rovpilot.record import messages as m
from rovpilot.record import topics as tp
from rovpilot.record.check import check_file
from rovpilot.record.schema import schema_bytes

MS = 1_000_000


@pytest.fixture
def good(tmp_path: Path) -> Path:
    rec = Recorder(tmp_path / "good", chunk_size=8192)
    for i in range(2000):
        rec.write(tp.TRUTH, i * 20 * MS, m.State(i * 0.02, [i * 1e-3] * 6, [0.5] * 6))
        if i % 10 == 0:
            rec.write(tp.TIMING, i * 20 * MS, m.LoopTiming(i * 0.02, 0.02, 0.0, 0.0, 0.0))
    rec.close()
    return rec.paths[0]


def test_good_file_passes(good: Path) -> None:
    report = check_file(good, deep=True)
    assert report.ok, report.findings
    assert report.has_summary and report.messages == 2200
    assert report.per_topic == {tp.TRUTH: 2000, tp.TIMING: 200}


def test_truncated_file_fails_and_reports_recovery(good: Path, tmp_path: Path) -> None:
    data = good.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    report = check_file(cut)
    assert not report.ok
    texts = " | ".join(f.text for f in report.findings)
    assert "no summary" in texts and "recovered" in texts
    assert 0 < report.messages < 2200


def test_flipped_bytes_inside_a_chunk_are_reported(good: Path, tmp_path: Path) -> None:
    with open(good, "rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[3]
    data = bytearray(good.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    for k in range(4):
        data[middle + k] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    report = check_file(bad)
    assert not report.ok
    errors = [f.text for f in report.findings if f.level == "error"]
    assert any(f"chunk at byte {chunk.chunk_start_offset}" in e for e in errors), errors
    assert any("CRC" in e or "decompression" in e for e in errors), errors


def test_backwards_time_and_missing_schema_are_errors(tmp_path: Path) -> None:
    path = tmp_path / "odd.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("rovpilot.Event", "jsonschema", schema_bytes(m.Event))
        ch = w.register_channel(tp.EVENTS, "json", sid)
        nos = w.register_channel("/raw", "json", 0)
        for t in (3, 5, 4):
            w.add_message(ch, t, b'{"t":0,"kind":"x","detail":""}', t)
        w.add_message(nos, 1, b"{}", 1)
        w.finish()
    report = check_file(path)
    errors = [f.text for f in report.findings if f.level == "error"]
    assert any("/events: log time goes backwards" in e for e in errors), errors
    assert any("/raw" in e and "schema missing" in e for e in errors), errors


def test_not_mcap(tmp_path: Path) -> None:
    path = tmp_path / "notes.mcap"
    path.write_text("hello")
    report = check_file(path)
    assert not report.ok and "not an MCAP file" in report.findings[0].text


def test_cli_exit_codes(good: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", "check", str(good)]) == 0
    assert "OK" in capsys.readouterr().out
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good.read_bytes()[:5000])
    assert main(["log", "check", "--json", str(good), str(cut)]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is False and [f["ok"] for f in out["files"]] == [True, False]
    assert main(["log", "check", str(tmp_path / "missing.mcap")]) == 2


def test_console_entry_point(good: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "rovpilot", "log", "check", str(good)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr


def test_info_lists_topics(good: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", "info", str(good)]) == 0
    out = capsys.readouterr().out
    assert "/sim/truth" in out and "rovpilot.State" in out and "2000" in out
    assert "metadata rovpilot.recorder" in out
