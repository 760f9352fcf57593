"""``hexlink report``: the trajectory offset and plots of a flight, from any ``.tlog``.

The offset is the papers' figure of merit (docs/missions.md#offset): the distance from the
vehicle to the nearest point of the polyline through the mission's waypoints, the start
included, where the start is the vehicle's position at first motion. The track is
resampled at a fixed rate (50 Hz by default, linear interpolation) from first motion until
the last waypoint is reached (within its acceptance radius, 0.5 m by default) or, if it
never is, until the closest approach to it; mean, std and max are taken over those samples.

Waypoints are placed in NED about the log's HOME_POSITION, else its first
GLOBAL_POSITION_INT fix. Logs without a mission still get their track plotted.

Rotor failures (:func:`logged_failures`) are listed and drawn as vertical lines on the time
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
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from hexlink.errors import UserError
from hexlink.estimate_report import (
    estimate_comparison,
    estimate_lines,
    estimate_png_path,
    plot_comparison,
)
from hexlink.failures import MOTOR_FAILURE_TYPES, MOTOR_UNIT, ROTORS, parse_rotor_announcement
from hexlink.flight_plan import Waypoint
from hexlink.metrics import OffsetSummary, polyline_distance, summarize_offsets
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
from hexlink.plant_link import INJECT_FAILURE, PLANT_COMPONENT_ID
from hexlink.tlog import read_tlog
from hexlink.tlog_flight import Flight, extract_flight

__all__ = [
    "DEFAULT_ACCEPTANCE_RADIUS_M",
    "DEFAULT_MOTION_THRESHOLD_M",
    "DEFAULT_RATE_HZ",
    "LoggedFailure",
    "OffsetTrace",
    "add_arguments",
    "first_motion_index",
    "flight_waypoints",
    "logged_failures",
    "make_report",
    "reach_indices",
    "resample_track",
    "run",
    "trajectory_offsets",
]

DEFAULT_RATE_HZ = 50.0
DEFAULT_ACCEPTANCE_RADIUS_M = 0.5
DEFAULT_MOTION_THRESHOLD_M = 0.1  # above GPS/EKF jitter at rest, far below any mission leg
_MAV_AUTOPILOT_ARDUPILOTMEGA = 3
_MAV_RESULT_ACCEPTED = 0
_FAILURE_TYPES = ("COMMAND_LONG", "COMMAND_ACK", "STATUSTEXT")
_TYPE_WORDS = {0: "restored", 1: "off"}


# --------------------------------------------------------------------------------------
# The offset


@dataclass(frozen=True)
class OffsetTrace:
    """Offset samples of one flight.

    Attributes
    ----------
    time_s : (S,) array, s, the fixed-rate sample times (log clock, as Flight.time_s).
    offset_m : (S,) array, m, distance to the mission polyline at each sample.
    position_ned_m : (S, 3) array, m, the resampled track.
    polyline_ned_m : (W + 1, 3) array, m, the start then the W waypoints.
    reached_last : bool, whether the last waypoint came within its acceptance radius
        (False: the window ends at the closest approach).
    summary : OffsetSummary, mean, std and max in m.
    """

    time_s: np.ndarray
    offset_m: np.ndarray
    position_ned_m: np.ndarray
    polyline_ned_m: np.ndarray
    reached_last: bool
    summary: OffsetSummary


def first_motion_index(position_ned_m: np.ndarray,
                       threshold_m: float = DEFAULT_MOTION_THRESHOLD_M) -> int | None:
    """Index of the last sample at rest before the vehicle first moves away.

    The vehicle has moved once it is more than ``threshold_m`` from its first position;
    the departure began where the distance from that position last stopped growing, so a
    clean departure starts exactly at its last resting sample and jitter cannot start the
    window early.

    Parameters
    ----------
    position_ned_m : (N, 3) array, m.
    threshold_m : float, m.

    Returns
    -------
    int index into the samples, or None if the vehicle never moved that far.
    """
    distance = np.linalg.norm(position_ned_m - position_ned_m[0], axis=1)
    moved = np.flatnonzero(distance > threshold_m)
    if moved.size == 0:
        return None
    k = int(moved[0])
    while k > 0 and distance[k - 1] < distance[k]:
        k -= 1
    return k


def reach_indices(position_ned_m: np.ndarray, waypoints_ned_m: np.ndarray,
                  radii_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """When each waypoint is reached, in mission order.

    Waypoint i is searched for from the sample where waypoint i-1 was reached, so a
    mission that returns to its start is not "finished" at take-off. A waypoint never
    within its radius counts at its closest approach.

    Parameters
    ----------
    position_ned_m : (N, 3) array, m.
    waypoints_ned_m : (W, 3) array, m.
    radii_m : (W,) array, m, acceptance radii.

    Returns
    -------
    indices : (W,) int array into the samples.
    reached : (W,) bool array, True where the waypoint came within its radius.
    """
    indices = np.zeros(len(waypoints_ned_m), dtype=int)
    reached = np.zeros(len(waypoints_ned_m), dtype=bool)
    current = 0
    for i, (waypoint, radius) in enumerate(zip(waypoints_ned_m, radii_m)):
        distance = np.linalg.norm(position_ned_m[current:] - waypoint, axis=1)
        inside = np.flatnonzero(distance <= radius)
        reached[i] = inside.size > 0
        current += int(inside[0]) if reached[i] else int(np.argmin(distance))
        indices[i] = current
    return indices, reached


def resample_track(time_s: np.ndarray, position_ned_m: np.ndarray, start_s: float,
                   rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of a track at ``rate_hz`` from ``start_s`` to its last sample.

    Parameters
    ----------
    time_s : (N,) increasing array, s.
    position_ned_m : (N, 3) array, m.
    start_s : float, s, first sample time (within the track).
    rate_hz : float, Hz.

    Returns
    -------
    (S,) times in s and (S, 3) positions in m.
    """
    count = math.floor((time_s[-1] - start_s) * rate_hz + 1e-9) + 1
    times = start_s + np.arange(count) / rate_hz
    positions = np.column_stack([np.interp(times, time_s, position_ned_m[:, axis])
                                 for axis in range(3)])
    return times, positions


