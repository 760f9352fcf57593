"""Seed 001's hexarotor on five rotors: the references it flies once a rotor has failed.

:mod:`hexlink.control.omni_fault` says what five rotors can give (every torque, the force in
the plane of the two intact pairs' axes). This module says what to ask of them, every
control period, so that the vehicle gets from wherever the failure caught it (hovering,
or at 32 m/s on a leg) to the ground at a walking pace. Two references, both followed
with bounded rate and acceleration and fed forward to the law (eq. 29's ``v_bar``,
``v_bar_dot``, ``w_bar``, ``w_bar_dot``), because the law's steps are what failed before
(docs/airframes.md#fault-tolerant-control, "what was tried"):

Position (:func:`position_reference`)
    The paper commands a pose as a step; a LAND plan from 30 m up is then a 28 m step,
    which eq. 29's PD answers by asking for 28 m/s^2 downwards, more than gravity: the
    rotors asked to push *down* with 9 N, the force the attitude must point swinging
    through the broken axis, the vehicle tumbling. Here the reference starts where the
    vehicle is, with its velocity, and moves towards the commanded position with bounded
    speed (:class:`FiveRotorLimits`: 2 m/s horizontally, 1.5 m/s down, 1 m/s up, and the
    route's speed) and bounded acceleration, slowing on the way in as ``sqrt(2 a d)`` so
    that it stops at the goal without going past it. A goal on the ground is reached at the
    touchdown speed (0.3 m/s). At cruise that is braking first, then coming back to the
    landing point: the horizontal limit is the rotors' share plus what the body drag gives
    at the reference's speed (the model's drag, 9.6e-3 N/(m/s)^2: 20 m/s^2 at 32 m/s), so
    the vehicle sheds most of its speed while the air helps. (``lyapunov-di``'s observer
    removes the drag the feed-forward does not carry; ``lyapunov`` and ``geometric`` leave
    it to their feedback, which then brakes a little harder than the reference.)
Attitude (:func:`attitude_reference`)
    The force the law asks for (weight plus the position loop's demand) must lie in the
    intact pairs' plane, so the broken pair's axis must be perpendicular to it. The target
    is kept from step to step (:func:`hexlink.control.omni_fault.freed_attitude` of the last
    target: the least rotation that makes the axis perpendicular to the force now), so it
    moves continuously as the force turns, braking included. The rule it replaces (the
    least rotation away from the mission's level attitude, with a 45 deg switch near the
    force line) jumped from one side of the force line to the other while braking, through
    the attitude where no pair carries the weight. Only the first target, when the broken
    axis lies along the force (a lifting rotor lost in a hover), is a choice
    (:data:`hexlink.control.omni_fault.LANDING_TURN_AXIS_FRD`: the pitch its survivor's
    lift turns it into). The commanded attitude then follows the target with bounded rate
    and angular acceleration (the same ``sqrt(2 a theta)`` approach, on the rotation vector
    between them), as the attitude shaper of large steps does
    (:mod:`hexlink.control.attitude_shaper`), so a 90 deg turn is flown as a turn and not
    as a step into the Gibbs bound.

Gains (:func:`recovery_gains`, :func:`recovery_geometric_gains`): after a failure the attitude
loop at 10 rad/s and the position loop at 2 rad/s, both critically damped.

Pure, plain floats: run by :class:`hexlink.control.omni.OmniController` at 250 Hz once a
rotor failure is known, its memory (:class:`FiveRotorMemory`) kept in the controller's.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

from hexlink.airframe import OmniHexParams
from hexlink.control.attitude_shaper import exp_rotation, rotation_vector
from hexlink.control.geometric import GeometricGains
from hexlink.control.lyapunov import LyapunovGains
from hexlink.control.omni_fault import freed_attitude
from hexlink.geometry import Quat, Vec3, quat_multiply, quat_normalize
from hexlink.state import VehicleState

__all__ = [
    "FIVE_ROTOR_LIMITS",
    "IDLE",
    "RECOVERY_ATTITUDE_STIFFNESS",
    "RECOVERY_POSITION_FREQUENCY_RADPS",
    "FiveRotorLimits",
    "FiveRotorMemory",
    "attitude_reference",
    "drag_acceleration",
    "position_reference",
    "recovery_gains",
    "recovery_geometric_gains",
    "start_references",
]

_ZERO3: Vec3 = (0.0, 0.0, 0.0)

RECOVERY_ATTITUDE_STIFFNESS = 100.0
"""eq. 29's attitude stiffness after a rotor failure, 1/s^2 (with rate damping 20 1/s: 10 rad/s,
critically damped, where the paper's 3 and 2 give 1.7 rad/s): losing a rotor of the lifting
pair needs a 90 deg turn before another pair can carry the weight, and at the paper's pace the
vehicle falls for two seconds first; the rotors' 0.025 s lag allows this much."""
RECOVERY_POSITION_FREQUENCY_RADPS = 2.0
"""The position loop's natural frequency after a rotor failure, rad/s, critically damped (eq.
29's K1 = 4, K2 = 4 1/s; the paper's 1 and 2 give 1 rad/s): the vehicle then flies a
reference that moves gently (:func:`position_reference`), and what it must
catch is the fall while the first turn gives the weight to another pair; at 1 rad/s a
lifting rotor stopped in a hover 1 m up touches down at 1.3 m/s, at 2 rad/s at 0.4 m/s."""


