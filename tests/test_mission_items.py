"""Mission items: frames to NED about home, validation results, mission_to_waypoints."""

from __future__ import annotations

import math

import pytest

from hexlink.geometry import ned_to_geodetic
from hexlink.mission.items import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_LOITER_TIME,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAV_CMD_WAYPOINT_USER_1,
    Mission,
    MissionError,
    MissionItem,
    item_position_ned,
)
from hexlink.mission.validate import (
    MAV_MISSION_INVALID_PARAM5_X,
    MAV_MISSION_INVALID_PARAM6_Y,
    MAV_MISSION_INVALID_PARAM7,
    MAV_MISSION_UNSUPPORTED,
    MAV_MISSION_UNSUPPORTED_FRAME,
    validate_item,
    validate_items,
)
from hexlink.navigation import mission_to_waypoints

MAI_HOME = (55.8110, 37.5000, 180.0)
SANTIAGO_HOME = (-33.45, -70.66, 570.0)
TROMSO_HOME = (69.6, 18.9, 100.0)

# WGS84, for an estimate of degrees per metre that does not go through pymap3d.
_A = 6378137.0
_E2 = 6.69437999014e-3


def _degrees_per_metre(lat_deg: float, height_m: float) -> tuple[float, float]:
    """(deg latitude per m north, deg longitude per m east) at a height above WGS84."""
    s = math.sin(math.radians(lat_deg))
    meridian = _A * (1 - _E2) / (1 - _E2 * s * s) ** 1.5 + height_m
    normal = _A / math.sqrt(1 - _E2 * s * s) + height_m
    return (math.degrees(1 / meridian),
            math.degrees(1 / (normal * math.cos(math.radians(lat_deg)))))


def wp(command: int = MAV_CMD_NAV_WAYPOINT, north: float = 0.0, east: float = 0.0,
       down: float = 0.0, **params) -> MissionItem:
    """An item in local NED (frame 1), which needs no geodesy to read."""
    return MissionItem(command, 1, north, east, down, **params)


# --- frames ------------------------------------------------------------------------------

TARGET_NED = (30.0, -40.0, -20.0)


def _items_in_every_frame(home) -> dict[str, MissionItem]:
    lat, lon, alt = ned_to_geodetic(*TARGET_NED, home)
    relative = alt - home[2]
    return {
        "0 global AMSL": MissionItem(16, 0, lat, lon, alt),
        "3 global relative": MissionItem(16, 3, lat, lon, relative),
        "5 global INT (float deg)": MissionItem(16, 5, lat, lon, alt),
        "6 relative INT (float deg)": MissionItem(16, 6, lat, lon, relative),
        "10 terrain (flat at home)": MissionItem(16, 10, lat, lon, relative),
        "11 terrain INT": MissionItem(16, 11, lat, lon, relative),
        "1 local NED": MissionItem(16, 1, 30.0, -40.0, -20.0),
        "4 local ENU": MissionItem(16, 4, -40.0, 30.0, 20.0),  # x east, y north, z up
    }


@pytest.mark.parametrize("home", [MAI_HOME, SANTIAGO_HOME, TROMSO_HOME])
@pytest.mark.parametrize("frame", list(_items_in_every_frame(MAI_HOME)))
def test_every_frame_gives_the_same_ned_point(home, frame: str) -> None:
    item = _items_in_every_frame(home)[frame]
    assert validate_item(item, 0) is None
    assert item_position_ned(item, home) == pytest.approx(TARGET_NED, abs=1e-3)


def test_relative_frames_follow_home_altitude_and_amsl_does_not() -> None:
    lat, lon, _ = ned_to_geodetic(0.0, 0.0, 0.0, MAI_HOME)
    raised_home = (MAI_HOME[0], MAI_HOME[1], MAI_HOME[2] + 50.0)
    relative = MissionItem(16, 3, lat, lon, 20.0)
    amsl = MissionItem(16, 0, lat, lon, MAI_HOME[2] + 20.0)
    assert item_position_ned(relative, raised_home)[2] == pytest.approx(-20.0, abs=1e-6)
    assert item_position_ned(amsl, raised_home)[2] == pytest.approx(30.0, abs=1e-6)


def test_mission_frame_has_no_position() -> None:
    with pytest.raises(MissionError, match="frame 2, which names no position"):
        item_position_ned(MissionItem(16, 2), MAI_HOME)


