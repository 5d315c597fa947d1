"""Analyse one recorded run (one or more rolled MCAP files) in a single streaming pass.

actual = /sim/truth when the log has it, else /estimate/state (the result says which).
Checkpoints default to hours 1, 3, 6, 12, 18, 24 for a run of 24 h or more, else the same
fractions of the run's length.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rovpilot.analysis.align import Aligner, Matched
from rovpilot.analysis.chatter import ThrusterActivity
from rovpilot.analysis.clearance import clearance_for
from rovpilot.analysis.metrics import (
    CheckpointMax,
    Decimator,
    ErrorStats,
    ExtremesAccumulator,
    FlagFraction,
    SpeedAccumulator,
    TimingAccumulator,
    TrackAccumulator,
    body_to_ned,
    pose_error,
)
from rovpilot.record import topics as tp
from rovpilot.record.messages import Event, Mission, MissionSegments
from rovpilot.record.reader import LogReader
from rovpilot.typedefs import FloatArray

DEFAULT_CHECKPOINT_HOURS: tuple[float, ...] = (1.0, 3.0, 6.0, 12.0, 18.0, 24.0)
PLOT_POINTS = 20000
PLOTTED_INTERNALS = ("s", "lambda_d", "K1", "K2", "h", "tau_d_hat")


class AnalysisError(ValueError):
    """The log lacks what the analysis needs (names the file and the topic)."""


class NothingTrackedError(AnalysisError):
    """The log has messages but no reference aligned with the vehicle's pose: the flight
    ended before its mission began (a failsafe or stop during start-up)."""


@dataclass
class Series:
    """Decimated time series kept for plots."""

    tracking: dict[str, FloatArray] = field(default_factory=dict)
    internal: dict[str, FloatArray] = field(default_factory=dict)
    thrusters: dict[str, FloatArray] = field(default_factory=dict)
    checkpoint_times: list[float] = field(default_factory=list)
    segments: list[Any] = field(default_factory=list)


def checkpoint_offsets(span_s: float, hours: Sequence[float] | None) -> list[float]:
    """Checkpoint offsets (s from the run start): ``hours`` as given, or the defaults
    (scaled to the same fractions of ``span_s`` when the run is shorter than 24 h)."""
    if hours is not None:
        return [h * 3600.0 for h in hours]
    full = DEFAULT_CHECKPOINT_HOURS[-1] * 3600.0
    scale = 1.0 if span_s >= full * (1 - 1e-6) else span_s / full
    return [h * 3600.0 * scale for h in DEFAULT_CHECKPOINT_HOURS]


def analyze_run(
    paths: Iterable[str | os.PathLike[str]], checkpoint_hours: Sequence[float] | None = None,
    progress: bool = False, keep_series: bool = False, workers: int = 1,
) -> tuple[dict[str, Any], Series]:
    """All metrics of the run in ``paths``; returns (JSON-ready result, plot series).
    ``workers``: processes decoding a long log's chunks (``LogReader``'s; the same result
    with any number)."""
    reader = LogReader(paths, workers=workers)
    counts = reader.message_counts()
    wanted = [tp.REFERENCE, tp.TRUTH, tp.ESTIMATE, tp.CONTROL_INTERNAL, tp.THRUSTER_COMMAND,
              tp.TIMING]
    available = reader.present(wanted)
    names = ", ".join(str(p) for p in reader.paths)
    actual = tp.TRUTH if tp.TRUTH in available else tp.ESTIMATE
    span = reader.time_span()
    if span is None:
        raise AnalysisError(f"{names}: no messages")
    if tp.REFERENCE not in available:
        raise NothingTrackedError(f"{names}: no {tp.REFERENCE} topic to compare against")
    start_s, end_s = span[0] * 1e-9, span[1] * 1e-9

    segments = _segments(reader)
    events = _events(reader)
    missions = reader.read_messages(tp.MISSION, Mission)
    clearance = clearance_for(missions[-1][1].text if missions else None)
    offsets = checkpoint_offsets(end_s - start_s, checkpoint_hours)

    est_vs_truth = actual == tp.TRUTH and tp.ESTIMATE in available
    wanted = [t for t in wanted if t in available]
    ref_fields = ["eta", "eta_dot", "segment"] + ([] if segments else ["eta_ddot"])
    fields = {
        tp.REFERENCE: ref_fields,  # eta_ddot only finds cruise without /mission/segments
        tp.TRUTH: ["eta", "nu"], tp.ESTIMATE: ["eta", "nu"],
        tp.THRUSTER_COMMAND: ["saturated", "pwm"],
        tp.TIMING: list(TimingAccumulator.FIELDS),
    }

    tracking = Aligner(tp.REFERENCE, actual)
    estimate = Aligner(tp.TRUTH, tp.ESTIMATE) if est_vs_truth else None
    errors = ErrorStats(6)
    est_errors = ErrorStats(6)
    checkpoints = CheckpointMax(start_s, offsets)
    track = TrackAccumulator()
    mission_track = TrackAccumulator()  # the mission's own segments: no go-to-start
    speed = SpeedAccumulator(segments.segments if segments else None)
    sat_internal = FlagFraction(tp.CONTROL_INTERNAL, "saturated")
    sat_thrusters = FlagFraction(tp.THRUSTER_COMMAND, "saturated")
    timing = TimingAccumulator(tp.TIMING)
    internals = ExtremesAccumulator(tp.CONTROL_INTERNAL, skip=("t", "saturated"))
    activity = ThrusterActivity(tp.THRUSTER_COMMAND, start_s, end_s)
    n_act = counts.get(actual, 0)
    series = Series(checkpoint_times=[start_s + o for o in offsets],
                    segments=list(segments.segments) if segments else [])
    dec_track = Decimator(max(n_act // PLOT_POINTS, 1))
    dec_internal = Decimator(max(counts.get(tp.CONTROL_INTERNAL, 0) // PLOT_POINTS, 1))
    dec_thr = Decimator(max(counts.get(tp.THRUSTER_COMMAND, 0) // PLOT_POINTS, 1))

    def on_tracking(m: Matched) -> None:
        ref_eta, act_eta = m.leader["eta"], m.follower["eta"]
        e = pose_error(ref_eta, act_eta)
        errors.add(e)
        checkpoints.add(m.t, e[:, :3])
        if clearance is not None:
            clearance.add(m.t, ref_eta, act_eta)
        ref_vel = m.leader.get("eta_dot", np.zeros_like(ref_eta))[:, :3]
        track.add(e[:, :3], ref_vel)
        seg_field = m.leader.get("segment")
        if seg_field is None:  # a log without segment numbers: every sample is the mission
            mission_track.add(e[:, :3], ref_vel)
        else:
            own = seg_field >= 0.0  # the go-to-start transit's reference is segment -1
            mission_track.add(e[own, :3], ref_vel[own])
        nu = m.follower.get("nu")
        v_ned = body_to_ned(act_eta, nu[:, :3]) if nu is not None else None
        seg = seg_field if seg_field is not None else np.full(m.t.size, -1.0)
        if v_ned is not None:
            acc = m.leader.get("eta_ddot", np.zeros_like(ref_eta))[:, :3]
            speed.add(m.t, seg, ref_vel, acc, v_ned)
        if keep_series:
            cols = {"t": m.t, "ref": ref_eta, "act": act_eta, "e": e, "segment": seg,
                    "ref_speed": np.linalg.norm(ref_vel, axis=1), "ref_vel": ref_vel}
            if v_ned is not None:
                cols["act_speed"] = np.linalg.norm(v_ned, axis=1)
            dec_track.add(**cols)

    bar = _progress_bar(sum(counts.get(t, 0) for t in wanted), progress)
    try:
        for batch in reader.iter_batches(wanted, fields, progress=bar.update if bar else None):
            for m in tracking.push(batch):
                on_tracking(m)
            if estimate is not None:
                for m in estimate.push(batch):
                    est_errors.add(pose_error(m.leader["eta"], m.follower["eta"]))
            sat_internal.add(batch)
            sat_thrusters.add(batch)
            timing.add(batch)
            internals.add(batch)
            activity.add(batch)
            if keep_series and batch.topic == tp.CONTROL_INTERNAL and len(batch):
                dec_internal.add(t=batch.t, **{k: v for k, v in batch.fields.items()
                                             if k in PLOTTED_INTERNALS})
            if keep_series and batch.topic == tp.THRUSTER_COMMAND and "pwm" in batch.fields:
                dec_thr.add(t=batch.t, pwm=batch.fields["pwm"])
    finally:
        if bar is not None:
            bar.close()
    tracking.finish()
    if errors.n == 0:
        raise NothingTrackedError(f"{names}: no {actual} samples aligned with {tp.REFERENCE}")

    result: dict[str, Any] = {
        "tracked": True,
        "files": [str(p) for p in reader.paths],
        "recovered": [
            {"path": str(r.path), "messages": r.messages, "stopped": r.error}
            for r in reader.reports if r.recovered
        ],
        "actual_topic": actual,
        "start_s": start_s,
        "duration_s": end_s - start_s,
        "samples": errors.n,
        "checkpoints": checkpoints.result(end_s),
        "mse": errors.mse()[:3],
        "mae": errors.mae()[:3],
        "max_deviation": errors.max()[:3],
        "mse_angles": errors.mse()[3:],
        "mae_angles": errors.mae()[3:],
        "max_angle_error_deg": float(np.degrees(max(errors.max()[3:]))),
        **track.result(),
        "mission_track": mission_track.result(),
        "clearance": clearance.result() if clearance is not None else None,
        "speed": speed.by_setpoint(),
        "speed_segments": speed.result(),
        "saturation": sat_internal.result() or sat_thrusters.result(),
        "events": events,
        "timing": timing.result(),
        "controller_internals": internals.result(),
        "thrusters": activity.result(),
        "estimate_error": None,
    }
    if result["saturation"] is not None:
        result["saturation"]["seconds"] = result["saturation"]["fraction"] * (end_s - start_s)
    if est_errors.n:
        result["estimate_error"] = {
            "mse": est_errors.mse(), "mae": est_errors.mae(), "max": est_errors.max(),
            "samples": est_errors.n,
        }
    if keep_series:
        series.tracking = dec_track.arrays()
        series.internal = dec_internal.arrays()
        series.thrusters = dec_thr.arrays()
    return result, series


def analyze_flight(paths: Iterable[str | os.PathLike[str]]) -> dict[str, Any]:
    """``analyze_run`` of a flown log; for a flight that ended before its mission began
    (``NothingTrackedError``) what the log does have: its files, the vehicle time it
    spans and the events (how the flight ended), with ``tracked`` False and the reason."""
    paths = list(paths)
    try:
        return analyze_run(paths)[0]
    except NothingTrackedError as exc:
        reason = str(exc)
    reader = LogReader(paths)
    span = reader.time_span()
    start_s, end_s = (span[0] * 1e-9, span[1] * 1e-9) if span is not None else (0.0, 0.0)
    return {
        "tracked": False,
        "reason": reason,
        "files": [str(p) for p in reader.paths],
        "recovered": [{"path": str(r.path), "messages": r.messages, "stopped": r.error}
                      for r in reader.reports if r.recovered],
        "start_s": start_s,
        "duration_s": end_s - start_s,
        "events": _events(reader),
    }


def _segments(reader: LogReader) -> MissionSegments | None:
    found = reader.read_messages(tp.MISSION_SEGMENTS, MissionSegments)
    if not found:
        return None
    merged = found[-1][1]
    if len(found) > 1:  # several missions in one run: keep every segment list
        merged = MissionSegments(found[0][1].t, found[-1][1].mission,
                                 [s for _, m in found for s in m.segments])
    return merged


def _events(reader: LogReader) -> dict[str, Any]:
    found = reader.read_messages(tp.EVENTS, Event)
    counts: dict[str, int] = {}
    listed: dict[str, list[dict[str, Any]]] = {"failsafe": [], "collision": [], "stop": []}
    time_scale: dict[str, Any] | None = None  # the daemon's plan time vs vehicle time
    for _, ev in found:
        counts[ev.kind] = counts.get(ev.kind, 0) + 1
        if ev.kind in listed:
            listed[ev.kind].append({"t": ev.t, "detail": ev.detail})
        elif ev.kind == "time_scale":
            try:
                time_scale = json.loads(ev.detail)
            except ValueError:
                time_scale = None
    return {"counts": counts, **listed, "time_scale": time_scale}


class _Bar:
    def __init__(self, total: int) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=total, unit="msg", unit_scale=True, file=sys.stderr,
                         desc="analyze", mininterval=0.5)

    def update(self, n: int) -> None:
        self._bar.update(n)

    def close(self) -> None:
        self._bar.close()


def _progress_bar(total: int, enabled: bool) -> _Bar | None:
    return _Bar(total) if enabled else None
