"""HIL_SENSOR and HIL_GPS, the sensor messages of PX4's simulator link, both ways.

The plant (``sim/plant.py``, or any simulator speaking PX4's HIL protocol) sends what the
vehicle's sensors measured; the companion's navigation filter reads it. Packers take the
shared sample types (:mod:`hexlink.measurements`) and give packets (or the wire values for
a caller that packs with its own :class:`~hexlink.wire.MessageLayout`); readers take a
message's wire-order values (:meth:`MessageLayout.unpack`) and give the samples back.

HIL_SENSOR (one per control step, at the IMU sample's time)
    ``time_usec``: the sample time (plant time, us). ``xacc..zacc``: specific force, body
    FRD, m/s^2 (about (0, 0, -9.81) at rest, level); ``xgyro..zgyro``: body rates FRD, rad/s;
    ``xmag..zmag``: the field in the body frame, gauss; ``abs_pressure``: static pressure,
    hPa; ``pressure_alt``: pressure altitude, m AMSL; ``temperature``: degC (the standard
    atmosphere's at that altitude); ``diff_pressure``: not measured (0). ``fields_updated``
    says which fields hold a new measurement (HIL_SENSOR_UPDATED_FLAGS): accelerometer and
    gyroscope always, the magnetometer's three bits and the barometer's (absolute pressure,
    pressure altitude, temperature) only in the messages where a sample was due; a field not
    flagged is 0 and is not a measurement. ``id``: 0 (one sensor set).

HIL_GPS (at the GPS rate, each one ``latency`` after the time it is valid for)
    ``time_usec``: the fix's *time of validity* (plant time, us), not the time it is sent:
    the plant sends it when it arrives, late, as a real receiver's solution reaches the
    flight controller late, and the filter needs the measurement's own time to fuse it
    where it belongs. ``lat``, ``lon``: degE7; ``alt``: mm AMSL; ``eph``, ``epv``: the
    receiver's horizontal / vertical accuracy, cm (1 sigma; MAVLink's text says HDOP / VDOP
    times 100, PX4's simulator link reads them as cm, and so do we); ``vel``: ground speed,
    cm/s; ``vn``, ``ve``, ``vd``: cm/s; ``cog``: course over ground, cdeg 0..35999;
    ``fix_type``: GPS_FIX_TYPE; ``satellites_visible``; ``id`` 0; ``yaw`` 0 (not given).

Bad values: a reader refuses (returns None) a HIL_SENSOR whose flagged fields are not
finite (NaN, inf) or whose pressure is not positive, and a HIL_GPS without a position
(latitude or longitude out of range) or without an accuracy (``eph`` / ``epv`` unknown,
UINT16_MAX), counting each refusal in the :class:`SensorDrops` it is given: such a
message is counted and dropped, never fed to the filter. Packers never raise: a value
float32 cannot hold travels as an infinity, an integer field is clamped to its type (a
NaN one becomes MAVLink's "unknown").
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from hexlink.atmosphere import pressure_altitude_m, pressure_hpa, temperature_c
from hexlink.measurements import BaroSample, GpsFix, ImuSample, MagSample
from hexlink.message_layout import MessageLayout
from hexlink.wire import mavlink

__all__ = [
    "BARO_FIELDS",
    "HIL_GPS_ID",
    "HIL_GPS_LAYOUT",
    "HIL_SENSOR_ID",
    "HIL_SENSOR_LAYOUT",
    "IMU_FIELDS",
    "MAG_FIELDS",
    "SensorDrops",
    "as_carried",
    "hil_gps_values",
    "hil_sensor_values",
    "pack_hil_gps",
    "pack_hil_sensor",
    "read_hil_gps",
    "read_hil_sensor",
]

HIL_SENSOR_ID: int = mavlink.MAVLINK_MSG_ID_HIL_SENSOR
HIL_GPS_ID: int = mavlink.MAVLINK_MSG_ID_HIL_GPS
HIL_SENSOR_LAYOUT = MessageLayout(mavlink.MAVLink_hil_sensor_message)
HIL_GPS_LAYOUT = MessageLayout(mavlink.MAVLink_hil_gps_message)

IMU_FIELDS: int = (mavlink.HIL_SENSOR_UPDATED_XACC | mavlink.HIL_SENSOR_UPDATED_YACC
                   | mavlink.HIL_SENSOR_UPDATED_ZACC | mavlink.HIL_SENSOR_UPDATED_XGYRO
                   | mavlink.HIL_SENSOR_UPDATED_YGYRO | mavlink.HIL_SENSOR_UPDATED_ZGYRO)
"""``fields_updated`` bits of an IMU sample (accelerometer and gyroscope, 0x3F)."""
MAG_FIELDS: int = (mavlink.HIL_SENSOR_UPDATED_XMAG | mavlink.HIL_SENSOR_UPDATED_YMAG
                   | mavlink.HIL_SENSOR_UPDATED_ZMAG)
"""``fields_updated`` bits of a magnetometer sample (0x1C0)."""
_ABS_PRESSURE: int = mavlink.HIL_SENSOR_UPDATED_ABS_PRESSURE
_PRESSURE_ALT: int = mavlink.HIL_SENSOR_UPDATED_PRESSURE_ALT
_TEMPERATURE: int = mavlink.HIL_SENSOR_UPDATED_TEMPERATURE
BARO_FIELDS: int = _ABS_PRESSURE | _PRESSURE_ALT | _TEMPERATURE
"""``fields_updated`` bits of a barometer sample (0x1A00)."""

_FLOAT32_MAX = 3.4028234663852886e38
_UINT16_UNKNOWN = 0xFFFF
_INT16_MAX = 0x7FFF
_INT32_MAX = 0x7FFFFFFF
_UINT64_MAX = (1 << 64) - 1
_NO_MAG = (0.0, 0.0, 0.0)
# HIL_SENSOR in wire order: time_usec, xacc, yacc, zacc, xgyro, ygyro, zgyro, xmag, ymag,
# zmag, abs_pressure, diff_pressure, pressure_alt, temperature, fields_updated, id.
_FIELDS_UPDATED = 14
# HIL_GPS in wire order: time_usec, lat, lon, alt, eph, epv, vel, vn, ve, vd, cog,
# fix_type, satellites_visible, id, yaw.


@dataclass
class SensorDrops:
    """The counting hook of the readers: how many messages each refused (module docstring)."""

    hil_sensor: int = 0
    hil_gps: int = 0


# --- HIL_SENSOR ---------------------------------------------------------------------------


def hil_sensor_values(imu: ImuSample, mag: MagSample | None = None, baro: BaroSample | None = None) -> tuple:
    """HIL_SENSOR's values in wire order (:data:`HIL_SENSOR_LAYOUT`) for one IMU sample and
    the magnetometer and barometer samples taken with it (None: none due); stamped with the
    IMU sample's time."""
    flags = IMU_FIELDS
    mx, my, mz = _NO_MAG
    if mag is not None:
        flags |= MAG_FIELDS
        mx, my, mz = mag.field_gauss
    pressure = altitude = temperature = 0.0
    if baro is not None:
        flags |= BARO_FIELDS
        pressure, altitude = baro.pressure_hpa, baro.pressure_altitude_m
        temperature = temperature_c(altitude)
    ax, ay, az = imu.accel_mps2
    gx, gy, gz = imu.gyro_radps
    return (_time_us(imu.time_s), ax, ay, az, gx, gy, gz, mx, my, mz, pressure, 0.0, altitude,
            temperature, flags, 0)


