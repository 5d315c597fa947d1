"""A mission drawn for people: its path in the tank, seen from above and from the side."""

from __future__ import annotations

from pathlib import Path

from rovpilot.mission.model import Mission


def plot_mission(mission: Mission, output: Path, points: int) -> Path:
    """Draw ``mission``'s reference path (``points`` samples over its duration) in its tank,
    top view (y east, x north) and side view (x north, z depth down), to ``output`` (PNG,
    PDF or SVG by its suffix). Returns ``output``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.patches import Rectangle

    from rovpilot.analysis.table import hms
    from rovpilot.typedefs import Reference

    trajectory = mission.trajectory
    times = np.linspace(0.0, trajectory.duration, max(2, points))
    path = np.empty((len(times), 3))
    reference = Reference()
    for i, t in enumerate(times):
        path[i] = trajectory.sample(float(t), reference).eta[:3]
    tank = mission.tank
    fig, (top, side) = plt.subplots(1, 2, figsize=(12, 5.5))
    top.add_patch(Rectangle((0, 0), tank.width, tank.length, fill=False, lw=1.5))
    top.plot(path[:, 1], path[:, 0], lw=0.8)
    # the start is a wide ring drawn over the end's small square: both stay visible when
    # the path closes on itself
    top.plot(path[-1, 1], path[-1, 0], "s", color="tab:red", ms=5, label="end", zorder=3)
    top.plot(path[0, 1], path[0, 0], "o", mfc="none", mec="tab:green", mew=2, ms=12,
             label="start", zorder=4)
    top.set(xlabel="y east (m)", ylabel="x north (m)", title="top view", aspect="equal",
            xlim=(-0.5, tank.width + 0.5), ylim=(-0.5, tank.length + 0.5))
    top.legend(loc="best")
    side.add_patch(Rectangle((0, 0), tank.length, tank.depth, fill=False, lw=1.5))
    side.plot(path[:, 0], path[:, 2], lw=0.8)
    side.plot(path[-1, 0], path[-1, 2], "s", color="tab:red", ms=5, zorder=3)
    side.plot(path[0, 0], path[0, 2], "o", mfc="none", mec="tab:green", mew=2, ms=12,
              zorder=4)
    side.set(xlabel="x north (m)", ylabel="z depth (m)", title="side view",
             xlim=(-0.5, tank.length + 0.5), ylim=(tank.depth + 0.5, -0.5))
    if tank.length / tank.depth < 12:
        side.set_aspect("equal")
    fig.suptitle(f"{mission.name} ({tank.name} {tank.length:g} x {tank.width:g} x "
                 f"{tank.depth:g} m, {hms(trajectory.duration)})")
    fig.tight_layout()
    fig.savefig(output, dpi=110)
    plt.close(fig)
    return output