@pytest.mark.parametrize(("home", "lat_sign", "lon_sign"), [
    (MAI_HOME, 1, 1), (TROMSO_HOME, 1, 1), (SANTIAGO_HOME, -1, -1), ((-0.5, -179.9, 0.0), -1, -1),
])
def test_point_north_east_of_home_in_both_hemispheres(home, lat_sign: int, lon_sign: int) -> None:
    assert math.copysign(1, home[0]) == lat_sign and math.copysign(1, home[1]) == lon_sign
    altitude = 25.0
    lat, lon, alt = ned_to_geodetic(100.0, 100.0, -altitude, home)
    item = MissionItem(16, 3, lat, lon, alt - home[2])
    assert item_position_ned(item, home) == pytest.approx((100.0, 100.0, -altitude), abs=1e-3)
    # North raises latitude and east raises longitude whatever the signs: in the south
    # the latitude gets less negative, in the west the longitude does.
    assert lat > home[0] and lon > home[1]
    assert abs(lat) < abs(home[0]) if lat_sign < 0 else abs(lat) > abs(home[0])
    # Magnitude, independently of pymap3d: the local radii at the leg's mid latitude. The
    # tangent plane leaves the parallel towards the equator (second order, about
    # d * tan(lat) * d / (2 R) = 2e-5 relative at Tromso), hence rel=5e-5; swapped axes
    # or a wrong radius would be off by far more.
    deg_north, deg_east = _degrees_per_metre(0.5 * (lat + home[0]), home[2] + altitude)
    assert lat - home[0] == pytest.approx(100.0 * deg_north, rel=5e-5)
    assert lon - home[1] == pytest.approx(100.0 * deg_east, rel=5e-5)
    # Curvature: the tangent plane is above the ellipsoid, by about d^2 / (2 R).
    assert alt - home[2] - altitude == pytest.approx(2e4 / (2 * 6.37e6), rel=0.02)


# --- validation results ------------------------------------------------------------------


@pytest.mark.parametrize(("item", "result", "words"), [
    (MissionItem(16, 3, 55.8, 37.5, math.nan), MAV_MISSION_INVALID_PARAM7, "NaN or infinite altitude"),
    (MissionItem(16, 0, 55.8, 37.5, math.inf), MAV_MISSION_INVALID_PARAM7, "NaN or infinite altitude"),
    (MissionItem(16, 3, 90.5, 37.5, 10.0), MAV_MISSION_INVALID_PARAM5_X, "latitude 90.5, outside"),
    (MissionItem(16, 6, math.nan, 37.5, 10.0), MAV_MISSION_INVALID_PARAM5_X, "latitude nan"),
    (MissionItem(16, 3, 55.8, -180.5, 10.0), MAV_MISSION_INVALID_PARAM6_Y, "longitude -180.5"),
    (MissionItem(16, 1, math.inf, 0.0, 0.0), MAV_MISSION_INVALID_PARAM5_X, "non-finite x"),
    (MissionItem(16, 4, 0.0, math.nan, 0.0), MAV_MISSION_INVALID_PARAM6_Y, "non-finite y"),
    (MissionItem(12345, 3, 55.8, 37.5, 10.0), MAV_MISSION_UNSUPPORTED, "command 12345, which hexlink does not fly"),
    (MissionItem(16, 7, 55.8, 37.5, 10.0), MAV_MISSION_UNSUPPORTED_FRAME, "frame 7, which hexlink does not support"),
])
def test_validate_item_answers_the_mavlink_result(item, result: int, words: str) -> None:
    problem = validate_item(item, 4)
    assert problem is not None
    assert (problem.seq, problem.result) == (4, result)
    assert problem.message.startswith("mission item 4 ") and words in problem.message


def test_validate_items_reports_the_first_problem_and_skips_non_positions() -> None:
    items = [MissionItem(178, 2, math.nan, math.nan, math.nan, param2=3.0),
             MissionItem(20, 2, math.nan, math.nan, math.nan),
             MissionItem(16, 3, 55.8, 37.5, 10.0),
             MissionItem(16, 3, 99.0, 37.5, 10.0),
             MissionItem(12345, 3)]
    assert validate_items(items[:3]) is None
    problem = validate_items(items)
    assert (problem.seq, problem.result) == (3, MAV_MISSION_INVALID_PARAM5_X)


# --- mission_to_waypoints ----------------------------------------------------------------


def test_change_speed_applies_to_later_waypoints_only() -> None:
    mission = Mission(items=(
        wp(north=10.0, down=-5.0),
        MissionItem(MAV_CMD_DO_CHANGE_SPEED, 2, param1=1.0, param2=4.5),
        wp(north=20.0, down=-5.0),
        wp(north=30.0, down=-5.0),
        MissionItem(MAV_CMD_DO_CHANGE_SPEED, 2, param1=1.0, param2=math.nan),  # no change
        wp(north=40.0, down=-5.0),
        MissionItem(MAV_CMD_DO_CHANGE_SPEED, 2, param1=2.0, param2=1.0),  # climb speed: not ours
        wp(north=50.0, down=-5.0),
        MissionItem(MAV_CMD_DO_CHANGE_SPEED, 2, param1=1.0, param2=-2.0),  # back to default
        wp(north=60.0, down=-5.0),
    ))
    waypoints = mission_to_waypoints(mission)
    assert [w.speed_mps for w in waypoints] == [None, 4.5, 4.5, 4.5, 4.5, None]
    assert [w.seq for w in waypoints] == [0, 2, 3, 5, 7, 9]  # the speed items fly nowhere


