"""Frames, rotations and angle helpers shared by the companion and the plant.

Conventions (docs/frames-and-units.md): world frame NED, body frame FRD, radians. Quaternions
are Hamilton, scalar first, rotating body vectors into the world frame. Euler angles are
the aerospace ZYX sequence (yaw psi, pitch theta, roll gamma/phi), as MAVLink's ATTITUDE.

Everything here works on plain floats and tuples: these run in the 1 kHz plant and the
250 Hz controller, where numpy's per-call overhead would dominate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pymap3d

__all__ = [
    "LocalGeodetic",
    "Quat",
    "Vec3",
    "body_rates_to_euler_rates",
    "euler_rates_to_body_rates",
    "euler_to_quat",
    "geodetic_to_ned",
    "ned_to_geodetic",
    "quat_conjugate",
    "quat_multiply",
    "quat_normalize",
    "quat_rotate",
    "quat_to_dcm",
    "quat_to_euler",
    "wrap_pi",
]

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # (w, x, y, z)

_TWO_PI = 2.0 * math.pi


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % _TWO_PI - math.pi


def euler_to_quat(roll: float, pitch: float, yaw: float) -> Quat:
    """ZYX Euler angles (rad) to a body-to-NED quaternion (w, x, y, z)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_to_euler(q: Sequence[float]) -> Vec3:
    """Body-to-NED quaternion (w, x, y, z) to ZYX Euler angles (roll, pitch, yaw) in rad."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sin_pitch = 2.0 * (w * y - z * x)
    pitch = math.asin(max(-1.0, min(1.0, sin_pitch)))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_to_dcm(q: Sequence[float]) -> tuple[Vec3, Vec3, Vec3]:
    """Rotation matrix R (body to world) of a unit quaternion, as three row tuples."""
    w, x, y, z = q
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


def quat_rotate(q: Sequence[float], v: Sequence[float]) -> Vec3:
    """``v`` (body) in the world frame: R(q) v for a unit quaternion (body to world)."""
    r0, r1, r2 = quat_to_dcm(q)
    return (r0[0] * v[0] + r0[1] * v[1] + r0[2] * v[2],
            r1[0] * v[0] + r1[1] * v[1] + r1[2] * v[2],
            r2[0] * v[0] + r2[1] * v[1] + r2[2] * v[2])


def quat_multiply(a: Sequence[float], b: Sequence[float]) -> Quat:
    """Hamilton product a * b."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_conjugate(q: Sequence[float]) -> Quat:
    """Inverse of a unit quaternion."""
    return (q[0], -q[1], -q[2], -q[3])


def quat_normalize(q: Sequence[float]) -> Quat:
    """Scale a quaternion to unit length."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def euler_rates_to_body_rates(
    roll: float, pitch: float, roll_rate: float, pitch_rate: float, yaw_rate: float
) -> tuple[float, float, float]:
    """ZYX Euler angle rates to body rates (p, q, r) in rad/s (exact kinematics)."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    p = roll_rate - sp * yaw_rate
    q = cr * pitch_rate + sr * cp * yaw_rate
    r = -sr * pitch_rate + cr * cp * yaw_rate
    return p, q, r


def body_rates_to_euler_rates(
    roll: float, pitch: float, p: float, q: float, r: float
) -> tuple[float, float, float]:
    """Body rates (p, q, r) to ZYX Euler rates (roll, pitch, yaw) in rad/s.

    Singular at pitch = +-90 deg, which neither planar controller ever commands (tilt is
    limited to 40 deg).
    """
    sr, cr = math.sin(roll), math.cos(roll)
    cp = math.cos(pitch)
    tp = math.tan(pitch)
    roll_rate = p + (q * sr + r * cr) * tp
    pitch_rate = q * cr - r * sr
    yaw_rate = (q * sr + r * cr) / cp
    return roll_rate, pitch_rate, yaw_rate


