"""Mission feasibility (hexlink.mission.feasibility, the sane numbers of mission.validate)
and where it is applied: the transfer's final ACK, Vehicle.load_mission, ``hexsim run``.

The issue this answers, found with pymavlink against the SITL pair: a waypoint at 1e38 m
was flown as an endless climb, one at -50 m left the vehicle armed on the ground for ever,
and a first waypoint 100 km away was accepted where PX4 refuses it (MIS_DIST_1WP).
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2
from udp_vehicle_server import UdpVehicleServer, Wire

from hexlink.mission.feasibility import (
    GROUND_LEVEL_M,
    RELIEF_M,
    ROUNDING_M,
    FeasibilityLimits,
    check_mission,
)
from hexlink.mission.files import load_mission
from hexlink.mission.item_messages import item_from_message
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
)
from hexlink.mission.transfer import MissionTransfer, UploadFailed
from hexlink.mission.validate import (
    MAV_MISSION_ERROR,
    MAV_MISSION_INVALID,
    MAV_MISSION_INVALID_PARAM1,
    MAV_MISSION_INVALID_PARAM2,
    MAV_MISSION_INVALID_PARAM3,
    MAV_MISSION_INVALID_PARAM4,
    MAV_MISSION_INVALID_PARAM5_X,
    MAV_MISSION_INVALID_PARAM7,
    MAX_ACCEPTANCE_RADIUS_M,
    MAX_SPEED_MPS,
    validate_item,
)
from hexlink.navigation import ends_on_ground, mission_to_waypoints
from hexlink.params import PARAM_SPECS, Params, float32
from hexlink.vehicle import DEFAULT_HOME, Vehicle
from sim.cli import main as hexsim

# MAVLink 2 (STATUSTEXT chunks are MAVLink 2 fields): mavutil picks the protocol from the
# environment when a dialect is loaded.
os.environ["MAVLINK20"] = "1"
mavutil.set_dialect("common")

REPO = Path(__file__).resolve().parents[1]
HOME = DEFAULT_HOME
LIMITS = Params().feasibility_limits()
_M_PER_DEG_LAT = 111_320.0


def ned(north: float = 0.0, east: float = 0.0, up: float = 10.0,
        command: int = MAV_CMD_NAV_WAYPOINT, **params) -> MissionItem:
    """An item in local NED (frame 1): exact metres, no geodesy."""
    return MissionItem(command, 1, north, east, -up, **params)


def rel(north_m: float, east_m: float, up_m: float, command: int = MAV_CMD_NAV_WAYPOINT,
        frame: int = 6) -> MissionItem:
    """An item ``north_m``/``east_m`` from HOME at ``up_m`` above it, in a global frame."""
    lat = HOME[0] + north_m / _M_PER_DEG_LAT
    lon = HOME[1] + east_m / (_M_PER_DEG_LAT * math.cos(math.radians(HOME[0])))
    z = up_m + HOME[2] if frame in (0, 5) else up_m
    return MissionItem(command, frame, lat, lon, z)


def check(*items: MissionItem, **limits):
    return check_mission(items, HOME, replace(LIMITS, **limits))


def refused(problem, seq: int, result: int, *words: str) -> None:
    assert problem is not None, "the mission was accepted"
    assert (problem.seq, problem.result) == (seq, result), problem
    for word in words:
        assert word in problem.message, problem.message
    assert "\n" not in problem.message and ". " not in problem.message  # one sentence


# --- the parameters ---------------------------------------------------------------------------


def test_parameters_defaults_ranges_and_names():
    specs = {s.name: s for s in PARAM_SPECS}
    assert [(specs[n].default, specs[n].minimum, specs[n].maximum, specs[n].group, specs[n].unit)
            for n in ("MIS_DIST_1WP", "MIS_DIST_WPS", "MIS_MIN_ALT", "MIS_MAX_ALT")] == [
        (900.0, 0.0, 10_000.0, "mission", "m"), (900.0, 0.0, 10_000.0, "mission", "m"),
        (0.5, 0.0, 50.0, "mission", "m"), (120.0, 1.0, 500.0, "mission", "m")]
    assert LIMITS == FeasibilityLimits(min_altitude_m=0.5, max_altitude_m=120.0,
                                       first_waypoint_max_m=900.0, leg_max_m=900.0,
                                       acceptance_radius_m=0.5)
    # Served by both airframes, with the mission settings.
    for kind in ("planar-hex", "omni-hex"):
        assert {"MIS_DIST_1WP", "MIS_DIST_WPS", "MIS_MIN_ALT", "MIS_MAX_ALT"} <= set(Params(airframe_kind=kind).names)


@pytest.mark.parametrize(("name", "value"), [
    ("MIS_MAX_ALT", 0.0), ("MIS_MAX_ALT", 1e38), ("MIS_MAX_ALT", math.nan),
    ("MIS_MIN_ALT", -1.0), ("MIS_MIN_ALT", 1000.0),
    ("MIS_DIST_1WP", -1.0), ("MIS_DIST_1WP", 1e6), ("MIS_DIST_WPS", math.inf),
])
def test_nonsense_parameter_values_are_refused(name, value):
    params = Params()
    before = params.get(name)
    assert params.set(name, value) is not None
    assert params.get(name) == before


def test_limits_follow_the_parameters_in_force():
    params = Params()
    for name, value in (("MIS_MIN_ALT", 2.0), ("MIS_MAX_ALT", 60.0), ("MIS_DIST_1WP", 0.0),
                        ("MIS_DIST_WPS", 300.0), ("NAV_ACC_RAD", 1.5)):
        assert params.set(name, value) is None
    assert params.feasibility_limits() == FeasibilityLimits(2.0, 60.0, 0.0, 300.0, 1.5)


def test_sanity_constants_are_the_parameter_ranges():
    specs = {s.name: s for s in PARAM_SPECS}
    assert MAX_SPEED_MPS == specs["PATH_CRUISE"].maximum == specs["LEL_VMAX"].maximum
    assert MAX_ACCEPTANCE_RADIUS_M == specs["NAV_ACC_RAD"].maximum


# --- the three cases ------------------------------------------------------------------


def test_an_altitude_of_1e38_is_refused():
    refused(check(rel(5, 0, 1e38)), 0, MAV_MISSION_INVALID_PARAM7, "mission item 0", "1e+38",
            "MIS_MAX_ALT")
    refused(check(ned(5, 0, 10), ned(10, 0, -1e38)), 1, MAV_MISSION_INVALID_PARAM7, "item 1",
            "1e+38", "below home")


def test_a_waypoint_50_m_below_home_is_refused():
    refused(check(rel(5, 0, -50)), 0, MAV_MISSION_INVALID_PARAM7, "mission item 0", "50 m below home",
            "ground")
    refused(check(rel(5, 0, 5, frame=0), rel(8, 0, -50, frame=0)), 1, MAV_MISSION_INVALID_PARAM7,
            "item 1", "50 m below")


def test_a_first_waypoint_100_km_away_is_refused():
    refused(check(rel(100_000, 0, 10)), 0, MAV_MISSION_INVALID, "mission item 0", "km from home",
            "MIS_DIST_1WP (900 m)")


# --- altitudes --------------------------------------------------------------------------------


@pytest.mark.parametrize("command", [MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_TIME,
                                     MAV_CMD_WAYPOINT_USER_1, MAV_CMD_NAV_TAKEOFF])
def test_maximum_altitude_at_the_boundary(command):
    assert check(ned(2, 0, 120.0, command)) is None
    refused(check(ned(2, 0, 120.01, command)), 0, MAV_MISSION_INVALID_PARAM7, "120.01 m above home",
            "MIS_MAX_ALT (120 m)")
    assert check(ned(2, 0, 200.0, command), max_altitude_m=200.0) is None


@pytest.mark.parametrize("command", [MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_TIME,
                                     MAV_CMD_WAYPOINT_USER_1, MAV_CMD_NAV_TAKEOFF])
def test_minimum_altitude_at_the_boundary(command):
    assert check(ned(2, 0, 0.5, command)) is None
    refused(check(ned(2, 0, 0.49, command)), 0, MAV_MISSION_INVALID_PARAM7, "0.49 m above home",
            "MIS_MIN_ALT (0.5 m)")
    refused(check(ned(2, 0, 1.5, command), min_altitude_m=2.0), 0, MAV_MISSION_INVALID_PARAM7,
            "MIS_MIN_ALT (2 m)")


def test_heights_are_above_home_in_every_frame():
    amsl = MissionItem(MAV_CMD_NAV_WAYPOINT, 5, HOME[0] + 1e-5, HOME[1], HOME[2] + 121.0)
    refused(check(amsl), 0, MAV_MISSION_INVALID_PARAM7, "121 m above home")
    assert check(replace(amsl, z=HOME[2] + 119.0)) is None
    enu = MissionItem(MAV_CMD_NAV_WAYPOINT, 4, 3.0, 2.0, -2.0)  # ENU z is up
    refused(check(enu), 0, MAV_MISSION_INVALID_PARAM7, "2 m below home")
    terrain = MissionItem(MAV_CMD_NAV_WAYPOINT, 11, HOME[0] + 1e-5, HOME[1], 130.0)
    refused(check(terrain), 0, MAV_MISSION_INVALID_PARAM7, "130 m above home")


def test_under_the_ground_at_the_rounding_boundary():
    # Within a centimetre of the ground is the ground (float32 and file rounding).
    start, last = ned(0, 0, -ROUNDING_M), ned(5, 0, 10)
    assert check(start, last) is None
    refused(check(ned(0, 0, -0.011), last), 0, MAV_MISSION_INVALID_PARAM7, "0.011 m below home")
    # Whatever MIS_MIN_ALT says: 0 does not let a waypoint under the ground.
    refused(check(ned(5, 0, 10), ned(6, 0, -1.0), min_altitude_m=0.0), 1, MAV_MISSION_INVALID_PARAM7,
            "1 m below home")


def test_a_mission_never_ends_below_the_ground():
    refused(check(ned(5, 0, 10), ned(8, 0, -0.5)), 1, MAV_MISSION_INVALID_PARAM7, "0.5 m below")
    refused(check(ned(5, 0, 10), ned(8, 0, -3.0, MAV_CMD_NAV_TAKEOFF)), 1,
            MAV_MISSION_INVALID_PARAM7, "takes off to 3 m below home")


def test_ground_level_waypoints_where_the_vehicle_stands_and_at_the_end():
    # seed 000's shape: the start on the ground at home, up, along, down to the ground.
    mission = (ned(0, 0, 0), ned(0, 0, 20), ned(40, 0, 20), ned(60, 0, GROUND_LEVEL_M - 0.01))
    assert check(*mission) is None
    # A start on the ground within the acceptance radius of home (NAV_ACC_RAD or its own).
    assert check(ned(0.5, 0, 0), *mission[1:]) is None
    refused(check(ned(0.6, 0, 0), *mission[1:]), 0, MAV_MISSION_INVALID_PARAM7, "0 m above home",
            "MIS_MIN_ALT")
    assert check(ned(0.6, 0, 0), *mission[1:], acceptance_radius_m=1.0) is None
    assert check(ned(2.0, 0, 0, param2=2.5), *mission[1:]) is None
    # On the ground anywhere else: a leg along the ground, or a touch mid-mission.
    refused(check(mission[0], ned(10, 0, 0), mission[1]), 1, MAV_MISSION_INVALID_PARAM7, "item 1")
    refused(check(*mission[:3], ned(50, 0, 0), mission[2]), 3, MAV_MISSION_INVALID_PARAM7,
            "item 3", "MIS_MIN_ALT")
    refused(check(ned(10, 0, 0)), 0, MAV_MISSION_INVALID_PARAM7, "item 0")  # never in the air
    # Ground level is what navigation lands as such (up to GROUND_LEVEL_M); above, the
    # minimum holds.
    at_the_band = (*mission[:3], ned(60, 0, GROUND_LEVEL_M))
    assert check(*at_the_band) is None
    assert ends_on_ground(mission_to_waypoints(Mission(at_the_band, HOME)))  # it lands there
    refused(check(*mission[:3], ned(60, 0, GROUND_LEVEL_M + 0.001)), 3, MAV_MISSION_INVALID_PARAM7,
            "0.201 m above home", "MIS_MIN_ALT")
    # Only plain waypoints land that way.
    refused(check(*mission[:3], ned(60, 0, 0, MAV_CMD_NAV_LOITER_TIME)), 3,
            MAV_MISSION_INVALID_PARAM7)
    # MIS_MIN_ALT 0 lets any waypoint fly at ground level.
    assert check(mission[0], ned(10, 0, 0), min_altitude_m=0.0) is None


def test_a_takeoff_is_held_to_the_height_it_climbs_to_and_flies_no_horizontal_position():
    far = MissionItem(MAV_CMD_NAV_TAKEOFF, 3, HOME[0] + 1.0, HOME[1], 5.0)  # 111 km away
    assert check(far, ned(5, 0, 5)) is None
    refused(check(replace(far, z=0.3), ned(5, 0, 5)), 0, MAV_MISSION_INVALID_PARAM7,
            "takes off to 0.3 m above home", "MIS_MIN_ALT")


def test_a_landing_altitude_is_not_flown_but_is_held_within_the_earths_relief():
    land = MissionItem(MAV_CMD_NAV_LAND, 0, HOME[0] + 1e-4, HOME[1], 0.0)  # AMSL 0: 488 m below
    assert check(ned(5, 0, 10), land) is None
    assert check(ned(5, 0, 10), replace(land, frame=6, z=0.0)) is None
    assert check(ned(5, 0, 10), replace(land, frame=6, z=RELIEF_M)) is None
    refused(check(ned(5, 0, 10), replace(land, frame=6, z=RELIEF_M + 1)), 1,
            MAV_MISSION_INVALID_PARAM7, "landing at 10001 m above home")
    refused(check(ned(5, 0, 10), replace(land, z=-1e38)), 1, MAV_MISSION_INVALID_PARAM7,
            "1e+38 m below home")


def test_return_to_launch_and_change_speed_have_no_position():
    assert check(ned(5, 0, 10), MissionItem(MAV_CMD_DO_CHANGE_SPEED, 2, 0, 0, -1e30, 1.0, 4.0),
                 MissionItem(MAV_CMD_NAV_RETURN_TO_LAUNCH, 2, 0, 0, 1e30)) is None


# --- distances --------------------------------------------------------------------------------


def test_first_waypoint_distance_at_the_boundary_and_disabled():
    assert check(ned(900.0, 0, 10)) is None
    assert check(ned(540.0, 720.0, 10)) is None  # 900 m, horizontally
    refused(check(ned(900.1, 0, 10)), 0, MAV_MISSION_INVALID, "900.1 m from home",
            "MIS_DIST_1WP (900 m)")
    assert check(ned(100_000.0, 0, 10), first_waypoint_max_m=0.0) is None
    assert check(ned(1500.0, 0, 10), first_waypoint_max_m=2000.0) is None
    # Horizontal only: a high waypoint right above home is not far.
    assert check(ned(0, 0, 120)) is None


def test_first_waypoint_is_the_first_the_vehicle_flies_to():
    # A takeoff climbs where the vehicle is; the first waypoint comes after it.
    refused(check(ned(0, 0, 5, MAV_CMD_NAV_TAKEOFF), ned(950, 0, 10)), 1, MAV_MISSION_INVALID,
            "MIS_DIST_1WP")
    refused(check(ned(950, 0, 0, MAV_CMD_NAV_LAND)), 0, MAV_MISSION_INVALID, "MIS_DIST_1WP")


def test_legs_at_the_boundary_and_disabled():
    assert check(ned(500, 0, 10), ned(500, 900.0, 10)) is None
    refused(check(ned(500, 0, 10), ned(500, 900.1, 10), ned(500, 0, 10)), 1, MAV_MISSION_INVALID,
            "mission item 1 is 900.1 m from item 0", "MIS_DIST_WPS (900 m)")
    assert check(ned(500, 0, 10), ned(500, 5000.0, 10), leg_max_m=0.0) is None
    # Every leg, in order: the first one too long is reported.
    refused(check(ned(500, 0, 10), ned(500, 800, 10), ned(-500, 800, 10), ned(-500, -800, 10)),
            2, MAV_MISSION_INVALID, "from item 1")
    # A DO item between two waypoints does not break the leg.
    refused(check(ned(500, 0, 10), MissionItem(MAV_CMD_DO_CHANGE_SPEED, 2, param1=1, param2=3),
                  ned(-500, 0, 10)), 2, MAV_MISSION_INVALID, "from item 0")


def test_after_a_return_the_next_leg_starts_at_home():
    back = MissionItem(MAV_CMD_NAV_RETURN_TO_LAUNCH, 2)
    assert check(ned(800, 0, 10), back, ned(-800, 0, 10)) is None  # 1600 m apart, via home
    refused(check(ned(800, 0, 10), back, ned(-901, 0, 10)), 2, MAV_MISSION_INVALID,
            "901 m from home (after item 1's return)", "MIS_DIST_WPS")


def test_distances_ignore_altitudes():
    # 1e38 m up over a point next to home is an altitude problem, not a distance one.
    refused(check(rel(5, 0, 1e38, frame=0)), 0, MAV_MISSION_INVALID_PARAM7, "MIS_MAX_ALT")


def test_a_mission_planned_about_another_home_is_told_by_its_distance():
    mission = load_mission(REPO / "missions" / "seed000_test2.plan")  # Moscow; HOME is Zurich
    refused(check_mission(mission.items, HOME, LIMITS), 0, MAV_MISSION_INVALID, "km from home",
            "MIS_DIST_1WP")
    assert check_mission(mission.items, mission.home, LIMITS) is None


# --- sane numbers, item by item (mission.validate), and their order -----------------------------


@pytest.mark.parametrize(("item", "result", "words"), [
    (ned(param1=3600.0), None, ""),
    (ned(param1=3601.0), MAV_MISSION_INVALID_PARAM1, "holds 3601 s"),
    (ned(command=MAV_CMD_NAV_LOITER_TIME, param1=1e38), MAV_MISSION_INVALID_PARAM1, "1e+38 s"),
    (ned(param2=50.0), None, ""),
    (ned(param2=50.5), MAV_MISSION_INVALID_PARAM2, "acceptance radius 50.5 m"),
    (ned(param4=-360.0), None, ""),
    (ned(param4=1e38), MAV_MISSION_INVALID_PARAM4, "heading 1e+38 degrees"),
    (ned(command=MAV_CMD_NAV_TAKEOFF, param4=361.0), MAV_MISSION_INVALID_PARAM4, "heading 361"),
    (ned(command=MAV_CMD_NAV_LOITER_TIME, param4=1e38), None, ""),  # an exit location, unread
    (ned(command=MAV_CMD_WAYPOINT_USER_1, param2=-180.0, param3=180.0), None, ""),
    (ned(command=MAV_CMD_WAYPOINT_USER_1, param2=181.0), MAV_MISSION_INVALID_PARAM2, "roll 181"),
    (ned(command=MAV_CMD_WAYPOINT_USER_1, param3=-1e38), MAV_MISSION_INVALID_PARAM3, "pitch -1e+38"),
    (MissionItem(MAV_CMD_DO_CHANGE_SPEED, 2, param1=1.0, param2=15.0), None, ""),
    (MissionItem(MAV_CMD_DO_CHANGE_SPEED, 2, param1=1.0, param2=1e38), MAV_MISSION_INVALID_PARAM2,
     "1e+38 m/s"),
    (MissionItem(MAV_CMD_DO_CHANGE_SPEED, 2, param1=1.0, param2=math.inf), MAV_MISSION_ERROR,
     "infinite param2"),
    (ned(1e38, 0, 10), MAV_MISSION_INVALID_PARAM5_X, "beyond 214 km"),
    (MissionItem(MAV_CMD_NAV_WAYPOINT, 6, 1e38, 8.5, 10.0), MAV_MISSION_INVALID_PARAM5_X,
     "latitude 1e+38"),
])
def test_sane_numbers_item_by_item(item, result, words):
    problem = validate_item(item, 3)
    if result is None:
        assert problem is None
        return
    refused(problem, 3, result, "mission item 3", words)
    refused(check_mission([ned(2, 0, 10), ned(2, 0, 10), ned(2, 0, 10), item], HOME, LIMITS), 3,
            result, words)


def test_item_problems_come_first_then_the_first_mission_problem_in_item_order():
    # As an upload meets them: each item is validated as it arrives, the mission at the end.
    refused(check(ned(5, 0, 10), ned(5, 0, -50), ned(5, 0, math.nan)), 2, MAV_MISSION_INVALID_PARAM7,
            "NaN")
    refused(check(ned(5, 0, 10), ned(5, 0, -50), ned(5, 0, 1e38)), 1, MAV_MISSION_INVALID_PARAM7,
            "below home")
    refused(check(ned(950, 0, 10), ned(950, 0, 1e38)), 0, MAV_MISSION_INVALID, "MIS_DIST_1WP")


def test_an_empty_mission_is_feasible():
    assert check() is None


@pytest.mark.parametrize("path", sorted(str(p.relative_to(REPO)) for p in [
    *REPO.glob("missions/*.plan"), *REPO.glob("missions/*.waypoints"), *REPO.glob("tests/data/*.plan")]))
def test_every_bundled_mission_passes_about_its_home(path):
    mission = load_mission(REPO / path)
    assert check_mission(mission.items, mission.home, LIMITS) is None


# --- the transfer and the vehicle ---------------------------------------------------------------


def _upload(target, items, now=0.0):
    """A sans-IO upload of ``items`` (as MISSION_ITEM) to a transfer or a vehicle: the
    final MISSION_ACK and everything said with it."""
    gcs = Wire()
    replies = target.handle(gcs.to_vehicle(mavlink2.MAVLink_mission_count_message(1, 1, len(items), 0)),
                            now)
    for seq, item in enumerate(items):
        replies = target.handle(gcs.to_vehicle(mavlink2.MAVLink_mission_item_message(
            1, 1, seq, item.frame, item.command, 0, 1, item.param1, item.param2, item.param3,
            item.param4, item.x, item.y, item.z, 0)), now)
    (ack,) = [m for m in replies if m.get_type() == "MISSION_ACK"]
    return ack, replies


def test_the_transfer_refuses_at_the_final_ack_and_keeps_its_mission():
    asked = []

    def feasibility(items):
        asked.append(len(items))
        return check_mission(items, HOME, LIMITS)

    transfer = MissionTransfer(feasibility=feasibility)
    good = [ned(5, 0, 10), ned(10, 0, 10)]
    assert _upload(transfer, good)[0].type == 0
    old = transfer.mission
    transfer.pop_events()
    ack, _ = _upload(transfer, [ned(5, 0, 10), ned(10, 0, 1e38)])
    assert ack.get_type() == "MISSION_ACK" and ack.type == MAV_MISSION_INVALID_PARAM7
    assert transfer.mission is old and not transfer.upload_in_progress
    (event,) = transfer.pop_events()
    assert event == UploadFailed(MAV_MISSION_INVALID_PARAM7,
                                 check_mission([ned(5, 0, 10), ned(10, 0, 1e38)], HOME, LIMITS).message)
    assert asked == [2, 2]  # once per complete mission, never for a partial one
    with pytest.raises(MissionError, match="MIS_MAX_ALT"):
        transfer.replace_mission([ned(5, 0, 500)])
    assert transfer.mission is old


def test_vehicle_load_mission_applies_the_checks_about_the_missions_home():
    vehicle = Vehicle("planar-hex")
    good = Mission((rel(5, 0, 5), rel(10, 0, 5)), HOME)
    vehicle.load_mission(good)
    moscow = load_mission(REPO / "missions" / "seed000_test2.plan")
    vehicle.load_mission(moscow)  # disarmed: the home follows the file's, and it passes
    assert vehicle.home == moscow.home and len(vehicle.mission.items) == 4
    bad = Mission((rel(5, 0, 5), rel(10, 0, -50)), HOME)
    with pytest.raises(MissionError) as refused_error:
        vehicle.load_mission(bad)
    assert str(refused_error.value) == check_mission(bad.items, HOME, LIMITS).message
    assert vehicle.home == moscow.home and vehicle.mission.items == moscow.items


def test_the_vehicle_checks_with_its_parameters_in_force():
    vehicle = Vehicle("planar-hex")
    high = [rel(5, 0, 150), rel(10, 0, 150)]
    ack, _ = _upload(vehicle, high)
    assert ack.type == MAV_MISSION_INVALID_PARAM7
    assert vehicle.mission.items == ()
    assert vehicle.params.set("MIS_MAX_ALT", 200.0) is None
    assert _upload(vehicle, high)[0].type == 0
    assert len(vehicle.mission.items) == 2


# --- hexsim run -------------------------------------------------------------------------------


def _plan(tmp_path, name, items, home=HOME):
    doc = {"fileType": "Plan", "version": 1, "groundStation": "test",
           "mission": {"version": 2, "plannedHomePosition": list(home), "items": [
               {"type": "SimpleItem", "command": i.command, "frame": i.frame,
                "params": [0, 0, 0, None, i.x, i.y, i.z], "autoContinue": True, "doJumpId": k + 1}
               for k, i in enumerate(items)]},
           "geoFence": {}, "rallyPoints": {}}
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return str(path)


@pytest.mark.parametrize(("items", "words"), [
    ([rel(0, 0, 0, frame=3), rel(5, 0, 1e38, frame=3)], ("mission item 1", "1e+38", "MIS_MAX_ALT")),
    ([rel(0, 0, 0, frame=3), rel(5, 0, -50, frame=3)], ("mission item 1", "50 m below home")),
    ([rel(100_000, 0, 10, frame=3), rel(100_010, 0, 10, frame=3)],
     ("mission item 0", "km from home", "MIS_DIST_1WP")),
])
def test_hexsim_run_refuses_an_infeasible_file_in_one_sentence(tmp_path, capsys, items, words):
    path = _plan(tmp_path, "bad.plan", items)
    assert hexsim(["run", path, "--max-time", "5"]) == 2
    err = capsys.readouterr().err
    line = err.strip()
    assert "\n" not in line and "Traceback" not in err and path in line
    for word in words:
        assert word in line


# --- a pymavlink ground station over UDP --------------------------------------------------------


class Peer:
    """pymavlink's own ``mavutil`` connection (``udpout``, 255/190), as a user's script."""

    def __init__(self, address: tuple[str, int]) -> None:
        host, port = address
        self.conn = mavutil.mavlink_connection(f"udpout:{host}:{port}", source_system=255,
                                               source_component=190, dialect="common")
        self.mav = self.conn.mav
        self.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID,
                                0, 0, 0)
        self.seen: list = []

    def wait(self, match, timeout_s: float = 3.0, what: str = "a message"):
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            msg = self.conn.recv_match(blocking=True, timeout=min(0.1, left))
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            self.seen.append(msg)
            if match(msg):
                return msg
        raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")

    def for_me(self, msg) -> bool:
        return getattr(msg, "target_system", None) == 255 and msg.target_component == 190

    def upload(self, msgs) -> int:
        """MISSION_ITEM_INTs as the vehicle asks for them; the final MISSION_ACK's type."""
        self.mav.send(self.mav.mission_count_encode(1, 1, len(msgs), 0))
        while True:
            msg = self.wait(lambda x: x.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK")
                            and self.for_me(x), what="MISSION_REQUEST_INT or MISSION_ACK")
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            self.mav.send(msgs[msg.seq])

    def download(self) -> list[tuple]:
        self.mav.send(self.mav.mission_request_list_encode(1, 1, 0))
        count = self.wait(lambda x: x.get_type() == "MISSION_COUNT" and self.for_me(x),
                          what="MISSION_COUNT").count
        out = []
        for seq in range(count):
            self.mav.send(self.mav.mission_request_int_encode(1, 1, seq, 0))
            got = self.wait(lambda x, s=seq: x.get_type() == "MISSION_ITEM_INT" and x.seq == s
                            and self.for_me(x), what=f"MISSION_ITEM_INT {seq}")
            out.append((got.frame, got.command, got.x, got.y, got.z))
        return out

    def statustext(self, timeout_s: float = 3.0) -> str:
        """The first whole STATUSTEXT since :attr:`seen` was cleared (MAVLink 2 chunks of
        one id joined; a chunk of the full 50 characters has a follower)."""
        chunks: dict[int, dict[int, str]] = {}
        queue = [m for m in self.seen if m.get_type() == "STATUSTEXT"]
        deadline = time.monotonic() + timeout_s
        while True:
            msg = queue.pop(0) if queue else self.wait(
                lambda x: x.get_type() == "STATUSTEXT", deadline - time.monotonic(), "STATUSTEXT")
            parts = chunks.setdefault(msg.id, {})
            parts[msg.chunk_seq] = msg.text
            texts = [parts.get(k, "") for k in range(max(parts) + 1)]
            if len(parts) == len(texts) and len(texts[-1]) < 50:
                return "".join(texts)

    def close(self) -> None:
        self.conn.close()


