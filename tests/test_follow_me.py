"""Follow Me (AUTO.FOLLOW_TARGET from FOLLOW_TARGET), SET_HOME_POSITION / DO_SET_HOME and the
geofence's return point (issue 15 items 2 and 5), sans-IO: the message decoded, the target
smoothed by FLW_TGT_RS, where the vehicle flies (distance, angle, height, the circling
limit), the hold when the target goes stale, the parameters MAVSDK's FollowMe writes, and
hypothesis properties of FOLLOW_TARGET and SET_HOME_POSITION.

The time is fed in (tests/test_vehicle.py's Rig); the flight over UDP against the SITL pair
is in tests/test_manual_sitl.py, MAVSDK's FollowMe plugin in tests/test_mavsdk_manual.py.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2
from test_mission_flow import _armed_in_air, _fence_circle, _rally
from test_vehicle import (
    ACCEPTED,
    AIR,
    ARM,
    DENIED,
    MISSION,
    RTL,
    Rig,
    cmd,
    cmd_int,
    mode_cmd,
    of_type,
    texts,
)
from udp_vehicle_server import LANDED, state_at

from hexlink.flight_plan import PlanKind
from hexlink.geometry import ned_to_geodetic
from hexlink.mission.fence_items import geofence_of
from hexlink.mission.items import MissionItem
from hexlink.vehicle import DEFAULT_HOME, Mode
from hexlink.vehicle.follow_target import (
    FOLLOW_LAG_S,
    STALE_S,
    FollowGeometry,
    FollowSettings,
    TargetEstimator,
    TargetFix,
    target_fix,
)
from hexlink.vehicle.sticks import BRAKE_MPS2

NAN = math.nan
SET_MODE = mavlink2.MAV_CMD_DO_SET_MODE
FOLLOW = (1, 4, 8)


def follow_target(north, east, up=0.0, vel=None, caps=None):
    """FOLLOW_TARGET at (north, east, up) about PX4's default home (AMSL altitude)."""
    lat, lon, alt = ned_to_geodetic(north, east, -up, DEFAULT_HOME)
    caps = (1 | (2 if vel is not None else 0)) if caps is None else caps
    return mavlink2.MAVLink_follow_target_message(
        0, caps, round(lat * 1e7), round(lon * 1e7), alt, list(vel or (NAN, NAN, NAN)), [NAN] * 3,
        [1.0, NAN, NAN, NAN], [NAN] * 3, [NAN] * 3, 0)


def following(state=AIR):
    rig = Rig()
    rig.observe(state)
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    assert rig.result(cmd(SET_MODE, *FOLLOW)) == ACCEPTED  # no target needed (MAVSDK sends it after)
    return rig


def target(rig):
    plan = rig.v.plan
    assert plan.kind == PlanKind.OFFBOARD and len(plan.waypoints) == 1, plan
    return plan.waypoints[0]


# -- the message and the estimate (pure) -----------------------------------------------------


def test_follow_target_needs_a_position_and_uses_velocity_only_when_it_says_so():
    fix = target_fix(follow_target(10.0, -5.0, 2.0), DEFAULT_HOME)
    assert isinstance(fix, TargetFix) and fix.velocity_ned_mps is None
    assert fix.position_ned_m == pytest.approx((10.0, -5.0, -2.0), abs=0.02)
    fix = target_fix(follow_target(0.0, 0.0, vel=(1.0, 2.0, 0.0)), DEFAULT_HOME)
    assert fix.velocity_ned_mps == pytest.approx((1.0, 2.0, 0.0))
    assert target_fix(follow_target(0.0, 0.0, vel=(1.0, 2.0, 0.0), caps=1), DEFAULT_HOME).velocity_ned_mps is None
    assert "no position" in target_fix(follow_target(0.0, 0.0, caps=2), DEFAULT_HOME)
    bad = follow_target(0.0, 0.0)
    bad.alt = math.inf
    assert isinstance(target_fix(bad, DEFAULT_HOME), str)


