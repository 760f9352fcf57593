"""What an IMU delivers for one sample: the mean specific force and the mean body rate over
the sample interval, from the true state at the interval's two ends.

A flight controller's IMU does not report the instantaneous acceleration and rate: its
driver integrates the sensor's kHz output into a delta-velocity and a delta-angle over each
sample interval (PX4: ``sensors/vehicle_imu`` with ``IntegratorConing``, the delta-angle
coning-compensated; ArduPilot: ``AP_InertialSensor``'s delta_velocity / delta_angle), and
the estimator takes those increments, or the same divided by the interval. Savage,
"Strapdown inertial navigation integration algorithm design, part 2: velocity and position
algorithms" (J. Guidance, Control and Dynamics 21(2), 1998), gives the velocity update
``v_k = v_{k-1} + C_{k-1} (dv + 1/2 dtheta x dv + sculling) + g T``: the body-frame
increment rotated into NED with the attitude at the interval's start plus the
rotation-compensation term, which to the same order is the attitude halfway through the
interval, ``C_mid = C_{k-1} Exp(dtheta / 2)``.

The plant knows the truth at each end of the interval, so it gives the increments exactly
as a perfect integrating IMU would, to that order:

* delta-angle: the rotation vector of the body's rotation over the interval,
  ``dtheta = Log(q0* (x) q1)`` (what a coning-compensated integrator reconstructs);
* delta-velocity: ``dv = C_mid^T (v1 - v0 - g T)``, ``g = (0, 0, +g)`` NED, the velocity
  change's specific-force part in the body frame halfway through. The velocity change
  holds everything that moved the vehicle between the two states, every physics substep
  and the ground's impulse at a touchdown (the plant stops the vehicle within one physics
  step, which no instantaneous sample sees).

The sample is ``(dv / T, dtheta / T)``: m/s^2 and rad/s, what HIL_SENSOR carries. For a
constant body rate and acceleration the rotation vector is exact and the delta-velocity's
error is of order ``(|w| T)^2 / 24`` of the force (7e-7 at 1 rad/s and 4 ms). An
estimator that predicts with ``C_mid`` (:func:`hexlink.estimation.nominal.propagate`)
recovers ``v1 - v0`` from the sample exactly (to rounding) when its attitude is the
truth's.

Frames as docs/frames-and-units.md: quaternions body FRD to NED, Hamilton, (w, x, y, z).
Plain floats throughout (compiled with the sensor models, setup.py).
"""

from __future__ import annotations

import math

__all__ = ["interval_means", "rotation_vector"]

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


def rotation_vector(q0: Quat, q1: Quat) -> Vec3:
    """``Log(q0* (x) q1)``: the body-frame rotation vector (rad) that takes attitude ``q0``
    to ``q1`` (Sola, "Quaternion kinematics for the error-state Kalman filter", 2017, eq.
    105), the shorter way round; ``q0`` and ``q1`` need not be unit."""
    aw, ax, ay, az = q0
    bw, bx, by, bz = q1
    # q0* (x) q1
    w = aw * bw + ax * bx + ay * by + az * bz
    x = aw * bx - ax * bw - ay * bz + az * by
    y = aw * by + ax * bz - ay * bw - az * bx
    z = aw * bz - ax * by + ay * bx - az * bw
    if w < 0.0:  # q and -q: the same rotation; take the one of angle at most pi
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1.0e-12 * w:
        f = 2.0 / w  # Log's first-order form, exact to rounding this close to the identity
    else:
        f = 2.0 * math.atan2(s, w) / s
    return (x * f, y * f, z * f)


def interval_means(q0: Quat, v0: Vec3, q1: Quat, v1: Vec3, dt_s: float,
                   gravity_mps2: float) -> tuple[Vec3, Vec3]:
    """The IMU sample of the interval from (``q0``, ``v0``) to (``q1``, ``v1``), ``dt_s``
    long: the mean specific force (body FRD, m/s^2) and the mean body rate (rad/s), as the
    module docstring derives them. ``q`` body to NED, ``v`` NED m/s; ``dt_s`` > 0."""
    tx, ty, tz = rotation_vector(q0, q1)
    # C_mid = C{q0 (x) Exp(dtheta / 2)}
    angle = math.sqrt(tx * tx + ty * ty + tz * tz)
    if angle < 1.0e-9:
        hw, hs = 1.0, 0.25
    else:
        hw, hs = math.cos(0.25 * angle), math.sin(0.25 * angle) / angle
    hx, hy, hz = tx * hs, ty * hs, tz * hs
    aw, ax, ay, az = q0
    w = aw * hw - ax * hx - ay * hy - az * hz
    x = aw * hx + ax * hw + ay * hz - az * hy
    y = aw * hy - ax * hz + ay * hw + az * hx
    z = aw * hz + ax * hy - ay * hx + az * hw
    n2 = w * w + x * x + y * y + z * z
    # The NED specific-force increment, then C_mid^T of it (rows of C^T: the body axes in
    # NED; dividing by |q|^2 makes it a rotation for a q that is not quite unit).
    dn = v1[0] - v0[0]
    de = v1[1] - v0[1]
    dd = v1[2] - v0[2] - gravity_mps2 * dt_s
    k = 1.0 / (n2 * dt_s)
    fx = ((w * w + x * x - y * y - z * z) * dn + 2.0 * (x * y + w * z) * de + 2.0 * (x * z - w * y) * dd) * k
    fy = (2.0 * (x * y - w * z) * dn + (w * w - x * x + y * y - z * z) * de + 2.0 * (y * z + w * x) * dd) * k
    fz = (2.0 * (x * z + w * y) * dn + 2.0 * (y * z - w * x) * de + (w * w - x * x - y * y + z * z) * dd) * k
    return (fx, fy, fz), (tx / dt_s, ty / dt_s, tz / dt_s)