def pack_hil_sensor(mav, imu: ImuSample, mag: MagSample | None = None, baro: BaroSample | None = None,
                    *, component: int | None = None) -> bytes:
    """HIL_SENSOR of :func:`hil_sensor_values`, packed with ``mav``'s identity (its
    component, or ``component``) and next sequence number (``mav.seq`` moves on), signed
    when ``mav`` signs."""
    return _pack(mav, HIL_SENSOR_LAYOUT, hil_sensor_values(imu, mag, baro), component)


def read_hil_sensor(fields: tuple, drops: SensorDrops | None = None
                    ) -> tuple[ImuSample | None, MagSample | None, BaroSample | None] | None:
    """HIL_SENSOR's wire-order values -> (IMU, magnetometer, barometer) samples, each None
    where ``fields_updated`` does not flag all of its fields; None for a message with a
    flagged field that is not finite or a pressure that is not positive (counted in
    ``drops``).

    A barometer is read from ``pressure_alt`` and ``abs_pressure``; a sender that flags only
    one of them has the other derived by the standard atmosphere. Values are float32's, as
    they travelled.
    """
    flags = fields[_FIELDS_UPDATED]
    t_s = fields[0] / 1e6
    imu = mag = baro = None
    ok = True
    if flags & IMU_FIELDS == IMU_FIELDS:
        ax, ay, az, gx, gy, gz = fields[1], fields[2], fields[3], fields[4], fields[5], fields[6]
        ok = _finite6(ax, ay, az, gx, gy, gz)
        imu = ImuSample(t_s, (ax, ay, az), (gx, gy, gz))
    if flags & MAG_FIELDS == MAG_FIELDS:
        mx, my, mz = fields[7], fields[8], fields[9]
        ok = ok and _finite6(mx, my, mz, 0.0, 0.0, 0.0)
        mag = MagSample(t_s, (mx, my, mz))
    if ok and flags & (_ABS_PRESSURE | _PRESSURE_ALT):
        pressure, altitude = fields[10], fields[12]
        if flags & _PRESSURE_ALT == 0:
            ok = math.isfinite(pressure) and pressure > 0.0
            if ok:
                altitude = pressure_altitude_m(pressure)
        elif flags & _ABS_PRESSURE == 0:
            # Below the tropopause only: the standard atmosphere's pressure is real there.
            ok = math.isfinite(altitude) and -5000.0 < altitude < 11000.0
            if ok:
                pressure = pressure_hpa(altitude)
        else:
            ok = math.isfinite(pressure) and pressure > 0.0 and math.isfinite(altitude)
        baro = BaroSample(t_s, altitude, pressure)
    if not ok:
        if drops is not None:
            drops.hil_sensor += 1
        return None
    return imu, mag, baro