def test_takeoff_climbs_straight_up_wherever_the_item_points() -> None:
    lat, lon, _ = ned_to_geodetic(50.0, 50.0, 0.0, MAI_HOME)
    far_takeoff = MissionItem(MAV_CMD_NAV_TAKEOFF, 3, lat, lon, 20.0)
    first, later = mission_to_waypoints(Mission(items=(far_takeoff, wp(north=10.0, east=5.0,
                                                                        down=-8.0)),
                                                home=MAI_HOME))
    assert first.position_ned_m == pytest.approx((0.0, 0.0, -20.0), abs=1e-3)
    assert first.command == MAV_CMD_NAV_TAKEOFF
    (_, again) = mission_to_waypoints(Mission(items=(wp(north=10.0, east=5.0, down=-8.0),
                                                     far_takeoff), home=MAI_HOME))
    assert again.position_ned_m == pytest.approx((10.0, 5.0, -20.0), abs=1e-3)
    assert later.position_ned_m == (10.0, 5.0, -8.0)


def test_return_to_launch_is_home_on_the_ground() -> None:
    # What the item says; how it is flown (climb, level, down) is hexlink.navigation's.
    mission = Mission(items=(wp(north=30.0, east=40.0, down=-25.0),
                             MissionItem(MAV_CMD_NAV_RETURN_TO_LAUNCH, 2)))
    out, home = mission_to_waypoints(mission)
    assert out.position_ned_m == (30.0, 40.0, -25.0) and not out.landing
    assert home.position_ned_m == (0.0, 0.0, 0.0) and home.landing
    assert home.command == MAV_CMD_NAV_RETURN_TO_LAUNCH and home.seq == 1


ATTITUDE = wp(MAV_CMD_WAYPOINT_USER_1, 5.0, 0.0, -10.0, param1=3.0, param2=10.0,
              param3=-5.0, param4=90.0)


def test_attitude_items_are_refused_for_the_planar_airframe() -> None:
    mission = Mission(items=(wp(down=-10.0), ATTITUDE))
    with pytest.raises(MissionError, match="mission item 1 is an attitude waypoint.*omni-hex"):
        mission_to_waypoints(mission, attitude_items=False)


def test_attitude_items_convert_degrees_to_radians() -> None:
    (w,) = mission_to_waypoints(Mission(items=(ATTITUDE,)))
    assert w.position_ned_m == (5.0, 0.0, -10.0)
    assert (w.roll_rad, w.pitch_rad, w.yaw_rad) == pytest.approx(
        (math.radians(10.0), math.radians(-5.0), math.pi / 2))
    assert w.hold_s == 3.0 and w.command == MAV_CMD_WAYPOINT_USER_1


def test_plain_waypoints_have_no_roll_or_pitch() -> None:
    (w,) = mission_to_waypoints(Mission(items=(wp(param2=10.0, param3=-5.0),)))
    assert (w.roll_rad, w.pitch_rad) == (0.0, 0.0)


@pytest.mark.parametrize("command", [MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_TAKEOFF,
                                     MAV_CMD_NAV_LAND, MAV_CMD_WAYPOINT_USER_1])
def test_nan_yaw_keeps_the_heading(command: int) -> None:
    (w,) = mission_to_waypoints(Mission(items=(wp(command, down=-5.0, param4=math.nan),)))
    assert w.yaw_rad is None


def test_yaw_degrees_become_radians_and_zero_means_north() -> None:
    yaws = [w.yaw_rad for w in mission_to_waypoints(Mission(items=(
        wp(param4=0.0), wp(param4=-170.0), wp(param4=270.0))))]
    assert yaws == pytest.approx([0.0, math.radians(-170.0), math.radians(270.0)])


def test_hold_and_acceptance_radius() -> None:
    waypoints = mission_to_waypoints(Mission(items=(
        wp(param1=2.5, param2=1.5), wp(param1=-1.0, param2=0.0), wp(),
        wp(MAV_CMD_NAV_LOITER_TIME, param1=7.0, param2=1.0))))
    assert [(w.hold_s, w.acceptance_radius_m) for w in waypoints] == [
        (2.5, 1.5), (0.0, None), (0.0, None), (7.0, None)]


def test_unknown_command_is_refused_with_its_number() -> None:
    with pytest.raises(MissionError, match="mission item 1 has command 12345, which hexlink"):
        mission_to_waypoints(Mission(items=(wp(), wp(12345))))


def test_nan_coordinate_is_refused() -> None:
    with pytest.raises(MissionError, match="mission item 0 has a NaN coordinate"):
        mission_to_waypoints(Mission(items=(wp(down=math.nan),)))
