"""The arrival-and-hold rule the guidance loops share (hexlink.control.arrival), and each
loop's use of it: a hold starts on arrival, is waited out wherever the vehicle drifts, ends
exactly at its end time, and the last waypoint ends the route only while the vehicle is there."""

import math

import pytest

from hexlink.airframe import OmniHexParams
from hexlink.control.arrival import NOT_HOLDING, hold_step, inside_radius, past_plane, reached
from hexlink.control.backstepping import LocomotionGains
from hexlink.control.omni import OmniController
from hexlink.control.path import PathGains, initial_path_memory, make_path_plan, path_guidance_step
from hexlink.control.route import build_route
from hexlink.control.trajectory import LelkovGains, initial_guidance_memory, lelkov_guidance_step
from hexlink.flight_plan import Waypoint
from hexlink.geometry import euler_to_quat
from hexlink.mission.items import MAV_CMD_WAYPOINT_USER_1
from hexlink.state import VehicleState

# --- the rule -------------------------------------------------------------------------------


def test_not_arrived_and_not_holding_stays_without_a_hold():
    assert hold_step(2.0, NOT_HOLDING, 5.0, False, True) == (False, NOT_HOLDING)
    assert hold_step(0.0, NOT_HOLDING, 5.0, False, True) == (False, NOT_HOLDING)


@pytest.mark.parametrize("hold_s", [0.0, -1.0, math.nan])
def test_no_hold_passes_at_once(hold_s):
    assert hold_step(hold_s, NOT_HOLDING, 5.0, True, True) == (True, NOT_HOLDING)


def test_arrival_starts_the_hold_which_ends_exactly_at_its_end_time():
    leave, until = hold_step(2.5, NOT_HOLDING, 10.0, True, True)
    assert (leave, until) == (False, 12.5)
    assert hold_step(2.5, until, math.nextafter(12.5, 0.0), True, True) == (False, 12.5)
    assert hold_step(2.5, until, 12.5, True, True) == (True, NOT_HOLDING)


def test_a_started_hold_is_waited_out_when_the_vehicle_leaves():
    _, until = hold_step(1.0, NOT_HOLDING, 3.0, True, True)
    # Drifted out: neither restarted nor stopped...
    assert hold_step(1.0, until, 3.5, False, True) == (False, 4.0)
    # ... and over on time, wherever the vehicle is.
    assert hold_step(1.0, until, 4.0, False, True) == (True, NOT_HOLDING)


def test_a_hold_at_the_last_waypoint_stays_over_until_the_vehicle_is_there():
    _, until = hold_step(2.0, NOT_HOLDING, 1.0, True, True)
    assert hold_step(2.0, until, 3.0, False, False) == (False, 3.0)  # over, not there: stays over
    assert hold_step(2.0, until, 60.0, False, False) == (False, 3.0)  # not restarted, however long
    assert hold_step(2.0, until, 60.004, True, True) == (True, NOT_HOLDING)  # there: done at once


def test_a_last_waypoint_without_hold_needs_the_vehicle_there():
    assert hold_step(0.0, NOT_HOLDING, 1.0, True, False) == (False, NOT_HOLDING)


def test_a_hold_started_and_over_in_one_step_still_needs_leave():
    # A hold below the resolution of the clock is over as it starts.
    assert hold_step(1e-20, NOT_HOLDING, 100.0, True, True) == (True, NOT_HOLDING)
    assert hold_step(1e-20, NOT_HOLDING, 100.0, True, False) == (False, 100.0)


# --- the geometric tests --------------------------------------------------------------------


def test_inside_radius_includes_the_sphere():
    route = build_route((0, 0, 0), [Waypoint((10.0, 0.0, 0.0), acceptance_radius_m=0.5)])
    assert inside_radius(route, 1, 10.0, 0.5, 0.0)
    assert not inside_radius(route, 1, 10.0, 0.0, 0.5001)
    assert inside_radius(route, 0, 0.3, 0.0, -0.3)  # the start, default radius 0.5


def test_past_plane_is_erratum_14_and_a_zero_leg_has_no_plane():
    route = build_route((0, 0, 0), [Waypoint((10.0, 0.0, 0.0)), Waypoint((10.0, 0.0, 0.0))])
    assert past_plane(route, 1, 10.0, 7.0, 0.0)  # on the plane, far to the side
    assert not past_plane(route, 1, 9.99, 7.0, 0.0)
    assert not past_plane(route, 2, 20.0, 0.0, 0.0)  # zero-length leg
    assert reached(route, 1, 10.0, 7.0, 0.0) and reached(route, 2, 10.2, 0.0, 0.0)
    assert not reached(route, 2, 11.0, 0.0, 0.0)