def test_the_estimate_tracks_a_moving_target_from_positions_a_second_apart():
    estimator = TargetEstimator()
    for k in range(8):  # 1.5 m/s east, reported at 1 Hz, position only
        estimator.update(TargetFix((0.0, 1.5 * k, 0.0), None), float(k), 0.1)
    position, velocity = estimator.estimate(7.5)
    assert velocity == pytest.approx((0.0, 1.5, 0.0), abs=0.05)
    assert position == pytest.approx((0.0, 1.5 * 7.5, 0.0), abs=0.1)  # extrapolated between reports
    estimator.update(TargetFix((500.0, 0.0, 0.0), None), 8.0, 0.1)  # a jump: afresh
    assert estimator.estimate(8.0) == ((500.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def test_responsiveness_zero_takes_each_report_and_one_smooths_most():
    raw, smooth = TargetEstimator(), TargetEstimator()
    for estimator, rs in ((raw, 0.0), (smooth, 1.0)):
        estimator.update(TargetFix((0.0, 0.0, 0.0), None), 0.0, rs)
        estimator.update(TargetFix((10.0, 0.0, 0.0), None), 1.0, rs)  # a jump
    assert raw.estimate(1.0)[0][0] == pytest.approx(10.0)
    assert 0.0 < smooth.estimate(1.0)[0][0] < 1.0


def test_geometry_keeps_the_distance_behind_a_moving_target_at_the_follow_height():
    geometry = FollowGeometry()
    settings_ = FollowSettings(height_m=10.0, distance_m=6.0)  # angle 180: behind
    wp = None
    for k in range(2000):  # 8 s: the bearing swings round at FLW_TGT_MAX_VEL
        wp = geometry.step((20.0, 0.0, 0.0), (2.0, 0.0, 0.0), (0.0, 0.0, -10.0), 0.004 * k, settings_)
    lead = 2.0 * (FOLLOW_LAG_S + 2.0 / (2.0 * BRAKE_MPS2))
    assert wp.position_ned_m == pytest.approx((14.0 + lead, 0.0, -10.0), abs=1e-6)
    assert wp.yaw_rad == pytest.approx(0.0)  # facing the target (north)


def test_the_follow_angle_moves_no_faster_than_flw_tgt_max_vel_along_the_circle():
    geometry = FollowGeometry()
    # The vehicle north of a target that moves east: behind it is west, a quarter turn away.
    s = FollowSettings(height_m=10.0, distance_m=8.0, max_tangential_mps=2.0)
    geometry.step((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (8.0, 0.0, -10.0), 0.0, s)
    wp = geometry.step((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (8.0, 0.0, -10.0), 0.1, s)
    turned = math.atan2(wp.position_ned_m[1] - 1.0 * (FOLLOW_LAG_S + 1.0 / (2 * BRAKE_MPS2)), wp.position_ned_m[0])
    assert turned == pytest.approx(-2.0 / 8.0 * 0.1, abs=1e-6)  # 0.25 rad/s, towards the west


def test_far_off_the_follow_height_the_vehicle_climbs_first_where_it_is():
    geometry = FollowGeometry()
    wp = geometry.step((30.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 2.0, -1.0), 0.0, FollowSettings())
    assert wp.position_ned_m == (1.0, 2.0, -8.0)
    three_d = geometry.step((30.0, 0.0, -20.0), (0.0, 0.0, 0.0), (1.0, 2.0, -26.0), 0.1,
                            FollowSettings(altitude_mode=2))
    assert three_d.position_ned_m[2] == pytest.approx(-28.0)  # FLW_TGT_ALT_M 2: above the target


# -- the vehicle -----------------------------------------------------------------------------


def test_follow_me_holds_without_a_target_follows_one_and_holds_when_it_goes_stale():
    rig = following()
    assert rig.v.mode == Mode.FOLLOW_TARGET
    assert target(rig).position_ned_m == (0.0, 0.0, -10.0)
    rig.send(follow_target(20.0, 0.0))
    rig.observe(AIR)
    wp = target(rig)
    assert wp.position_ned_m == pytest.approx((12.0, 0.0, -8.0), abs=0.01)  # FLW_TGT_DST, FLW_TGT_HT
    out = rig.run(STALE_S + 0.2, AIR)
    assert sum("Follow target lost: holding" in t for t in texts(out)) == 1
    assert target(rig).position_ned_m == (0.0, 0.0, -10.0)
    out = rig.send(follow_target(20.0, 0.0))
    out += rig.observe(AIR)
    assert any("Follow target found" in t for t in texts(out))


def test_follow_me_on_the_ground_is_idle_without_a_target_and_climbs_with_one():
    rig = following(LANDED)
    assert rig.v.plan.kind == PlanKind.IDLE and rig.v.armed
    rig.send(follow_target(20.0, 0.0))
    rig.observe(LANDED)
    assert target(rig).position_ned_m == pytest.approx((0.0, 0.0, -8.0))  # the height first, here


def test_flw_tgt_parameters_have_px4s_defaults_and_the_ranges_mavsdk_checks():
    params = Rig().v.params
    assert {n: params.get(n) for n in ("FLW_TGT_HT", "FLW_TGT_DST", "FLW_TGT_FA", "FLW_TGT_RS", "FLW_TGT_ALT_M",
                                       "FLW_TGT_MAX_VEL")} == {
        "FLW_TGT_HT": 8.0, "FLW_TGT_DST": 8.0, "FLW_TGT_FA": 180.0, "FLW_TGT_RS": 0.1, "FLW_TGT_ALT_M": 0.0,
        "FLW_TGT_MAX_VEL": 5.0}
    assert params.set("FLW_TGT_HT", 7.0) is not None and params.set("FLW_TGT_FA", 181.0) is not None
    assert params.set("FLW_TGT_ALT_M", 0.5) is not None


def test_an_ignored_follow_target_says_why_at_most_every_5_s():
    rig = following()
    out = rig.send(follow_target(0.0, 0.0, caps=0))
    out += rig.send(follow_target(0.0, 0.0, caps=0))
    assert sum("FOLLOW_TARGET ignored: it has no position" in t for t in texts(out)) == 1


# -- home and the fence's return point ---------------------------------------------------------


def _home_position(rig):
    return rig.v._reporter.build(mavlink2.MAVLINK_MSG_ID_HOME_POSITION)


def test_set_home_position_moves_where_returns_go_and_home_position_says_so():
    rig = Rig()
    rig.observe(AIR)
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    lat, lon, alt = ned_to_geodetic(30.0, -10.0, 0.0, DEFAULT_HOME)
    out = rig.send(mavlink2.MAVLink_set_home_position_message(
        1, round(lat * 1e7), round(lon * 1e7), round(alt * 1000), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0))
    assert any("Home moved 32 m from the origin" in t for t in texts(out))
    home = _home_position(rig)
    assert (home.x, home.y, home.z) == pytest.approx((30.0, -10.0, 0.0), abs=0.02)
    assert home.latitude == round(lat * 1e7)
    assert rig.result(mode_cmd(RTL)) == ACCEPTED
    assert rig.v.plan.waypoints[-1].position_ned_m == pytest.approx((30.0, -10.0, 0.0), abs=0.02)


def test_do_set_home_command_here_or_at_a_point_and_its_refusals():
    rig = Rig()
    rig.observe(state_at((5.0, 6.0, -10.0)))
    assert rig.result(cmd(mavlink2.MAV_CMD_DO_SET_HOME, 1)) == ACCEPTED
    assert rig.v._navigator.home_ned_m == (5.0, 6.0, 0.0)
    lat, lon, _ = ned_to_geodetic(-20.0, 0.0, 0.0, DEFAULT_HOME)
    assert rig.result(cmd_int(mavlink2.MAV_CMD_DO_SET_HOME, 0, (0, 0, 0, 0), round(lat * 1e7), round(lon * 1e7))) \
        == ACCEPTED
    assert rig.v._navigator.home_ned_m == pytest.approx((-20.0, 0.0, 0.0), abs=0.02)
    replies = rig.send(cmd(mavlink2.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, NAN, 8.0, 0.0))
    assert of_type(replies, "COMMAND_ACK")[0].result == DENIED and any("not a point" in t for t in texts(replies))
    far_lat, far_lon, _ = ned_to_geodetic(5000.0, 0.0, 0.0, DEFAULT_HOME)
    replies = rig.send(cmd(mavlink2.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, far_lat, far_lon, 0.0))
    assert any("MIS_DIST_1WP" in t for t in texts(replies))


def _return_point(north, east, up=10.0):
    lat, lon, _ = ned_to_geodetic(north, east, 0.0, DEFAULT_HOME)
    return MissionItem(5000, 3, lat, lon, up, 0, 0, 0, 0)


def test_a_return_breach_goes_to_the_fences_return_point_and_other_returns_do_not():
    rig = Rig()
    fence = [_return_point(-15.0, 5.0), _fence_circle(30.0)]
    assert geofence_of(fence, DEFAULT_HOME).return_point is not None
    _armed_in_air(rig, fence=fence, rally=[_rally(35.0, 0.0)], action=3)
    assert rig.result(mode_cmd(MISSION)) == ACCEPTED
    out = rig.observe(state_at((40.0, 0.0, -5.0)))
    assert rig.v.mode == Mode.RTL
    assert any("returning to the fence's return point" in t for t in texts(out))
    assert rig.v.plan.waypoints[-1].position_ned_m[:2] == pytest.approx((-15.0, 5.0), abs=0.02)
    assert rig.result(mode_cmd(3)) == ACCEPTED  # hold, then an ordinary return: the nearest rally point
    assert rig.result(mode_cmd(RTL)) == ACCEPTED
    assert rig.v.plan.waypoints[-1].position_ned_m[:2] == pytest.approx((35.0, 0.0), abs=0.02)


# -- properties ------------------------------------------------------------------------------

_floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32),
                    st.sampled_from([NAN, math.inf, -math.inf, 0.0, 1e30]))
_int32 = st.one_of(st.integers(-(2**31), 2**31 - 1), st.sampled_from([0, 473977420, 85455940]))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 255), _int32, _int32, _floats, st.lists(_floats, min_size=3, max_size=3),
       st.sampled_from([AIR, LANDED]))