def as_carried(imu: ImuSample, mag: MagSample | None = None, baro: BaroSample | None = None,
               fix: GpsFix | None = None) -> tuple[ImuSample, MagSample | None, BaroSample | None, GpsFix | None]:
    """The samples as the companion reads them after HIL_SENSOR and HIL_GPS carried them
    (float32 fields, degE7, mm, cm/s), without packets: what an in-process run feeds its
    filter, so that it sees what the SITL pair's companion sees. A sample the readers
    would drop (not finite) comes back None (the IMU sample: as it was, unrounded)."""
    read = read_hil_sensor(HIL_SENSOR_LAYOUT.struct.unpack(HIL_SENSOR_LAYOUT.struct.pack(
        *hil_sensor_values(imu, mag, baro))))
    carried_imu, carried_mag, carried_baro = read if read is not None else (imu, None, None)
    carried_fix = None
    if fix is not None:
        carried_fix = read_hil_gps(HIL_GPS_LAYOUT.struct.unpack(HIL_GPS_LAYOUT.struct.pack(*hil_gps_values(fix))))
    return carried_imu or imu, carried_mag, carried_baro, carried_fix


def _finite6(a: float, b: float, c: float, d: float, e: float, f: float) -> bool:
    # x - x is 0.0 for a finite x, NaN for NaN and inf: one test for all six.
    return (a - a) + (b - b) + (c - c) + (d - d) + (e - e) + (f - f) == 0.0


# --- HIL_GPS ------------------------------------------------------------------------------


def hil_gps_values(fix: GpsFix) -> tuple:
    """HIL_GPS's values in wire order (:data:`HIL_GPS_LAYOUT`) for one fix, stamped with
    its time of validity (module docstring). A fix with a position or velocity that is not
    finite travels without a position (latitude and longitude INT32_MAX), which
    :func:`read_hil_gps` drops."""
    vn, ve, vd = fix.velocity_ned_mps
    lat, lon, alt = fix.latitude_deg * 1e7, fix.longitude_deg * 1e7, fix.altitude_m * 1000.0
    speed = math.hypot(vn, ve)
    if not _finite6(lat, lon, alt, vn, ve, vd):
        lat = lon = float(_INT32_MAX)
        vn = ve = vd = speed = 0.0
    # The course of a fix that moves by at least the wire's 1 cm/s; 0 at rest.
    cog = round(math.degrees(math.atan2(ve, vn)) * 100.0) % 36000 if speed >= 0.005 else 0
    return (_time_us(fix.time_s), _int32(lat), _int32(lon), _int32(alt),
            _uint16(fix.eph_m * 100.0), _uint16(fix.epv_m * 100.0), _uint16(speed * 100.0),
            _int16(vn * 100.0), _int16(ve * 100.0), _int16(vd * 100.0), cog,
            _uint8(fix.fix_type, 0), _uint8(fix.satellites, 255), 0, 0)