def trajectory_offsets(time_s: np.ndarray, position_ned_m: np.ndarray,
                       waypoints_ned_m: np.ndarray, radii_m: np.ndarray, *,
                       rate_hz: float = DEFAULT_RATE_HZ,
                       motion_threshold_m: float = DEFAULT_MOTION_THRESHOLD_M) -> OffsetTrace | None:
    """The offset of a track from its mission (docs/missions.md#offset).

    Parameters
    ----------
    time_s : (N,) increasing array, s.
    position_ned_m : (N, 3) array, NED m, in the waypoints' frame.
    waypoints_ned_m : (W, 3) array, NED m, W >= 1.
    radii_m : (W,) array, m, acceptance radii.
    rate_hz : float, Hz, fixed sampling rate of the offset.
    motion_threshold_m : float, m, how far the vehicle must go to count as moving.

    Returns
    -------
    OffsetTrace, or None when the track has fewer than two samples or never moves.
    """
    if len(time_s) < 2 or len(waypoints_ned_m) == 0:
        return None
    start = first_motion_index(position_ned_m, motion_threshold_m)
    if start is None:
        return None
    times, positions = resample_track(time_s, position_ned_m, float(time_s[start]), rate_hz)
    indices, reached = reach_indices(positions, waypoints_ned_m, radii_m)
    end = int(indices[-1]) + 1
    polyline = np.vstack([position_ned_m[start], waypoints_ned_m])
    offsets = polyline_distance(positions[:end], polyline)
    return OffsetTrace(times[:end], offsets, positions[:end], polyline, bool(reached[-1]),
                       summarize_offsets(offsets))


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
        _plot(flight, waypoints, trace, reason, report, Path(png_path), failures)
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
# Rotor failures


@dataclass(frozen=True)
class LoggedFailure:
    """A rotor failure the log records.

    Attributes
    ----------
    time_s : float, s since the log's first record (the plots' clock, as ``Flight.time_s``).
    rotors : tuple of int, 1..6 (all six for a command's instance 0).
    effectiveness : float, the fraction of its thrust each keeps (0 stopped, 1 restored).
    kind : ``"command"`` (a ground station's MAV_CMD_INJECT_FAILURE, accepted: at its
        COMMAND_ACK) or ``"plant"`` (the plant's sentence that the failure took effect).
    text : str, one line saying it.
    """

    time_s: float
    rotors: tuple[int, ...]
    effectiveness: float
    kind: str
    text: str

    def as_dict(self) -> dict:
        return {"time_s": round(self.time_s, 6), "rotors": list(self.rotors),
                "effectiveness": round(self.effectiveness, 6), "kind": self.kind, "text": self.text}


