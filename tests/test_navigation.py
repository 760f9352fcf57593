"""Navigation: how missions and the vehicle's modes become the waypoints that are flown."""

from __future__ import annotations

import pytest

from hexlink.mission.items import (
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    Mission,
    MissionError,
    MissionItem,
)
from hexlink.navigation import (
    SLOW_DESCENT_M,
    NavSettings,
    ends_on_ground,
    flown_mission,
    hold_plan,
    land_plan,
    mission_plan,
    mission_to_waypoints,
    return_plan,
    takeoff_plan,
)
from hexlink.params import Params

SETTINGS = NavSettings(acceptance_radius_m=0.5, land_speed_mps=0.7, return_altitude_m=5.0)


def item(command: int, north: float = 0.0, east: float = 0.0, down: float = 0.0) -> MissionItem:
    return MissionItem(command, 1, north, east, down)  # local NED: no geodesy


def positions(waypoints) -> list[tuple[float, float, float]]:
    return [tuple(w.position_ned_m) for w in waypoints]


def test_rtl_item_climbs_to_the_return_altitude() -> None:
    # The case: takeoff to 2 m, a waypoint at 2 m, RTL with RTL_RETURN_ALT 5: the
    # flight home is at 5 m, not at 2 m.
    mission = Mission((item(MAV_CMD_NAV_TAKEOFF, down=-2.0), item(MAV_CMD_NAV_WAYPOINT, 20.0, 0.0, -2.0),
                       item(MAV_CMD_NAV_RETURN_TO_LAUNCH)))
    plan = flown_mission(mission, SETTINGS, attitude_items=False)
    assert positions(plan) == [(0.0, 0.0, -2.0), (20.0, 0.0, -2.0), (20.0, 0.0, -5.0),
                               (0.0, 0.0, -5.0), (0.0, 0.0, -SLOW_DESCENT_M), (0.0, 0.0, 0.0)]
    assert [w.seq for w in plan] == [0, 1, 2, 2, 2, 2]
    assert [w.landing for w in plan] == [False] * 5 + [True]
    assert plan[-1].speed_mps == SETTINGS.land_speed_mps


def test_rtl_item_above_the_return_altitude_keeps_its_height() -> None:
    mission = Mission((item(MAV_CMD_NAV_WAYPOINT, 0.0, 30.0, -12.0), item(MAV_CMD_NAV_RETURN_TO_LAUNCH)))
    plan = flown_mission(mission, SETTINGS, attitude_items=False)
    assert positions(plan) == [(0.0, 30.0, -12.0), (0.0, 0.0, -12.0), (0.0, 0.0, -2.0), (0.0, 0.0, 0.0)]


def test_rtl_mode_and_rtl_item_fly_the_same_legs() -> None:
    here = (20.0, -10.0, -3.0)
    mode = return_plan(here, SETTINGS)
    as_item = mission_plan(mission_to_waypoints(Mission((item(MAV_CMD_NAV_RETURN_TO_LAUNCH),))), 0,
                           here, SETTINGS)
    assert positions(mode) == positions(as_item)
    assert [w.landing for w in mode] == [w.landing for w in as_item]


def test_land_item_is_flown_level_then_straight_down() -> None:
    mission = Mission((item(MAV_CMD_NAV_WAYPOINT, 0.0, 0.0, -10.0), item(MAV_CMD_NAV_LAND, 15.0, 5.0, -7.0)))
    plan = flown_mission(mission, SETTINGS, attitude_items=False)
    # The item's altitude is not used: a landing ends on the ground.
    assert positions(plan) == [(0.0, 0.0, -10.0), (15.0, 5.0, -10.0), (15.0, 5.0, -2.0), (15.0, 5.0, 0.0)]
    assert [w.command for w in plan[1:]] == [MAV_CMD_NAV_LAND] * 3
    assert ends_on_ground(mission_to_waypoints(mission))


def test_a_low_landing_is_one_slow_leg() -> None:
    plan = land_plan((3.0, 4.0, -1.5), SETTINGS)
    assert positions(plan) == [(3.0, 4.0, 0.0)]
    assert plan[0].speed_mps == SETTINGS.land_speed_mps and plan[0].landing


def test_takeoff_first_in_line_climbs_from_where_the_vehicle_is() -> None:
    waypoints = mission_to_waypoints(Mission((item(MAV_CMD_NAV_TAKEOFF, 50.0, 50.0, -8.0),
                                              item(MAV_CMD_NAV_WAYPOINT, 10.0, 0.0, -8.0))))
    plan = mission_plan(waypoints, 0, (1.0, 2.0, 0.0), SETTINGS)
    assert positions(plan)[0] == (1.0, 2.0, -8.0)


def test_mission_plan_from_a_later_item_and_default_radii() -> None:
    waypoints = mission_to_waypoints(Mission((item(MAV_CMD_NAV_WAYPOINT, 1.0, 0.0, -5.0),
                                              item(MAV_CMD_NAV_WAYPOINT, 2.0, 0.0, -5.0),
                                              item(MAV_CMD_NAV_WAYPOINT, 3.0, 0.0, -5.0))))
    plan = mission_plan(waypoints, 1, (0.0, 0.0, -5.0), SETTINGS)
    assert [w.seq for w in plan] == [1, 2]
    assert all(w.acceptance_radius_m == SETTINGS.acceptance_radius_m for w in plan)


def test_hold_and_takeoff_plans() -> None:
    (hold,) = hold_plan((1.0, 2.0, -3.0), SETTINGS)
    assert hold.position_ned_m == (1.0, 2.0, -3.0) and hold.seq == -1
    (up,) = takeoff_plan((1.0, 2.0, 0.0), 4.0, SETTINGS)
    assert up.position_ned_m == (1.0, 2.0, -4.0) and up.command == MAV_CMD_NAV_TAKEOFF


def test_ends_on_ground() -> None:
    assert not ends_on_ground(())
    assert not ends_on_ground(mission_to_waypoints(Mission((item(MAV_CMD_NAV_WAYPOINT, down=-5.0),))))
    assert ends_on_ground(mission_to_waypoints(Mission((item(MAV_CMD_NAV_WAYPOINT, 5.0, 0.0, -0.1),))))
    assert ends_on_ground(mission_to_waypoints(Mission((item(MAV_CMD_NAV_RETURN_TO_LAUNCH),))))


def test_too_few_waypoints_is_one_sentence_naming_the_mission() -> None:
    with pytest.raises(MissionError, match=r"^one\.plan has 1 waypoint\(s\); a flight needs at least two$"):
        flown_mission(Mission((item(MAV_CMD_NAV_WAYPOINT, down=-5.0),)), SETTINGS, attitude_items=False,
                      minimum_waypoints=2, name="one.plan")


def test_settings_come_from_the_parameters() -> None:
    params = Params(airframe_kind="planar-hex")
    assert params.set("RTL_RETURN_ALT", 12.0) is None
    assert params.nav_settings() == NavSettings(params.acceptance_radius_m, params.land_speed_mps, 12.0)
    plan = return_plan((30.0, 0.0, -2.0), params.nav_settings())
    assert min(w.position_ned_m[2] for w in plan) == -12.0
    assert plan[-1].position_ned_m == (0.0, 0.0, 0.0)
