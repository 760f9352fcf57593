"""What the plant sends: the plant outbox (docs/plant-link.md).

:class:`PlantOutbox` owns the plant's MAVLink identity (system 1, ``PLANT_COMPONENT_ID``,
its sequence numbers and, on a signed link, its signing state) and packs everything the
plant says. Its one entry point for the state, :meth:`PlantOutbox.state`, builds the
datagram of one control period; a new message for the companion (a sensor) is one more
packer here and one more line in :meth:`PlantOutbox.state`.

The state datagram, in this order:

* ODOMETRY: ``frame_id`` = ``child_frame_id`` = MAV_FRAME_LOCAL_NED, so position *and
  velocity* are NED (MAVLink reads the velocity in ``child_frame_id``); quaternion body
  (FRD) to NED, w first; body rates FRD; covariances unknown (NaN first element);
  ``reset_counter`` random per plant process (a restarted plant is a reset).
* HIL_STATE_QUATERNION: PX4's form, position as latitude/longitude/altitude about
  ``home`` (flat earth about home: exact to millimetres within kilometres), specific force
  in mG from the velocity change over the control period.
* Wind (``wind`` not calm): the true wind at the state's time (mean + gust + turbulence,
  NED m/s, :meth:`sim.wind.Wind.at`) as WIND_COV, from the plant's wind component
  (``WIND_COMPONENT_ID``, its own sequence numbers, so the plant's own stream is the same in
  calm air and in wind); variances NaN (unknown), accuracies 0 (unknown), ``wind_alt`` the
  vehicle's altitude AMSL. The companion logs it with every plant packet; no controller
  reads it. In calm air nothing is added.
* A STATUSTEXT for each rotor failure that took effect since the last state (and the same
  line on stderr), whatever its source (``--motor-fail`` or an injection).
* With a battery, every 0.5 s of plant time: BATTERY_STATUS (:meth:`PlantOutbox.battery_status`,
  :mod:`hexlink.battery_link`).

Besides: HEARTBEAT at 1 Hz (wall, :class:`sim.plant.PlantServer` says when), and the
answers to commands (:mod:`sim.plant_injections`).

Every value travels as float32 (MAVLink); the plant's own state stays float64 and is never
rounded, so a lockstep run differs from the in-process runner only by what the controller
sees (float32 state, float32 thrust ratios).
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from typing import Any

from hexlink.battery_link import BatteryReading, battery_status
from hexlink.frame_packers import HeadPacker
from hexlink.message_layout import MessageLayout
from hexlink.plant_link import HIL_STATE_LAYOUT, ODOMETRY_LAYOUT, PLANT_COMPONENT_ID
from hexlink.sensor_link import HIL_GPS_LAYOUT, HIL_SENSOR_LAYOUT, hil_gps_values, hil_sensor_values
from hexlink.signing import setup_signing
from hexlink.state import VehicleState
from hexlink.wire import mavlink
from sim.rotors import MotorFailure, describe_failure
from sim.sensors import SensorReadings
from sim.wind import Wind

__all__ = ["DEFAULT_HOME", "WIND_COMPONENT_ID", "PlantOutbox", "flat_earth"]

DEFAULT_HOME = (47.397742, 8.545594, 488.0)  # PX4 SITL's default home (lat, lon, alt AMSL)
WIND_COMPONENT_ID = mavlink.MAV_COMP_ID_USER2  # the world's weather: WIND_COV, in wind only
_WIND_COV = MessageLayout(mavlink.MAVLink_wind_cov_message)
_FRAME_NED = mavlink.MAV_FRAME_LOCAL_NED
_NAN_COVARIANCE = (math.nan,) + (0.0,) * 20
_RESET_COUNTER_IN_TAIL = 44  # ODOMETRY's tail: covariances (42), frame_id, child_frame_id, reset_counter, ...
# The plant link's layouts, from its one codec (the companion packs and reads the same).
_ODOMETRY = ODOMETRY_LAYOUT
_HIL_STATE = HIL_STATE_LAYOUT
_G0 = 9.80665  # mG of HIL_STATE_QUATERNION
_EARTH_A = 6378137.0  # WGS84
_EARTH_E2 = 6.69437999014e-3


class PlantOutbox:
    """The plant's MAVLink sender (module docstring).

    Parameters
    ----------
    home : (lat_deg, lon_deg, alt_amsl_m) of NED (0, 0, 0), for HIL_STATE_QUATERNION.
    period_s : the control period (s), over which the specific force is taken.
    gravity_mps2 : the airframe's gravity (m/s^2).
    wind : the true wind, sent as WIND_COV; None in calm air (nothing sent).
    signing_key : 32-byte MAVLink 2 signing key, or None for an unsigned link.
    say : where one-line notices go (a rotor failure's sentence).
    """

    def __init__(self, *, home: tuple[float, float, float], period_s: float, gravity_mps2: float,
                 wind: Wind | None, signing_key: bytes | None, say: Callable[[str], None]):
        self.say = say
        self.period_s = period_s
        self.gravity_mps2 = gravity_mps2
        # ODOMETRY's reset_counter: drawn per plant process, so that a companion sees a
        # restarted plant as a reset even when the new plant's clock has passed the old one.
        self.reset_counter = random.SystemRandom().randrange(256)
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=PLANT_COMPONENT_ID)
        if signing_key is not None:
            # The timestamp starts at 0 here (no clock in this class) and follows the wall
            # clock through PlantServer.sync_signing_clock.
            setup_signing(self.mav, signing_key, unix_time_s=0.0)
        self.signing = self.mav.signing if signing_key is not None else None
        self._geo = flat_earth(home)
        self._previous_velocity = (0.0, 0.0, 0.0)
        self._wind = wind
        self._wind_seq = 0
        self._announced = 0  # failures already announced
        self._odometry: HeadPacker | None = None  # made at the first state

    # --- the state datagram -------------------------------------------------------------

    def state(self, s: VehicleState, time_us: int, time_s: float, failures: Sequence[MotorFailure]) -> bytes:
        """The datagram of the state ``s`` at ``time_us`` (= ``time_s``), given the rotor
        failures that took effect so far (module docstring: what, in which order).

        Every control period: each of the state's tuples is read once, ODOMETRY is packed
        from its 14 varying values (:class:`hexlink.frame_packers.HeadPacker`: the
        covariances, frames, reset counter and quality are packed once), and the integer
        fields of HIL_STATE_QUATERNION are rounded inline (:func:`_int16`'s rule)."""
        n, e, d = s.position_ned_m
        vn, ve, vd = velocity = s.velocity_ned_mps
        p, q, r = s.body_rates_radps
        qw, qx, qy, qz = s.quaternion
        lat, lon, alt = self._geo(n, e, d)
        mav = self.mav
        seq = mav.seq
        system = mav.srcSystem
        signing = self.signing
        odometry = self._odometry
        if odometry is None or odometry.tail[_RESET_COUNTER_IN_TAIL] != self.reset_counter:
            odometry = self._odometry_packer()
        out = odometry.pack(seq, system, PLANT_COMPONENT_ID, time_us, n, e, d, qw, qx, qy, qz, vn, ve, vd, p, q, r,
                            signing=signing)
        # HIL_STATE_QUATERNION: specific force (mG) from the velocity change over the period
        # (_specific_force_body, written out: this runs every control period).
        period = self.period_s
        pvn, pve, pvd = self._previous_velocity
        a0, a1, a2 = (vn - pvn) / period, (ve - pve) / period, (vd - pvd) / period
        a2 -= self.gravity_mps2
        ax = (1 - 2 * (qy * qy + qz * qz)) * a0 + 2 * (qx * qy + qw * qz) * a1 + 2 * (qx * qz - qw * qy) * a2
        ay = 2 * (qx * qy - qw * qz) * a0 + (1 - 2 * (qx * qx + qz * qz)) * a1 + 2 * (qy * qz + qw * qx) * a2
        az = 2 * (qx * qz + qw * qy) * a0 + 2 * (qy * qz - qw * qx) * a1 + (1 - 2 * (qx * qx + qy * qy)) * a2
        self._previous_velocity = velocity
        speed_cmps = math.sqrt(vn * vn + ve * ve + vd * vd) * 100.0
        speed = round(speed_cmps) if 0.0 <= speed_cmps <= 65535.0 else _uint16(speed_cmps)
        vn, ve, vd = vn * 100.0, ve * 100.0, vd * 100.0
        ax, ay, az = ax * 1000.0 / _G0, ay * 1000.0 / _G0, az * 1000.0 / _G0
        out += _HIL_STATE.pack(
            (seq + 1) & 0xFF, system, PLANT_COMPONENT_ID, time_us, qw, qx, qy, qz, p, q, r, lat, lon, alt,
            round(vn) if -32768.0 <= vn <= 32767.0 else _int16(vn),
            round(ve) if -32768.0 <= ve <= 32767.0 else _int16(ve),
            round(vd) if -32768.0 <= vd <= 32767.0 else _int16(vd), speed, speed,
            round(ax) if -32768.0 <= ax <= 32767.0 else _int16(ax),
            round(ay) if -32768.0 <= ay <= 32767.0 else _int16(ay),
            round(az) if -32768.0 <= az <= 32767.0 else _int16(az), signing=signing)
        mav.seq = (seq + 2) & 0xFF
        if self._wind is not None:
            out += self._wind_cov(self._wind, time_us, time_s, alt)
        if self._announced < len(failures):
            out += self._failures(failures)
        return out

    def _odometry_packer(self) -> HeadPacker:
        """ODOMETRY's packer for the present reset counter (made again if it changed)."""
        packer = self._odometry
        if packer is None or packer.tail[_RESET_COUNTER_IN_TAIL] != self.reset_counter:
            packer = self._odometry = HeadPacker(_ODOMETRY, 14, (
                *_NAN_COVARIANCE, *_NAN_COVARIANCE, _FRAME_NED, _FRAME_NED, self.reset_counter,
                mavlink.MAV_ESTIMATOR_TYPE_NAIVE, 100))
        return packer

    def sensors(self, readings: SensorReadings) -> bytes:
        """HIL_SENSOR of one control step's samples, and HIL_GPS when a fix arrived with them
        (hexlink.sensor_link: the messages of PX4's simulator link), after the state's other
        messages in its datagram."""
        if readings.imu is None:
            return b""
        out = self._pack_fast(HIL_SENSOR_LAYOUT, *hil_sensor_values(readings.imu, readings.mag, readings.baro))
        if readings.gps is not None:
            out += self._pack_fast(HIL_GPS_LAYOUT, *hil_gps_values(readings.gps))
        return out

    def _wind_cov(self, wind: Wind, t_us: int, time_s: float, alt_mm: int) -> bytes:
        wn, we, wd = wind.at(time_s)
        data = _WIND_COV.pack(self._wind_seq, self.mav.srcSystem, WIND_COMPONENT_ID, t_us, wn, we, wd,
                              math.nan, math.nan, alt_mm / 1000.0, 0.0, 0.0, signing=self.signing)
        self._wind_seq = (self._wind_seq + 1) & 0xFF
        return data

    def _failures(self, failures: Sequence[MotorFailure]) -> bytes:
        out = b""
        while self._announced < len(failures):
            failure = failures[self._announced]
            self._announced += 1
            self.say(f"hexsim plant: {describe_failure(failure)}")
            text = describe_failure(failure).encode("ascii")
            out += self.pack(self.mav.statustext_encode(mavlink.MAV_SEVERITY_WARNING, text, 0, 0))
        return out

    def _specific_force_body(self, velocity: tuple[float, float, float], w: float, x: float, y: float,
                             z: float) -> tuple[float, float, float]:
        """What an accelerometer reads (FRD, m/s^2): R^T (a - g), a from the last period
        (``velocity`` NED m/s now, ``w, x, y, z`` the body-to-NED quaternion)."""
        period = self.period_s
        a = [(v - pv) / period for v, pv in zip(velocity, self._previous_velocity)]
        a[2] -= self.gravity_mps2
        # Rows of R^T are the columns of R (body axes in NED).
        return (
            (1 - 2 * (y * y + z * z)) * a[0] + 2 * (x * y + w * z) * a[1] + 2 * (x * z - w * y) * a[2],
            2 * (x * y - w * z) * a[0] + (1 - 2 * (x * x + z * z)) * a[1] + 2 * (y * z + w * x) * a[2],
            2 * (x * z + w * y) * a[0] + 2 * (y * z - w * x) * a[1] + (1 - 2 * (x * x + y * y)) * a[2],
        )

    # --- other messages -----------------------------------------------------------------

    def heartbeat(self) -> bytes:
        return self.pack(self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE))

    def battery_status(self, reading: BatteryReading) -> bytes:
        """BATTERY_STATUS of the plant's battery (:mod:`hexlink.battery_link`), appended to a
        state datagram at a low rate (:class:`sim.plant.PlantServer` says when)."""
        return self.pack(battery_status(reading))

    def pack(self, msg: Any) -> bytes:
        """A pymavlink message from the plant (signed on a signed link)."""
        data: bytes = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return data

    def _pack_fast(self, layout: MessageLayout, *values: Any) -> bytes:
        mav = self.mav
        data = layout.pack(mav.seq, mav.srcSystem, PLANT_COMPONENT_ID, *values, signing=self.signing)
        mav.seq = (mav.seq + 1) & 0xFF
        return data


def _int16(v: float) -> int:
    return max(-32768, min(32767, round(v))) if math.isfinite(v) else 0


def _uint16(v: float) -> int:
    return max(0, min(65535, round(v))) if math.isfinite(v) else 0


def flat_earth(home: tuple[float, float, float]) -> Callable[[float, float, float], tuple[int, int, int]]:
    """NED metres about ``home`` -> (lat degE7, lon degE7, alt mm AMSL), WGS84 radii at home."""
    lat0, lon0, alt0 = home
    s = math.sin(math.radians(lat0))
    w = math.sqrt(1.0 - _EARTH_E2 * s * s)
    meridian = _EARTH_A * (1.0 - _EARTH_E2) / (w * w * w) + alt0
    normal = (_EARTH_A / w + alt0) * math.cos(math.radians(lat0))
    deg_per_m_lat = math.degrees(1.0 / meridian)
    deg_per_m_lon = math.degrees(1.0 / normal) if normal > 1e-6 else 0.0

    def geo(n: float, e: float, d: float) -> tuple[int, int, int]:
        lat = lat0 + n * deg_per_m_lat
        lon = lon0 + e * deg_per_m_lon
        return round(lat * 1e7), round(lon * 1e7), round((alt0 - d) * 1000.0)

    return geo
