"""``path``: our path-following trajectory loop for the planar hexrotor.

It feeds the same locomotion loop as ``lelkov`` (seed 000, eqs. 8-33) but, instead of
heading for the next waypoint, it moves a reference point along the polyline and makes the
vehicle track it:

1. The reference moves along the current leg with a distance-to-go braking profile,
   ``v = sqrt(v_end^2 + 2 a d)`` capped at cruise speed, ``v_end`` being the corner speed
   at the leg's end (zero at the last waypoint and before a hold).
2. Corner speed is chosen so the velocity vector turns by at most
   ``corner_velocity_jump_mps`` at the vertex: ``2 v sin(angle / 2) <= jump``.
3. The reference velocity follows that target with bounded acceleration and jerk (the
   time-optimal jerk-limited approach), so commands never step: steps drive thrust
   negative at waypoint switches (DESIGN.md section 6).
4. Feed-forward through the inverse of the locomotion loop's linearised velocity response
   (:func:`velocity_response_inverse`): command ``v_ref + c1 a_ref + c2 jerk_ref`` so that
   the vehicle's velocity, not the command, follows the reference. This is what the seed's
   own loop lacks: its horizontal velocity lags by (1 + n2) / k2 = 0.98 s, its vertical by
   1 / k6 = 0.215 s, so it climbs ahead of the line.
5. PID on the 3-D error to the reference point corrects what the feed-forward misses (the
   integral removes steady errors, such as a velocity loop that runs a few percent fast).
6. The heading turns over each leg in proportion to progress, rate limited.

Waypoints count as reached when the reference passes them and the vehicle is within
``max_lag_m`` of it; the last one when the vehicle is inside its acceptance radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from hexlink.control.backstepping import LocomotionGains, VelocityCommand, velocity_response_inverse
from hexlink.control.route import Route
from hexlink.geometry import quat_to_euler, wrap_pi
from hexlink.state import VehicleState

__all__ = ["PathGains", "PathMemory", "initial_path_memory", "path_guidance_step", "corner_speeds"]


@dataclass(frozen=True)
class PathGains:
    """Tuning of the path-following loop (SI units)."""

    cruise_speed_mps: float = 3.0
    max_accel_mps2: float = 1.75  # horizontal
    max_jerk_mps3: float = 3.5  # horizontal
    max_vertical_accel_mps2: float = 2.5  # the vertical loop is 4.5x faster (1 / k6 = 0.215 s)
    max_vertical_jerk_mps3: float = 5.0
    brake_accel_fraction: float = 0.7  # of max_accel: room for the jerk-limited approach
    corner_velocity_jump_mps: float = 0.15
    reference_pull_per_s: float = 2.0  # brings the reference back onto the leg after a corner
    position_kp: float = 0.8  # 1/s, on the error to the reference point
    velocity_kd: float = 1.5  # on the velocity error to the reference
    position_ki: float = 0.8  # 1/s^2: removes steady errors such as a biased velocity loop
    # The vertical loop is first order and 4.5x faster: it takes stiffer gains.
    vertical_kp: float = 3.0
    vertical_ki: float = 6.0
    max_integral_mps: float = 0.5  # anti-windup bound on the integral term
    max_correction_mps: float = 1.5
    max_lag_m: float = 1.0  # the reference waits for a vehicle further behind than this
    max_yaw_rate_radps: float = 0.6
    feedforward: float = 1.0  # 0 disables the velocity-response feed-forward (for study)
    approach_tau_s: float = 0.3  # the reference's last approach to a target speed
    smoothing_tau_s: float = 0.1  # first-order filter on the reference: gives it a snap


class PathMemory(NamedTuple):
    """The reference point and the loop's progress (NED metres, m/s, m/s^2, rad)."""

    index: int  # vertex the reference flies to
    done: bool
    hold_until_s: float
    p_ref: tuple[float, float, float]
    v_ref: tuple[float, float, float]
    a_ref: tuple[float, float, float]
    smooth: tuple  # the filtered reference: (p, v, a, jerk) NED
    integral: tuple[float, float, float]  # ki * integral of the position error, m/s
    yaw_ref: float
    leg_yaw_start: float
    corner: tuple[float, ...]