def _command_failure(msg) -> tuple[tuple[int, ...], float, str] | None:
    """(rotors, effectiveness, words) of a COMMAND_LONG injecting a rotor failure that the
    vehicle can accept; None for any other command."""
    unit, failure_type, instance = msg.param1, msg.param2, msg.param3
    if msg.command != INJECT_FAILURE or not all(map(math.isfinite, (unit, failure_type, instance))):
        return None
    if round(unit) != MOTOR_UNIT:
        return None
    effectiveness = MOTOR_FAILURE_TYPES.get(round(failure_type))
    if effectiveness is None or not 0 <= round(instance) <= ROTORS:
        return None
    rotors = tuple(range(1, ROTORS + 1)) if round(instance) == 0 else (round(instance),)
    which = "all rotors" if len(rotors) > 1 else f"rotor {rotors[0]}"
    word = _TYPE_WORDS.get(round(failure_type), f"slow ({effectiveness * 100.0:.0f} %)")
    return rotors, effectiveness, f"{which} {word}"


def logged_failures(log_path: str | Path, start_time_us: int) -> list[LoggedFailure]:
    """The rotor failures in a log, in file order (module docstring).

    A command counts when a COMMAND_ACK MAV_CMD_INJECT_FAILURE ACCEPTED addressed to its
    sender follows it; the companion's own injections to the plant (addressed to the
    plant's component) and a ground station's retries of an accepted command (``confirmation``
    > 0, the same parameters) do not: the plant's sentence says when those took effect.

    Parameters
    ----------
    log_path : the ``.tlog``.
    start_time_us : the log's first record time (``Flight.start_time_us``), us.
    """
    found: list[LoggedFailure] = []
    waiting: dict[tuple[int, int], tuple] = {}  # sender -> (rotors, effectiveness, words, params)
    last_accepted: dict[tuple[int, int], tuple] = {}
    for time_us, msg in read_tlog(log_path, types=_FAILURE_TYPES):
        kind = msg.get_type()
        time_s = (time_us - start_time_us) / 1e6
        if kind == "STATUSTEXT":
            said = parse_rotor_announcement(msg.text)
            # A lockstep plant re-sends a state datagram the companion did not answer, its
            # announcement with it: the same sentence (the same "from t") is one failure.
            if said is not None and not any(f.kind == "plant" and f.text == msg.text for f in found):
                found.append(LoggedFailure(time_s, (said.rotor,), said.effectiveness, "plant", msg.text))
        elif kind == "COMMAND_LONG":
            failure = _command_failure(msg)
            sender = (msg.get_srcSystem(), msg.get_srcComponent())
            if failure is None or msg.target_component == PLANT_COMPONENT_ID:
                continue
            params = (msg.param1, msg.param2, msg.param3)
            if msg.confirmation > 0 and last_accepted.get(sender) == params:
                continue  # a retry: accepted again, executed once
            waiting[sender] = (*failure, params)
        elif kind == "COMMAND_ACK" and msg.command == INJECT_FAILURE:
            target = (msg.target_system, msg.target_component)
            sender = target if target in waiting else next(iter(waiting), None) if target == (0, 0) else None
            if sender is None:
                continue
            rotors, effectiveness, words, params = waiting.pop(sender)
            if msg.result == _MAV_RESULT_ACCEPTED:
                last_accepted[sender] = params
                found.append(LoggedFailure(time_s, rotors, effectiveness, "command",
                                           f"{words}: MAV_CMD_INJECT_FAILURE from {sender[0]}/{sender[1]} accepted"))
    return found


# --------------------------------------------------------------------------------------
# Plots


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


def _plot(flight: Flight, waypoints: list[Waypoint], trace: OffsetTrace | None, reason: str,
          report: dict, png_path: Path, failures: Sequence[LoggedFailure] = ()) -> None:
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
