"""Seed 000 trajectory loop (``lelkov``): PD on the waypoint error with relative velocity
limits (eqs. 6-7), the errata of docs/errata.md#seed-000 applied:

* 11 - eq. 6's heading output is a rate; it is integrated into a heading reference, and
  every heading error is wrapped to [-pi, pi).
* 12 - eq. 6's ``-k_d de/dt`` is positive velocity feedback (de/dt = -v for a fixed goal);
  we use the usual PD sign, derivative on the measurement: ``k_p e - k_d v``.
* 13 - eq. 7 is dimensionless as printed; read as ``|v_i| <= v_max |L_i| / L``.
* 14 - a waypoint is reached inside its acceptance radius or on crossing the plane through
  it normal to the leg (:func:`hexlink.control.arrival.reached`); each eq. 7 limit has a
  floor so that a leg along one axis still corrects the error across it.

Holds are waited out by the rule all guidance loops share (:mod:`hexlink.control.arrival`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from hexlink.control.arrival import NOT_HOLDING, hold_step, reached
from hexlink.control.backstepping import VelocityCommand
from hexlink.control.route import Route
from hexlink.geometry import Vec3, quat_to_euler, wrap_pi
from hexlink.pickling import reduce_by_init
from hexlink.state import VehicleState

__all__ = ["GuidanceMemory", "LelkovGains", "advance", "initial_guidance_memory", "lelkov_guidance_step"]


@dataclass(frozen=True)
class LelkovGains:
    """Seed 000, Section 4; v_max of eq. 7 and the floor of erratum 14."""

    kpx: float = 0.45
    kpy: float = 0.7
    kpz: float = 1.3
    kph: float = 3.4
    kdx: float = 0.1
    kdy: float = 0.1
    kdz: float = 0.1
    kdh: float = 0.2
    max_speed_mps: float = 3.0
    limit_floor_fraction: float = 0.05  # of max_speed_mps

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)  # picklable when compiled (hexlink.pickling)


class GuidanceMemory(NamedTuple):
    """Progress along the route and the heading reference, rad."""

    vertex: int  # route vertex being flown to
    yaw_ref: float
    hold_until_s: float  # < 0: not holding (hexlink.control.arrival)
    done: bool


def initial_guidance_memory(route: Route, state: VehicleState) -> GuidanceMemory:
    _, _, yaw = quat_to_euler(state.quaternion)
    return GuidanceMemory(min(1, route.last), yaw, NOT_HOLDING, route.last == 0)


def advance(route: Route, memory: GuidanceMemory, position: Vec3, time_s: float) -> GuidanceMemory:
    """Move on from every vertex reached (erratum 14: :func:`~hexlink.control.arrival.reached`)
    whose hold is over, by the shared rule of :func:`~hexlink.control.arrival.hold_step`."""
    index, yaw_ref, hold_until, done = memory
    pn, pe, pd = position
    last = route.last
    while not done:
        arrived = reached(route, index, pn, pe, pd)
        leave, hold_until = hold_step(route.hold_s[index], hold_until, time_s, arrived, arrived or index != last)
        if not leave:
            break
        if index == last:
            done = True
        else:
            index += 1
    return GuidanceMemory(index, yaw_ref, hold_until, done)


def lelkov_guidance_step(
    state: VehicleState, route: Route, memory: GuidanceMemory, gains: LelkovGains, dt_s: float
) -> tuple[VelocityCommand, GuidanceMemory]:
    """Eqs. 6-7: desired velocities and heading rate towards the current waypoint."""
    position = state.position_ned_m
    # Progress can change only holding or on arrival (a hold is waited out wherever the
    # vehicle is: hexlink.control.arrival).
    if not memory.done and (memory.hold_until_s >= 0.0
                            or reached(route, memory.vertex, position[0], position[1], position[2])):
        memory = advance(route, memory, position, state.time_s)
    index = memory.vertex
    goal = route.vertices[index]
    vn, ve, vd = state.velocity_ned_mps
    _, t, _ = route.legs[index]
    vmax = route.speed_mps[index] or gains.max_speed_mps
    floor = gains.limit_floor_fraction * vmax
    lim_n = max(vmax * abs(t[0]), floor)
    lim_e = max(vmax * abs(t[1]), floor)
    lim_d = max(vmax * abs(t[2]), floor)
    vn_d = gains.kpx * (goal[0] - position[0]) - gains.kdx * vn
    ve_d = gains.kpy * (goal[1] - position[1]) - gains.kdy * ve
    vd_d = gains.kpz * (goal[2] - position[2]) - gains.kdz * vd
    vn_d = -lim_n if vn_d < -lim_n else lim_n if vn_d > lim_n else vn_d
    ve_d = -lim_e if ve_d < -lim_e else lim_e if ve_d > lim_e else ve_d
    vd_d = -lim_d if vd_d < -lim_d else lim_d if vd_d > lim_d else vd_d

    # Heading (eq. 6, errata 11 and 12): a rate from the wrapped error, integrated. Only
    # the yaw of the ZYX angles is needed (geometry.quat_to_euler's third angle).
    qw, qx, qy, qz = state.quaternion
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    yaw_goal = route.yaw_goal_rad[index]
    if yaw_goal is None:
        yaw_goal = memory.yaw_ref
    yaw_rate_body = state.body_rates_radps[2]
    yaw_rate_d = gains.kph * wrap_pi(yaw_goal - yaw) - gains.kdh * yaw_rate_body
    yaw_ref = wrap_pi(memory.yaw_ref + yaw_rate_d * dt_s)
    return (
        VelocityCommand((vn_d, ve_d, vd_d), yaw_ref, yaw_rate_d),
        GuidanceMemory(index, yaw_ref, memory.hold_until_s, memory.done),
    )

