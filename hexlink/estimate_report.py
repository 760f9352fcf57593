"""``hexlink report`` on a flight flown on the navigation filter: the estimate against the truth.

A log of the SITL pair flown with ``--state estimate`` holds both (issue 13): the plant's
true state (ODOMETRY, every control step) and the samples the companion's filter was fed
(HIL_SENSOR, HIL_GPS), with the preamble's filter settings (``state=estimate nav_...``,
:mod:`hexlink.log_preamble`). The estimate the vehicle flew on at every step is rebuilt from
them exactly as in flight, the way ``hexlink replay`` does (:func:`hexlink.replay.
flown_states`): the filter is part of the deterministic control path. So the comparison is
at the control rate, whatever rate the vehicle streamed its telemetry at (a lockstep pair
running 20 times faster than real time sends 20 times fewer LOCAL_POSITION_NED per simulated
second). A truth-mode log has no comparison to make.

:func:`estimate_comparison` takes every step at which a controller flew and the errors of
the estimate by :mod:`hexlink.navigation_errors`, the definitions the in-process runner
reports (``hexsim run --state estimate``'s ``estimate_errors``). GPS outages are where the
plant's HIL_GPS fixes stop: a gap between fixes longer than :data:`OUTAGE_GAP_S` (or five
fix intervals, if longer), up to the log's end if none comes back. :func:`plot_comparison`
draws the horizontal track (truth and estimate) and the errors over time, the outages
shaded.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hexlink.errors import UserError
from hexlink.log_preamble import LogDecoder, PreambleEnd
from hexlink.navigation_errors import attitude_errors, rms_figures
from hexlink.replay import flown_states
from hexlink.state import VehicleState
from hexlink.tlog import TlogError, read_tlog

__all__ = ["OUTAGE_GAP_S", "EstimateComparison", "estimate_comparison", "estimate_lines",
           "estimate_png_path", "plot_comparison"]

OUTAGE_GAP_S = 1.0
"""A gap between GPS fixes longer than this (or five fix intervals) is an outage, s."""


@dataclass(frozen=True)
class EstimateComparison:
    """The estimate against the truth over one log's flight (times: s since the log's first
    record, as :class:`hexlink.tlog_flight.Flight`'s; NED m about home).

    Attributes
    ----------
    time_s : (S,) the control steps at which a controller flew.
    estimate_ned_m, truth_ned_m : (S, 3) positions.
    horizontal_m, vertical_m : (S,) horizontal error and vertical error (estimate less truth).
    velocity_mps : (S,) norm of the velocity error.
    roll_deg, pitch_deg, yaw_deg : (S,) attitude errors (:mod:`hexlink.navigation_errors`).
    truth_track_ned_m : (T, 3) the whole true track (every step), for the top view.
    outages_s : ((start, end), ...) GPS outages.
    figures : :func:`hexlink.navigation_errors.rms_figures` of the S steps.
    """

    time_s: np.ndarray
    estimate_ned_m: np.ndarray
    truth_ned_m: np.ndarray
    horizontal_m: np.ndarray
    vertical_m: np.ndarray
    velocity_mps: np.ndarray
    roll_deg: np.ndarray
    pitch_deg: np.ndarray
    yaw_deg: np.ndarray
    truth_track_ned_m: np.ndarray
    outages_s: tuple[tuple[float, float], ...]
    figures: dict

    def as_dict(self) -> dict:
        """JSON form: the figures, the outages (s, rounded to 1 ms)."""
        return {**self.figures,
                "gps_outages_s": [[round(a, 3), round(b, 3)] for a, b in self.outages_s]}


def _flew_on_estimate(log_path: str | Path) -> bool:
    """Whether the log's first complete hexlink preamble says ``state=estimate`` (read up to
    its end, which is at the log's start)."""
    decoder = LogDecoder()
    try:
        for _, msg in read_tlog(log_path, types=LogDecoder.message_types):
            for event in decoder.feed(msg):
                if isinstance(event, PreambleEnd):
                    return event.setup.options.get("state") == "estimate"
    except (TlogError, ValueError):  # a damaged preamble: no comparison, the rest of the report stands
        return False
    return False


