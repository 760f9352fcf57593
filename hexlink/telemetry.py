"""What the vehicle tells ground stations: message builders and the stream scheduler.

Builders are pure functions from the vehicle's state to one pymavlink message (messages
without a target: telemetry is for every peer). :class:`TelemetryScheduler` decides which
streams are due at a given time, at PX4's ground-station rates (docs/mavlink.md#telemetry)
unless SET_MESSAGE_INTERVAL said otherwise; it never reads a clock.

Units on the wire are MAVLink's: degE7, millimetres, cm/s, centidegrees where the message
says so. Motor outputs are PX4's (:mod:`hexlink.motor_outputs`): ACTUATOR_OUTPUT_STATUS
carries the six motors' normalised outputs (thrust / thrust_max: 0..1 for a motor that only
pushes, -1..1 for a reversible one), motors 1..6 in ``actuator[0..5]`` and ``active`` =
0b111111; SERVO_OUTPUT_RAW the PWM pulse widths they stand for.

PROTOCOL_VERSION (id 300) is not in pymavlink 2.4.50's dialects:
:class:`MAVLink_protocol_version_message` is its definition, in pymavlink's own shape, so
that it packs and signs like any other message (and a parser that registers it in its
``mavlink_map`` decodes and checks it).
"""

from __future__ import annotations

import functools
import math
import struct
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

from pymavlink.dialects.v20 import common as mavlink2

from hexlink import __version__
from hexlink.battery_link import BatteryReading
from hexlink.geometry import LocalGeodetic, quat_to_euler
from hexlink.motor_outputs import throttle_percent
from hexlink.state import VehicleState

__all__ = [
    "CAPABILITIES",
    "DEFAULT_RATES_HZ",
    "MOTOR_COUNT",
    "STATUSTEXT_CHUNK",
    "MAVLink_protocol_version_message",
    "TelemetryScheduler",
    "actuator_output_status",
    "altitude",
    "attitude",
    "attitude_quaternion",
    "autopilot_version",
    "extended_sys_state",
    "flight_sw_version",
    "global_position_int",
    "gps_global_origin",
    "heartbeat",
    "home_position",
    "local_position_ned",
    "message_interval",
    "ping_reply",
    "protocol_version",
    "servo_output_raw",
    "statustext",
    "sys_status",
    "vfr_hud",
]

MOTOR_COUNT = 6
STATUSTEXT_CHUNK = 50  # characters per STATUSTEXT

MSG_HEARTBEAT = mavlink2.MAVLINK_MSG_ID_HEARTBEAT
MSG_SYS_STATUS = mavlink2.MAVLINK_MSG_ID_SYS_STATUS
MSG_GLOBAL_POSITION_INT = mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
MSG_LOCAL_POSITION_NED = mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED
MSG_ATTITUDE = mavlink2.MAVLINK_MSG_ID_ATTITUDE
MSG_ATTITUDE_QUATERNION = mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
MSG_EXTENDED_SYS_STATE = mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE
MSG_HOME_POSITION = mavlink2.MAVLINK_MSG_ID_HOME_POSITION
MSG_ACTUATOR_OUTPUT_STATUS = mavlink2.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS
MSG_MISSION_CURRENT = mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT
MSG_VFR_HUD = mavlink2.MAVLINK_MSG_ID_VFR_HUD
MSG_ALTITUDE = mavlink2.MAVLINK_MSG_ID_ALTITUDE
MSG_SERVO_OUTPUT_RAW = mavlink2.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW
MSG_BATTERY_STATUS = mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS
MSG_PROTOCOL_VERSION = 300
MSG_AVAILABLE_MODES = 435
MSG_CURRENT_MODE = 436
MSG_GPS_GLOBAL_ORIGIN = mavlink2.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN

@functools.lru_cache(maxsize=8)
def _geodetic(home: tuple[float, ...]) -> LocalGeodetic:
    """The NED -> geodetic conversion about ``home``, made once per home: the streams call
    it about ten times a second (pymap3d's ned2geodetic costs hundreds of microseconds)."""
    return LocalGeodetic(home)