def test_follow_target_never_raises_wedges_or_flies_nan(caps, lat, lon, alt, vel, state):
    rig = following(state)
    rig.send(mavlink2.MAVLink_follow_target_message(0, caps, lat, lon, alt, vel, [NAN] * 3, [1.0, 0, 0, 0],
                                                    [NAN] * 3, [NAN] * 3, 0))
    rig.run(0.1, state)
    for w in rig.v.plan.waypoints:
        assert all(math.isfinite(c) for c in w.position_ned_m) and w.position_ned_m[2] <= 0.0
        assert w.speed_mps is None or (math.isfinite(w.speed_mps) and w.speed_mps > 0.0)
    rig.send(follow_target(20.0, 0.0))  # not wedged: a good report is followed, FLW_TGT_DST from it
    rig.run(0.1, AIR)
    n, e, _ = target(rig).position_ned_m
    assert math.hypot(n - 20.0, e) == pytest.approx(8.0, abs=0.05)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 255), _int32, _int32, _int32, st.lists(_floats, min_size=3, max_size=3))
def test_set_home_position_never_raises_or_wedges(target_system, lat, lon, alt, xyz):
    rig = Rig()
    rig.observe(AIR)
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    rig.send(mavlink2.MAVLink_set_home_position_message(target_system, lat, lon, alt, *xyz, [1, 0, 0, 0], 0, 0, 0, 0))
    north, east, down = rig.v._navigator.home_ned_m
    assert math.isfinite(north) and math.isfinite(east) and down == 0.0
    assert rig.result(mode_cmd(RTL)) == ACCEPTED  # a return still plans
    assert all(math.isfinite(c) for w in rig.v.plan.waypoints for c in w.position_ned_m)
