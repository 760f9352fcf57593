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
   negative at waypoint switches (docs/errata.md#seed-000).
4. Feed-forward through the inverse of the locomotion loop's linearised velocity response
   (:func:`velocity_response_inverse_lagged`): command ``v_ref + c1 a_ref + c2 jerk_ref +
   c3 snap_ref (+ c4 crackle_ref)`` so that the vehicle's velocity, not the command,
   follows the reference. This is what the seed's own loop lacks: its horizontal velocity
   lags by (1 + n2) / k2 = 0.98 s, its vertical by 1 / k6 = 0.215 s, so it climbs ahead
   of the line. With rotors that lag (the model's ``motor_time_constant_s`` tau > 0) the
   inverse gains the vertical c2 = tau / k6 and the horizontal c4 = tau / ((1 + k k') k2)
   on the fourth derivative of velocity; see "Rotor lag" below.
5. PID on the 3-D error to the reference point corrects what the feed-forward misses (the
   integral removes steady errors, such as a velocity loop that runs a few percent fast).
6. The heading turns over each leg in proportion to progress, rate limited.

Rotor lag
---------
With the controller's model saying the rotors lag (``motor_time_constant_s`` tau > 0):

* Feed-forward: :func:`velocity_response_inverse_lagged` adds the vertical c2 = tau / k6
  and the horizontal c4 = tau / ((1 + k k') k2) on the fourth derivative of velocity (the
  "crackle").
* A second smoothing stage. The jerk-limited reference has a piecewise-constant jerk; one
  first-order stage of ``smoothing_tau_s`` makes its jerk continuous and gives it the
  bounded, stepping snap that c3 multiplies. A snap step is a moment step (moment ~ tilt
  acceleration ~ snap), which rotors with a lag cannot give, and c4's derivative of that
  snap would be an impulse. So the reference passes through a second first-order stage
  whose time constant is tau itself: its snap is continuous, its crackle a bounded step,
  and ``c4 crackle`` is at most ``c3`` times a snap step whatever tau is (c4 / tau = c3).
  Equivalently: the vehicle tracks the second stage's reference and the snap term is taken
  from the first stage, which leads it (``snap_1 = snap_2 + tau crackle_2``). The stage
  delays the reference along the path by tau (0.05 s). A dirty derivative of the first
  stage's snap instead (no stage) doubles the c3 term's response to each snap step and
  flies further from the line; dropping c4 leaves the horizontal velocity loop lagging.
* Spin-up: the rotors may start from rest, and from rest they give only
  ``(1 - exp(-t / tau))^2`` of a thrust command (thrust ~ speed^2, the speed lagging), so
  the vehicle cannot follow a reference that leaves at once (and while it sits on the
  ground it cannot tilt). The reference waits at the start of each plan until that share
  is 95 % (3.7 tau, 0.18 s for planar-hex); a plan that starts in the air hovers that long.

With tau = 0 none of this runs and the loop is the ideal rotors' one, to the bit.

Waypoints count as reached when the reference passes them and the vehicle is within
``max_lag_m`` of it; the last one when the vehicle is inside its acceptance radius or past
its plane. Holds follow the rule all guidance loops share (:mod:`hexlink.control.arrival`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from hexlink.control.arrival import NOT_HOLDING, hold_step, inside_radius, reached
from hexlink.control.backstepping import (
    LocomotionGains,
    VelocityCommand,
    velocity_response_inverse_lagged,
)
from hexlink.control.route import Route
from hexlink.geometry import Vec3, quat_to_euler, wrap_pi
from hexlink.pickling import reduce_by_init
from hexlink.state import VehicleState

__all__ = [
    "PathGains",
    "PathMemory",
    "PathPlan",
    "corner_speeds",
    "initial_path_memory",
    "make_path_plan",
    "path_guidance_step",
]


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

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)  # picklable when compiled (hexlink.pickling)


class PathMemory(NamedTuple):
    """The reference point and the loop's progress (NED metres, m/s, m/s^2, rad)."""

    vertex: int  # the reference flies to this route vertex
    done: bool
    hold_until_s: float
    p_ref: Vec3
    v_ref: Vec3
    a_ref: Vec3
    smooth: tuple[Vec3, Vec3, Vec3, Vec3]  # the filtered reference: (p, v, a, jerk) NED
    lag_stage: tuple[Vec3, Vec3, Vec3, Vec3]  # its second stage (rotor lag only): (p, v, a, jerk)
    integral: Vec3  # ki * integral of the position error, m/s
    yaw_ref: float
    leg_yaw_start: float
    start_time_s: float = 0.0  # state time of the plan's first step (the rotors' spin-up counts from it)


@dataclass(frozen=True)
class PathPlan:
    """Everything about a route and the gains that does not change during a flight,
    computed once (the loop runs at 250 Hz)."""

    route: Route
    gains: PathGains
    corner: tuple[float, ...]  # speed allowed at each vertex, m/s
    cruise: tuple[float, ...]  # cruise speed of the leg ending at each vertex, m/s
    limits: tuple[tuple[float, float], ...]  # (accel, jerk) along the leg ending at each vertex
    arrive_m: tuple[float, ...]  # how far along its leg the reference has reached each vertex
    c1: Vec3  # velocity-response inverse, s
    c2: Vec3  # s^2
    c3: Vec3  # s^3
    c4: Vec3 = (0.0, 0.0, 0.0)  # s^4 (rotor lag)
    motor_tau_s: float = 0.0  # the model's rotor lag: the second stage's time constant (0: none)
    spin_up_s: float = 0.0  # the reference waits this long at the start (rotor lag; 0: not at all)
    k: tuple[float, ...] = ()  # the gains the step multiplies, in _GAIN_ORDER (one unpack beats 20 lookups)

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)  # picklable when compiled (hexlink.pickling)


# With rotor lag the reference waits at the start until rotors started from rest give this
# share of their commanded thrust (``(1 - exp(-t / tau))^2`` of it): 3.7 tau.
_SPIN_UP_THRUST_FRACTION = 0.95

# The braking profile brings the reference to a vertex where it must stop (a hold) only
# asymptotically, the last centimetre taking seconds: within this it counts as there.
_AT_STOP_M = 0.01

_GAIN_ORDER = (
    "reference_pull_per_s", "brake_accel_fraction", "max_lag_m", "approach_tau_s", "max_accel_mps2",
    "max_jerk_mps3", "smoothing_tau_s", "position_ki", "vertical_ki", "max_integral_mps", "position_kp",
    "vertical_kp", "velocity_kd", "max_correction_mps", "feedforward", "max_yaw_rate_radps",
)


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


def _leg_limits(t, gains: PathGains) -> tuple[float, float]:
    """Acceleration and jerk limits along a leg of direction ``t``: an ellipse between the
    horizontal and vertical limits (a zero-length leg gets the horizontal ones)."""
    h2 = t[0] * t[0] + t[1] * t[1]
    v2 = t[2] * t[2]
    if h2 + v2 == 0.0:
        return gains.max_accel_mps2, gains.max_jerk_mps3
    accel = 1.0 / math.sqrt(h2 / gains.max_accel_mps2 ** 2 + v2 / gains.max_vertical_accel_mps2 ** 2)
    jerk = 1.0 / math.sqrt(h2 / gains.max_jerk_mps3 ** 2 + v2 / gains.max_vertical_jerk_mps3 ** 2)
    return accel, jerk


def make_path_plan(
    route: Route, gains: PathGains, locomotion_gains: LocomotionGains, motor_tau_s: float = 0.0
) -> PathPlan:
    """Precompute a route's corner speeds, per-leg limits and the feed-forward coefficients.

    ``motor_tau_s`` is the controller's model of the rotors' time constant, s (0: ideal
    rotors, the loop as before rotor dynamics; module docstring, "Rotor lag").
    """
    if not (motor_tau_s >= 0.0 and math.isfinite(motor_tau_s)):
        raise ValueError(f"the rotor time constant must be 0 or more seconds, not {motor_tau_s!r}")
    c1, c2, c3, c4 = velocity_response_inverse_lagged(locomotion_gains, motor_tau_s)
    spin_up = -motor_tau_s * math.log(1.0 - math.sqrt(_SPIN_UP_THRUST_FRACTION)) if motor_tau_s > 0.0 else 0.0
    n = len(route.vertices)
    return PathPlan(
        route,
        gains,
        corner_speeds(route, gains),
        tuple(_cruise(route, i, gains) for i in range(n)),
        tuple(_leg_limits(route.leg(i)[1], gains) for i in range(n)),
        tuple(route.leg(i)[2] - (_AT_STOP_M if route.hold_s[i] > 0.0 else 0.0) for i in range(n)),
        c1,
        c2,
        c3,
        c4,
        float(motor_tau_s),
        spin_up,
        tuple(float(getattr(gains, name)) for name in _GAIN_ORDER),
    )


def initial_path_memory(route: Route, state: VehicleState) -> PathMemory:
    _, _, yaw = quat_to_euler(state.quaternion)
    zero = (0.0, 0.0, 0.0)
    p0 = state.position_ned_m
    return PathMemory(min(1, route.last), route.last == 0, NOT_HOLDING, p0, zero, zero, (p0, zero, zero, zero),
                      (p0, zero, zero, zero), zero, yaw, yaw, state.time_s)


def _approach(gap: float, accel: float, jerk: float, tau: float) -> float:
    """Acceleration that closes a velocity gap as fast as the jerk limit allows, unovershot.

    The last part of the gap closes exponentially with time constant ``tau``: the pure
    square-root law has infinite slope at zero and chatters between +-jerk in discrete time.
    """
    return min(min(accel, math.sqrt(2.0 * jerk * gap)), gap / tau)


def _advance(plan: PathPlan, memory: PathMemory, pn: float, pe: float, pd: float, lag: float, now_s: float):
    """Progress: the reference passes vertices; the vehicle must keep up, and holds wait.

    This loop's arrival is its reference passing the vertex (a zero-length leg: the vehicle
    inside the radius), not looked at again once the hold has started (resting on the
    vertex, the reference may settle a rounding error short of the leg's end: re-testing
    it held the vehicle there for ever); holding or not, the vehicle must be within
    ``max_lag_m`` of the reference. The last vertex without a hold counts as for
    ``lelkov`` (:func:`~hexlink.control.arrival.reached`), and with one it ends the route
    once the hold is over and the vehicle is there. The hold itself is the rule all loops
    share (:func:`~hexlink.control.arrival.hold_step`): once over it stays over (restarting
    it at the last vertex, when a gust had carried the vehicle out of a small radius, held
    it for ever too).

    Returns (index, done, hold_until_s, leg_yaw_start).
    """
    route, gains = plan.route, plan.gains
    index, done, hold_until = memory.vertex, memory.done, memory.hold_until_s
    leg_yaw_start = memory.leg_yaw_start
    p_ref = memory.p_ref
    last = route.last
    while not done:
        hold = route.hold_s[index]
        if index == last and hold <= 0.0 and reached(route, index, pn, pe, pd):
            done = True
            break
        if lag > gains.max_lag_m:  # holding or not, the vehicle must keep up
            break
        if hold_until >= 0.0:
            arrived = True  # holding: the reference is not looked at again
        else:
            a, t, length = route.legs[index]
            if length > 0.0:
                s_ref = (p_ref[0] - a[0]) * t[0] + (p_ref[1] - a[1]) * t[1] + (p_ref[2] - a[2]) * t[2]
                arrived = s_ref >= plan.arrive_m[index]
            else:
                arrived = inside_radius(route, index, pn, pe, pd)
        leave, hold_until = hold_step(hold, hold_until, now_s, arrived,
                                      index != last or reached(route, index, pn, pe, pd))
        if not leave:
            break
        if index == last:
            done = True
        else:
            index += 1
            leg_yaw_start = memory.yaw_ref
    return index, done, hold_until, leg_yaw_start


def path_guidance_step(
    state: VehicleState,
    plan: PathPlan,
    memory: PathMemory,
    dt_s: float,
) -> tuple[VelocityCommand, PathMemory]:
    """One step of the path-following loop; see the module docstring.

    Written out per axis: this runs at 250 Hz and tuple arithmetic would cost several times
    the control law itself.
    """
    route = plan.route
    (pull, brake_fraction, max_lag, tau, max_accel, max_jerk, tau_s, ki_h, ki_v, max_integral,
     kp_h, kp_v, kd, max_correction, ff, max_yaw_rate) = plan.k
    pn, pe, pd = state.position_ned_m
    rn, re, rd = memory.p_ref
    vrn, vre, vrd = memory.v_ref
    arn, are, ard = memory.a_ref
    lag = math.sqrt((rn - pn) ** 2 + (re - pe) ** 2 + (rd - pd) ** 2)
    index, done = memory.vertex, memory.done
    a, t, length = route.legs[index]
    # Only near a vertex (or at the last one, or holding) can progress change.
    if (done or index == route.last or length == 0.0 or memory.hold_until_s >= 0.0
            or (rn - a[0]) * t[0] + (re - a[1]) * t[1] + (rd - a[2]) * t[2] >= plan.arrive_m[index]):
        index, done, hold_until, leg_yaw_start = _advance(plan, memory, pn, pe, pd, lag, state.time_s)
    else:
        hold_until, leg_yaw_start = memory.hold_until_s, memory.leg_yaw_start

    if index != memory.vertex:
        a, t, length = route.legs[index]
    tn, te, td = t
    if done or hold_until >= 0.0 or length == 0.0:
        # At a vertex: the reference rests on it.
        b = route.vertices[index]
        gn, ge, gd = pull * (b[0] - rn), pull * (b[1] - re), pull * (b[2] - rd)
        fraction = 1.0
    else:
        qn, qe, qd = rn - a[0], re - a[1], rd - a[2]
        s_ref = qn * tn + qe * te + qd * td
        to_go = length - s_ref if s_ref < length else 0.0
        leg_accel, leg_jerk = plan.limits[index]
        brake = brake_fraction * leg_accel
        v_end = plan.corner[index]
        # Braking starts early by the distance covered while the deceleration ramps up at
        # the jerk limit, so the reference reaches v_end at the vertex, not past it.
        v_along = vrn * tn + vre * te + vrd * td
        ramp_m = (v_along if v_along > 0.0 else 0.0) * brake / leg_jerk
        room = to_go - ramp_m if to_go > ramp_m else 0.0
        speed = min(plan.cruise[index], math.sqrt(v_end * v_end + 2.0 * brake * room))
        if lag > max_lag:
            speed *= max_lag / lag  # let a vehicle that fell behind catch up
        # Along the leg at ``speed``, and back onto it if a corner carried the reference off.
        gn = speed * tn - pull * (qn - s_ref * tn)
        ge = speed * te - pull * (qe - s_ref * te)
        gd = speed * td - pull * (qd - s_ref * td)
        fraction = s_ref / length
        fraction = 0.0 if fraction < 0.0 else 1.0 if fraction > 1.0 else fraction

    # Reference velocity: the time-optimal jerk-limited approach to the target, along the
    # leg and across it separately, so that turning at a vertex cancels the old leg's
    # velocity with the full acceleration instead of the small share a common vector
    # limit would leave it while the reference speeds up along the new leg.
    leg_accel, leg_jerk = plan.limits[index]
    dvn, dve, dvd = gn - vrn, ge - vre, gd - vrd
    dv_along = dvn * tn + dve * te + dvd * td
    xn, xe, xd = dvn - dv_along * tn, dve - dv_along * te, dvd - dv_along * td
    gap = abs(dv_along)
    # see _approach; min of three as two two-argument calls (the same value), which the
    # compiled build compares unboxed
    a_along = min(min(leg_accel, math.sqrt(2.0 * leg_jerk * gap)), gap / tau)
    if dv_along < 0.0:
        a_along = -a_along
    cross = math.sqrt(xn * xn + xe * xe + xd * xd)
    if cross > 1e-12:
        k = min(min(max_accel, math.sqrt(2.0 * max_jerk * cross)), cross / tau) / cross
        xn, xe, xd = xn * k, xe * k, xd * k
    else:
        xn = xe = xd = 0.0
    ar_along = arn * tn + are * te + ard * td
    max_da_along = leg_jerk * dt_s
    da_along = a_along - ar_along
    da_along = -max_da_along if da_along < -max_da_along else max_da_along if da_along > max_da_along else da_along
    # Cross-leg change of acceleration, jerk limited as a vector.
    cn, ce, cd = xn - (arn - ar_along * tn), xe - (are - ar_along * te), xd - (ard - ar_along * td)
    dc = math.sqrt(cn * cn + ce * ce + cd * cd)
    max_da = max_jerk * dt_s
    if dc > max_da:
        k = max_da / dc
        cn, ce, cd = cn * k, ce * k, cd * k
    dan, dae, dad = da_along * tn + cn, da_along * te + ce, da_along * td + cd
    jn, je, jd = dan / dt_s, dae / dt_s, dad / dt_s
    arn, are, ard = arn + dan, are + dae, ard + dad
    vrn, vre, vrd = vrn + arn * dt_s, vre + are * dt_s, vrd + ard * dt_s
    rn, re, rd = rn + vrn * dt_s, re + vre * dt_s, rd + vrd * dt_s

    if plan.spin_up_s > 0.0 and state.time_s - memory.start_time_s < plan.spin_up_s:
        # Rotor lag: the rotors may be spinning up from rest; the reference waits for them
        # (module docstring, "Rotor lag").
        rn, re, rd = memory.p_ref
        vrn = vre = vrd = arn = are = ard = jn = je = jd = 0.0
    # The tracked reference is the jerk-limited one through 1 / (tau s + 1): the same
    # path, delayed by tau, with a bounded snap that the feed-forward's third term needs.
    (spn, spe, spd), (svn, sve, svd), (san, sae, sad), (sjn, sje, sjd) = memory.smooth
    beta = dt_s / (tau_s + dt_s)
    spn, spe, spd = spn + beta * (rn - spn), spe + beta * (re - spe), spd + beta * (rd - spd)
    svn, sve, svd = svn + beta * (vrn - svn), sve + beta * (vre - sve), svd + beta * (vrd - svd)
    san, sae, sad = san + beta * (arn - san), sae + beta * (are - sae), sad + beta * (ard - sad)
    snap_n, snap_e, snap_d = (jn - sjn) / tau_s, (je - sje) / tau_s, (jd - sjd) / tau_s
    sjn, sje, sjd = sjn + beta * (jn - sjn), sje + beta * (je - sje), sjd + beta * (jd - sjd)
    lag_stage = memory.lag_stage
    c1, c2, c3, c4 = plan.c1, plan.c2, plan.c3, plan.c4
    lag_s = plan.motor_tau_s
    if lag_s > 0.0:
        # Rotor lag: a second stage of the rotors' time constant (module docstring), whose
        # snap is continuous and whose crackle c4 multiplies. From here on the tracked
        # reference is this stage's.
        (qpn, qpe, qpd), (qvn, qve, qvd), (qan, qae, qad), (qjn, qje, qjd) = lag_stage
        beta2 = dt_s / (lag_s + dt_s)
        snap2_n, snap2_e, snap2_d = (sjn - qjn) / lag_s, (sje - qje) / lag_s, (sjd - qjd) / lag_s
        crackle_n = (snap_n - snap2_n) / lag_s
        crackle_e = (snap_e - snap2_e) / lag_s
        crackle_d = (snap_d - snap2_d) / lag_s
        qpn, qpe, qpd = qpn + beta2 * (spn - qpn), qpe + beta2 * (spe - qpe), qpd + beta2 * (spd - qpd)
        qvn, qve, qvd = qvn + beta2 * (svn - qvn), qve + beta2 * (sve - qve), qvd + beta2 * (svd - qvd)
        qan, qae, qad = qan + beta2 * (san - qan), qae + beta2 * (sae - qae), qad + beta2 * (sad - qad)
        qjn, qje, qjd = qjn + beta2 * (sjn - qjn), qje + beta2 * (sje - qje), qjd + beta2 * (sjd - qjd)
        lag_stage = ((qpn, qpe, qpd), (qvn, qve, qvd), (qan, qae, qad), (qjn, qje, qjd))
        tpn, tpe, tpd, tvn, tve, tvd = qpn, qpe, qpd, qvn, qve, qvd
        ff_n = c1[0] * qan + c2[0] * qjn + c3[0] * snap2_n + c4[0] * crackle_n
        ff_e = c1[1] * qae + c2[1] * qje + c3[1] * snap2_e + c4[1] * crackle_e
        ff_d = c1[2] * qad + c2[2] * qjd + c3[2] * snap2_d + c4[2] * crackle_d
    else:
        tpn, tpe, tpd, tvn, tve, tvd = spn, spe, spd, svn, sve, svd
        ff_n = c1[0] * san + c2[0] * sjn + c3[0] * snap_n
        ff_e = c1[1] * sae + c2[1] * sje + c3[1] * snap_e
        ff_d = c1[2] * sad + c2[2] * sjd + c3[2] * snap_d

    # Track it: feed-forward through the loop's inverse plus PID on the error.
    en, ee, ed = tpn - pn, tpe - pe, tpd - pd
    ki_h, ki_v = ki_h * dt_s, ki_v * dt_s
    i_n, i_e, i_d = memory.integral
    i_n, i_e, i_d = i_n + ki_h * en, i_e + ki_h * ee, i_d + ki_v * ed
    i_norm = math.sqrt(i_n * i_n + i_e * i_e + i_d * i_d)
    if i_norm > max_integral:
        k = max_integral / i_norm
        i_n, i_e, i_d = i_n * k, i_e * k, i_d * k
    vn, ve, vd = state.velocity_ned_mps
    on = kp_h * en + kd * (tvn - vn) + i_n
    oe = kp_h * ee + kd * (tve - ve) + i_e
    od = kp_v * ed + kd * (tvd - vd) + i_d
    o_norm = math.sqrt(on * on + oe * oe + od * od)
    if o_norm > max_correction:
        k = max_correction / o_norm
        on, oe, od = on * k, oe * k, od * k
    command_v = (tvn + ff * ff_n + on, tve + ff * ff_e + oe, tvd + ff * ff_d + od)

    # Heading: turn in proportion to progress along the leg, rate limited.
    yaw_goal = route.yaw_goal_rad[index]
    if yaw_goal is None:
        yaw_goal = leg_yaw_start
    wanted = leg_yaw_start + wrap_pi(yaw_goal - leg_yaw_start) * fraction
    step_max = max_yaw_rate * dt_s
    delta = wrap_pi(wanted - memory.yaw_ref)
    delta = -step_max if delta < -step_max else step_max if delta > step_max else delta
    yaw_ref = wrap_pi(memory.yaw_ref + delta)
    new_memory = PathMemory(
        index, done, hold_until, (rn, re, rd), (vrn, vre, vrd), (arn, are, ard),
        ((spn, spe, spd), (svn, sve, svd), (san, sae, sad), (sjn, sje, sjd)), lag_stage,
        (i_n, i_e, i_d), yaw_ref, leg_yaw_start, memory.start_time_s,
    )
    return VelocityCommand(command_v, yaw_ref, delta / dt_s), new_memory