def _item_int(mav, seq: int, item: MissionItem):
    return mav.mission_item_int_encode(1, 1, seq, item.frame, item.command, 0, 1, 0.0, 0.0, 0.0,
                                       math.nan, round(item.x * 1e7), round(item.y * 1e7), item.z, 0)


def _as_received(msg) -> MissionItem:
    """The item the vehicle stores from ``msg``: degE7 and a float32 altitude."""
    return replace(item_from_message(msg), z=float32(msg.z))


@pytest.mark.parametrize(("bad", "result"), [
    (rel(8, 0, 1e38), MAV_MISSION_INVALID_PARAM7),
    (rel(8, 0, -50), MAV_MISSION_INVALID_PARAM7),
    (rel(100_000, 0, 10), MAV_MISSION_INVALID),
], ids=["1e38 m", "-50 m", "100 km"])
def test_a_udp_ground_station_is_refused_with_the_result_and_told_why(bad, result):
    with UdpVehicleServer(Vehicle("planar-hex")) as srv:
        peer = Peer(srv.address)
        try:
            good = [_item_int(peer.mav, 0, rel(3, 0, 2)), _item_int(peer.mav, 1, rel(6, 0, 2))]
            assert peer.upload(good) == mavutil.mavlink.MAV_MISSION_ACCEPTED
            before = peer.download()
            assert [(f, c, x, y) for f, c, x, y, _ in before] == [
                (6, 16, m.x, m.y) for m in good]
            # The infeasible item first (the first waypoint) or second (the altitudes).
            items = [bad, rel(9, 0, 5)] if result == MAV_MISSION_INVALID else [rel(3, 0, 2), bad]
            msgs = [_item_int(peer.mav, seq, item) for seq, item in enumerate(items)]
            peer.seen.clear()
            assert peer.upload(msgs) == result
            sentence = check_mission([_as_received(m) for m in msgs], HOME, LIMITS).message
            assert peer.statustext() == f"Mission upload failed: {sentence}"
            assert peer.download() == before
            with srv.lock:
                assert len(srv.vehicle.mission.items) == 2
        finally:
            peer.close()