def corner_speeds(route: Route, gains: PathGains) -> tuple[float, ...]:
    """Speed (m/s) allowed when passing each vertex; zero at the end and before holds."""
    speeds = [0.0] * len(route.vertices)
    for i in range(1, route.last):
        _, t_in, l_in = route.leg(i)
        _, t_out, l_out = route.leg(i + 1)
        if route.hold_s[i] > 0.0 or l_in == 0.0 or l_out == 0.0:
            continue
        cos_angle = max(-1.0, min(1.0, sum(a * b for a, b in zip(t_in, t_out))))
        half_sin = math.sqrt(max(0.0, 0.5 * (1.0 - cos_angle)))  # sin(angle / 2)
        cruise = min(_cruise(route, i, gains), _cruise(route, i + 1, gains))
        speeds[i] = cruise if half_sin < 1e-6 else min(cruise, gains.corner_velocity_jump_mps / (2.0 * half_sin))
    return tuple(speeds)


def _cruise(route: Route, index: int, gains: PathGains) -> float:
    return route.speed_mps[index] or gains.cruise_speed_mps


def initial_path_memory(route: Route, state: VehicleState) -> PathMemory:
    _, _, yaw = quat_to_euler(state.quaternion)
    zero = (0.0, 0.0, 0.0)
    p0 = tuple(state.position_ned_m)
    return PathMemory(min(1, route.last), route.last == 0, -1.0, p0, zero, zero, (p0, zero, zero, zero),
                      zero, yaw, yaw, ())


def _vehicle_arrived(route: Route, index: int, position) -> bool:
    b = route.vertices[index]
    rel = [p - bi for p, bi in zip(position, b)]
    if _norm(rel) <= route.radius_m[index]:
        return True
    _, t, length = route.leg(index)
    return length > 0.0 and rel[0] * t[0] + rel[1] * t[1] + rel[2] * t[2] >= 0.0


def _approach(gap: float, accel: float, jerk: float, tau: float) -> float:
    """Acceleration that closes a velocity gap as fast as the jerk limit allows, unovershot.

    The last part of the gap closes exponentially with time constant ``tau``: the pure
    square-root law has infinite slope at zero and chatters between +-jerk in discrete time.
    """
    return min(accel, math.sqrt(2.0 * jerk * gap), gap / tau)


def _leg_limits(t, gains: PathGains) -> tuple[float, float]:
    """Acceleration and jerk limits along a leg of direction ``t``: an ellipse between the
    horizontal and vertical limits."""
    h2 = t[0] * t[0] + t[1] * t[1]
    v2 = t[2] * t[2]
    accel = 1.0 / math.sqrt(h2 / gains.max_accel_mps2 ** 2 + v2 / gains.max_vertical_accel_mps2 ** 2)
    jerk = 1.0 / math.sqrt(h2 / gains.max_jerk_mps3 ** 2 + v2 / gains.max_vertical_jerk_mps3 ** 2)
    return accel, jerk


