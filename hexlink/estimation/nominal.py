"""The filter's nominal state and its kinematics, on plain floats (250 Hz hot path).

Sola, "Quaternion kinematics for the error-state Kalman filter" (2017), Section 5: the
nominal state is integrated from the IMU without noise (eq. 260), the error state's mean is
injected into it after each correction (eqs. 282-283). Frames as docs/frames-and-units.md:
position and velocity NED, quaternion body (FRD) to NED, Hamilton, (w, x, y, z); the
attitude error is local (in the body frame): ``q_true = q (x) q{dtheta}``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

__all__ = [
    "Nominal",
    "dcm_rows",
    "inject",
    "propagate",
    "quat_from_rotation_vector",
    "tilt_compensated_yaw",
    "yaw_of",
]

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


class Nominal(NamedTuple):
    """The nominal state (16 numbers that an error of 16 states perturbs).

    position_ned_m, velocity_ned_mps : NED; quaternion : body FRD to NED (w, x, y, z);
    accel_bias_mps2, gyro_bias_radps : the IMU's biases in the body frame (subtracted from
    its readings); baro_bias_m : what the barometer reads above the true height.
    """

    position_ned_m: Vec3
    velocity_ned_mps: Vec3
    quaternion: Quat
    accel_bias_mps2: Vec3
    gyro_bias_radps: Vec3
    baro_bias_m: float


def quat_from_rotation_vector(x: float, y: float, z: float) -> Quat:
    """q{theta} = Exp(theta) of a rotation vector (rad), Sola eq. 101; its first-order
    form below a nanoradian, where the exact one would divide by zero."""
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1.0e-9:
        return (1.0, 0.5 * x, 0.5 * y, 0.5 * z)
    s = math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), x * s, y * s, z * s)


def dcm_rows(q: Quat) -> tuple[float, float, float, float, float, float, float, float, float]:
    """R{q} (body to NED) row by row, Sola eq. 115."""
    w, x, y, z = q
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))


def _times_normalized(q: Quat, d: Quat) -> Quat:
    """q (x) d, renormalised (rounding would otherwise drift the norm)."""
    aw, ax, ay, az = q
    bw, bx, by, bz = d
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:  # keep the scalar part non-negative: q and -q are the same attitude
        n = -n
    return (w * n, x * n, y * n, z * n)


def propagate(
    nominal: Nominal, accel: Vec3, gyro: Vec3, dt: float, gravity: float
) -> tuple[Nominal, Vec3, Vec3]:
    """One IMU step of the nominal state (Sola eq. 260, the biases and the baro offset
    held), with readings already clipped to the sensor's range.

    The readings are means over the interval ``dt`` that ends at the sample, as an IMU
    driver delivers them (delta-angle and delta-velocity over the interval, divided by it:
    :mod:`sim.imu_interval`). The rate is held over the interval, so the attitude moves by
    ``q{w dt}``; the specific force is rotated into NED with the attitude halfway through,
    ``R_mid = R{q (x) q{w dt / 2}}``, Savage's rotation compensation ("Strapdown inertial
    navigation integration algorithm design, part 2", 1998: ``C_{k-1} (dv + 1/2 dtheta x
    dv)``, the same to first order in ``dtheta``) in place of Sola's start-of-step ``R``,
    which rotates a mean force with an attitude up to ``|w| dt`` old.

    Returns the new nominal state, the body-frame rotation vector ``(w_m - w_b) dt`` (rad)
    and the specific-force velocity increment in NED, ``R_mid (a_m - a_b) dt`` (m/s), which
    the covariance propagation accumulates.
    """
    (pn, pe, pd), (vn, ve, vd), q, ab, wb, bb = nominal
    ax = accel[0] - ab[0]
    ay = accel[1] - ab[1]
    az = accel[2] - ab[2]
    tx = (gyro[0] - wb[0]) * dt
    ty = (gyro[1] - wb[1]) * dt
    tz = (gyro[2] - wb[2]) * dt
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = dcm_rows(
        _times_normalized(q, quat_from_rotation_vector(0.5 * tx, 0.5 * ty, 0.5 * tz)))
    dvn = (r00 * ax + r01 * ay + r02 * az) * dt
    dve = (r10 * ax + r11 * ay + r12 * az) * dt
    dvd = (r20 * ax + r21 * ay + r22 * az) * dt
    # a = R_mid (a_m - a_b) + g, with g = (0, 0, +gravity) in NED
    an = dvn
    ae = dve
    ad = dvd + gravity * dt
    position = (pn + (vn + 0.5 * an) * dt, pe + (ve + 0.5 * ae) * dt, pd + (vd + 0.5 * ad) * dt)
    velocity = (vn + an, ve + ae, vd + ad)
    quaternion = _times_normalized(q, quat_from_rotation_vector(tx, ty, tz))
    return Nominal(position, velocity, quaternion, ab, wb, bb), (tx, ty, tz), (dvn, dve, dvd)


def inject(nominal: Nominal, dx: list[float]) -> Nominal:
    """The error state's mean ``dx`` (16 numbers: dp, dv, dtheta, da_b, dw_b, db_baro) added
    to the nominal state, Sola eqs. 282-283: sums, and ``q (x) q{dtheta}`` for the attitude."""
    (pn, pe, pd), (vn, ve, vd), q, ab, wb, bb = nominal
    return Nominal(
        (pn + dx[0], pe + dx[1], pd + dx[2]),
        (vn + dx[3], ve + dx[4], vd + dx[5]),
        _times_normalized(q, quat_from_rotation_vector(dx[6], dx[7], dx[8])),
        (ab[0] + dx[9], ab[1] + dx[10], ab[2] + dx[11]),
        (wb[0] + dx[12], wb[1] + dx[13], wb[2] + dx[14]),
        bb + dx[15],
    )


def yaw_of(q: Quat) -> float:
    """ZYX yaw (rad) of a body-to-NED quaternion."""
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def tilt_compensated_yaw(field: Vec3, roll: float, pitch: float, declination: float) -> float:
    """The yaw (rad) that a body-frame field reading says, levelled with ``roll`` and
    ``pitch``: the field in the yaw-only frame is ``Ry(pitch) Rx(roll) m_body``, its
    heading there is ``declination - yaw``."""
    mx, my, mz = field
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    # Rx(roll) m
    y1 = cr * my - sr * mz
    z1 = sr * my + cr * mz
    # Ry(pitch) (...)
    x2 = cp * mx + sp * z1
    return declination - math.atan2(y1, x2)
