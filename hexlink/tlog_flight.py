"""A flight out of a telemetry log (what ``hexlink report`` reads): the track, attitude and
motor outputs as arrays, the mission and home the log holds, whichever autopilot wrote it
(:func:`extract_flight`, :class:`Flight`). Reading the log itself is :mod:`hexlink.tlog`'s.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pymap3d

from hexlink.geometry import quat_to_euler
from hexlink.mission.items import GLOBAL_FRAMES, MissionItem
from hexlink.tlog import Table, read_tlog

if TYPE_CHECKING:  # annotations only, never evaluated at run time
    from pymavlink.dialects.v20.ardupilotmega import MAVLink_message

__all__ = ["ATTITUDE_SOURCES", "MOTOR_SOURCES", "TRACK_SOURCES", "Flight", "extract_flight"]

# Which messages give which quantity, best first (the first one present wins).
TRACK_SOURCES = ("ODOMETRY", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT")
ATTITUDE_SOURCES = ("ATTITUDE", "ATTITUDE_QUATERNION", "ODOMETRY")
MOTOR_SOURCES = ("ACTUATOR_OUTPUT_STATUS", "HIL_ACTUATOR_CONTROLS", "SERVO_OUTPUT_RAW")
_MISSION_TYPES = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM")
_TABLE_TYPES = TRACK_SOURCES + ATTITUDE_SOURCES + MOTOR_SOURCES  # read as tables, not messages
_FLIGHT_TYPES = frozenset(_TABLE_TYPES + _MISSION_TYPES + ("HOME_POSITION", "HEARTBEAT"))
_HEXROTOR_MOTORS = 6
_MOTOR_UNITS = {
    # hexlink, as PX4: thrust / thrust_max (before issue 15 hexlink sent newtons here).
    "ACTUATOR_OUTPUT_STATUS": "normalised output, as sent in ACTUATOR_OUTPUT_STATUS",
    "HIL_ACTUATOR_CONTROLS": "fraction of max thrust",
    "SERVO_OUTPUT_RAW": "PWM 1000-2000 us as 0-1",
}
_MAV_TYPE_GCS = 6
_MAV_AUTOPILOT_INVALID = 8


def _readonly(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class Flight:
    """What a log says about one flight, as arrays. Times are seconds since the log's first
    record (``start_time_us`` on the log's clock); arrays are read-only.

    Attributes
    ----------
    time_s : (N,) array, s, increasing, of the track.
    position_ned_m : (N, 3) array, NED metres about home. ODOMETRY and LOCAL_POSITION_NED
        as the vehicle reports them, less HOME_POSITION's local x, y, z when one was seen;
        GLOBAL_POSITION_INT converted about HOME_POSITION, else about the first fix, with
        down = -relative_alt.
    attitude_time_s : (K,) array, s.
    attitude_rad : (K, 3) array, rad, ZYX Euler (roll, pitch, yaw).
    motor_time_s : (J,) array, s.
    motor_thrusts : (J, M) array in ``motor_units`` (M = 6 for hexlink's sources; the
        channels in use for SERVO_OUTPUT_RAW).
    motor_units : str, what the motor values mean.
    mission : tuple of MissionItem in seq order: the last complete mission (type 0)
        transfer (MISSION_COUNT and every item) seen, either direction; () if none.
    home : (lat_deg, lon_deg, alt_amsl_m) of the last HOME_POSITION, or None.
    first_fix : (lat_deg, lon_deg, alt_amsl_m) of the first GLOBAL_POSITION_INT with a
        position (lat, lon not both 0), or None.
    autopilot : MAV_AUTOPILOT of the vehicle's HEARTBEAT (3 ArduPilot, 12 PX4), or None.
    source : dict, quantity ("position", "attitude", "motors", "home", "mission") -> the
        message that gave it.
    position_coverage : dict, each usable position message -> the fraction of the
        flight's span (first to last position of any of them) it covers, 0-1.
    notes : tuple of sentences about the choice of sources (a track that is not the first
        source present, or that covers only part of the flight).
    missing : tuple of sentences saying what the log lacks.
    warnings : tuple of sentences about damage the reader stepped over.
    records : int, records framed in the log (decoded or not; unknown ids included).
    start_time_us, end_time_us : int, first and last record timestamps, microseconds.
    """

    time_s: np.ndarray
    position_ned_m: np.ndarray
    attitude_time_s: np.ndarray
    attitude_rad: np.ndarray
    motor_time_s: np.ndarray
    motor_thrusts: np.ndarray
    motor_units: str = ""
    mission: tuple[MissionItem, ...] = ()
    home: tuple[float, float, float] | None = None
    first_fix: tuple[float, float, float] | None = None
    autopilot: int | None = None
    source: Mapping[str, str] = field(default_factory=dict)
    position_coverage: Mapping[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    missing: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    records: int = 0
    start_time_us: int = 0
    end_time_us: int = 0

    @property
    def duration_s(self) -> float:
        """Span of the track in seconds (0 with fewer than two samples)."""
        return float(self.time_s[-1] - self.time_s[0]) if len(self.time_s) > 1 else 0.0


class _Samples:
    """What a flight is made of: the tables of the FAST_TYPES read, and per other message
    type (source system/component, time_us, msg) in file order."""

    def __init__(self, tables: Mapping[str, Table]) -> None:
        self.tables = tables
        self.by_type: dict[str, list[tuple[tuple[int, int], int, MAVLink_message]]] = defaultdict(list)
        self.mission_events: list[MAVLink_message] = []  # file order: a transfer is a sequence

    def add(self, time_us: int, msg: MAVLink_message) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        name = msg.get_type()
        self.by_type[name].append((src, time_us, msg))
        if name in _MISSION_TYPES:
            self.mission_events.append(msg)

    def main_stream(self, name: str) -> list[tuple[int, MAVLink_message]]:
        """Samples of ``name`` (a message type) from the system/component that sent most.

        A log of both links (or of several vehicles) can hold the same message from more
        than one sender; mixing them would make the track jump between them.
        """
        rows = self.by_type.get(name, [])
        if not rows:
            return []
        main = Counter(src for src, _, _ in rows).most_common(1)[0][0]
        return [(t, m) for src, t, m in rows if src == main]

    def main_table(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(T,) times_us and (T,) wire values of ``name`` (a table type) from the sender of
        most of them (of those tied, the first heard, as :meth:`main_stream` takes it)."""
        table = self.tables.get(name)
        if table is None:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        senders, first, counts = np.unique(table.source, return_index=True, return_counts=True)
        tied = np.flatnonzero(counts == counts.max())
        main = senders[tied[np.argmin(first[tied])]]
        rows = table.source == main
        return table.time_us[rows], table.values[rows]


def _time_series(times_us: np.ndarray, values: np.ndarray,
                 start_us: int) -> tuple[np.ndarray, np.ndarray]:
    """Sorted by time, one sample per timestamp (the last), finite rows only.

    Parameters
    ----------
    times_us : (T,) int array, microseconds on the log's clock.
    values : (T, D) array.
    start_us : int, the log's first timestamp.

    Returns
    -------
    (T',) seconds since ``start_us`` and (T', D) values.
    """
    if len(times_us) == 0:
        return np.zeros(0), values[:0]
    finite = np.all(np.isfinite(values), axis=1)
    times_us, values = times_us[finite], values[finite]
    order = np.argsort(times_us, kind="stable")
    times_us, values = times_us[order], values[order]
    last_of_each = np.append(times_us[1:] != times_us[:-1], True)
    return (times_us[last_of_each] - start_us) / 1e6, values[last_of_each]


def _columns(values: np.ndarray, *names: str) -> np.ndarray:
    """(T, D) float array of the named wire fields (scalars) side by side."""
    return np.column_stack([values[name].astype(float) for name in names])


def _euler(quaternions: list) -> np.ndarray:
    """(K, 3) roll, pitch, yaw (rad) of (w, x, y, z) rows of Python floats, one by one as
    :func:`hexlink.geometry.quat_to_euler` takes them."""
    return np.array([quat_to_euler(tuple(q)) for q in quaternions], dtype=float).reshape(-1, 3)


_NO_SERIES = (None, np.zeros(0, dtype=np.int64), np.zeros((0, 0)))


def _home(samples: _Samples) -> tuple[tuple[float, float, float] | None, np.ndarray]:
    """Home (lat, lon, alt AMSL) and its local NED x, y, z from the last HOME_POSITION."""
    rows = samples.main_stream("HOME_POSITION")
    if not rows:
        return None, np.zeros(3)
    msg = rows[-1][1]
    home = (msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
    local = np.array([msg.x, msg.y, msg.z], dtype=float)
    return home, np.where(np.isfinite(local), local, 0.0)


def _fixes(values: np.ndarray) -> np.ndarray:
    """Rows of GLOBAL_POSITION_INT values with a fix (0, 0 is how autopilots say "no fix yet")."""
    return (values["lat"] != 0) | (values["lon"] != 0)


def _first_fix(samples: _Samples) -> tuple[float, float, float] | None:
    _, values = samples.main_table("GLOBAL_POSITION_INT")
    fixed = np.flatnonzero(_fixes(values)) if len(values) else np.zeros(0, dtype=np.int64)
    if not len(fixed):
        return None
    first = values[fixed[0]]
    return (int(first["lat"]) / 1e7, int(first["lon"]) / 1e7, int(first["alt"]) / 1000.0)


def _global_track(times: np.ndarray, values: np.ndarray,
                  origin: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """GLOBAL_POSITION_INT rows with a fix, to NED about ``origin``; down from relative_alt."""
    fixed = _fixes(values)
    times, raw = times[fixed], _columns(values[fixed], "lat", "lon", "relative_alt")
    if not len(times):
        return times, np.zeros((0, 3))
    lat, lon, up = raw[:, 0] / 1e7, raw[:, 1] / 1e7, raw[:, 2] / 1000.0
    # Vectorised pymap3d: geometry.geodetic_to_ned is the scalar form of the same call.
    n, e, d = pymap3d.geodetic2ned(lat, lon, origin[2] + up, origin[0], origin[1], origin[2])
    return times, np.column_stack([n, e, d])


# A later source is taken over LOCAL_POSITION_NED only if it covers this much more of the
# flight: both come from the same estimator, at the same rate, and end together in every
# log seen; what differs is when the local one starts (ArduPilot sends it only once its
# EKF has an origin, long after the global one when the vehicle was armed early).
_COVERAGE_MARGIN = 0.05


def _track_candidates(samples: _Samples, home, home_local: np.ndarray, first_fix):
    """Each usable position source: name -> ((T,) times_us, (T, 3) NED m), in
    TRACK_SOURCES order; a source with no finite position is left out."""
    out = {}
    for name in TRACK_SOURCES:
        times, values = samples.main_table(name)
        if not len(times):
            continue
        if name == "GLOBAL_POSITION_INT":
            origin = home or first_fix
            if origin is None:
                continue
            times, ned = _global_track(times, values, origin)
        else:
            ned = _columns(values, "x", "y", "z") - home_local
        if np.isfinite(ned).all(axis=1).any():
            out[name] = (times, ned)
    return out


def _coverage(candidates) -> dict[str, float]:
    """Per source, the fraction of the flight's span (first to last finite position of any
    source) between its own first and last finite position."""
    spans = {}
    for name, (times, ned) in candidates.items():
        finite = times[np.isfinite(ned).all(axis=1)]
        spans[name] = (int(finite.min()), int(finite.max()))
    start = min(a for a, _ in spans.values())
    span = max(b for _, b in spans.values()) - start
    return {name: (1.0 if span == 0 else (b - a) / span) for name, (a, b) in spans.items()}


def _track(samples: _Samples, home, home_local: np.ndarray, first_fix):
    """(source name, (T,) times_us, (T, 3) NED m, coverage by source).

    ODOMETRY, when there is one, is hexlink's plant state: the truth, taken whole. Other
    autopilots' logs have LOCAL_POSITION_NED and GLOBAL_POSITION_INT from one estimator;
    the first of them in TRACK_SOURCES order is taken unless the other covers the flight
    by more (:data:`_COVERAGE_MARGIN`): one source whole, never two joined, so the track
    has no seam and needs no estimated offset between frames. GLOBAL_POSITION_INT is
    converted about HOME_POSITION, the origin the mission's waypoints are placed about.
    """
    candidates = _track_candidates(samples, home, home_local, first_fix)
    if not candidates:
        return (*_NO_SERIES, {})
    coverage = _coverage(candidates)
    if "ODOMETRY" in candidates:
        return ("ODOMETRY", *candidates["ODOMETRY"], coverage)
    names = list(candidates)
    best = names[0]
    for name in names[1:]:
        if coverage[name] > coverage[best] + _COVERAGE_MARGIN:
            best = name
    return (best, *candidates[best], coverage)


def _attitude(samples: _Samples):
    """(source name, (K,) times_us, (K, 3) roll, pitch, yaw rad)."""
    for name in ATTITUDE_SOURCES:
        times, values = samples.main_table(name)
        if not len(times):
            continue
        if name == "ATTITUDE":
            euler = _columns(values, "roll", "pitch", "yaw")
        elif name == "ATTITUDE_QUATERNION":
            euler = _euler(_columns(values, "q1", "q2", "q3", "q4").tolist())
        else:  # ODOMETRY's q: w, x, y, z
            euler = _euler(values["q"].astype(float).tolist())
        if np.isfinite(euler).all(axis=1).any():
            return name, times, euler
    return _NO_SERIES


def _motors(samples: _Samples):
    """(source name, (J,) times_us, (J, M) motor values)."""
    for name in MOTOR_SOURCES:
        times, values = samples.main_table(name)
        if not len(times):
            continue
        if name == "SERVO_OUTPUT_RAW":
            # Port 0, the channels ever used, PWM 1000-2000 us as 0-1.
            port0 = values["port"] == 0
            times = times[port0]
            pwm = _columns(values[port0], *(f"servo{i}_raw" for i in range(1, 9)))
            used = np.flatnonzero(pwm.any(axis=0)) if len(times) else np.zeros(0, dtype=np.int64)
            motors = (pwm[:, used] - 1000.0) / 1000.0
        else:
            field = "actuator" if name == "ACTUATOR_OUTPUT_STATUS" else "controls"
            motors = values[field][:, :_HEXROTOR_MOTORS].astype(float)
        if motors.size:
            return name, times, motors
    return _NO_SERIES


def _mission_item(msg: MAVLink_message) -> MissionItem:
    """A MISSION_ITEM_INT or MISSION_ITEM as a MissionItem in its frame's units."""
    x, y = float(msg.x), float(msg.y)
    if msg.get_type() == "MISSION_ITEM_INT":
        if msg.frame in GLOBAL_FRAMES:
            x, y = x / 1e7, y / 1e7  # degE7
        elif msg.frame != 2:  # MAV_FRAME_MISSION carries raw params 5, 6
            x, y = x / 1e4, y / 1e4  # local frames: metres * 1e4
    return MissionItem(
        command=msg.command, frame=msg.frame, x=x, y=y, z=float(msg.z),
        param1=msg.param1, param2=msg.param2, param3=msg.param3, param4=msg.param4,
        autocontinue=bool(msg.autocontinue),
    )


def _mission(samples: _Samples) -> tuple[MissionItem, ...] | None:
    """The last complete mission transfer: a MISSION_COUNT and then all its items.

    Uploads and downloads look alike in a log (count, then items by seq, repeats allowed),
    so both count. Items seen without a count (ArduPilot ground stations fetch item 0, the
    home, on their own) are not a mission.
    """
    complete = None
    count, items = 0, {}
    for msg in samples.mission_events:
        if getattr(msg, "mission_type", 0) != 0:
            continue
        if msg.get_type() == "MISSION_COUNT":
            count, items = msg.count, {}
            continue
        if msg.seq < count:
            items[msg.seq] = _mission_item(msg)
            if len(items) == count:
                complete = tuple(items[s] for s in range(count))
    return complete


def _autopilot(samples: _Samples) -> int | None:
    for _, _, msg in samples.by_type.get("HEARTBEAT", []):
        if msg.type != _MAV_TYPE_GCS and msg.autopilot != _MAV_AUTOPILOT_INVALID:
            return msg.autopilot
    return None


def _track_notes(name: str, coverage: Mapping[str, float], origin: str) -> list[str]:
    """A sentence when the track is not the first source present, or leaves part out."""
    first = next(n for n in TRACK_SOURCES if n in coverage)
    if name != first:
        return [(f"the track is {name} about {origin}: {first} covers only "
                 f"{coverage[first]:.0%} of the flight, {name} {coverage[name]:.0%}")]
    if coverage[name] < 1.0 - _COVERAGE_MARGIN:
        return [f"the track ({name}) covers only {coverage[name]:.0%} of the flight"]
    return []


def extract_flight(path: str | Path, *, dialect: str = "ardupilotmega") -> Flight:
    """Read a log and return its :class:`Flight`.

    Track from ODOMETRY, else LOCAL_POSITION_NED, else GLOBAL_POSITION_INT, unless the
    global one covers more of the flight's time span (see :func:`_track`); attitude from
    ATTITUDE, else ATTITUDE_QUATERNION, else ODOMETRY; motors from ACTUATOR_OUTPUT_STATUS,
    else HIL_ACTUATOR_CONTROLS (``controls[0..5]``), else SERVO_OUTPUT_RAW (other
    autopilots). What is not there is listed in ``Flight.missing``, never an error.

    Raises
    ------
    TlogError
        The file is not a readable telemetry log (see :func:`read_tlog`).
    """
    reader = read_tlog(path, types=_FLIGHT_TYPES, dialect=dialect)
    tables, records = reader.tables(_TABLE_TYPES)
    samples = _Samples(tables)
    for time_us, msg in records:
        samples.add(time_us, msg)
    start_us = reader.first_time_us or 0
    home, home_local = _home(samples)
    first_fix = _first_fix(samples)
    source: dict[str, str] = {}
    missing: list[str] = []

    track_name, track_times, track_ned, coverage = _track(samples, home, home_local, first_fix)
    time_s, position = _time_series(track_times, track_ned, start_us)
    notes = []
    if track_name:
        source["position"] = track_name
        notes += _track_notes(track_name, coverage, "HOME_POSITION" if home else "the first fix")
    else:
        missing.append("no position track: the log has no ODOMETRY, LOCAL_POSITION_NED or "
                       "GLOBAL_POSITION_INT with a fix")
    att_name, *att = _attitude(samples)
    att_time, attitude = _time_series(*att, start_us)
    if att_name:
        source["attitude"] = att_name
    else:
        missing.append("no attitude: the log has no ATTITUDE, ATTITUDE_QUATERNION or ODOMETRY")
    motor_name, *motor = _motors(samples)
    motor_time, motors = _time_series(*motor, start_us)
    if motor_name:
        source["motors"] = motor_name
    else:
        missing.append("no motor outputs: the log has no ACTUATOR_OUTPUT_STATUS, "
                       "HIL_ACTUATOR_CONTROLS or SERVO_OUTPUT_RAW")
    if home:
        source["home"] = "HOME_POSITION"
    else:
        missing.append("no HOME_POSITION: global positions are taken about the first fix")
    mission = _mission(samples)
    if mission:
        source["mission"] = "MISSION_ITEM_INT" if "MISSION_ITEM_INT" in samples.by_type else "MISSION_ITEM"
    else:
        missing.append("no mission: the log holds no complete mission transfer "
                       "(MISSION_COUNT and all its items)")

    return Flight(
        time_s=_readonly(time_s),
        position_ned_m=_readonly(position.reshape(-1, 3)),
        attitude_time_s=_readonly(att_time),
        attitude_rad=_readonly(attitude.reshape(-1, 3)),
        motor_time_s=_readonly(motor_time),
        motor_thrusts=_readonly(motors if motors.size else np.zeros((0, 0))),
        motor_units=_MOTOR_UNITS.get(motor_name or "", ""),
        mission=mission or (),
        home=home,
        first_fix=first_fix,
        autopilot=_autopilot(samples),
        source=source,
        position_coverage={name: round(c, 4) for name, c in coverage.items()},
        notes=tuple(notes),
        missing=tuple(missing),
        warnings=tuple(reader.warnings),
        records=reader.records + reader.filtered + sum(reader.unknown_ids.values()),
        start_time_us=start_us,
        end_time_us=reader.last_time_us or start_us,
    )