DEFAULT_RATES_HZ: Mapping[int, float] = {
    MSG_HEARTBEAT: 1.0,
    MSG_SYS_STATUS: 1.0,
    MSG_EXTENDED_SYS_STATE: 1.0,
    MSG_MISSION_CURRENT: 1.0,
    MSG_HOME_POSITION: 0.5,
    MSG_GLOBAL_POSITION_INT: 5.0,
    MSG_LOCAL_POSITION_NED: 5.0,
    MSG_ATTITUDE: 10.0,
    MSG_ATTITUDE_QUATERNION: 10.0,
    MSG_ACTUATOR_OUTPUT_STATUS: 10.0,
    # PX4's "normal" (ground station) MAVLink mode for the rest.
    MSG_VFR_HUD: 4.0,
    MSG_ALTITUDE: 1.0,
    MSG_SERVO_OUTPUT_RAW: 1.0,
    MSG_BATTERY_STATUS: 0.5,  # only with a battery (hexlink.vehicle.battery_monitor)
    # PX4 streams it at 0.5 Hz; here it is off until asked for (SET_MESSAGE_INTERVAL):
    # pymavlink's common dialect, and with it MAVProxy and pymavlink scripts, cannot decode
    # it, and an undecodable message cannot have its signature checked there either.
    MSG_CURRENT_MODE: 0.0,
}
"""Stream rates (Hz) by message id, in the order streams go out when due together."""

# What the vehicle really does: missions as MISSION_ITEM and MISSION_ITEM_INT, COMMAND_INT,
# float parameters, MAVLink 2. Not fence or rally (those lists stay empty), not offboard
# setpoints, and no integer parameter encoding (every parameter is REAL32).
CAPABILITIES = (
    mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)

# SYS_STATUS sensors that the state source stands for: the plant's state (or an estimator
# fed by these) is what gyro, accelerometer, magnetometer and GPS would give.
_STATE_SENSORS = (
    mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink2.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink2.MAV_SYS_STATUS_AHRS
)
_PREARM = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
_GEOFENCE = mavlink2.MAV_SYS_STATUS_GEOFENCE
_BATTERY = mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY

_UINT16_MAX = 0xFFFF
_INT16_MAX = 2**15 - 1
_INT32_MAX = 2**31 - 1


def _clamp_int(value: float, limit: int) -> int:
    if not math.isfinite(value):
        return 0
    return max(-limit, min(limit, round(value)))


# -- builders ------------------------------------------------------------------------------


def heartbeat(custom_mode: int, armed: bool, system_status: int) -> mavlink2.MAVLink_message:
    """HEARTBEAT: a PX4 hexarotor; ``base_mode`` CUSTOM_MODE_ENABLED, + SAFETY_ARMED if armed.

    Parameters
    ----------
    custom_mode : int
        PX4's ``main << 16 | sub << 24``.
    armed : bool
    system_status : int
        MAV_STATE (STANDBY, ACTIVE, CRITICAL).
    """
    base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        base |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    return mavlink2.MAVLink_heartbeat_message(
        mavlink2.MAV_TYPE_HEXAROTOR, mavlink2.MAV_AUTOPILOT_PX4, base, custom_mode,
        system_status, 3,
    )


