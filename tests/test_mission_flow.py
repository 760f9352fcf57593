"""The mission items beyond waypoints, flown through the sans-IO vehicle (tests/test_vehicle.py's
Rig: every message crosses pymavlink's packer and parser), and their pure pieces
(hexlink.mission_flow, hexlink.vehicle.geofence). The UDP round trips with a pymavlink peer
are in tests/test_mission_kinds_udp.py.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2
from test_vehicle import (
    ACCEPTED,
    AIR,
    ARM,
    LOITER,
    MISSION,
    RTL,
    Rig,
    cmd,
    mode_cmd,
    of_type,
    texts,
    wp,
)
from udp_vehicle_server import state_at

from hexlink.geometry import ned_to_geodetic
from hexlink.mission.fence_items import geofence_of
from hexlink.mission.items import Mission, MissionError, MissionItem
from hexlink.mission_flow import mission_flow
from hexlink.vehicle import DEFAULT_HOME, Mode
from hexlink.vehicle.geofence import GeofenceMonitor, breach, inside_polygon

NAN = math.nan


def do(command, *params):
    p = [float(v) for v in params] + [0.0] * (4 - len(params))
    return MissionItem(command, 2, 0.0, 0.0, 0.0, *p)


def reached(msgs):
    return [m.seq for m in of_type(msgs, "MISSION_ITEM_REACHED")]


def fly_plan(rig, state=AIR):
    """The runner flies the whole plan: every waypoint reached, in order."""
    out = []
    count = len(rig.v.plan.waypoints)
    epoch = rig.v.plan.epoch
    for k in range(1, count + 1):
        if rig.v.plan.epoch != epoch:
            break
        out += rig.progress(k, done=k == count, state=state)
    return out


def fly_all(rig, limit=50):
    out = []
    for _ in range(limit):
        if rig.v.mission_state == mavlink2.MISSION_STATE_COMPLETE:
            break
        epoch = rig.v.plan.epoch
        out += fly_plan(rig)
        if rig.v.plan.epoch == epoch:
            break  # nothing new to fly: a stop
    return out


# -- DO_JUMP -------------------------------------------------------------------------------

def test_do_jump_repeats_its_target_then_carries_on_with_the_reports_right():
    items = [wp(0, 0, -5), wp(10, 0, -5), wp(10, 10, -5), do(177, 1, 2), wp(0, 10, -5)]
    rig = Rig().flying(items)
    seqs = [w.seq for w in rig.v.plan.waypoints]
    assert seqs == [0, 1, 2, 1, 2, 1, 2, 4]  # the jump taken twice, as PX4 takes it
    currents = []
    out = []
    for k in range(1, len(seqs) + 1):
        out += rig.progress(k, done=k == len(seqs))
        currents.append(rig.v.current_seq)
    assert reached(out) == [0, 1, 2, 3, 1, 2, 3, 1, 2, 3, 4]
    assert currents == [1, 2, 1, 2, 1, 2, 4, 4]
    assert rig.v.mission_state == mavlink2.MISSION_STATE_COMPLETE


def test_a_jump_to_itself_or_beyond_the_mission_is_refused():
    rig = Rig()
    rig.observe()
    for target in (1, 5):
        replies = rig.send(mavlink2.MAVLink_mission_count_message(1, 1, 2, 0))
        from hexlink.mission.item_messages import item_to_message
        rig.send(item_to_message(wp(0, 0, -5), 0, target=(1, 1)))
        replies = rig.send(item_to_message(do(177, target, 1), 1, target=(1, 1)))
        (ack,) = of_type(replies, "MISSION_ACK")
        assert ack.type == mavlink2.MAV_MISSION_INVALID_PARAM1
        assert any("jumps" in t for t in texts(replies))


# -- stops ---------------------------------------------------------------------------------

def test_autocontinue_zero_stops_at_the_item_until_moved_on():
    stop = MissionItem(16, 1, 10.0, 0.0, -5.0, 0.0, 0.0, 0.0, NAN, autocontinue=False)
    rig = Rig().flying([wp(0, 0, -5), stop, wp(10, 10, -5)])
    assert [w.seq for w in rig.v.plan.waypoints] == [0, 1]
    out = fly_plan(rig)
    assert reached(out) == [0, 1]
    assert rig.v.current_seq == 1 and rig.v.mission_state == mavlink2.MISSION_STATE_ACTIVE
    assert rig.v.mode == Mode.MISSION
    # Pause and resume: the mission carries on past the stop.
    assert rig.result(mode_cmd(LOITER)) == ACCEPTED
    assert rig.result(mode_cmd(MISSION)) == ACCEPTED
    assert [w.seq for w in rig.v.plan.waypoints] == [2]


def test_autocontinue_zero_is_left_by_mission_set_current():
    stop = MissionItem(16, 1, 10.0, 0.0, -5.0, 0.0, 0.0, 0.0, NAN, autocontinue=False)
    rig = Rig().flying([wp(0, 0, -5), stop, wp(10, 10, -5)])
    fly_plan(rig)
    rig.send(mavlink2.MAVLink_mission_set_current_message(1, 1, 2))
    assert [w.seq for w in rig.v.plan.waypoints] == [2]


def test_loiter_unlim_holds_there_and_is_never_reached():
    hold = MissionItem(17, 1, 10.0, 0.0, -5.0, 0.0, 0.0, 0.0, NAN)
    rig = Rig().flying([wp(0, 0, -5), hold, wp(10, 10, -5)])
    assert rig.v.plan.waypoints[-1].position_ned_m == (10.0, 0.0, -5.0)
    out = fly_plan(rig)
    assert reached(out) == [0]
    assert rig.v.current_seq == 1 and rig.v.mission_state == mavlink2.MISSION_STATE_ACTIVE
    # A new start of the mission holds it again; the mode change is what leaves it.
    assert rig.result(mode_cmd(LOITER)) == ACCEPTED
    assert rig.result(mode_cmd(MISSION)) == ACCEPTED
    assert [w.seq for w in rig.v.plan.waypoints] == [1]


# -- delays and headings -------------------------------------------------------------------

def test_nav_delay_and_condition_delay_hold_where_the_vehicle_is():
    rig = Rig().flying([wp(0, 0, -5), wp(10, 0, -5), MissionItem(93, 2, 0, 0, 0, 4.0, -1, -1, -1),
                        do(112, 3.0), wp(10, 10, -5)])
    plan = rig.v.plan.waypoints
    assert [(w.seq, w.position_ned_m, w.hold_s) for w in plan[2:4]] == [
        (2, (10.0, 0.0, -5.0), 4.0), (3, (10.0, 0.0, -5.0), 3.0)]
    out = fly_all(rig)
    assert reached(out) == [0, 1, 2, 3, 4]


def test_nav_delay_until_a_time_of_day_waits_by_the_vehicles_utc_clock():
    until = MissionItem(93, 2, 0, 0, 0, -1.0, 12.0, 0.0, 30.0)
    rig = Rig()
    rig.v.utc_offset_s = 12 * 3600.0  # UTC midnight + 12 h at t = 0
    rig.flying([wp(0, 0, -5), until, wp(10, 0, -5)])
    assert [w.seq for w in rig.v.plan.waypoints] == [0, 1]  # ends at the delay: wait unknown yet
    rig.progress(1)
    epoch = rig.v.plan.epoch
    rig.progress(2, done=True)
    assert rig.v.plan.epoch != epoch
    first = rig.v.plan.waypoints[0]
    assert first.seq == 1 and 29.0 < first.hold_s <= 30.0


def test_condition_yaw_absolute_and_relative():
    items = [wp(0, 0, -5), do(115, 90.0, 10.0, 1.0, 0.0), do(115, 45.0, 10.0, -1.0, 1.0), wp(10, 0, -5)]
    rig = Rig().flying(items)
    yaws = [w.yaw_rad for w in rig.v.plan.waypoints]
    assert yaws[1] == pytest.approx(math.pi / 2) and yaws[2] == pytest.approx(math.pi / 4)
    assert yaws[3] is None  # keeps the heading in force


def test_roi_location_turns_every_later_waypoint_to_face_it_until_cleared():
    lat, lon, _ = ned_to_geodetic(0.0, 20.0, 0.0, DEFAULT_HOME)
    roi = MissionItem(195, 3, lat, lon, 0.0, 0.0, 0.0, 0.0, 0.0)
    items = [wp(0, 0, -5), roi, wp(10, 0, -5, p4=0.0), do(197), wp(20, 0, -5)]
    rig = Rig().flying(items)
    plan = rig.v.plan.waypoints
    assert plan[1].yaw_rad == pytest.approx(math.atan2(20.0, -10.0), abs=1e-3)
    assert plan[2].yaw_rad is None


def test_change_speed_climb_and_descent_cap_the_vertical_legs():
    items = [wp(0, 0, -5), do(178, 2, 0.5, -1), wp(0, 0, -15), do(178, 3, 0.25, -1),
             wp(0, 0, -5), do(178, 1, 4.0, -1), wp(30, 0, -5)]
    rig = Rig().flying(items)
    plan = rig.v.plan.waypoints
    assert plan[1].speed_mps == pytest.approx(0.5)
    assert plan[2].speed_mps == pytest.approx(0.25)
    assert plan[3].speed_mps == pytest.approx(4.0)  # level: the ground speed


# -- payload, home -------------------------------------------------------------------------

def test_payload_items_are_passed_with_one_statustext_per_kind():
    items = [wp(0, 0, -5), do(2000, 0, 2), do(203), do(1000, 0, -45), wp(10, 0, -5), do(211, 1, 1)]
    rig = Rig().flying(items)
    out = fly_all(rig)
    said = texts(out)
    assert "mission item 1: no camera on this vehicle, skipped" in said
    assert "mission item 3: no gimbal on this vehicle, skipped" in said
    assert "mission item 5: no gripper on this vehicle, skipped" in said
    assert sum("camera" in t for t in said) == 1
    assert reached(out) == [0, 1, 2, 3, 4, 5]


def test_do_set_home_in_flight_moves_where_a_return_goes():
    lat, lon, _ = ned_to_geodetic(10.0, 10.0, 0.0, DEFAULT_HOME)
    items = [wp(0, 0, -5), MissionItem(179, 3, lat, lon, 0.0, 0.0, 0.0, 0.0, 0.0), wp(20, 0, -5)]
    rig = Rig().flying(items)
    fly_all(rig)
    rig.observe(state_at((20.0, 0.0, -5.0)))
    assert rig.result(mode_cmd(RTL)) == ACCEPTED
    assert rig.v.plan.waypoints[-1].position_ned_m[:2] == pytest.approx((10.0, 10.0), abs=0.01)


def test_unsupported_commands_are_refused_with_a_sentence_naming_them():
    rig = Rig()
    rig.observe()
    from hexlink.mission.item_messages import item_to_message
    rig.send(mavlink2.MAVLink_mission_count_message(1, 1, 1, 0))
    replies = rig.send(item_to_message(do(84), 0, target=(1, 1)))
    (ack,) = of_type(replies, "MISSION_ACK")
    assert ack.type == mavlink2.MAV_MISSION_UNSUPPORTED
    assert any("command 84" in t for t in texts(replies))


# -- geofence and rally --------------------------------------------------------------------

def _fence_circle(radius, inclusion=True, centre=(0.0, 0.0)):
    lat, lon, _ = ned_to_geodetic(centre[0], centre[1], 0.0, DEFAULT_HOME)
    return MissionItem(5003 if inclusion else 5004, 0, lat, lon, 0.0, float(radius), 0, 0, 0)


def _rally(north, east, up=10.0):
    lat, lon, _ = ned_to_geodetic(north, east, 0.0, DEFAULT_HOME)
    return MissionItem(5100, 3, lat, lon, up, 0, 0, 0, 0)


def _armed_in_air(rig, fence=(), rally=(), action=None):
    rig.observe()
    rig.v.load_mission(Mission((wp(0, 0, -5), wp(50, 0, -5)), DEFAULT_HOME, tuple(fence), tuple(rally)))
    if action is not None:
        rig.v.params.set("GF_ACTION", action)
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    assert rig.result(mode_cmd(LOITER)) == ACCEPTED
    rig.observe(AIR)


@pytest.mark.parametrize(("action", "mode"), [(0, Mode.MISSION), (1, Mode.MISSION),
                                                (2, Mode.LOITER), (3, Mode.RTL), (5, Mode.LAND)])
def test_a_breach_does_what_gf_action_says_and_shows_in_sys_status(action, mode):
    rig = Rig()
    _armed_in_air(rig, fence=[_fence_circle(30.0)], action=action)
    assert rig.result(mode_cmd(MISSION)) == ACCEPTED
    out = rig.observe(state_at((40.0, 0.0, -5.0)))
    assert rig.v.mode == mode
    said = [t for t in texts(out) if "Geofence breached" in t]
    assert len(said) == (0 if action == 0 else 1)
    status = rig.v._reporter.build(1)  # SYS_STATUS
    bit = mavlink2.MAV_SYS_STATUS_GEOFENCE
    assert status.onboard_control_sensors_present & bit
    assert not status.onboard_control_sensors_health & bit
    assert not [t for t in texts(rig.observe(state_at((41.0, 0.0, -5.0)))) if "Geofence" in t]


def test_no_fence_is_not_present_in_sys_status():
    rig = Rig()
    rig.observe()
    status = rig.v._reporter.build(1)
    bit = mavlink2.MAV_SYS_STATUS_GEOFENCE
    assert not status.onboard_control_sensors_present & bit
    assert status.onboard_control_sensors_health & bit  # MAVProxy reads a clear bit as a breach


def test_max_distance_and_altitude_breach_without_shapes():
    rig = Rig()
    _armed_in_air(rig, action=3)
    rig.v.params.set("GF_MAX_VER_DIST", 8.0)
    rig.observe(state_at((0.0, 0.0, -9.0)))
    assert rig.v.mode == Mode.RTL


def test_return_goes_to_the_nearest_of_home_and_the_rally_points():
    rig = Rig()
    _armed_in_air(rig, rally=[_rally(40.0, 0.0), _rally(-40.0, 0.0)])
    rig.observe(state_at((30.0, 5.0, -5.0)))
    assert rig.result(mode_cmd(RTL)) == ACCEPTED
    assert rig.v.plan.waypoints[-1].position_ned_m[:2] == pytest.approx((40.0, 0.0), abs=1e-3)
    rig.observe(state_at((2.0, 0.0, -5.0)))
    rig.result(mode_cmd(LOITER))
    rig.result(mode_cmd(RTL))
    assert rig.v.plan.waypoints[-1].position_ned_m[:2] == pytest.approx((0.0, 0.0))


def test_polygons_inside_and_outside():
    square = ((10.0, 10.0), (10.0, -10.0), (-10.0, -10.0), (-10.0, 10.0))
    assert inside_polygon(0.0, 0.0, square) and not inside_polygon(11.0, 0.0, square)
    lat = [ned_to_geodetic(n, e, 0.0, DEFAULT_HOME) for n, e in square]
    items = [MissionItem(5002, 0, la, lo, 0.0, 4.0, 0, 0, 0) for la, lo, _ in lat]
    fence = geofence_of(items, DEFAULT_HOME)
    assert breach(fence, (0.0, 0.0, -5.0)) == "inside an exclusion polygon"
    assert breach(fence, (20.0, 0.0, -5.0)) is None


# -- property tests ------------------------------------------------------------------------

floats = st.floats(allow_nan=True, allow_infinity=True, width=32)
commands = st.sampled_from([16, 17, 19, 20, 21, 22, 93, 112, 115, 177, 178, 179, 183, 195, 197,
                            201, 203, 205, 206, 211, 1000, 1001, 2000, 2500, 42600, 84])
items = st.builds(lambda c, f, x, y, z, p, a: MissionItem(c, f, x, y, z, *p, autocontinue=a),
                  commands, st.sampled_from([0, 1, 2, 3, 6]), floats, floats, floats,
                  st.tuples(floats, floats, floats, floats), st.booleans())


@settings(max_examples=150, deadline=None)
@given(st.lists(items, max_size=8))
def test_random_missions_are_judged_and_flown_without_raising(mission_items):
    from hexlink.mission.validate import validate_items
    if validate_items(mission_items) is not None:
        return
    try:
        flow = mission_flow(Mission(tuple(mission_items), DEFAULT_HOME))
    except MissionError:
        return
    assert len(flow.steps) <= 20_000
    rig = Rig()
    rig.observe()
    try:
        rig.v.load_mission(Mission(tuple(mission_items), DEFAULT_HOME))
    except MissionError:
        return
    if rig.result(cmd(ARM, 1)) != ACCEPTED:
        return
    rig.result(mode_cmd(MISSION))
    fly_all(rig, limit=30)  # ends: complete, or held at a stop


fence_items = st.builds(lambda c, x, y, z, p1: MissionItem(c, 0, x, y, z, p1, 0.0, 0.0, 0.0),
                        st.sampled_from([5000, 5001, 5002, 5003, 5004, 5100, 16]),
                        floats, floats, floats, floats)


@settings(max_examples=150, deadline=None)
@given(st.lists(fence_items, max_size=8),
       st.tuples(floats, floats, floats), st.floats(allow_nan=True, allow_infinity=True))
def test_random_fences_and_positions_never_raise(fence, position, action):
    from hexlink.mission.fence_items import validate_area_items
    if validate_area_items(fence, 1) is not None:
        return
    shapes = geofence_of(fence, DEFAULT_HOME)
    monitor = GeofenceMonitor()
    for _ in range(2):
        monitor.check(shapes, position, action=action, max_horizontal_m=10.0, max_vertical_m=5.0,
                      in_flight=True)
