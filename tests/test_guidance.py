"""Trajectory loops: waypoint arrival (erratum 14), eq. 7 limits, corner speeds, heading."""

import math

import pytest

from hexlink.control.path import PathGains, corner_speeds
from hexlink.control.route import build_route
from hexlink.control.trajectory import LelkovGains, initial_guidance_memory, lelkov_guidance_step
from hexlink.flight_plan import Waypoint
from hexlink.geometry import euler_to_quat
from hexlink.state import VehicleState
from sim.closed_loop import RunConfig, RunStatus, fly_planar
from sim.wind import Wind


def state_at(position, velocity=(0.0, 0.0, 0.0), yaw=0.0, t=0.0):
    return VehicleState(t, tuple(position), tuple(velocity), euler_to_quat(0.0, 0.0, yaw), (0.0, 0.0, 0.0))


def test_eq7_limits_are_relative_to_the_leg_and_floored():
    route = build_route((0, 0, 0), [Waypoint((30.0, 40.0, 0.0))])
    memory = initial_guidance_memory(route, state_at((0, 0, 0)))
    cmd, _ = lelkov_guidance_step(state_at((0, 0, 0)), route, memory, LelkovGains(), 0.004)
    vn, ve, _ = cmd.velocity_ned_mps
    assert vn == pytest.approx(3.0 * 30 / 50)  # v_max |L_x| / L (erratum 13)
    assert ve == pytest.approx(3.0 * 40 / 50)
    # Across the leg the limit is the floor, not zero, so a cross error is corrected (14).
    cmd, _ = lelkov_guidance_step(state_at((0, 0, 1.0)), route, memory, LelkovGains(), 0.004)
    assert cmd.velocity_ned_mps[2] == pytest.approx(-0.05 * 3.0)


def test_pd_uses_derivative_on_measurement_erratum_12():
    route = build_route((0, 0, 0), [Waypoint((2.0, 0.0, 0.0))])
    memory = initial_guidance_memory(route, state_at((0, 0, 0)))
    still, _ = lelkov_guidance_step(state_at((0, 0, 0)), route, memory, LelkovGains(), 0.004)
    moving, _ = lelkov_guidance_step(state_at((0, 0, 0), (1.0, 0, 0)), route, memory, LelkovGains(), 0.004)
    assert moving.velocity_ned_mps[0] < still.velocity_ned_mps[0]  # moving towards it: damped


def test_waypoint_counts_when_its_plane_is_crossed_erratum_14():
    route = build_route((0, 0, 0), [Waypoint((10.0, 0.0, 0.0)), Waypoint((10.0, 10.0, 0.0))])
    memory = initial_guidance_memory(route, state_at((0, 0, 0)))
    _, memory = lelkov_guidance_step(state_at((9.0, 3.0, 0.0)), route, memory, LelkovGains(), 0.004)
    assert memory.vertex == 1  # 3 m to the side, 1 m short: not yet
    _, memory = lelkov_guidance_step(state_at((10.01, 3.0, 0.0)), route, memory, LelkovGains(), 0.004)
    assert memory.vertex == 2  # past the plane through it: reached, though 3 m away


def test_axis_aligned_leg_with_offset_start_does_not_deadlock():
    """A pure radius with the per-axis limits of eq. 7 would never correct the side error."""
    wps = [Waypoint((0.0, 0.0, -10.0)), Waypoint((40.0, 0.0, -10.0))]
    result = fly_planar(wps, "lelkov")
    assert result.status is RunStatus.COMPLETED


def test_corner_speed_bounds_the_velocity_jump():
    gains = PathGains()
    wps = [Waypoint((0, 0, -10)), Waypoint((20, 0, -10)), Waypoint((20, 20, -10)), Waypoint((40, 20, -10)),
           Waypoint((60, 20, -10))]
    route = build_route((0, 0, -10), wps)
    speeds = corner_speeds(route, gains)
    assert speeds[-1] == 0.0  # stop at the end
    # 90 deg corners: 2 v sin(45 deg) = jump.
    assert speeds[2] == pytest.approx(gains.corner_velocity_jump_mps / (2 * math.sin(math.radians(45))))
    assert speeds[4] == pytest.approx(gains.cruise_speed_mps)  # straight on: full speed


