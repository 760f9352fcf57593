"""Pictures of an in-process run: path against waypoints, offset, motor thrusts."""

from __future__ import annotations

import numpy as np

from hexlink.metrics import polyline_distance

__all__ = ["plot_run"]


def plot_run(result, path: str, title: str = "") -> None:
    """Write a PNG: top view, side view, offset over time and the six thrusts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    trace = result.trace
    t = np.asarray(trace.time_s)
    p = np.asarray(trace.position_ned_m)
    thrusts = np.asarray(trace.thrusts_n)
    vertices = np.asarray(result.route.vertices)
    offset = polyline_distance(p, vertices)

    fig, axes = plt.subplots(2, 2, figsize=(12, 9))
    ax = axes[0, 0]
    ax.plot(vertices[:, 1], vertices[:, 0], "o--", color="tab:red", label="waypoints")
    ax.plot(p[:, 1], p[:, 0], color="tab:blue", label="vehicle")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title("top view")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    ax = axes[0, 1]
    ax.plot(t, -p[:, 2], label="altitude (vehicle)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("altitude [m]")
    ax.set_title("altitude")
    ax.grid(True)
    ax = axes[1, 0]
    ax.plot(t, offset * 100.0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("offset [cm]")
    ax.set_title("distance to the mission polyline")
    ax.grid(True)
    ax = axes[1, 1]
    for k in range(thrusts.shape[1]):
        ax.plot(t, thrusts[:, k], label=f"T{k + 1}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("thrust [N]")
    ax.set_title("motor thrusts")
    ax.legend(ncol=3)
    ax.grid(True)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