def sys_status(state_valid: bool, armable: bool, *, fence_present: bool = False,
               fence_healthy: bool = True, battery: BatteryReading | None = None,
               battery_healthy: bool = True,
               sensors: tuple[int, int] | None = None) -> mavlink2.MAVLink_message:
    """SYS_STATUS with honest health bits.

    Gyro, accelerometer, magnetometer, GPS and AHRS are present and enabled always and
    healthy while the state is valid; PREARM_CHECK is healthy when arming would succeed.
    ``sensors`` (present = enabled, healthy), when given, replaces those sensor bits (the
    navigation filter's view, :mod:`hexlink.vehicle.navigation_health`).
    The geofence is present and enabled only when the vehicle has one (``fence_present``),
    and healthy unless breached; without a fence its health bit stays set, because MAVProxy
    reports a breach for a clear one. Battery fields say "not measured" without a
    ``battery``; with one, its voltage (mV), current (cA) and remaining charge (%), and the
    battery sensor present, enabled and healthy unless ``battery_healthy`` is False (the
    vehicle says so from its critical level on).
    """
    sensors_present = _STATE_SENSORS if sensors is None else sensors[0]
    present = sensors_present | _PREARM | (_GEOFENCE if fence_present else 0)
    health = _GEOFENCE if fence_healthy or not fence_present else 0
    if sensors is not None:
        health |= sensors[1] & sensors_present
    elif state_valid:
        health |= _STATE_SENSORS
    if armable:
        health |= _PREARM
    voltage_mv, current_ca, remaining = _UINT16_MAX, -1, -1
    if battery is not None:
        present |= _BATTERY
        if battery_healthy:
            health |= _BATTERY
        voltage_mv = _clamp_int(battery.voltage_v * 1000.0, _UINT16_MAX - 1) if math.isfinite(
            battery.voltage_v) else _UINT16_MAX
        voltage_mv = max(0, voltage_mv)
        current_ca = max(-1, _clamp_int(battery.current_a * 100.0, _INT16_MAX)) if math.isfinite(
            battery.current_a) else -1
        remaining = max(0, min(100, round(battery.remaining * 100.0))) if math.isfinite(battery.remaining) else -1
    return mavlink2.MAVLink_sys_status_message(
        present, present, health, 0, voltage_mv, current_ca, remaining, 0, 0, 0, 0, 0, 0,
    )


def extended_sys_state(landed_state: int) -> mavlink2.MAVLink_message:
    """EXTENDED_SYS_STATE: MAV_LANDED_STATE (the only source of MAVSDK's ``in_air``)."""
    return mavlink2.MAVLink_extended_sys_state_message(
        mavlink2.MAV_VTOL_STATE_UNDEFINED, landed_state)


def global_position_int(
    state: VehicleState, home: tuple[float, float, float], time_boot_ms: int
) -> mavlink2.MAVLink_message:
    """GLOBAL_POSITION_INT from the NED state about ``home`` = (lat_deg, lon_deg, alt_amsl_m).

    ``alt`` is mm AMSL, ``relative_alt`` mm above home, velocities cm/s NED, ``hdg`` the
    yaw in centidegrees 0..35999.
    """
    north, east, down = state.position_ned_m
    lat, lon, alt_amsl = _geodetic(tuple(home))(north, east, down)
    vn, ve, vd = state.velocity_ned_mps
    _, _, yaw = quat_to_euler(state.quaternion)
    hdg = round(math.degrees(yaw) * 100.0) % 36000 if math.isfinite(yaw) else _UINT16_MAX
    return mavlink2.MAVLink_global_position_int_message(
        time_boot_ms & 0xFFFFFFFF,
        _clamp_int(lat * 1e7, _INT32_MAX),
        _clamp_int(lon * 1e7, _INT32_MAX),
        _clamp_int(alt_amsl * 1000.0, _INT32_MAX),
        _clamp_int(-down * 1000.0, _INT32_MAX),
        _clamp_int(vn * 100.0, _INT16_MAX),
        _clamp_int(ve * 100.0, _INT16_MAX),
        _clamp_int(vd * 100.0, _INT16_MAX),
        hdg,
    )


def local_position_ned(state: VehicleState, time_boot_ms: int) -> mavlink2.MAVLink_message:
    """LOCAL_POSITION_NED: metres and m/s about home."""
    return mavlink2.MAVLink_local_position_ned_message(
        time_boot_ms & 0xFFFFFFFF, *state.position_ned_m, *state.velocity_ned_mps)


def attitude(state: VehicleState, time_boot_ms: int) -> mavlink2.MAVLink_message:
    """ATTITUDE: ZYX Euler angles (rad) and body rates p, q, r (rad/s)."""
    roll, pitch, yaw = quat_to_euler(state.quaternion)
    return mavlink2.MAVLink_attitude_message(
        time_boot_ms & 0xFFFFFFFF, roll, pitch, yaw, *state.body_rates_radps)


def attitude_quaternion(state: VehicleState, time_boot_ms: int) -> mavlink2.MAVLink_message:
    """ATTITUDE_QUATERNION: body-to-NED (w, x, y, z) and body rates (rad/s)."""
    return mavlink2.MAVLink_attitude_quaternion_message(
        time_boot_ms & 0xFFFFFFFF, *state.quaternion, *state.body_rates_radps, [0.0] * 4)