def _outages(times_us: np.ndarray, start_us: int, end_us: int) -> tuple[tuple[float, float], ...]:
    """GPS outages from the plant's fix record times (module docstring), s since ``start_us``."""
    if len(times_us) < 2:
        return ()
    gaps = np.diff(times_us) / 1e6
    limit = max(OUTAGE_GAP_S, 5.0 * float(np.median(gaps)))
    out = [((int(a) - start_us) / 1e6, (int(b) - start_us) / 1e6)
           for a, b, gap in zip(times_us[:-1], times_us[1:], gaps) if gap > limit]
    if (end_us - int(times_us[-1])) / 1e6 > limit:
        out.append(((int(times_us[-1]) - start_us) / 1e6, (end_us - start_us) / 1e6))
    return tuple(out)


def _gps_fix_times(log_path: str | Path) -> tuple[np.ndarray, int | None]:
    """The record times (us) of the plant's HIL_GPS fixes, and the log's last record time."""
    reader = read_tlog(log_path, types=("HIL_GPS",))
    times = sorted({t for t, _ in reader})
    return np.array(times, dtype=np.int64), reader.last_time_us


def estimate_comparison(log_path: str | Path, start_time_us: int, end_time_us: int) -> EstimateComparison | None:
    """The estimate against the truth in an estimate-mode hexlink log (module docstring);
    None for any other log (truth mode, another autopilot's) or one replay cannot follow.

    ``start_time_us``, ``end_time_us``: the log's first and last record times
    (``Flight.start_time_us``, ``Flight.end_time_us``), us.
    """
    if not _flew_on_estimate(log_path):
        return None
    steps: list[tuple[VehicleState, VehicleState, bool]] = []
    try:
        flown_states(log_path, lambda truth, flown, flying: steps.append((truth, flown, flying)))
    except TlogError:  # a log replay refuses (cut off, damaged): no comparison
        return None
    flying = [(t, e) for t, e, f in steps if f]
    if not flying:
        return None
    start_s = start_time_us / 1e6
    time_s = np.array([t.time_s for t, _ in flying]) - start_s
    p_true = np.array([t.position_ned_m for t, _ in flying], dtype=float)
    p_est = np.array([e.position_ned_m for _, e in flying], dtype=float)
    dv = np.array([e.velocity_ned_mps for _, e in flying], dtype=float) - np.array(
        [t.velocity_ned_mps for t, _ in flying], dtype=float)
    angles = np.array([attitude_errors(e.quaternion, t.quaternion) for t, e in flying], dtype=float)
    dp = p_est - p_true
    horizontal2 = dp[:, 0] ** 2 + dp[:, 1] ** 2
    velocity2 = np.sum(dv * dv, axis=1)
    roll, pitch, yaw = angles[:, 0], angles[:, 1], angles[:, 2]
    figures = rms_figures(len(flying), float(horizontal2.sum()), float((dp[:, 2] ** 2).sum()),
                          float(velocity2.sum()), float((0.5 * (roll ** 2 + pitch ** 2)).sum()),
                          float((yaw ** 2).sum()), float(np.sqrt(horizontal2.max())))
    fixes_us, _ = _gps_fix_times(log_path)
    return EstimateComparison(
        time_s=time_s, estimate_ned_m=p_est, truth_ned_m=p_true, horizontal_m=np.sqrt(horizontal2),
        vertical_m=dp[:, 2], velocity_mps=np.sqrt(velocity2), roll_deg=np.degrees(roll),
        pitch_deg=np.degrees(pitch), yaw_deg=np.degrees(yaw),
        truth_track_ned_m=np.array([t.position_ned_m for t, _, _ in steps], dtype=float),
        outages_s=_outages(fixes_us, start_time_us, end_time_us), figures=figures)