def recovery_gains(gains: LyapunovGains) -> LyapunovGains:
    """The gains flown after a rotor failure: the attitude loop's at
    :data:`RECOVERY_ATTITUDE_STIFFNESS`, the position loop's at least at
    :data:`RECOVERY_POSITION_FREQUENCY_RADPS`."""
    k = max(gains.attitude_stiffness, RECOVERY_ATTITUDE_STIFFNESS)
    damping = 2.0 * math.sqrt(k)
    dx, dy, dz = gains.rate_damping
    wn = RECOVERY_POSITION_FREQUENCY_RADPS
    px, py, pz = gains.position_stiffness
    vx, vy, vz = gains.velocity_damping
    return dataclasses.replace(gains, attitude_stiffness=k,
                               rate_damping=(max(dx, damping), max(dy, damping), max(dz, damping)),
                               position_stiffness=(max(px, wn * wn), max(py, wn * wn), max(pz, wn * wn)),
                               velocity_damping=(max(vx, 2.0 * wn), max(vy, 2.0 * wn), max(vz, 2.0 * wn)))


def recovery_geometric_gains(gains: GeometricGains) -> GeometricGains:
    """``geometric``'s gains after a rotor failure: the attitude loop at least as fast and as
    damped as eq. 29's recovery (:data:`RECOVERY_ATTITUDE_STIFFNESS`: 10 rad/s, critically
    damped), the position loop at least :data:`RECOVERY_POSITION_FREQUENCY_RADPS`, for the
    same reasons."""
    wn = max(gains.attitude_natural_frequency_radps, math.sqrt(RECOVERY_ATTITUDE_STIFFNESS))
    return dataclasses.replace(gains, attitude_natural_frequency_radps=wn,
                               attitude_damping_ratio=max(gains.attitude_damping_ratio, 1.0),
                               position_natural_frequency_radps=max(gains.position_natural_frequency_radps,
                                                                    RECOVERY_POSITION_FREQUENCY_RADPS),
                               position_damping_ratio=max(gains.position_damping_ratio, 1.0))


class FiveRotorLimits(NamedTuple):
    """How fast the five-rotor references may move (SI units).

    Fields
    ------
    horizontal_speed_mps, descent_mps, climb_mps : speed limits of the position reference
        (PX4's MPC_XY_VEL_MAX-like horizontal limit, well inside what one pair gives; the
        descent at the LAND plan's MPC_Z_VEL_MAX_DN; the route's own speed caps them too)
    horizontal_accel_mps2 : the rotors' share of the horizontal braking and speeding up, about
        1 g: 5 N beside the 4.9 N weight, 7 N on one pair of 12 N, the rest left to the
        feedback and the torques (the model's body drag at the reference's speed is added to
        it when braking: from 32 m/s it stops in 2.2 s and 28 m)
    vertical_accel_mps2 : the vertical acceleration limit (a fall the turn left is caught
        at this rate)
    approach_accel_mps2 : the deceleration of the ``sqrt(2 a d)`` approach to the goal, so
        the reference arrives at rest (on the ground: at the touchdown speed)
    touchdown_mps : the speed the reference reaches the ground at, and keeps below it
        (a third of the 1 m/s a safe touchdown may have)
    below_ground_m : how far below the ground the reference goes on, so that the vehicle
        lands whatever its height estimate says but presses on the ground with a bounded
        force once there (eq. 29's position stiffness times this)
    linear_time_s : within ``a T^2`` of the goal the approach is linear, ``d / T``, not the
        square root (whose slope is infinite at the goal)
    attitude_rate_radps : top rate of the attitude reference (the recovery attitude loop's
        10 rad/s bandwidth: faster cannot be followed)
    attitude_accel_radps2 : its angular acceleration limit: half the six-rotor worst-case
        torque authority over J (the attitude shaper's 88 rad/s^2), which the turning pair
        gives with thrust to spare beside the weight
    attitude_linear_time_s : as ``linear_time_s``, for the attitude approach
    """

    horizontal_speed_mps: float = 2.0
    descent_mps: float = 1.5
    climb_mps: float = 1.0
    horizontal_accel_mps2: float = 10.0
    vertical_accel_mps2: float = 4.0
    approach_accel_mps2: float = 1.0
    touchdown_mps: float = 0.3
    below_ground_m: float = 0.5
    linear_time_s: float = 0.5
    attitude_rate_radps: float = 10.0
    attitude_accel_radps2: float = 88.0
    attitude_linear_time_s: float = 0.1


