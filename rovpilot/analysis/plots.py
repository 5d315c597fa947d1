"""PNG plots of an analysed run (matplotlib, Agg backend, no display needed)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rovpilot.analysis.run import Series

_AXES = ("x", "y", "z")


def write_plots(series: Series, result: dict[str, Any], directory: str | Path) -> list[Path]:
    """Write error.png, path.png, speed.png and (if logged) internals.png, pwm.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    tr = series.tracking
    written: list[Path] = []
    if not tr:
        return written
    t0 = result["start_s"]
    unit, scale = _time_unit(result["duration_s"])
    th = (tr["t"] - t0) / scale

    fig, axs = plt.subplots(3, 1, sharex=True, figsize=(10, 7))
    for i, ax in enumerate(axs):
        ax.plot(th, tr["e"][:, i], lw=0.6)
        ax.set_ylabel(f"e_{_AXES[i]} (m)")
        for c in result["checkpoints"]:
            tc = c["hour"] * 3600.0 / scale
            ax.axvline(tc, color="r", lw=0.6, ls="--")
            ax.plot([tc], [c["max_deviation"][i]], "rv", ms=4)
        ax.grid(True, lw=0.3)
    axs[-1].set_xlabel(f"time ({unit})")
    fig.suptitle(f"tracking error (reference - {result['actual_topic']})")
    written.append(_save(fig, out_dir / "error.png"))

    ref, act = tr["ref"], tr["act"]
    fig = plt.figure(figsize=(13, 4.5))
    views = ((0, 1, "top: y east (m)", "x north (m)"), (0, 2, "side: x north (m)", "z down (m)"))
    for k, (a, b, xl, yl) in enumerate(views):
        ax = fig.add_subplot(1, 3, k + 1)
        if k == 0:
            ax.plot(ref[:, 1], ref[:, 0], lw=0.8, label="reference")
            ax.plot(act[:, 1], act[:, 0], lw=0.6, label="actual")
        else:
            ax.plot(ref[:, a], ref[:, b], lw=0.8)
            ax.plot(act[:, a], act[:, b], lw=0.6)
            ax.invert_yaxis()
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(True, lw=0.3)
        if k == 0:
            ax.legend(fontsize=7)
    ax3 = fig.add_subplot(1, 3, 3, projection="3d")
    ax3.plot(ref[:, 1], ref[:, 0], -ref[:, 2], lw=0.8)
    ax3.plot(act[:, 1], act[:, 0], -act[:, 2], lw=0.6)
    ax3.set_xlabel("east")
    ax3.set_ylabel("north")
    ax3.set_zlabel("up (-z)")
    written.append(_save(fig, out_dir / "path.png"))

    if "act_speed" in tr:
        fig, ax = plt.subplots(figsize=(10, 4))
        ax.plot(th, tr["ref_speed"], lw=0.8, label="reference speed")
        ax.plot(th, tr["act_speed"], lw=0.5, label="actual speed")
        for s in result["speed"]:
            ax.axhline(s["v_set"], color="k", lw=0.3, ls=":")
        ax.set_xlabel(f"time ({unit})")
        ax.set_ylabel("speed (m/s)")
        ax.legend(fontsize=7)
        ax.grid(True, lw=0.3)
        written.append(_save(fig, out_dir / "speed.png"))

    internal = {k: v for k, v in series.internal.items() if k != "t"}
    if internal and "t" in series.internal:
        ti = (series.internal["t"] - t0) / scale
        fig, axs = plt.subplots(len(internal), 1, sharex=True,
                                figsize=(10, 2 + 1.6 * len(internal)), squeeze=False)
        for ax, (name, v) in zip(axs[:, 0], internal.items(), strict=True):
            ax.plot(ti, v.reshape(v.shape[0], -1), lw=0.5)
            ax.set_ylabel(name)
            ax.grid(True, lw=0.3)
        axs[-1, 0].set_xlabel(f"time ({unit})")
        fig.suptitle("controller internals")
        written.append(_save(fig, out_dir / "internals.png"))

    if "pwm" in series.thrusters:
        tp = (series.thrusters["t"] - t0) / scale
        fig, ax = plt.subplots(figsize=(10, 4))
        ax.plot(tp, np.asarray(series.thrusters["pwm"]), lw=0.4)
        ax.set_xlabel(f"time ({unit})")
        ax.set_ylabel("PWM (us)")
        ax.grid(True, lw=0.3)
        written.append(_save(fig, out_dir / "pwm.png"))
    return written


def _time_unit(duration_s: float) -> tuple[str, float]:
    """Axis unit for a run of ``duration_s``: seconds, minutes or hours."""
    if duration_s < 600.0:
        return "s", 1.0
    if duration_s < 7200.0:
        return "min", 60.0
    return "h", 3600.0


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
