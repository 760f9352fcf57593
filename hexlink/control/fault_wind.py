"""The omni rotor-failure detector's wind estimate (:mod:`hexlink.control.fault_detection`,
step 2): the horizontal wind that makes the body-drag model explain the residual force.

The autopilots estimate the wind without an airspeed sensor from the drag the same way
(PX4's ``Ekf::fuseDrag``, EKF/drag_fusion.cpp; ArduPilot's
``NavEKF3_core::FuseDragForces``): here the thrusts are known, so the residual force is the
drag the model lacks, and one Gauss-Newton step of the drag model ``D(u) = K |u| u`` per
period, taken at ``dt / wind_time_constant_s`` of its length, is a slow observer of it
(Chen and Patton, *Robust Model-Based Fault Diagnosis for Dynamic Systems*, 1999, ch. 3).
The detector decides when it may learn (no rotor's evidence gathering, no moment in the
residual); these are the two pure steps. Written out on floats: the compiled build keeps
them unboxed. Also the two kernels the detector shares with it (a vector into the body, a
six-term dot product).
"""

from __future__ import annotations

import math

from hexlink.control.rotor_prediction import Six

__all__ = ["WIND_MIN_AIRSPEED_MPS", "dot6", "finite", "lag_band_n", "learn_wind", "to_body", "wind_correction"]

Vec3 = tuple[float, float, float]
_ZERO3: Vec3 = (0.0, 0.0, 0.0)

WIND_MIN_AIRSPEED_MPS = 5.0
"""The drag's slope is taken as never below its slope at this airspeed (m/s): that slope
vanishes with the airspeed (:func:`wind_correction`)."""


def lag_band_n(slow: Six, fast: Six) -> float:
    """The widest gap (N) between the rotors' mean thrust over the period through the
    slowest and the fastest lag the detector allows for (step 1's band).

    While a command changes, the thrust the rotors gave depends on a lag known only to a
    factor, and the residual force of such a period is the model's, not the air's: learnt
    as drag at hover (where the drag's slope is small) it made metres per second of wind in
    still air out of each of seed 001's attitude steps, with a detector that believed the
    rotors twice as fast as they were, until a false alarm. The estimate learns only where
    this gap is below ``wind_moment_gate_n``, the residual a drag can make."""
    widest = 0.0
    for i in range(6):
        gap = abs(slow[i] - fast[i])
        if gap > widest:
            widest = gap
    return widest


def learn_wind(wind: Vec3, correction: Vec3, dt: float, rate: float, limit: float) -> Vec3:
    """One period of the wind estimate: a step of ``dt * rate`` (``rate`` = 1 /
    ``wind_time_constant_s``) along the Newton correction, the result held within ``limit``
    (m/s, ``wind_limit_mps``); the estimate as it was if the step is not finite."""
    gain = dt * rate
    if gain > 1.0:
        gain = 1.0
    wn = wind[0] + gain * correction[0]
    we = wind[1] + gain * correction[1]
    wd = wind[2] + gain * correction[2]
    size = math.sqrt(wn * wn + we * we + wd * wd)
    if size > limit:
        scale = limit / size
        wn, we, wd = wn * scale, we * scale, wd * scale
    if not finite(wn + we + wd):
        return wind
    return wn, we, wd