def _norm(v) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def path_guidance_step(
    state: VehicleState,
    route: Route,
    memory: PathMemory,
    gains: PathGains,
    locomotion_gains: LocomotionGains,
    dt_s: float,
) -> tuple[VelocityCommand, PathMemory]:
    """One step of the path-following loop; see the module docstring."""
    corner = memory.corner or corner_speeds(route, gains)
    position = state.position_ned_m
    index, done, hold_until = memory.index, memory.done, memory.hold_until_s
    p_ref, v_ref, a_ref = memory.p_ref, memory.v_ref, memory.a_ref
    lag = _norm([r - p for r, p in zip(p_ref, position)])
    leg_yaw_start = memory.leg_yaw_start

    # Progress: the reference passes vertices; the vehicle must keep up, and holds wait.
    while not done:
        a, t, length = route.leg(index)
        b = route.vertices[index]
        if index == route.last and route.hold_s[index] <= 0.0 and _vehicle_arrived(route, index, position):
            done = True  # the last waypoint counts as for ``lelkov``: radius or its plane
            break
        s_ref = sum((r - ai) * ti for r, ai, ti in zip(p_ref, a, t))
        if length > 0.0 and s_ref < length:
            break
        if length == 0.0 and _norm([bi - p for bi, p in zip(b, position)]) > route.radius_m[index]:
            break
        if lag > gains.max_lag_m:
            break
        if route.hold_s[index] > 0.0:
            if hold_until < 0.0:
                hold_until = state.time_s + route.hold_s[index]
            if state.time_s < hold_until:
                break
        hold_until = -1.0
        if index == route.last:
            if _norm([bi - p for bi, p in zip(b, position)]) > route.radius_m[index]:
                break
            done = True
        else:
            index += 1
            leg_yaw_start = memory.yaw_ref

    a, t, length = route.leg(index)
    b = route.vertices[index]
    if done or hold_until >= 0.0 or length == 0.0:
        # At a vertex: the reference rests on it.
        target = tuple(gains.reference_pull_per_s * (bi - r) for bi, r in zip(b, p_ref))
        fraction = 1.0
    else:
        rel = [r - ai for r, ai in zip(p_ref, a)]
        s_ref = rel[0] * t[0] + rel[1] * t[1] + rel[2] * t[2]
        to_go = max(length - s_ref, 0.0)
        leg_accel, leg_jerk = _leg_limits(t, gains)
        brake = gains.brake_accel_fraction * leg_accel
        v_end = corner[index]
        # Braking starts early by the distance covered while the deceleration ramps up at
        # the jerk limit, so the reference reaches v_end at the vertex, not past it.
        v_along = v_ref[0] * t[0] + v_ref[1] * t[1] + v_ref[2] * t[2]
        ramp_m = max(v_along, 0.0) * brake / leg_jerk
        speed = min(_cruise(route, index, gains),
                    math.sqrt(v_end * v_end + 2.0 * brake * max(to_go - ramp_m, 0.0)))
        if lag > gains.max_lag_m:
            speed *= gains.max_lag_m / lag  # let a vehicle that fell behind catch up
        pull = gains.reference_pull_per_s
        target = tuple(speed * ti - pull * (ri - s_ref * ti) for ti, ri in zip(t, rel))
        fraction = min(max(s_ref / length, 0.0), 1.0)

    # Reference velocity: the time-optimal jerk-limited approach to the target, along the
    # leg and across it separately, so that turning at a vertex cancels the old leg's
    # velocity with the full acceleration instead of the small share a common vector
    # limit would leave it while the reference speeds up along the new leg.
    if length == 0.0:
        t = (0.0, 0.0, 0.0)
    leg_accel, leg_jerk = _leg_limits(t, gains) if length > 0.0 else (gains.max_accel_mps2, gains.max_jerk_mps3)
    dv = [tc - vc for tc, vc in zip(target, v_ref)]
    dv_along = dv[0] * t[0] + dv[1] * t[1] + dv[2] * t[2]
    dv_cross = [d - dv_along * ti for d, ti in zip(dv, t)]
    a_along = math.copysign(_approach(abs(dv_along), leg_accel, leg_jerk, gains.approach_tau_s), dv_along)
    cross_norm = _norm(dv_cross)
    a_cross_mag = _approach(cross_norm, gains.max_accel_mps2, gains.max_jerk_mps3, gains.approach_tau_s)
    a_des = [
        a_along * ti + (c * a_cross_mag / cross_norm if cross_norm > 1e-12 else 0.0)
        for ti, c in zip(t, dv_cross)
    ]
    ar_along = a_ref[0] * t[0] + a_ref[1] * t[1] + a_ref[2] * t[2]
    ar_cross = [ar - ar_along * ti for ar, ti in zip(a_ref, t)]
    ad_along = a_along
    ad_cross = [ad - ad_along * ti for ad, ti in zip(a_des, t)]
    max_da = gains.max_jerk_mps3 * dt_s
    max_da_along = leg_jerk * dt_s
    da_along = max(-max_da_along, min(max_da_along, ad_along - ar_along))
    da_cross = [ad - ar for ad, ar in zip(ad_cross, ar_cross)]
    dc = _norm(da_cross)
    if dc > max_da:
        da_cross = [c * max_da / dc for c in da_cross]
    da = [da_along * ti + c for ti, c in zip(t, da_cross)]
    jerk = tuple(d / dt_s for d in da)
    a_ref = tuple(ar + d for ar, d in zip(a_ref, da))
    v_ref = tuple(vr + ar * dt_s for vr, ar in zip(v_ref, a_ref))
    p_ref = tuple(pr + vr * dt_s for pr, vr in zip(p_ref, v_ref))

    # The tracked reference is the jerk-limited one through 1 / (tau s + 1): the same
    # path, delayed by tau, with a bounded snap that the feed-forward's third term needs.
    sp, sv, sa, sj = memory.smooth
    beta = dt_s / (gains.smoothing_tau_s + dt_s)
    sp = tuple(x + beta * (r - x) for x, r in zip(sp, p_ref))
    sv = tuple(x + beta * (r - x) for x, r in zip(sv, v_ref))
    sa = tuple(x + beta * (r - x) for x, r in zip(sa, a_ref))
    snap = tuple((r - x) / gains.smoothing_tau_s for x, r in zip(sj, jerk))
    sj = tuple(x + beta * (r - x) for x, r in zip(sj, jerk))

    # Track it: feed-forward through the loop's inverse plus PD on the error.
    c1, c2, c3 = velocity_response_inverse(locomotion_gains)
    ff = gains.feedforward
    velocity = state.velocity_ned_mps
    error = [r - p for r, p in zip(sp, position)]
    ki = (gains.position_ki, gains.position_ki, gains.vertical_ki)
    kp = (gains.position_kp, gains.position_kp, gains.vertical_kp)
    integral = [i + k * e * dt_s for i, k, e in zip(memory.integral, ki, error)]
    i_norm = _norm(integral)
    if i_norm > gains.max_integral_mps:
        integral = [i * gains.max_integral_mps / i_norm for i in integral]
    corr = [k * e + gains.velocity_kd * (vr - v) + i
            for k, e, vr, v, i in zip(kp, error, sv, velocity, integral)]
    c_norm = _norm(corr)
    if c_norm > gains.max_correction_mps:
        corr = [c * gains.max_correction_mps / c_norm for c in corr]
    command_v = tuple(
        vr + ff * (k1 * ar + k2 * jr + k3 * sr) + c
        for vr, k1, ar, k2, jr, k3, sr, c in zip(sv, c1, sa, c2, sj, c3, snap, corr)
    )

    # Heading: turn in proportion to progress along the leg, rate limited.
    yaw_goal = route.yaw_goal_rad[index]
    if yaw_goal is None:
        yaw_goal = leg_yaw_start
    wanted = leg_yaw_start + wrap_pi(yaw_goal - leg_yaw_start) * fraction
    step_max = gains.max_yaw_rate_radps * dt_s
    delta = max(-step_max, min(step_max, wrap_pi(wanted - memory.yaw_ref)))
    yaw_ref = wrap_pi(memory.yaw_ref + delta)
    new_memory = PathMemory(index, done, hold_until, p_ref, v_ref, a_ref, (sp, sv, sa, sj),
                            tuple(integral), yaw_ref, leg_yaw_start, corner)
    return VelocityCommand(command_v, yaw_ref, delta / dt_s), new_memory