def home_position(home: tuple[float, float, float], time_usec: int,
                  home_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> mavlink2.MAVLink_message:
    """HOME_POSITION: degE7 and mm AMSL of the home at ``home_ned_m`` about the local origin
    ``home`` (lat_deg, lon_deg, alt_amsl_m), which x, y, z give: the origin itself (all 0)
    unless DO_SET_HOME or SET_HOME_POSITION moved the home."""
    north, east, down = home_ned_m
    lat, lon, alt = home if home_ned_m == (0.0, 0.0, 0.0) else _geodetic(tuple(home))(north, east, down)
    return mavlink2.MAVLink_home_position_message(
        _clamp_int(lat * 1e7, _INT32_MAX), _clamp_int(lon * 1e7, _INT32_MAX),
        _clamp_int(alt * 1000.0, _INT32_MAX), north, east, down, [1.0, 0.0, 0.0, 0.0],
        0.0, 0.0, 0.0, time_usec,
    )


def gps_global_origin(home: tuple[float, float, float], time_usec: int) -> mavlink2.MAVLink_message:
    """GPS_GLOBAL_ORIGIN: degE7 and mm AMSL. The local frame's origin is home (HOME_POSITION's
    x = y = z = 0), where PX4 SITL's EKF origin is too (MAVSDK's ``get_gps_global_origin``)."""
    lat, lon, alt = home
    return mavlink2.MAVLink_gps_global_origin_message(
        _clamp_int(lat * 1e7, _INT32_MAX), _clamp_int(lon * 1e7, _INT32_MAX),
        _clamp_int(alt * 1000.0, _INT32_MAX), time_usec)


def actuator_output_status(outputs: Sequence[float], time_usec: int) -> mavlink2.MAVLink_message:
    """ACTUATOR_OUTPUT_STATUS: the motors' normalised outputs in ``actuator[0..5]``
    (:func:`hexlink.motor_outputs.normalised_outputs`)."""
    values = [float(u) for u in list(outputs)[:MOTOR_COUNT]]
    active = (1 << len(values)) - 1
    return mavlink2.MAVLink_actuator_output_status_message(
        time_usec, active, values + [0.0] * (32 - len(values)))


def servo_output_raw(pwm_us: Sequence[int], time_usec: int) -> mavlink2.MAVLink_message:
    """SERVO_OUTPUT_RAW of port 0: the motors' pulse widths (us) in ``servo1..6_raw``
    (:func:`hexlink.motor_outputs.pwm_outputs`), the channels without a motor 0."""
    raw = [max(0, min(_UINT16_MAX, int(p))) for p in list(pwm_us)[:MOTOR_COUNT]]
    raw += [0] * (16 - len(raw))
    return mavlink2.MAVLink_servo_output_raw_message(time_usec & 0xFFFFFFFF, 0, *raw)


def vfr_hud(state: VehicleState, home: tuple[float, float, float],
            outputs: Sequence[float] | None) -> mavlink2.MAVLink_message:
    """VFR_HUD: airspeed = groundspeed (there is no airspeed sensor, as PX4 reports it
    then), the horizontal speed (m/s), heading (deg 0..359), throttle (%,
    :func:`hexlink.motor_outputs.throttle_percent`; 0 before the first control step),
    altitude AMSL (m) and climb rate (m/s, up positive)."""
    north, east, down = state.position_ned_m
    vn, ve, vd = state.velocity_ned_mps
    ground = math.hypot(vn, ve)
    _, _, yaw = quat_to_euler(state.quaternion)
    heading = round(math.degrees(yaw)) % 360 if math.isfinite(yaw) else 0
    _, _, alt_amsl = _geodetic(tuple(home))(north, east, down)
    throttle = throttle_percent(outputs) if outputs else 0
    return mavlink2.MAVLink_vfr_hud_message(ground, ground, heading, throttle, alt_amsl, -vd)


def altitude(state: VehicleState, home: tuple[float, float, float],
             time_usec: int) -> mavlink2.MAVLink_message:
    """ALTITUDE (m): monotonic and AMSL the altitude above mean sea level (one source that
    never jumps: the state), local and relative the height above home (home is the local
    origin), terrain and bottom clearance NaN (no terrain data, no range finder)."""
    north, east, down = state.position_ned_m
    _, _, alt_amsl = _geodetic(tuple(home))(north, east, down)
    return mavlink2.MAVLink_altitude_message(
        time_usec, alt_amsl, alt_amsl, -down, -down, math.nan, math.nan)


def ping_reply(ping: mavlink2.MAVLink_message) -> mavlink2.MAVLink_message:
    """The answer to a PING request (``target_system`` 0): the same ``time_usec`` and
    ``seq``, addressed to its sender, which is how PX4 answers (mavlink.io's ping
    service)."""
    return mavlink2.MAVLink_ping_message(
        ping.time_usec, ping.seq, ping.get_srcSystem(), ping.get_srcComponent())


def statustext(text: str, severity: int = mavlink2.MAV_SEVERITY_INFO,
               chunk_id: int = 0) -> list[mavlink2.MAVLink_message]:
    """STATUSTEXT for ``text``: one message, or 50-character chunks sharing ``chunk_id``.

    MAVLink 2 splits longer texts into chunks numbered by ``chunk_seq``; the last chunk is
    shorter than 50 characters (an empty one follows a text of exact multiples), which is
    how a receiver knows the text ended. ``chunk_id`` must be non-zero for chunked texts.
    """
    data = text.encode("ascii", errors="replace")
    if len(data) <= STATUSTEXT_CHUNK:
        return [mavlink2.MAVLink_statustext_message(severity, data, 0, 0)]
    if chunk_id == 0:
        raise ValueError("a chunked STATUSTEXT needs a non-zero chunk_id")
    chunks = [data[i:i + STATUSTEXT_CHUNK] for i in range(0, len(data), STATUSTEXT_CHUNK)]
    if len(chunks[-1]) == STATUSTEXT_CHUNK:
        chunks.append(b"")
    return [mavlink2.MAVLink_statustext_message(severity, chunk, chunk_id & 0xFFFF, seq & 0xFF)
            for seq, chunk in enumerate(chunks)]


def flight_sw_version(version: str = __version__) -> int:
    """``major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE_DEV``."""
    parts = [int(p) if p.isdigit() else 0 for p in version.split(".")[:3]]
    parts += [0] * (3 - len(parts))
    major, minor, patch = (min(255, p) for p in parts)
    return major << 24 | minor << 16 | patch << 8 | mavlink2.FIRMWARE_VERSION_TYPE_DEV


def autopilot_version(system_id: int) -> mavlink2.MAVLink_message:
    """AUTOPILOT_VERSION: the capabilities hexlink has and its version; ``uid`` = system id."""
    return mavlink2.MAVLink_autopilot_version_message(
        CAPABILITIES, flight_sw_version(), 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
        system_id, [0] * 18,
    )


class MAVLink_protocol_version_message(mavlink2.MAVLink_message):
    """PROTOCOL_VERSION (id 300): the MAVLink versions spoken and the hashes of the
    definitions and library (zeros: not known). Fields and ``crc_extra`` as in MAVLink's
    definition of it (a test recomputes the CRC extra from the fields). The class
    attributes are those pymavlink's parser reads (``mavlink_map``)."""

    id = MSG_PROTOCOL_VERSION
    msgname = "PROTOCOL_VERSION"
    fieldnames: ClassVar[list[str]] = [
        "version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
    ordered_fieldnames: ClassVar[list[str]] = fieldnames
    fieldtypes: ClassVar[list[str]] = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    fielddisplays_by_name: ClassVar[dict[str, str]] = {}
    fieldenums_by_name: ClassVar[dict[str, str]] = {}
    fieldunits_by_name: ClassVar[dict[str, str]] = {}
    native_format = bytearray(b"<HHHBB")
    orders: ClassVar[list[int]] = [0, 1, 2, 3, 4]
    lengths: ClassVar[list[int]] = [1, 1, 1, 8, 8]
    array_lengths: ClassVar[list[int]] = [0, 0, 0, 8, 8]
    crc_extra = 217
    unpacker = struct.Struct("<HHH8B8B")
    instance_field = None
    instance_offset = -1

    def __init__(self, version: int, min_version: int, max_version: int,
                 spec_version_hash: Sequence[int], library_version_hash: Sequence[int]) -> None:
        mavlink2.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.version = version
        self.min_version = min_version
        self.max_version = max_version
        self.spec_version_hash = list(spec_version_hash)
        self.library_version_hash = list(library_version_hash)

    def pack(self, mav: Any, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(self.version, self.min_version, self.max_version,
                                     *self.spec_version_hash, *self.library_version_hash)
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


def protocol_version() -> MAVLink_protocol_version_message:
    """PROTOCOL_VERSION as PX4 sends it on MAVLink 2: version 200, from 100 to 200."""
    return MAVLink_protocol_version_message(200, 100, 200, [0] * 8, [0] * 8)


def message_interval(msg_id: int, interval_us: int) -> mavlink2.MAVLink_message:
    """MESSAGE_INTERVAL: the answer to GET_MESSAGE_INTERVAL (-1 disabled, 0 unsupported)."""
    return mavlink2.MAVLink_message_interval_message(msg_id, interval_us)


# -- scheduling ----------------------------------------------------------------------------


class TelemetryScheduler:
    """Which streams are due, given the time; rates adjustable per message id.

    Each stream keeps its next due time and advances by whole periods, so the average
    rate is exact whatever the tick spacing (call :meth:`due` at least as often as the
    fastest stream); after a gap longer than a period it restarts from now rather than
    sending a burst.

    Parameters
    ----------
    rates_hz : mapping of message id to Hz, optional
        Default rates; :data:`DEFAULT_RATES_HZ` when None.
    """

    def __init__(self, rates_hz: Mapping[int, float] | None = None) -> None:
        self._defaults = dict(DEFAULT_RATES_HZ if rates_hz is None else rates_hz)
        self._period_s: dict[int, float | None] = {
            msg_id: (1.0 / hz if hz > 0.0 else None) for msg_id, hz in self._defaults.items()
        }
        self._next_s: dict[int, float | None] = {msg_id: None for msg_id in self._defaults}

    @property
    def streams(self) -> tuple[int, ...]:
        """Message ids that can be streamed (whether enabled or not)."""
        return tuple(self._defaults)

    def add_stream(self, msg_id: int, rate_hz: float) -> None:
        """Make ``msg_id`` a stream, at ``rate_hz`` by default (0: off until asked for); a
        stream it already is keeps its rates."""
        if msg_id in self._defaults:
            return
        self._defaults[msg_id] = rate_hz
        self._period_s[msg_id] = 1.0 / rate_hz if rate_hz > 0.0 else None
        self._next_s[msg_id] = None

    def interval_us(self, msg_id: int) -> int:
        """The stream's interval in microseconds: -1 disabled, 0 not a stream."""
        if msg_id not in self._period_s:
            return 0
        period = self._period_s[msg_id]
        return -1 if period is None else round(period * 1e6)

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL: -1 disables, 0 restores the default, > 0 sets the period.

        Returns False (nothing changed) for a message that is not a stream or a
        non-finite or otherwise meaningless interval.
        """
        if msg_id not in self._defaults or not math.isfinite(interval_us):
            return False
        if interval_us == -1:
            self._period_s[msg_id] = None
        elif interval_us == 0:
            hz = self._defaults[msg_id]
            self._period_s[msg_id] = 1.0 / hz if hz > 0.0 else None
        elif interval_us > 0:
            self._period_s[msg_id] = interval_us * 1e-6
        else:
            return False
        self._next_s[msg_id] = None  # start the new rate now
        return True

    def due(self, now_s: float) -> list[int]:
        """Message ids due at ``now_s``, in :data:`DEFAULT_RATES_HZ` order; each is then
        scheduled one period later."""
        due = []
        for msg_id, period in self._period_s.items():
            if period is None:
                continue
            next_s = self._next_s[msg_id]
            # A clock that went back (a restarted plant) restarts the stream too.
            if next_s is None or next_s - now_s > period:
                next_s = now_s
            if now_s >= next_s:
                due.append(msg_id)
                late = now_s - next_s >= period
                self._next_s[msg_id] = (now_s if late else next_s) + period
            else:
                self._next_s[msg_id] = next_s
        return due