# --- the loops ------------------------------------------------------------------------------


def _state(t, position, quaternion=(1.0, 0.0, 0.0, 0.0)):
    return VehicleState(t, position, (0.0, 0.0, 0.0), quaternion, (0.0, 0.0, 0.0))


def _held_route():
    return build_route((0, 0, -5), [Waypoint((5.0, 0.0, -5.0), hold_s=1.0, acceptance_radius_m=0.1),
                                    Waypoint((5.0, 5.0, -5.0), hold_s=1.0, acceptance_radius_m=0.1)])


def test_lelkov_waits_out_a_hold_the_vehicle_drifted_out_of_and_ends_only_there():
    route, gains = _held_route(), LelkovGains()
    memory = initial_guidance_memory(route, _state(0.0, (0.0, 0.0, -5.0)))
    _, memory = lelkov_guidance_step(_state(2.0, (5.0, 0.0, -5.0)), route, memory, gains, 0.004)
    assert (memory.vertex, memory.hold_until_s) == (1, 3.0)
    away = (4.0, 0.0, -5.0)  # 1 m short: outside the radius, before the plane
    _, memory = lelkov_guidance_step(_state(2.996, away), route, memory, gains, 0.004)
    assert memory.vertex == 1
    _, memory = lelkov_guidance_step(_state(3.0, away), route, memory, gains, 0.004)
    assert (memory.vertex, memory.hold_until_s) == (2, NOT_HOLDING)
    _, memory = lelkov_guidance_step(_state(4.0, (5.0, 5.0, -5.0)), route, memory, gains, 0.004)
    _, memory = lelkov_guidance_step(_state(5.2, (5.0, 4.0, -5.0)), route, memory, gains, 0.004)
    assert not memory.done and memory.hold_until_s == 5.0  # over, the vehicle not there: stays over
    _, memory = lelkov_guidance_step(_state(9.0, (5.0, 5.05, -5.0)), route, memory, gains, 0.004)
    assert memory.done


def test_path_waits_out_a_hold_while_the_vehicle_keeps_up():
    route = _held_route()
    plan = make_path_plan(route, PathGains(), LocomotionGains())
    memory = initial_path_memory(route, _state(0.0, (0.0, 0.0, -5.0)))
    # The reference rests on vertex 1, the hold started at 2 s; the vehicle 0.5 m off,
    # outside the 0.1 m radius but within max_lag_m.
    memory = memory._replace(p_ref=(5.0, 0.0, -5.0), hold_until_s=3.0)
    _, memory = path_guidance_step(_state(2.996, (5.0, 0.5, -5.0)), plan, memory, 0.004)
    assert (memory.vertex, memory.hold_until_s) == (1, 3.0)
    _, late = path_guidance_step(_state(3.0, (5.0, 1.5, -5.0)), plan, memory, 0.004)
    assert late.vertex == 1  # 1.5 m behind its reference: path's own lag rule waits
    _, memory = path_guidance_step(_state(3.0, (5.0, 0.5, -5.0)), plan, memory, 0.004)
    assert (memory.vertex, memory.hold_until_s) == (2, NOT_HOLDING)


def test_omni_waits_out_a_hold_through_an_attitude_excursion():
    waypoints = [Waypoint((0.0, 0.0, -10.0), yaw_rad=0.0, hold_s=1.0, command=MAV_CMD_WAYPOINT_USER_1),
                 Waypoint((5.0, 0.0, -10.0), yaw_rad=0.0, command=MAV_CMD_WAYPOINT_USER_1, seq=1)]
    controller = OmniController.from_waypoints("lyapunov", OmniHexParams(), waypoints, start_ned_m=(0.0, 0.0, -10.0))
    memory = controller.initial_memory(_state(0.0, (0.0, 0.0, -10.0)))
    _, memory, info = controller.step(_state(0.5, (0.0, 0.0, -10.0)), memory)
    assert (info.target_index, memory.hold_until_s) == (1, 1.5)
    tilted = euler_to_quat(math.radians(5.0), 0.0, 0.0)  # beyond the 2 deg tolerance
    _, memory, info = controller.step(_state(1.5, (0.0, 0.0, -10.0), tilted), memory)
    assert info.target_index == 2 and not info.done
