"""Attitude reference shaper of the omni controllers: a large attitude step becomes a
rest-to-rest rotation about the step's axis with bounded rate and acceleration.

Why
---
Eq. 29 of seed 001 with the Gibbs bound (``lyapunov``'s module docstring, docs/errata.md
seed 001 erratum 6) is the paper's law for every attitude error below the bound's angle
``theta_cap = 2 atan(s_max)`` (120 deg for ``s_max = tan 60 deg``). A step beyond it starts
where the feedback is bounded: a constant torque accelerates the vehicle for as long as the
error is beyond theta_cap, and the vehicle enters the paper's region with more rate than
the paper's damping removes before the command. The vehicle then goes past the command:
7.2 % on a 168 deg step, 8.4 % on 179 deg (0 % up to 125 deg).

What
----
A step of more than theta_cap (:func:`plan_turn`) is flown as the reference

    q_r(t) = q_from * q(s(t) n),   w_bar = s_dot n,   w_bar_dot = s_ddot n,

from the attitude in force ``q_from`` to the goal: ``q(v)`` is the unit quaternion of the
rotation vector v, ``n`` the unit axis of the short-way rotation ``q_from^* q_goal`` and
``s`` the time-optimal rest-to-rest profile with ``|s_dot| <= rate`` and
``|s_ddot| <= accel`` (accelerate, coast at the rate, brake; or accelerate and brake when
the turn is too short to reach the rate). ``n`` is the same in the from- and the desired
body frame, so ``w_bar`` and ``w_bar_dot`` are already in the desired body frame eq. 29
wants (erratum 2), and eq. 29 cancels them exactly (erratum 1's feed-forward
``D~ w_bar_dot - w~ x D~ w_bar``). ``w_bar_dot`` is taken as the mean over the coming
control period (:func:`shaped_attitude`), since the torque is held for that period. So the
vehicle tracks the reference with an error that stays near zero and never reaches the Gibbs
bound, and the reference stops at the goal without going past it. At the end of the
profile the command is the goal at rest: the paper's step command again.

A step of at most theta_cap is not touched: the command is the paper's step, bit for bit.

Limits (:func:`shaper_limits`, from the controller's model and gains)
---------------------------------------------------------------------
engage angle
    ``theta_cap = 2 atan(gains.gibbs_limit)``: where the law stops being the paper's.
rate
    ``sqrt(k) s_max`` (3 rad/s with the paper's k = 3 and s_max = tan 60 deg). With the
    model exact, the attitude part of eq. 32, ``V = k |sigma~|^2 / 2 + |w~|^2 / 2``, never
    grows (eq. 34, rotation rows). A vehicle turning at this rate whose reference stops
    where the vehicle is (a hold, a controller rebuilt at the current pose) starts with
    ``V = |w~|^2 / 2 <= k s_max^2 / 2`` and so keeps ``|sigma~| <= s_max``: it stays where the
    law is the paper's and its proof holds. On this airframe the rate, not the
    acceleration, sets the time of a turn (179 deg in 1.07 s).
acceleration
    ``TORQUE_SHARE * torque_authority_nm(model) / max(J)``: half the torque the allocation can
    add about the worst axis while the rotors also carry the weight in the worst body
    direction (:func:`torque_authority_nm`: 1.77 N m for the omni-hex, so 88 rad/s^2 with
    J = 0.01 kg m^2, 3 rad/s reached in 34 ms). The other half is left to the feedback (at
    most ``J ((k/2) s_max (1 + s_max^2) + K2 |w~|)``: 0.10 N m with the Gibbs bound, plus the
    damping), to the position loop's share of the force and to model error, so the turn's
    wrench fits the allocation unscaled (largest rotor thrust in a turn at hover:
    2.45 N + 2.01 x 0.88 N = 4.2 N of 6 N).

The shaper is pure: the plan is computed once at the switch and kept in the controller's
memory (:class:`ShapedTurn`); evaluating it needs only the time.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from hexlink.airframe import OmniHexParams
from hexlink.control.lyapunov import LyapunovGains
from hexlink.control.omni_allocation import gamma_frd_inverse
from hexlink.geometry import Quat, Vec3, quat_multiply

__all__ = [
    "NO_TURN",
    "TORQUE_SHARE",
    "ShapedTurn",
    "ShaperLimits",
    "exp_rotation",
    "plan_turn",
    "rotation_vector",
    "shaped_attitude",
    "shaper_limits",
    "torque_authority_nm",
    "turn_active",
]

# Share of the worst-case torque authority the shaped turn's feed-forward may use (the rest
# is the feedback's, the position loop's and model error's; module docstring).
TORQUE_SHARE = 0.5

_ZERO3: Vec3 = (0.0, 0.0, 0.0)


class ShaperLimits(NamedTuple):
    """Where the shaper engages and how fast it turns (module docstring, "Limits").

    Fields
    ------
    engage_angle_rad : steps larger than this are shaped (theta_cap, rad)
    rate_radps : largest rotation rate of the reference, rad/s
    accel_radps2 : largest angular acceleration of the reference, rad/s^2
    """

    engage_angle_rad: float
    rate_radps: float
    accel_radps2: float


class ShapedTurn(NamedTuple):
    """The plan of one shaped turn, kept in the controller's memory.

    ``angle_rad == 0`` means no turn (the step is the paper's). Times are state times, s.

    Fields
    ------
    start_time_s : when the turn starts (the switch)
    from_quaternion : the attitude in force at the switch (body FRD to NED)
    goal_quaternion : the commanded attitude the turn ends at
    axis : unit rotation axis n, the same in the from- and desired body frames
    angle_rad : total angle of the turn, rad (0 .. pi)
    rate_radps : the profile's top rate (the rate limit, or less on a short turn)
    accel_radps2 : the profile's acceleration while it speeds up and slows down
    accel_time_s : duration of each of the two acceleration phases
    duration_s : duration of the whole turn
    """

    start_time_s: float
    from_quaternion: Quat
    goal_quaternion: Quat
    axis: Vec3
    angle_rad: float
    rate_radps: float
    accel_radps2: float
    accel_time_s: float
    duration_s: float


NO_TURN = ShapedTurn(0.0, (1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), _ZERO3, 0.0, 0.0, 0.0, 0.0, 0.0)


def rotation_vector(q: Quat) -> Vec3:
    """theta * n of a unit quaternion on the short way (|theta| <= pi)."""
    w, x, y, z = q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    k = 2.0 * math.atan2(s, w) / s
    return (k * x, k * y, k * z)


def exp_rotation(v: Vec3) -> Quat:
    """Unit quaternion of the rotation vector v (inverse of :func:`rotation_vector`)."""
    angle = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if angle < 1e-12:
        return (1.0, 0.5 * v[0], 0.5 * v[1], 0.5 * v[2])
    k = math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), k * v[0], k * v[1], k * v[2])


def torque_authority_nm(model: OmniHexParams) -> float:
    """Torque (N m) the allocation can deliver about ANY body axis while the rotors also
    carry the weight ``m g`` in ANY body direction, without leaving the thrust limits.

    Rotor i's thrust is ``a_i . f + b_i . tau`` (rows of eq. 9's Gamma^-1, in FRD), so
    ``|f_i| <= m g |a_i| + |b_i| |tau|``; every rotor stays within ``f_lim`` (the smaller of
    the two thrust limits' sizes) when ``|tau| <= (f_lim - m g |a_i|) / |b_i|`` for all i.
    The bound is reached (a_i along the weight, b_i along the torque), so it is the exact
    worst case: 1.77 N m for the omni-hex (+-6 N rotors, 2.45 N each of two rotors for the
    weight, |b_i| = 2.01 1/m). 0 when the airframe cannot hold its weight in every attitude.
    """
    inv = gamma_frd_inverse(model.arm_m, model.torque_coeff / model.thrust_coeff)
    f_lim = min(model.thrust_max_n, -model.thrust_min_n)
    weight = model.mass_kg * model.gravity_mps2
    authority = math.inf
    for row in inv:
        a = math.sqrt(row[0] * row[0] + row[1] * row[1] + row[2] * row[2])
        b = math.sqrt(row[3] * row[3] + row[4] * row[4] + row[5] * row[5])
        if b > 0.0:
            authority = min(authority, (f_lim - weight * a) / b)
    return max(0.0, authority) if math.isfinite(authority) else 0.0


def shaper_limits(model: OmniHexParams, gains: LyapunovGains) -> ShaperLimits:
    """The shaper's engage angle, rate and acceleration limits for this model and gains
    (module docstring, "Limits")."""
    inertia = max(model.inertia_x_kgm2, model.inertia_y_kgm2, model.inertia_z_kgm2)
    return ShaperLimits(
        2.0 * math.atan(gains.gibbs_limit),
        math.sqrt(gains.attitude_stiffness) * gains.gibbs_limit,
        TORQUE_SHARE * torque_authority_nm(model) / inertia,
    )


def plan_turn(from_quaternion: Quat, goal_quaternion: Quat, start_time_s: float, limits: ShaperLimits) -> ShapedTurn:
    """The shaped turn from the attitude in force to the goal, or :data:`NO_TURN` when the
    step is at most ``limits.engage_angle_rad`` (the paper's step is left as it is) or the
    limits are not positive."""
    qf = from_quaternion
    rel = quat_multiply((qf[0], -qf[1], -qf[2], -qf[3]), goal_quaternion)
    turn = rotation_vector(rel)
    angle = math.sqrt(turn[0] * turn[0] + turn[1] * turn[1] + turn[2] * turn[2])
    rate, accel = limits.rate_radps, limits.accel_radps2
    if angle <= limits.engage_angle_rad or not (rate > 0.0 and accel > 0.0):
        return NO_TURN
    if angle * accel < rate * rate:  # too short to reach the rate: bang-bang
        rate = math.sqrt(angle * accel)
    accel_time = rate / accel
    duration = 2.0 * accel_time + (angle - rate * accel_time) / rate
    axis = (turn[0] / angle, turn[1] / angle, turn[2] / angle)
    return ShapedTurn(start_time_s, from_quaternion, goal_quaternion, axis, angle, rate, accel,
                      accel_time, duration)


def turn_active(turn: ShapedTurn, time_s: float) -> bool:
    """True while the turn's reference still moves (before its end)."""
    return turn.angle_rad > 0.0 and time_s - turn.start_time_s < turn.duration_s


def _profile(turn: ShapedTurn, tau: float) -> tuple[float, float, float]:
    """(s, s_dot, s_ddot) of the turn's profile ``tau`` seconds after its start."""
    if tau >= turn.duration_s:
        return turn.angle_rad, 0.0, 0.0
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    accel, rate, ta = turn.accel_radps2, turn.rate_radps, turn.accel_time_s
    if tau < ta:  # speeding up
        return 0.5 * accel * tau * tau, accel * tau, accel
    if tau <= turn.duration_s - ta:  # at the top rate
        return 0.5 * rate * ta + rate * (tau - ta), rate, 0.0
    left = turn.duration_s - tau  # slowing down to rest at the goal
    return turn.angle_rad - 0.5 * accel * left * left, accel * left, -accel


def shaped_attitude(turn: ShapedTurn, time_s: float, period_s: float) -> tuple[Quat, Vec3, Vec3]:
    """The reference at ``time_s``: (quaternion, w_bar rad/s, w_bar_dot rad/s^2), rates in the
    desired body frame. After the end it is the goal at rest.

    ``w_bar_dot`` is the reference's MEAN angular acceleration over the coming control
    period ``period_s``, ``(s_dot(t + period) - s_dot(t)) / period``: the torque is held
    for that period, so this is the feed-forward that brings the vehicle's rate to the
    reference's at the next step. The instantaneous value would start each phase of the
    profile up to one period late, a rate error of up to ``accel * period`` (0.35 rad/s at
    88 rad/s^2 and 250 Hz) that the slow attitude feedback would turn into overshoot.
    """
    tau = time_s - turn.start_time_s
    if tau >= turn.duration_s:
        return turn.goal_quaternion, _ZERO3, _ZERO3
    # At the start too: the first period's feed-forward is the one that starts the turn.
    s, ds, _ = _profile(turn, tau)
    dds = (_profile(turn, tau + period_s)[1] - ds) / period_s
    n = turn.axis
    quaternion = quat_multiply(turn.from_quaternion, exp_rotation((s * n[0], s * n[1], s * n[2])))
    return quaternion, (ds * n[0], ds * n[1], ds * n[2]), (dds * n[0], dds * n[1], dds * n[2])
