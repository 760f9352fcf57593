"""``hexlink report``: the trajectory offset and plots of a flight, from any ``.tlog``.

The offset is the papers' figure of merit (docs/missions.md#offset): the distance from the
vehicle to the nearest point of the polyline through the mission's waypoints, the start
included, where the start is the vehicle's position at first motion. The track is
resampled at a fixed rate (50 Hz by default, linear interpolation) from first motion until
the last waypoint is reached (within its acceptance radius, 0.5 m by default) or, if it
never is, until the closest approach to it; mean, std and max are taken over those samples.

Waypoints are placed in NED about the log's HOME_POSITION, else its first
GLOBAL_POSITION_INT fix. Logs without a mission still get their track plotted.

The offset itself is :mod:`hexlink.log_offsets`, the figure :mod:`hexlink.report_plots`.

Rotor failures (:mod:`hexlink.log_failures`) are listed and drawn as vertical lines on the time
plots: a ground station's MAV_CMD_INJECT_FAILURE that the vehicle accepted (dashed, at its
COMMAND_ACK), and the plant's sentence that a failure took effect (solid,
``rotor 3 at 0 % from t = 12.000 s``, :mod:`hexlink.failures`).

A log flown on the navigation filter (``--state estimate``) also gets its estimate against
the truth the log holds: RMS errors in the text and JSON, and a second figure
(``NAME-estimate.png``: the horizontal track, truth and estimate, and the errors over time
with the GPS outages shaded), by :mod:`hexlink.estimate_report`.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from hexlink.errors import UserError
from hexlink.estimate_report import (
    estimate_comparison,
    estimate_lines,
    estimate_png_path,
    plot_comparison,
)
from hexlink.flight_plan import Waypoint
from hexlink.log_failures import LoggedFailure, logged_failures
from hexlink.log_offsets import (
    DEFAULT_ACCEPTANCE_RADIUS_M,
    DEFAULT_RATE_HZ,
    OffsetTrace,
    trajectory_offsets,
)
from hexlink.mission.items import (
    GLOBAL_FRAMES,
    MAV_CMD_NAV_TAKEOFF,
    PAYLOAD_COMMANDS,
    SUPPORTED_COMMANDS,
    Mission,
    MissionError,
    MissionItem,
)
from hexlink.navigation import flown_mission
from hexlink.params import Params
from hexlink.report_plots import plot_report
from hexlink.tlog_flight import Flight, extract_flight

__all__ = ["add_arguments", "flight_waypoints", "make_report", "run"]

_MAV_AUTOPILOT_ARDUPILOTMEGA = 3


# --------------------------------------------------------------------------------------
# From a log


def _takeoff_above_home(item: MissionItem, home: tuple[float, float, float]) -> MissionItem:
    """A global TAKEOFF item moved to home's latitude and longitude.

    A takeoff climbs straight up, so only its altitude counts; but ArduPilot ground
    stations write its latitude and longitude as 0, 0, and converting that point to NED
    about home puts the altitude thousands of kilometres down.
    """
    if item.command == MAV_CMD_NAV_TAKEOFF and item.frame in GLOBAL_FRAMES:
        return replace(item, x=home[0], y=home[1])
    return item


def flight_waypoints(flight: Flight) -> tuple[list[Waypoint], list[str]]:
    """The flight's mission as NED waypoints about its home, and notes on what was left out.

    ArduPilot's item 0 is its home, not a place to fly to, and is left out; commands
    hexlink does not fly (camera, servo, jumps) are left out rather than failing the
    report.
    """
    notes: list[str] = []
    items = list(enumerate(flight.mission))
    if flight.autopilot == _MAV_AUTOPILOT_ARDUPILOTMEGA and items:
        items = items[1:]
        notes.append("ArduPilot's mission item 0 (its home) is not a waypoint and was left out")
    seqs = [seq for seq, item in items if item.command in SUPPORTED_COMMANDS]
    flyable = [flight.mission[seq] for seq in seqs]
    if len(flyable) < len(items):
        notes.append(f"{len(items) - len(flyable)} mission items with commands hexlink does not "
                     "fly were left out")
    payload = sum(1 for item in flyable if item.command in PAYLOAD_COMMANDS)
    if payload:
        notes.append(f"{payload} mission items for a payload (camera, gimbal, servo, ...) were passed "
                     "over, as the vehicle passes them over in flight")
    home = flight.home or flight.first_fix
    if home is None and any(item.frame in GLOBAL_FRAMES for item in flyable):
        notes.append("the mission is global but the log has no HOME_POSITION or GPS fix to "
                     "place it by")
        return [], notes
    if home is not None:
        flyable = [_takeoff_above_home(item, home) for item in flyable]
    try:
        # Flown as the vehicle flies it (RTL at RTL_RETURN_ALT, landings level then down),
        # with the default mission settings: the same line hexsim run measures against.
        waypoints = flown_mission(Mission(tuple(flyable), home or (0.0, 0.0, 0.0)),
                                  Params().nav_settings(), attitude_items=True)
    except MissionError as exc:
        notes.append(f"the mission cannot be flown: {exc}")
        return [], notes
    # Back to the log's own item numbers, as a ground station shows them.
    return [replace(w, seq=seqs[w.seq]) for w in waypoints], notes


def _no_offset_reason(flight: Flight, waypoints: list[Waypoint]) -> str:
    if len(flight.time_s) < 2:
        return "no offset: the log has no position track"
    if not flight.mission:
        return "no offset: the log holds no mission"
    if not waypoints:
        return "no offset: the mission has no waypoints hexlink can place"
    return "no offset: the vehicle never moved"


def make_report(log_path: str | Path, png_path: str | Path | None = None, *,
                rate_hz: float = DEFAULT_RATE_HZ,
                acceptance_radius_m: float = DEFAULT_ACCEPTANCE_RADIUS_M) -> dict:
    """Numbers (and optionally plots) of the flight in a log.

    Parameters
    ----------
    log_path : the ``.tlog``.
    png_path : where to write the plots (PNG), or None for numbers only.
    rate_hz : float, Hz, offset sampling rate.
    acceptance_radius_m : float, m, for waypoints that do not give their own.

    Returns
    -------
    dict, JSON-ready: ``samples`` (track samples), ``duration_s`` (track span),
    ``offset_m`` ({mean, std, max} in m, or None without a mission), ``waypoints``
    (count), and details: ``log``, ``records``, ``log_duration_s``, ``source`` (which
    message gave the track, attitude, motors, home, mission), ``position_coverage`` (the
    fraction of the flight each position message covers: the track is the one that covers
    it, see :func:`hexlink.tlog_flight.extract_flight`), ``waypoints_ned_m``, ``offset_samples``, ``offset_window_s``, ``last_waypoint_reached``,
    ``failures`` (the rotor failures, :meth:`LoggedFailure.as_dict` each), ``notes``
    (sentences: what is missing or was left out), ``png``; for a log flown on the navigation
    filter, ``estimate_errors`` (the estimate's RMS errors against the truth and the GPS
    outages, :mod:`hexlink.estimate_report`; None otherwise) and ``estimate_png`` (its
    figure, ``NAME-estimate.png`` beside ``png``).

    Raises
    ------
    TlogError
        The file is not a readable telemetry log.
    UserError
        The PNG cannot be written.
    """
    flight = extract_flight(log_path)
    waypoints, notes = flight_waypoints(flight) if flight.mission else ([], [])
    trace = _flight_offsets(flight, waypoints, rate_hz, acceptance_radius_m)
    reason = _no_offset_reason(flight, waypoints) if trace is None else ""
    if trace is None:
        notes.insert(0, reason)
    elif not trace.reached_last:
        notes.append("the last waypoint was never reached: the offset runs to the closest "
                     "approach")
    failures = logged_failures(log_path, flight.start_time_us)
    report = _as_dict(log_path, png_path, flight, waypoints, trace, notes, failures)
    # Flown on the navigation filter: its estimate against the truth (hexlink.estimate_report).
    comparison = estimate_comparison(log_path, flight.start_time_us, flight.end_time_us)
    report["estimate_errors"] = None if comparison is None else comparison.as_dict()
    report["estimate_png"] = None
    if png_path is not None:
        plot_report(flight, waypoints, trace, reason, report, Path(png_path), failures)
        if comparison is not None:
            report["estimate_png"] = str(estimate_png_path(png_path))
            plot_comparison(comparison, report["estimate_png"], f"{Path(log_path).name}: the estimate "
                            "against the truth (the plant's ODOMETRY)")
    return report


def _flight_offsets(flight: Flight, waypoints: list[Waypoint], rate_hz: float,
                    acceptance_radius_m: float) -> OffsetTrace | None:
    if not waypoints or len(flight.time_s) < 2:
        return None
    wp_ned = np.array([w.position_ned_m for w in waypoints], dtype=float)
    radii = np.array([w.acceptance_radius_m or acceptance_radius_m for w in waypoints])
    return trajectory_offsets(flight.time_s, flight.position_ned_m, wp_ned, radii, rate_hz=rate_hz)


def _as_dict(log_path, png_path, flight: Flight, waypoints: list[Waypoint],
             trace: OffsetTrace | None, notes: list[str], failures: list[LoggedFailure]) -> dict:
    """The report's JSON form: the four headline keys first, then the details."""
    offset = None if trace is None else {k: round(v, 6) for k, v in trace.summary.as_dict().items()}
    window = None if trace is None else [round(float(trace.time_s[0]), 3),
                                         round(float(trace.time_s[-1]), 3)]
    return {
        "samples": len(flight.time_s),
        "duration_s": round(flight.duration_s, 3),
        "offset_m": offset,
        "waypoints": len(waypoints),
        "log": str(log_path),
        "records": flight.records,
        "log_duration_s": round((flight.end_time_us - flight.start_time_us) / 1e6, 3),
        "source": dict(flight.source),
        "position_coverage": dict(flight.position_coverage),
        "waypoints_ned_m": [[round(c, 3) for c in w.position_ned_m] for w in waypoints],
        "offset_samples": 0 if trace is None else len(trace.offset_m),
        "offset_window_s": window,
        "last_waypoint_reached": None if trace is None else trace.reached_last,
        "failures": [f.as_dict() for f in failures],
        "notes": list(flight.warnings) + list(flight.notes) + list(flight.missing) + notes,
        "png": None if png_path is None else str(png_path),
    }