def wind_correction(
    gamma_force: tuple[Six, Six, Six], drag_coeffs: Vec3,
    fx: float, fy: float, fz: float, ux: float, uy: float, uz: float, speed: float, mean: Six,
    qw0: float, qx0: float, qy0: float, qz0: float, qw1: float, qx1: float, qy1: float, qz1: float,
) -> Vec3:
    """The change of the horizontal wind (NED, m/s; down 0) that makes the drag model
    explain the period's residual force: one Gauss-Newton step on ``D(u) = K |u| u`` at
    the body airspeed ``u = v - w`` (step 2).

    ``fx, fy, fz`` is the thrust force seen (body, N; the drag at the current wind taken
    off), ``mean`` the thrusts predicted, ``gamma_force`` the rows of Gamma (eq. 9's
    forward map) that give their force, ``drag_coeffs`` K per body axis; the two
    attitudes are the period's ends: their difference ``e`` is the drag the model
    lacks. Moving the wind by ``dw`` moves the drag by ``-J dw``, ``J = K (|u| I + u u' /
    |u|)``; with ``A`` J's columns along north and east (in the body), the step solves
    ``A'A dw = -A'e``. The slope's ``|u| I`` is taken at no less than
    ``WIND_MIN_AIRSPEED_MPS``: at zero airspeed J vanishes (a hover where the estimate
    is still zero would never learn the wind it hovers in), and a smaller step than
    Newton's there only slows the estimate where the drag is small anyway.
    """
    gx, gy, gz = gamma_force
    ex = fx - dot6(gx, mean[0], mean[1], mean[2], mean[3], mean[4], mean[5])
    ey = fy - dot6(gy, mean[0], mean[1], mean[2], mean[3], mean[4], mean[5])
    ez = fz - dot6(gz, mean[0], mean[1], mean[2], mean[3], mean[4], mean[5])
    kx, ky, kz = drag_coeffs
    # North and east in the body at the period's mean attitude (as the force was taken).
    nx0, ny0, nz0 = to_body(qw0, qx0, qy0, qz0, 1.0, 0.0, 0.0)
    nx1, ny1, nz1 = to_body(qw1, qx1, qy1, qz1, 1.0, 0.0, 0.0)
    ox0, oy0, oz0 = to_body(qw0, qx0, qy0, qz0, 0.0, 1.0, 0.0)
    ox1, oy1, oz1 = to_body(qw1, qx1, qy1, qz1, 0.0, 1.0, 0.0)
    nx, ny, nz = 0.5 * (nx0 + nx1), 0.5 * (ny0 + ny1), 0.5 * (nz0 + nz1)
    ox, oy, oz = 0.5 * (ox0 + ox1), 0.5 * (oy0 + oy1), 0.5 * (oz0 + oz1)
    inv = 1.0 / speed if speed > 0.0 else 0.0
    an = (ux * nx + uy * ny + uz * nz) * inv
    ae = (ux * ox + uy * oy + uz * oz) * inv
    # J's columns: K (|u| n + u (u . n) / |u|), |u| floored in the first term.
    sl = speed if speed > WIND_MIN_AIRSPEED_MPS else WIND_MIN_AIRSPEED_MPS
    jnx, jny, jnz = kx * (sl * nx + an * ux), ky * (sl * ny + an * uy), kz * (sl * nz + an * uz)
    jex, jey, jez = kx * (sl * ox + ae * ux), ky * (sl * oy + ae * uy), kz * (sl * oz + ae * uz)
    a11 = jnx * jnx + jny * jny + jnz * jnz
    a12 = jnx * jex + jny * jey + jnz * jez
    a22 = jex * jex + jey * jey + jez * jez
    b1 = -(jnx * ex + jny * ey + jnz * ez)
    b2 = -(jex * ex + jey * ey + jez * ez)
    det = a11 * a22 - a12 * a12
    if not det > 0.0:
        return _ZERO3
    return (a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det, 0.0


def to_body(w: float, x: float, y: float, z: float, vn: float, ve: float, vd: float) -> tuple[float, float, float]:
    """``R^T v`` for the body-to-NED quaternion (w, x, y, z): a turn by its conjugate."""
    # With u = -(x, y, z): t = 2 u x v, R^T v = v + w t + u x t (no 3x3 matrix needed).
    tx = 2.0 * (ve * z - vd * y)
    ty = 2.0 * (vd * x - vn * z)
    tz = 2.0 * (vn * y - ve * x)
    return (
        vn + w * tx - (y * tz - z * ty),
        ve + w * ty - (z * tx - x * tz),
        vd + w * tz - (x * ty - y * tx),
    )


def finite(x: float) -> bool:
    """math.isfinite, which the compiled build would call through Python (isinf and isnan
    it compiles to C)."""
    return not (math.isinf(x) or math.isnan(x))


def dot6(row: Six, a: float, b: float, c: float, d: float, e: float, f: float) -> float:
    return row[0] * a + row[1] * b + row[2] * c + row[3] * d + row[4] * e + row[5] * f