def test_hold_time_waits_at_the_waypoint():
    wps = [Waypoint((0, 0, -5)), Waypoint((5, 0, -5), hold_s=3.0), Waypoint((10, 0, -5))]
    for controller in ("lelkov", "path"):
        plain = fly_planar([wps[0], Waypoint((5, 0, -5)), wps[2]], controller)
        held = fly_planar(wps, controller)
        assert held.status is RunStatus.COMPLETED
        assert held.flight_time_s > plain.flight_time_s + 2.5


@pytest.mark.parametrize("hold_s", [8.0, 12.0])
def test_a_long_hold_is_waited_out_once_and_the_mission_goes_on(hold_s):
    # The path reference used to re-test its arrival during a hold; resting on the vertex it
    # could settle a rounding error short and hold the vehicle there until "stuck".
    wps = [Waypoint((0, 0, -5), hold_s=hold_s), Waypoint((3, 0, -5))]
    plain = {c: fly_planar([Waypoint((0, 0, -5)), wps[1]], c).flight_time_s for c in ("lelkov", "path")}
    held = {c: fly_planar(wps, c) for c in ("lelkov", "path")}
    for controller, result in held.items():
        assert result.status is RunStatus.COMPLETED, result.reason
        assert hold_s < result.flight_time_s - plain[controller] < hold_s + 1.0
    assert held["path"].flight_time_s <= 1.15 * held["lelkov"].flight_time_s


@pytest.mark.parametrize("controller", ["lelkov", "path"])
def test_heading_waypoints_across_pi_turn_the_short_way(controller):
    wps = [Waypoint((0, 0, -5), yaw_rad=math.radians(170)), Waypoint((15, 0, -5), yaw_rad=math.radians(-170))]
    result = fly_planar(wps, controller)
    assert result.status is RunStatus.COMPLETED
    yaws = [e[2] for e in result.trace.euler_rad]
    i170 = next(i for i, y in enumerate(yaws) if y > math.radians(165))
    # After reaching 170 deg it goes on through 180 deg: never back below 150 deg.
    later = [y for y in yaws[i170:] if y > 0]
    assert min(later) > math.radians(150)


@pytest.mark.parametrize("controller", ["lelkov", "path"])
def test_a_hold_at_the_last_waypoint_is_not_restarted_by_a_gust(controller):
    # A 5 cm radius in a gusty 12 m/s wind: path used to start the hold afresh whenever the
    # gust carried the vehicle out of the radius as the hold ended (stuck at 60 s).
    gusty = RunConfig(wind=Wind((0.0, 12.0, 0.0), (6.0, 6.0, 2.0), 2.0))
    last = {"acceptance_radius_m": 0.05}
    plain = fly_planar([Waypoint((0, 0, -5)), Waypoint((5, 0, -5), **last)], controller, config=gusty)
    held = fly_planar([Waypoint((0, 0, -5)), Waypoint((5, 0, -5), hold_s=2.0, **last)], controller, config=gusty)
    assert held.status is RunStatus.COMPLETED, held.reason
    assert held.flight_time_s < plain.flight_time_s + 2.0 + 1.0


@pytest.mark.parametrize("controller", ["lelkov", "path"])
def test_holds_count_in_the_stall_and_time_limits(controller):
    # 60 s without a new waypoint is "stuck", 60 s + 4 s/m the time limit: holds add to both.
    long_hold = fly_planar([Waypoint((0, 0, -5), hold_s=70.0), Waypoint((3, 0, -5))], controller)
    assert long_hold.status is RunStatus.COMPLETED, long_hold.reason
    many = [Waypoint((3.0 * i, 0, -5), hold_s=25.0) for i in range(5)]
    assert fly_planar(many, controller).status is RunStatus.COMPLETED