# --------------------------------------------------------------------------------------
# Command line


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``hexlink report``."""
    parser.add_argument("log", type=Path, help="telemetry log (.tlog) to read")
    parser.add_argument("-o", "--output", type=Path, metavar="FILE.png",
                        help="write the plots to this PNG file")
    parser.add_argument("--json", action="store_true", help="print the numbers as JSON")
    parser.add_argument("--rate", type=float, default=DEFAULT_RATE_HZ, metavar="HZ",
                        help=f"offset sampling rate (default {DEFAULT_RATE_HZ:g} Hz)")
    parser.add_argument("--acceptance-radius", type=float, default=DEFAULT_ACCEPTANCE_RADIUS_M,
                        metavar="M", help="waypoint acceptance radius where the mission gives "
                        f"none (default {DEFAULT_ACCEPTANCE_RADIUS_M:g} m)")


def _summary_lines(report: dict) -> list[str]:
    source = report["source"]
    offset = report["offset_m"]
    lines = [
        f"log       {report['log']} ({report['records']} records, {report['log_duration_s']:.1f} s)",
        (f"track     {source.get('position', 'none')}: {report['samples']} samples over "
         f"{report['duration_s']:.1f} s"),
        f"attitude  {source.get('attitude', 'none')}",
        f"motors    {source.get('motors', 'none')}",
        f"mission   {report['waypoints']} waypoints" if "mission" in source else "mission   none",
    ]
    if offset is None:
        lines.append("offset    not computed")
    else:
        lines.append(f"offset    mean {offset['mean']:.3f} m, std {offset['std']:.3f} m, "
                     f"max {offset['max']:.3f} m over {report['offset_samples']} samples "
                     f"({report['offset_window_s'][0]:.1f}-{report['offset_window_s'][1]:.1f} s)")
    for failure in report["failures"]:
        lines.append(f"failure   {failure['time_s']:.3f} s: {failure['text']}"
                     + (" (plant)" if failure["kind"] == "plant" else ""))
    if report.get("estimate_errors"):
        lines += estimate_lines(report["estimate_errors"])
    for key in ("png", "estimate_png"):
        if report.get(key):
            lines.append(f"plot      {report[key]}")
    return lines


def run(args: argparse.Namespace) -> int:
    """``hexlink report LOG [-o FILE.png] [--json]``: print the numbers, draw the plots."""
    if not (args.rate > 0.0 and args.rate <= 1000.0):  # inf: no array that long
        raise UserError(f"--rate must be positive and at most 1000 Hz, not {args.rate:g}")
    if not (args.acceptance_radius > 0.0 and args.acceptance_radius <= 1000.0):
        raise UserError("--acceptance-radius must be positive and at most 1000 m, not "
                        f"{args.acceptance_radius:g}")
    if args.output is not None:
        if args.output.resolve() == args.log.resolve():
            raise UserError(f"the plot would overwrite the log {args.log}; choose another -o")
        if not args.output.parent.is_dir():
            raise UserError(f"cannot write the plot to {args.output}: "
                            f"folder {args.output.parent} does not exist")
    report = make_report(args.log, args.output, rate_hz=args.rate,
                         acceptance_radius_m=args.acceptance_radius)
    for note in report["notes"]:
        print(f"hexlink report: {note}", file=sys.stderr)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print("\n".join(_summary_lines(report)))
    return 0