def estimate_lines(figures: dict) -> list[str]:
    """The report's text lines for :meth:`EstimateComparison.as_dict`'s figures."""
    lines = [(f"estimate  RMS against the truth over {figures['samples']} control steps in flight: "
              f"horizontal {figures['horizontal_rms_m']:.3f} m (max {figures['horizontal_max_m']:.3f} m), "
              f"vertical {figures['vertical_rms_m']:.3f} m, velocity {figures['velocity_rms_mps']:.3f} m/s, "
              f"roll/pitch {figures['roll_pitch_rms_deg']:.2f} deg, yaw {figures['yaw_rms_deg']:.2f} deg")]
    lines += [f"gps       outage {a:.1f}-{b:.1f} s" for a, b in figures["gps_outages_s"]]
    return lines


def _shade(ax, outages: tuple[tuple[float, float], ...]) -> None:
    for i, (a, b) in enumerate(outages):
        ax.axvspan(a, b, color="0.85", zorder=0, label="GPS outage" if i == 0 else None)


def plot_comparison(comparison: EstimateComparison, png_path: str | Path, title: str = "") -> None:
    """The comparison's figure (module docstring) as a PNG; :class:`UserError` if it cannot
    be written."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    c = comparison
    f = c.figures
    fig = Figure(figsize=(14, 11), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(4, 2, width_ratios=[1.0, 1.3])
    top = fig.add_subplot(grid[:, 0])
    top.set_title("top view (north up)")
    top.plot(c.truth_track_ned_m[:, 1], c.truth_track_ned_m[:, 0], color="k", lw=1.2, label="truth (ODOMETRY)")
    top.plot(c.estimate_ned_m[:, 1], c.estimate_ned_m[:, 0], color="C1", lw=1.0,
             label="estimate flown on (the filter over the logged samples)")
    top.set_xlabel("east (m)")
    top.set_ylabel("north (m)")
    top.set_aspect("equal", adjustable="datalim")
    top.grid(True, alpha=0.3)
    top.legend(fontsize=8, loc="upper left")  # "best" searches every point: seconds on a long log
    panels = [
        ("position error", "m", c.time_s,
         ((c.horizontal_m, f"horizontal, RMS {f['horizontal_rms_m']:.2f} m"),
          (c.vertical_m, f"vertical (down), RMS {f['vertical_rms_m']:.2f} m"))),
        ("velocity error", "m/s", c.time_s, ((c.velocity_mps, f"|error|, RMS {f['velocity_rms_mps']:.3f} m/s"),)),
        ("roll / pitch error", "deg", c.time_s,
         ((c.roll_deg, "roll"), (c.pitch_deg, f"pitch (RMS of both {f['roll_pitch_rms_deg']:.2f} deg)"))),
        ("yaw error", "deg", c.time_s, ((c.yaw_deg, f"yaw, RMS {f['yaw_rms_deg']:.2f} deg"),)),
    ]
    for row, (name, unit, times, lines) in enumerate(panels):
        ax = fig.add_subplot(grid[row, 1])
        ax.set_title(f"estimate less truth: {name}")
        _shade(ax, c.outages_s)
        for values, label in lines:
            ax.plot(times, values, lw=0.9, label=label)
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_ylabel(unit)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
        if row == len(panels) - 1:
            ax.set_xlabel("time since log start (s)")
    if title:
        fig.suptitle(title, fontsize=11)
    try:
        fig.savefig(png_path, format="png", dpi=100)
    except OSError as exc:
        raise UserError(f"cannot write the plot to {png_path}: {exc.strerror or exc}") from exc


def estimate_png_path(png_path: str | Path) -> Path:
    """Where the estimate figure goes beside the report's plot: ``NAME-estimate.png``."""
    path = Path(png_path)
    return path.with_name(f"{path.stem}-estimate{path.suffix or '.png'}")