def geodetic_to_ned(
    lat_deg: float, lon_deg: float, alt_m: float, home: Sequence[float]
) -> Vec3:
    """Geodetic point to local NED metres about ``home`` = (lat_deg, lon_deg, alt_m).

    Both altitudes must be on the same datum (both AMSL, or both relative to home).

    pymap3d's ``geodetic2ned`` (WGS-84: both points to ECEF, the difference rotated into
    the local frame) written out on floats, operation for operation, so that it gives the
    same bits (tests/test_geodetic.py) in a few microseconds instead of hundreds: the filter
    fuses every GPS fix through it. Its one ``hypot`` stays numpy's, which rounds
    differently from ``math.hypot``.
    """
    x1, y1, z1 = _ecef(lat_deg, lon_deg, alt_m)
    x2, y2, z2 = _ecef(home[0], home[1], home[2])
    u, v, w = x1 - x2, y1 - y2, z1 - z2
    lat0, lon0 = math.radians(home[0]), math.radians(home[1])
    t = math.cos(lon0) * u + math.sin(lon0) * v
    east = -math.sin(lon0) * u + math.cos(lon0) * v
    up = math.cos(lat0) * t + math.sin(lat0) * w
    north = -math.sin(lat0) * t + math.cos(lat0) * w
    return north, east, -up


def _ecef(lat_deg: float, lon_deg: float, alt_m: float) -> Vec3:
    """pymap3d's ``geodetic2ecef`` on WGS-84, as it computes it (N from the hypot)."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    a, b = _WGS84_A, _WGS84_B
    prime = a ** 2 / float(np.hypot(a * math.cos(lat), b * math.sin(lat)))
    x = (prime + alt_m) * math.cos(lat) * math.cos(lon)
    y = (prime + alt_m) * math.cos(lat) * math.sin(lon)
    z = (prime * (b / a) ** 2 + alt_m) * math.sin(lat)
    return x, y, z


def ned_to_geodetic(
    north_m: float, east_m: float, down_m: float, home: Sequence[float]
) -> Vec3:
    """Local NED metres about ``home`` back to (lat_deg, lon_deg, alt_m)."""
    lat, lon, alt = pymap3d.ned2geodetic(north_m, east_m, down_m, home[0], home[1], home[2])
    return float(lat), float(lon), float(alt)


# WGS-84 (NIMA TR8350.2): semi-major axis, semi-minor axis as pymap3d gives it, first
# eccentricity squared.
_WGS84_A = 6378137.0
_WGS84_B = 6356752.31424518
_WGS84_E2 = (1.0 / 298.257223563) * (2.0 - 1.0 / 298.257223563)


class LocalGeodetic:
    """NED metres about ``home`` (lat deg, lon deg, alt m) -> (lat deg, lon deg, alt m) on
    WGS-84, as :func:`ned_to_geodetic` (pymap3d: NED -> ECEF by the local rotation, ECEF ->
    geodetic) to 1e-12 deg and 0.1 um, in a few microseconds where pymap3d takes hundreds
    (numpy on scalars): the GPS model and the telemetry's positions.

    ECEF -> geodetic by the fixed-point iteration ``lat = atan2(z + e^2 N(lat) sin(lat), p)``
    from home's latitude; its error shrinks by about e^2 = 0.0067 per round, so a few rounds
    reach the last bit for any point near the earth's surface.
    """

    def __init__(self, home: Sequence[float]) -> None:
        lat, lon = math.radians(home[0]), math.radians(home[1])
        self.home_lat_rad = lat
        sl, cl = math.sin(lat), math.cos(lat)
        so, co = math.sin(lon), math.cos(lon)
        n0 = _WGS84_A / math.sqrt(1.0 - _WGS84_E2 * sl * sl)
        h = float(home[2])
        self._origin = ((n0 + h) * cl * co, (n0 + h) * cl * so, (n0 * (1.0 - _WGS84_E2) + h) * sl)
        # Columns: the north, east and down axes of home in ECEF.
        self._north = (-sl * co, -sl * so, cl)
        self._east = (-so, co, 0.0)
        self._down = (-cl * co, -cl * so, -sl)

    def __call__(self, n: float, e: float, d: float) -> tuple[float, float, float]:
        o, un, ue, ud = self._origin, self._north, self._east, self._down
        x = o[0] + un[0] * n + ue[0] * e + ud[0] * d
        y = o[1] + un[1] * n + ue[1] * e + ud[1] * d
        z = o[2] + un[2] * n + ud[2] * d
        p = math.sqrt(x * x + y * y)
        lat = self.home_lat_rad
        for _ in range(10):
            s = math.sin(lat)
            prime = _WGS84_A / math.sqrt(1.0 - _WGS84_E2 * s * s)
            nxt = math.atan2(z + _WGS84_E2 * prime * s, p)
            if abs(nxt - lat) < 1e-15:
                lat = nxt
                break
            lat = nxt
        s, c = math.sin(lat), math.cos(lat)
        alt = p * c + z * s - _WGS84_A * math.sqrt(1.0 - _WGS84_E2 * s * s)
        return math.degrees(lat), math.degrees(math.atan2(y, x)), alt
