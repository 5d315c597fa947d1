"""Reproduce the paper's tank tests (experiments S2 and S3), in process or over MAVLink.

Flies every speed-run and path mission of ``mission_files/`` with ``rovpilot sim``'s
defaults (paper-rov, MDSMAC, simulated IMU/attitude/depth/sonars/DVL, Gaussian
disturbance, 10 % model error), analyses each log and prints one table: speed error on the
cruise part against the paper's figures, cross-track and depth RMS, saturation. With
``--mavlink`` each mission is flown by ``rovpilot run`` instead: the daemon over MAVLink
against its built-in firmware_sim in lockstep (same disturbance and model error, one port
sonar and a DVL), judged against firmware_sim's truth.

    python benchmarks/tank_tests.py [--json] [--seed N] [--workers 2] [--mavlink]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: mission file -> the paper's reported speed error (%), where it gives one.
MISSIONS: dict[str, str] = {
    "speed_z_0.10.toml": "<= 5",
    "speed_z_0.15.toml": "<= 5",
    "speed_z_0.50.toml": "<= 4",
    "speed_z_1.00.toml": "39 (current limit)",
    "speed_x_0.50.toml": "<= 5.33",
    "speed_x_0.65.toml": "<= 5.33",
    "speed_x_1.00.toml": "23.33 (current limit)",
    "speed_y_0.50.toml": "<= 5.33",
    "paths_0.15.toml": "-",
    "paths_0.50.toml": "-",
}


def _over_mavlink(path: Path, seed: int) -> tuple[dict[str, Any], str | None]:
    """``rovpilot run PATH`` in lockstep: (analysis, failure or None)."""
    import subprocess

    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run([sys.executable, "-m", "rovpilot", "run", str(path), "--seed",
                               str(seed), "--json", "--no-progress", "--log", tmp],
                              capture_output=True, text=True, timeout=3600)
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    return out["analysis"], None if proc.returncode == 0 else f"{out['result']}: {out['detail']}"


def fly(name: str, seed: int, mavlink: bool = False) -> dict[str, Any]:
    """Fly one mission, analyse its log, return the row."""
    from rovpilot.analysis.run import analyze_run
    from rovpilot.mission import load_mission
    from rovpilot.sim.mission_run import FlightOptions, fly_mission

    mission = load_mission(ROOT / "mission_files" / name)
    if mavlink:
        result, failure = _over_mavlink(ROOT / "mission_files" / name, seed)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            flight = fly_mission(mission, FlightOptions(seed=seed), Path(tmp) / "log")
            result, _ = analyze_run(flight.log_paths)
        failure = None if flight.collision is None else str(flight.collision)
    speeds = [s for s in result["speed"] if s["kind"] in ("line", "depth", "arc")]
    main = max(speeds, key=lambda s: s["v_set"]) if speeds else None
    return {
        "mission": name,
        "collision": failure,
        "v_set": main["v_set"] if main else None,
        "v_mean": main["v_mean"] if main else None,
        "speed_error_pct": 100 * main["speed_error"] if main else None,
        "paper_pct": MISSIONS[name],
        "cross_track_rms": result["cross_track"]["rms"],
        "depth_rms": (result["mse"][2]) ** 0.5,
        "saturation_pct": 100 * result["saturation"]["fraction"],
        "warnings": [str(w) for w in mission.warnings],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--mavlink", action="store_true",
                        help="fly each mission with `rovpilot run` over MAVLink (lockstep)")
    args = parser.parse_args()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(fly, MISSIONS, [args.seed] * len(MISSIONS),
                             [args.mavlink] * len(MISSIONS)))
    if args.json:
        print(json.dumps({"seed": args.seed, "rows": rows}))
        return 0
    print("| mission | v_set | v_mean | speed error % | paper % | cross-track RMS m | "
          "depth RMS m | saturated % |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['mission']} | {r['v_set']:.2f} | {r['v_mean']:.3f} | "
              f"{r['speed_error_pct']:.2f} | {r['paper_pct']} | {r['cross_track_rms']:.4f} | "
              f"{r['depth_rms']:.4f} | {r['saturation_pct']:.1f} |"
              + (f" COLLISION: {r['collision']}" if r["collision"] else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
