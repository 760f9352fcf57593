"""``hexlink report``'s figure: the top and side views of the track against the mission, the
offset, the attitude and the motors over time, rotor failures marked (matplotlib's object
API on an Agg canvas: no pyplot, no global backend switch for callers).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hexlink.errors import UserError
from hexlink.failures import ROTORS
from hexlink.flight_plan import Waypoint
from hexlink.log_failures import LoggedFailure
from hexlink.log_offsets import DEFAULT_ACCEPTANCE_RADIUS_M, OffsetTrace, reach_indices
from hexlink.tlog_flight import Flight

__all__ = ["plot_report"]


def _along_track_m(position_ned_m: np.ndarray) -> np.ndarray:
    """(N,) cumulative horizontal distance along the track, m."""
    steps = np.linalg.norm(np.diff(position_ned_m[:, :2], axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def _break_wraps(angle_deg: np.ndarray) -> np.ndarray:
    """A copy with NaN where the angle wraps, so plots do not draw a line across."""
    out = angle_deg.astype(float).copy()
    jumps = np.flatnonzero(np.abs(np.diff(out)) > 180.0)
    return np.insert(out, jumps + 1, np.nan)


def _wrap_times(time_s: np.ndarray, angle_deg: np.ndarray) -> np.ndarray:
    jumps = np.flatnonzero(np.abs(np.diff(angle_deg)) > 180.0)
    return np.insert(time_s.astype(float), jumps + 1, np.nan)


def _at_least(ax, x: np.ndarray, y: np.ndarray, span_m: float = 2.0) -> None:
    """Widen axes whose data spans less than ``span_m``: EKF jitter of a vehicle on the
    ground, drawn at full scale, looks like a flight."""
    for values, set_lim in ((x, ax.set_xlim), (y, ax.set_ylim)):
        low, high = float(np.nanmin(values)), float(np.nanmax(values))
        if high - low < span_m:
            middle = 0.5 * (low + high)
            set_lim(middle - 0.5 * span_m, middle + 0.5 * span_m)


def _empty(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def _plot_top(ax, flight: Flight, waypoints: list[Waypoint], trace: OffsetTrace | None) -> None:
    ax.set_title("top view (north up)")
    pos = flight.position_ned_m
    if len(pos) == 0:
        _empty(ax, "no position track in the log")
        return
    ax.plot(pos[:, 1], pos[:, 0], color="C0", lw=1.5, label=f"track ({flight.source['position']})")
    ax.plot(pos[0, 1], pos[0, 0], "^", color="C2", ms=8, label="first position")
    ax.plot(pos[-1, 1], pos[-1, 0], "s", color="C4", ms=6, label="last position")
    if waypoints:
        line = trace.polyline_ned_m if trace is not None else np.array([w.position_ned_m for w in waypoints])
        ax.plot(line[:, 1], line[:, 0], "--", color="k", lw=1.0, label="mission polyline")
        wp = np.array([w.position_ned_m for w in waypoints])
        ax.plot(wp[:, 1], wp[:, 0], "o", color="C3", ms=6, label="waypoints (mission seq)")
        for w, p in zip(waypoints, wp):
            ax.annotate(str(w.seq), (p[1], p[0]), textcoords="offset points", xytext=(5, 5),
                        fontsize=8, color="C3")
    _at_least(ax, pos[:, 1], pos[:, 0])
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")


def _plot_side(ax, flight: Flight, waypoints: list[Waypoint]) -> None:
    ax.set_title("side view")
    pos = flight.position_ned_m
    if len(pos) == 0:
        _empty(ax, "no position track in the log")
        return
    along = _along_track_m(pos)
    ax.plot(along, -pos[:, 2], color="C0", lw=1.5, label="track")
    if waypoints:
        wp = np.array([w.position_ned_m for w in waypoints])
        # Place each waypoint where the track came to it: the two share one distance axis.
        indices, _ = reach_indices(pos, wp, np.full(len(wp), DEFAULT_ACCEPTANCE_RADIUS_M))
        ax.plot(along[indices], -wp[:, 2], "o--", color="C3", ms=6, lw=1.0,
                label="waypoints (at the track's distance)")
    _at_least(ax, along, -pos[:, 2])
    ax.set_xlabel("horizontal distance along track (m)")
    ax.set_ylabel("altitude above home (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")


def _plot_offset(ax, trace: OffsetTrace | None, reason: str) -> None:
    ax.set_title("offset from the mission polyline")
    if trace is None:
        _empty(ax, reason)
        return
    s = trace.summary
    ax.plot(trace.time_s, trace.offset_m * 100.0, color="C0", lw=1.2, label="offset")
    ax.axhline(s.mean * 100.0, color="C1", ls="--", lw=1.0, label=f"mean {s.mean * 100:.1f} cm")
    peak = int(np.argmax(trace.offset_m))
    ax.plot(trace.time_s[peak], trace.offset_m[peak] * 100.0, "v", color="C3",
            label=f"max {s.max * 100:.1f} cm")
    ax.set_xlabel("time since log start (s)")
    ax.set_ylabel("offset (cm)")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")


def _plot_attitude(ax, flight: Flight) -> None:
    ax.set_title("attitude")
    if len(flight.attitude_time_s) == 0:
        _empty(ax, "no attitude in the log")
        return
    degrees = np.degrees(flight.attitude_rad)
    for axis, name in enumerate(("roll", "pitch", "yaw")):
        ax.plot(_wrap_times(flight.attitude_time_s, degrees[:, axis]),
                _break_wraps(degrees[:, axis]), lw=1.0, label=name)
    ax.set_xlabel("time since log start (s)")
    ax.set_ylabel(f"angle (deg, {flight.source['attitude']})")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")


def _plot_motors(ax, flight: Flight) -> None:
    ax.set_title("motor outputs")
    if flight.motor_thrusts.size == 0:
        _empty(ax, "no motor outputs in the log")
        return
    for motor in range(flight.motor_thrusts.shape[1]):
        ax.plot(flight.motor_time_s, flight.motor_thrusts[:, motor], lw=0.9, label=f"motor {motor + 1}")
    ax.set_xlabel("time since log start (s)")
    ax.set_ylabel(f"{flight.source['motors']}\n({flight.motor_units})")
    ax.grid(True, alpha=0.3)
    # Outside the axes: motor lines often run flat along the top or bottom.
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.005, 1.0))


_FAILURE_STYLES = {"command": ("--", "failure injected (command accepted)"),
                   "plant": ("-", "failure in effect (plant)")}


def _mark_failures(ax, failures: Sequence[LoggedFailure]) -> None:
    """Each failure as a vertical line (dashed: the command; solid: the plant), labelled with
    its rotors at the top of the axes; one legend entry per kind."""
    labelled: set[str] = set()
    for failure in failures:
        style, label = _FAILURE_STYLES[failure.kind]
        ax.axvline(failure.time_s, color="k", ls=style, lw=1.0, alpha=0.8,
                   label=None if failure.kind in labelled else label)
        labelled.add(failure.kind)
        rotors = "all" if len(failure.rotors) == ROTORS else ",".join(map(str, failure.rotors))
        ax.annotate(f"R{rotors} {failure.effectiveness * 100.0:.0f}%", (failure.time_s, 1.0),
                    xycoords=("data", "axes fraction"), xytext=(2, -10), textcoords="offset points",
                    fontsize=7, color="k")


def _title(report: dict) -> str:
    offset = report["offset_m"]
    numbers = ("no mission offset" if offset is None else
               f"offset mean {offset['mean']:.3f} m, std {offset['std']:.3f} m, max {offset['max']:.3f} m")
    return (f"{Path(report['log']).name}: {report['samples']} track samples over "
            f"{report['duration_s']:.1f} s, {report['waypoints']} waypoints, {numbers}")


def plot_report(flight: Flight, waypoints: list[Waypoint], trace: OffsetTrace | None, reason: str,
                report: dict, png_path: Path, failures: Sequence[LoggedFailure] = ()) -> None:
    """Draw the report's figure to ``png_path``; :class:`UserError` if it cannot be written."""
    # The object API with an Agg canvas: no pyplot, no global backend switch for callers.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14, 13), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, 2, height_ratios=[1.4, 1.0, 0.9])
    _plot_top(fig.add_subplot(grid[0, 0]), flight, waypoints, trace)
    _plot_side(fig.add_subplot(grid[0, 1]), flight, waypoints)
    time_axes = [(fig.add_subplot(grid[1, 0]), trace is not None),
                 (fig.add_subplot(grid[1, 1]), len(flight.attitude_time_s) > 0),
                 (fig.add_subplot(grid[2, :]), flight.motor_thrusts.size > 0)]
    _plot_offset(time_axes[0][0], trace, reason)
    _plot_attitude(time_axes[1][0], flight)
    _plot_motors(time_axes[2][0], flight)
    if failures:
        for ax, drawn in time_axes:
            if drawn:  # an empty panel says why it is empty, with no axis to mark
                _mark_failures(ax, failures)
                ax.legend(fontsize=8, **({"loc": "upper left", "bbox_to_anchor": (1.005, 1.0)}
                                         if ax is time_axes[2][0] else {"loc": "best"}))
    fig.suptitle(_title(report), fontsize=11)
    try:
        fig.savefig(png_path, format="png", dpi=100)
    except OSError as exc:
        raise UserError(f"cannot write the plot to {png_path}: {exc.strerror or exc}") from exc