def pack_hil_gps(mav, fix: GpsFix, *, component: int | None = None) -> bytes:
    """HIL_GPS of :func:`hil_gps_values`, packed as :func:`pack_hil_sensor` packs."""
    return _pack(mav, HIL_GPS_LAYOUT, hil_gps_values(fix), component)


def read_hil_gps(fields: tuple, drops: SensorDrops | None = None) -> GpsFix | None:
    """HIL_GPS's wire-order values -> the :class:`GpsFix` (``time_s`` its time of validity);
    None for a message without a position (latitude beyond +-90 deg, longitude beyond +-180
    deg) or without an accuracy (``eph`` or ``epv`` UINT16_MAX), counted in ``drops``.

    A fix type below 3D is returned as sent: whether to use it is the filter's call.
    ``satellites_visible`` 255 (unknown) reads 0.
    """
    lat, lon, eph, epv = fields[1], fields[2], fields[4], fields[5]
    if (not -900_000_000 <= lat <= 900_000_000 or not -1_800_000_000 <= lon <= 1_800_000_000
            or eph == _UINT16_UNKNOWN or epv == _UINT16_UNKNOWN):
        if drops is not None:
            drops.hil_gps += 1
        return None
    satellites = fields[12]
    return GpsFix(fields[0] / 1e6, lat / 1e7, lon / 1e7, fields[3] / 1000.0,
                  (fields[7] / 100.0, fields[8] / 100.0, fields[9] / 100.0), eph / 100.0, epv / 100.0,
                  fields[11], 0 if satellites == 255 else satellites)


# --- packing ------------------------------------------------------------------------------


def _pack(mav, layout: MessageLayout, values: tuple, component: int | None) -> bytes:
    signing = mav.signing if mav.signing.sign_outgoing else None
    comp = mav.srcComponent if component is None else component
    try:
        data = layout.pack(mav.seq, mav.srcSystem, comp, *values, signing=signing)
    except (OverflowError, struct.error):  # a float beyond float32: it travels as an infinity
        values = tuple(_float32_range(v) for v in values)
        data = layout.pack(mav.seq, mav.srcSystem, comp, *values, signing=signing)
    mav.seq = (mav.seq + 1) & 0xFF
    return data


def _float32_range(v: object) -> object:
    if isinstance(v, float) and math.isfinite(v) and abs(v) > _FLOAT32_MAX:
        return math.copysign(math.inf, v)
    return v


def _time_us(t_s: float) -> int:
    """``t_s`` in whole microseconds within uint64 (0 for a time that is not a positive number)."""
    if not math.isfinite(t_s) or t_s <= 0.0:
        return 0
    if t_s >= _UINT64_MAX / 1e6:  # t_s * 1e6 may overflow to inf: the uint64's last microsecond
        return _UINT64_MAX
    return min(round(t_s * 1e6), _UINT64_MAX)


def _int32(v: float) -> int:
    if math.isnan(v):  # a fix whose position is unknown travels with its altitude as 0
        return 0
    return _INT32_MAX if v >= _INT32_MAX else -_INT32_MAX - 1 if v <= -_INT32_MAX - 1 else round(v)


def _int16(v: float) -> int:
    if not math.isfinite(v):
        return 0
    return _INT16_MAX if v >= _INT16_MAX else -_INT16_MAX - 1 if v <= -_INT16_MAX - 1 else round(v)


def _uint16(v: float) -> int:
    """An unsigned 16-bit field; NaN and what does not fit are UINT16_MAX, "unknown"."""
    if not (0.0 <= v < _UINT16_UNKNOWN - 0.5):
        return 0 if v < 0.0 else _UINT16_UNKNOWN
    return round(v)


def _uint8(v: int, otherwise: int) -> int:
    return v if isinstance(v, int) and 0 <= v <= 255 else otherwise