FIVE_ROTOR_LIMITS = FiveRotorLimits()


class FiveRotorMemory(NamedTuple):
    """What the five-rotor references keep between steps (NED, FRD, SI).

    Fields
    ------
    started : False until the first step after the failure became known (:func:`start_references`)
    position_ned_m, velocity_ned_mps : the position reference and its velocity
    target_quaternion : the freed attitude in force (body FRD to NED), kept continuous
    quaternion : the attitude reference that follows it
    rates_radps : the attitude reference's body rates (in its own frame), rad/s
    """

    started: bool = False
    position_ned_m: Vec3 = _ZERO3
    velocity_ned_mps: Vec3 = _ZERO3
    target_quaternion: Quat = (1.0, 0.0, 0.0, 0.0)
    quaternion: Quat = (1.0, 0.0, 0.0, 0.0)
    rates_radps: Vec3 = _ZERO3


IDLE = FiveRotorMemory()


def start_references(state: VehicleState) -> FiveRotorMemory:
    """The references at the first five-rotor step: the vehicle's own position, velocity,
    attitude and rates, so that nothing steps; the target is chosen at the first
    :func:`attitude_reference`."""
    return FiveRotorMemory(True, state.position_ned_m, state.velocity_ned_mps, state.quaternion,
                           state.quaternion, state.body_rates_radps)


def _approach(distance: float, speed_limit: float, accel: float, linear_time: float) -> float:
    """The speed (>= 0) at ``distance`` (>= 0) from the goal that stops at it: ``sqrt(2 a d)``,
    linear ``d / T`` near it, at most ``speed_limit``."""
    speed = math.sqrt(2.0 * accel * distance)
    linear = distance / linear_time
    speed = linear if linear < speed else speed
    return speed_limit if speed > speed_limit else speed


def drag_acceleration(velocity_ned_mps: Vec3, model: OmniHexParams) -> float:
    """The body drag's deceleration (m/s^2, >= 0) at a speed through still air, from the
    model's largest axis coefficient (the frame is the same along its three axes):
    ``1/2 rho |C A| v^2 / m``."""
    vn, ve, vd = velocity_ned_mps
    c = max(abs(model.force_coeff_x * model.area_x_m2), abs(model.force_coeff_y * model.area_y_m2),
            abs(model.force_coeff_z * model.area_z_m2))
    return 0.5 * model.air_density_kgpm3 * c * (vn * vn + ve * ve + vd * vd) / model.mass_kg


def position_reference(
    memory: FiveRotorMemory,
    goal_ned_m: Vec3,
    speed_cap_mps: float,
    period_s: float,
    model: OmniHexParams,
    limits: FiveRotorLimits = FIVE_ROTOR_LIMITS,
) -> tuple[Vec3, Vec3, Vec3, FiveRotorMemory]:
    """This step's position reference (NED m), its velocity (m/s) and acceleration (m/s^2,
    the mean over the coming period), and the memory for the next step.

    The velocity is steered towards the approach velocity (towards ``goal_ned_m``: at most
    the limits and ``speed_cap_mps``, stopping at the goal) at the acceleration limits;
    the horizontal braking limit adds the model's drag deceleration at the reference's
    speed (module docstring)."""
    pn, pe, pd = memory.position_ned_m
    vn, ve, vd = memory.velocity_ned_mps
    gn, ge, gd = goal_ned_m
    # Horizontal: towards the goal, slowing as sqrt(2 a d).
    en, ee = gn - pn, ge - pe
    distance = math.sqrt(en * en + ee * ee)
    horizontal_limit = limits.horizontal_speed_mps if limits.horizontal_speed_mps < speed_cap_mps else speed_cap_mps
    speed = _approach(distance, horizontal_limit, limits.approach_accel_mps2, limits.linear_time_s)
    wn, we = (en / distance * speed, ee / distance * speed) if distance > 0.0 else (0.0, 0.0)
    # Vertical: down at the descent limit, up at the climb limit; a goal on the ground (at or
    # below home's height, where every LAND plan ends) is reached at the touchdown speed, and
    # the reference goes on down at it, so the vehicle lands whatever its height estimate says.
    ed = gd - pd
    vertical_limit = limits.descent_mps if ed > 0.0 else limits.climb_mps
    vertical_limit = vertical_limit if vertical_limit < speed_cap_mps else speed_cap_mps
    if gd >= 0.0:
        touchdown = limits.touchdown_mps if limits.touchdown_mps < vertical_limit else vertical_limit
        if ed > 0.0:
            wd = math.sqrt(touchdown * touchdown + 2.0 * limits.approach_accel_mps2 * ed)
            wd = vertical_limit if wd > vertical_limit else wd
        else:  # below the ground: on at the touchdown speed, stopping the margin further down
            margin = limits.below_ground_m + ed
            wd = _approach(margin if margin > 0.0 else 0.0, touchdown, limits.approach_accel_mps2,
                           limits.linear_time_s)
    else:
        wd = math.copysign(_approach(abs(ed), vertical_limit, limits.approach_accel_mps2, limits.linear_time_s), ed)
    # The change of velocity, within the acceleration limits (horizontal: as a vector; the
    # drag brakes as well, so braking may ask for its share more).
    dn, de = wn - vn, we - ve
    change = math.sqrt(dn * dn + de * de)
    accel = limits.horizontal_accel_mps2
    if dn * vn + de * ve < 0.0:
        accel += drag_acceleration((vn, ve, vd), model)
    step = accel * period_s
    if change > step:
        dn, de = dn * step / change, de * step / change
    dd = wd - vd
    step = limits.vertical_accel_mps2 * period_s
    dd = step if dd > step else -step if dd < -step else dd
    un, ue, ud = vn + dn, ve + de, vd + dd
    inverse = 1.0 / period_s
    new = memory._replace(
        position_ned_m=(pn + 0.5 * period_s * (vn + un), pe + 0.5 * period_s * (ve + ue),
                        pd + 0.5 * period_s * (vd + ud)),
        velocity_ned_mps=(un, ue, ud))
    return memory.position_ned_m, memory.velocity_ned_mps, (dn * inverse, de * inverse, dd * inverse), new


def attitude_reference(
    memory: FiveRotorMemory,
    force_ned: Vec3,
    failed_rotor: int,
    period_s: float,
    limits: FiveRotorLimits = FIVE_ROTOR_LIMITS,
) -> tuple[Quat, Vec3, Vec3, FiveRotorMemory]:
    """This step's attitude reference (body FRD to NED), its body rates (rad/s, in its own
    frame) and angular acceleration (rad/s^2, the mean over the coming period), and the
    memory for the next step.

    ``force_ned`` (N) is the force the law asks the rotors for; the target turns with it
    (:func:`hexlink.control.omni_fault.freed_attitude`), and the reference follows the
    target with bounded rate and acceleration."""
    target = freed_attitude(memory.target_quaternion, force_ned, failed_rotor)
    q = memory.quaternion
    # The rotation from the reference to the target, in the reference's body frame.
    ex, ey, ez = rotation_vector(quat_multiply((q[0], -q[1], -q[2], -q[3]), target))
    angle = math.sqrt(ex * ex + ey * ey + ez * ez)
    rate = _approach(angle, limits.attitude_rate_radps, limits.attitude_accel_radps2,
                     limits.attitude_linear_time_s)
    wx, wy, wz = (ex / angle * rate, ey / angle * rate, ez / angle * rate) if angle > 0.0 else _ZERO3
    px, py, pz = memory.rates_radps
    dx, dy, dz = wx - px, wy - py, wz - pz
    change = math.sqrt(dx * dx + dy * dy + dz * dz)
    step = limits.attitude_accel_radps2 * period_s
    if change > step:
        dx, dy, dz = dx * step / change, dy * step / change, dz * step / change
    ux, uy, uz = px + dx, py + dy, pz + dz
    half = 0.5 * period_s
    turned = quat_normalize(quat_multiply(q, exp_rotation((half * (px + ux), half * (py + uy), half * (pz + uz)))))
    inverse = 1.0 / period_s
    new = memory._replace(target_quaternion=target, quaternion=turned, rates_radps=(ux, uy, uz))
    return q, memory.rates_radps, (dx * inverse, dy * inverse, dz * inverse), new
