"""The vehicle state machine (hexlink.vehicle), sans-IO: time is fed in, nothing sleeps.

Every message crosses pymavlink's packer and parser both ways (tests/udp_vehicle_server.py
``Wire``), so the vehicle sees what a socket would hand it and every reply encodes.
"""

from __future__ import annotations

import inspect
import math

import pytest
from pymavlink.dialects.v20 import common as mavlink2
from udp_vehicle_server import LANDED, Wire, state_at, types

from hexlink import telemetry
from hexlink.flight_plan import FlightProgress, PlanKind, VehicleProtocol
from hexlink.geometry import ned_to_geodetic
from hexlink.mission.item_messages import item_to_message
from hexlink.mission.items import Mission, MissionError, MissionItem
from hexlink.params import Params
from hexlink.vehicle import DEFAULT_HOME, Mode, Vehicle, custom_mode_of, mode_of_custom

NAN = math.nan
ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
DENIED = mavlink2.MAV_RESULT_DENIED
TEMP = mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
UNSUPPORTED = mavlink2.MAV_RESULT_UNSUPPORTED
ARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = mavlink2.MAV_CMD_DO_SET_MODE
LOITER, MISSION, RTL, LAND = 3, 4, 5, 6

AIR = state_at((0.0, 0.0, -10.0))


def wp(north, east, down, command=16, p1=0.0, p2=0.0, p4=NAN) -> MissionItem:
    """A local-NED item (frame 1): x north, y east, z down, metres."""
    return MissionItem(command, 1, north, east, down, p1, p2, 0.0, p4)


SPEED = MissionItem(178, 2, 0.0, 0.0, 0.0, 1.0, 2.0, -1.0, 0.0)  # DO_CHANGE_SPEED 2 m/s
SQUARE = [wp(0, 0, -5), SPEED, wp(10, 0, -5), wp(10, 10, -5)]


def cmd(command, *params, target=(1, 1), confirmation=0):
    p = [float(v) for v in params] + [0.0] * (7 - len(params))
    return mavlink2.MAVLink_command_long_message(*target, command, confirmation, *p)


def cmd_int(command, frame=0, params=(0.0, 0.0, 0.0, 0.0), x=0, y=0, z=0.0, target=(1, 1)):
    return mavlink2.MAVLink_command_int_message(*target, frame, command, 0, 0, *params, x, y, z)


def mode_cmd(sub):
    return cmd(SET_MODE, 1, 4, sub)


def acks(msgs):
    return [(m.command, m.result) for m in msgs if m.get_type() == "COMMAND_ACK"]


def texts(msgs):
    """STATUSTEXTs, chunks joined."""
    out, chunks = [], {}
    for m in msgs:
        if m.get_type() != "STATUSTEXT":
            continue
        if m.id == 0:
            out.append(m.text)
        else:
            chunks.setdefault(m.id, []).append(m.text)
            if len(m.text) < 50:
                out.append("".join(chunks.pop(m.id)))
    return out


def of_type(msgs, kind):
    return [m for m in msgs if m.get_type() == kind]


class Rig:
    """A vehicle, the wire to it and a clock."""

    def __init__(self, kind="planar-hex", **kwargs) -> None:
        self.v = Vehicle(kind, **kwargs)
        self.wire = Wire()
        self.t = 0.0

    def send(self, msg, dt=0.01):
        self.t += dt
        return self.wire.send(self.v, msg, self.t)

    def result(self, msg, dt=0.01):
        replies = self.send(msg, dt)
        found = acks(replies)
        assert len(found) == 1, types(replies)
        return found[0][1]

    def observe(self, state=LANDED, progress=None, dt=0.004):
        self.t += dt
        return self.wire.to_gcs(self.v.observe(state, [9.8] * 6, progress, self.t))

    def tick(self, dt=0.02):
        self.t += dt
        return self.wire.to_gcs(self.v.tick(self.t))

    def progress(self, reached, done=False, state=AIR):
        return self.observe(state, FlightProgress(self.v.plan.epoch, reached, done))

    def run(self, seconds, state=LANDED, rate_hz=50.0):
        out = []
        for _ in range(round(seconds * rate_hz)):
            out += self.observe(state, dt=0.5 / rate_hz)
            out += self.tick(0.5 / rate_hz)
        return out

    def upload(self, items):
        replies = self.send(mavlink2.MAVLink_mission_count_message(1, 1, len(items), 0))
        for seq, item in enumerate(items):
            assert of_type(replies, "MISSION_REQUEST_INT")[-1].seq == seq
            replies = self.send(item_to_message(item, seq, target=(1, 1)))
        ack = of_type(replies, "MISSION_ACK")
        assert ack and ack[-1].type == mavlink2.MAV_MISSION_ACCEPTED, types(replies)
        return replies

    def flying(self, items=SQUARE):
        """Landed state, mission uploaded, armed, started."""
        self.observe()
        self.upload(items)
        assert self.result(cmd(ARM, 1)) == ACCEPTED
        assert self.result(mode_cmd(MISSION)) == ACCEPTED
        return self


# -- identity ------------------------------------------------------------------------------


def test_vehicle_implements_the_protocol():
    vehicle = Vehicle("planar-hex")
    for name in ("plan", "handle", "tick", "observe", "load_mission", "arm", "start_mission"):
        assert hasattr(VehicleProtocol, name) and hasattr(vehicle, name), name
        if callable(getattr(VehicleProtocol, name)):
            wanted = inspect.signature(getattr(VehicleProtocol, name)).parameters
            have = inspect.signature(getattr(Vehicle, name)).parameters
            assert list(have)[:len(wanted)] == list(wanted), name


def test_unknown_airframe_kind_is_refused():
    with pytest.raises(ValueError, match="airframe kind"):
        Vehicle("quad")


def test_first_tick_sends_a_px4_hexarotor_heartbeat_in_hold():
    rig = Rig()
    beat = of_type(rig.tick(), "HEARTBEAT")[0]
    assert (beat.type, beat.autopilot) == (13, 12)
    assert beat.base_mode == mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert beat.custom_mode == 0x03040000  # AUTO.LOITER, MAVSDK's "Hold"
    assert beat.system_status == mavlink2.MAV_STATE_STANDBY


def test_custom_mode_encoding_round_trips():
    assert custom_mode_of(Mode.MISSION) == 0x04040000
    for mode in (Mode.TAKEOFF, Mode.LOITER, Mode.MISSION, Mode.RTL, Mode.LAND):
        assert mode_of_custom(custom_mode_of(mode)) == mode
    assert mode_of_custom(3 << 16 | 1 << 24) is None  # POSCTL's ORBIT sub mode
    assert mode_of_custom(7 << 16) is None  # STABILIZED


def test_arming_shows_in_an_immediate_heartbeat():
    rig = Rig()
    rig.tick()
    rig.observe()
    replies = rig.send(cmd(ARM, 1))
    beat = of_type(replies, "HEARTBEAT")[-1]
    assert beat.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    assert beat.system_status == mavlink2.MAV_STATE_ACTIVE
    assert types(replies).index("COMMAND_ACK") < types(replies).index("HEARTBEAT")


# -- arming --------------------------------------------------------------------------------


def test_arming_without_a_state_is_temporarily_rejected_with_a_reason():
    rig = Rig()
    replies = rig.send(cmd(ARM, 1))
    assert acks(replies) == [(ARM, TEMP)]
    assert any("state" in t for t in texts(replies))
    assert not rig.v.armed
    assert rig.v.arm(rig.t) is not None


def test_force_arms_without_a_state():
    rig = Rig()
    assert rig.result(cmd(ARM, 1, 21196)) == ACCEPTED
    assert rig.v.armed


def test_arming_in_mission_mode_without_a_mission_is_denied():
    rig = Rig()
    rig.observe()
    assert rig.result(mode_cmd(MISSION)) == DENIED  # no mission: no AUTO.MISSION at all
    rig.upload(SQUARE)
    assert rig.result(mode_cmd(MISSION)) == ACCEPTED
    rig.send(mavlink2.MAVLink_mission_clear_all_message(1, 1, 0))
    replies = rig.send(cmd(ARM, 1))
    assert acks(replies) == [(ARM, DENIED)]
    assert any("mission" in t for t in texts(replies))


def test_arming_on_the_ground_in_hold_waits_then_disarms_after_com_disarm_prflt():
    rig = Rig()
    rig.observe()
    epoch = rig.v.plan.epoch
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    assert rig.v.plan.epoch == epoch + 1
    assert (rig.v.plan.kind, rig.v.plan.armed) == (PlanKind.IDLE, True)
    rig.run(9.5)  # PX4's 10 s to take off
    assert rig.v.armed
    out = rig.run(1.0)
    assert not rig.v.armed
    assert "Not launched in 10 s: disarmed" in texts(out)


def test_com_disarm_prflt_zero_or_less_never_disarms_and_a_launch_stops_it():
    for value in (0.0, -1.0):
        rig = Rig(params=Params(overrides={"COM_DISARM_PRFLT": value}))
        rig.observe()
        assert rig.result(cmd(ARM, 1)) == ACCEPTED
        rig.run(30.0)
        assert rig.v.armed
    rig = Rig()
    rig.observe()
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    assert rig.result(cmd(mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)) == ACCEPTED
    rig.run(12.0)  # taking off (plan TAKEOFF, not idle): no pre-flight disarm
    assert rig.v.armed


def test_repeated_arm_is_accepted_without_a_second_effect():
    rig = Rig()
    rig.observe()
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    epoch = rig.v.plan.epoch
    for confirmation in (1, 2, 3):
        assert rig.result(cmd(ARM, 1, confirmation=confirmation)) == ACCEPTED
    assert rig.result(cmd(ARM, 1), dt=5.0) == ACCEPTED  # outside the retry window too
    assert rig.v.plan.epoch == epoch


def test_retried_mission_start_is_not_executed_twice():
    rig = Rig().flying()
    rig.progress(1)  # item 0 reached
    assert rig.result(cmd(mavlink2.MAV_CMD_MISSION_START, 2)) == ACCEPTED
    epoch, current = rig.v.plan.epoch, rig.v.current_seq
    assert current == 2
    rig.progress(1)  # item 2 reached: now at 3
    assert rig.result(cmd(mavlink2.MAV_CMD_MISSION_START, 2, confirmation=1), dt=0.5) == ACCEPTED
    assert (rig.v.plan.epoch, rig.v.current_seq) == (epoch, 3)
    # The same command later is a new request: back to item 2.
    assert rig.result(cmd(mavlink2.MAV_CMD_MISSION_START, 2), dt=3.0) == ACCEPTED
    assert rig.v.current_seq == 2 and rig.v.plan.epoch == epoch + 1


def test_disarming_in_the_air_is_denied_unless_forced():
    rig = Rig()
    rig.observe(AIR)
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    replies = rig.send(cmd(ARM, 0))
    assert acks(replies) == [(ARM, DENIED)]
    assert any("in the air" in t for t in texts(replies))
    assert rig.result(cmd(ARM, 0, 21196)) == ACCEPTED
    assert not rig.v.armed and rig.v.plan.kind == PlanKind.IDLE and not rig.v.plan.armed


def test_disarm_on_the_ground_and_repeated_disarm():
    rig = Rig()
    rig.observe()
    rig.result(cmd(ARM, 1))
    assert rig.result(cmd(ARM, 0)) == ACCEPTED
    assert rig.result(cmd(ARM, 0, confirmation=1)) == ACCEPTED
    assert not rig.v.armed


def test_arm_with_nan_param1_is_denied():
    rig = Rig()
    rig.observe()
    assert rig.result(cmd(ARM, NAN)) == DENIED


# -- modes ---------------------------------------------------------------------------------


def test_set_mode_mission_flies_the_mission_and_shows_in_the_heartbeat():
    rig = Rig().flying()
    plan = rig.v.plan
    assert plan.kind == PlanKind.MISSION and plan.armed
    assert [w.seq for w in plan.waypoints] == [0, 2, 3]  # the DO item has no waypoint
    assert plan.waypoints[1].speed_mps == 2.0
    assert all(w.acceptance_radius_m == rig.v.params.acceptance_radius_m for w in plan.waypoints)
    assert rig.v.mission_state == mavlink2.MISSION_STATE_ACTIVE
    beat = of_type(rig.tick(), "HEARTBEAT")[0]
    assert beat.custom_mode == 0x04040000


def test_pause_holds_where_the_vehicle_is_and_resume_continues():
    rig = Rig().flying()
    rig.progress(1)  # item 0 reached; DO item 1 passed; now at 2
    here = state_at((4.0, 0.0, -5.0))
    rig.observe(here)
    assert rig.result(mode_cmd(LOITER)) == ACCEPTED
    plan = rig.v.plan
    assert plan.kind == PlanKind.HOLD
    assert plan.waypoints[0].position_ned_m == (4.0, 0.0, -5.0) and plan.waypoints[0].seq == -1
    assert rig.v.mission_state == mavlink2.MISSION_STATE_PAUSED
    assert rig.result(mode_cmd(MISSION)) == ACCEPTED
    assert [w.seq for w in rig.v.plan.waypoints] == [2, 3]
    assert rig.v.mission_state == mavlink2.MISSION_STATE_ACTIVE


def test_modes_other_than_px4_auto_are_denied():
    rig = Rig()
    rig.observe()
    assert rig.result(cmd(SET_MODE, 1, 1, 0)) == DENIED  # MANUAL
    assert rig.result(cmd(SET_MODE, 1, 7, 0)) == DENIED  # STABILIZED
    assert rig.result(cmd(SET_MODE, 1, 4, 1)) == DENIED  # AUTO.READY
    assert rig.result(cmd(SET_MODE, 0, 0, 0)) == DENIED
    assert rig.v.mode == Mode.LOITER


def test_set_mode_to_the_mode_in_force_changes_nothing():
    rig = Rig().flying()
    epoch = rig.v.plan.epoch
    assert rig.result(mode_cmd(MISSION), dt=3.0) == ACCEPTED
    assert rig.v.plan.epoch == epoch


def test_mission_start_takes_its_first_item_and_refuses_a_missing_one():
    rig = Rig()
    rig.observe()
    rig.upload(SQUARE)
    rig.result(cmd(ARM, 1))
    assert rig.result(cmd(mavlink2.MAV_CMD_MISSION_START, 9)) == DENIED
    assert rig.result(cmd(mavlink2.MAV_CMD_MISSION_START, 2)) == ACCEPTED
    assert rig.v.mode == Mode.MISSION
    assert [w.seq for w in rig.v.plan.waypoints] == [2, 3]


def test_mission_start_while_disarmed_sets_the_mode_and_arming_flies():
    rig = Rig()
    rig.observe()
    rig.upload(SQUARE)
    assert rig.result(cmd(mavlink2.MAV_CMD_MISSION_START, 0)) == ACCEPTED
    assert rig.v.mode == Mode.MISSION and rig.v.plan.kind == PlanKind.IDLE
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    assert rig.v.plan.kind == PlanKind.MISSION


def test_takeoff_defaults_to_mis_takeoff_alt_then_holds():
    rig = Rig()
    rig.observe(state_at((1.0, 2.0, 0.0)))
    rig.result(cmd(ARM, 1))
    nan7 = (NAN,) * 7
    assert rig.result(cmd(mavlink2.MAV_CMD_NAV_TAKEOFF, *nan7)) == ACCEPTED
    plan = rig.v.plan
    assert plan.kind == PlanKind.TAKEOFF and rig.v.mode == Mode.TAKEOFF
    assert plan.waypoints[-1].position_ned_m == (1.0, 2.0, -5.0)
    assert rig.v.landed_state == mavlink2.MAV_LANDED_STATE_TAKEOFF
    rig.progress(1, done=True, state=state_at((1.0, 2.0, -5.0)))
    assert rig.v.mode == Mode.LOITER and rig.v.plan.kind == PlanKind.HOLD
    assert rig.v.plan.waypoints[0].position_ned_m == (1.0, 2.0, -5.0)


def test_takeoff_altitude_is_amsl_in_command_long_and_framed_in_command_int():
    rig = Rig()
    rig.observe()
    rig.result(cmd(ARM, 1))
    home_alt = DEFAULT_HOME[2]
    assert rig.result(cmd(mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN,
                          home_alt + 12.0)) == ACCEPTED
    assert rig.v.plan.waypoints[-1].position_ned_m[2] == pytest.approx(-12.0)
    replies = rig.send(cmd(mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 10.0))
    assert acks(replies)[0][1] == DENIED
    assert any("AMSL" in t for t in texts(replies))
    assert rig.result(cmd_int(mavlink2.MAV_CMD_NAV_TAKEOFF, frame=6, z=7.0)) == ACCEPTED
    assert rig.v.plan.waypoints[-1].position_ned_m[2] == pytest.approx(-7.0)


def test_takeoff_land_and_return_need_the_vehicle_armed():
    rig = Rig()
    rig.observe()
    for command in (mavlink2.MAV_CMD_NAV_TAKEOFF, mavlink2.MAV_CMD_NAV_LAND,
                    mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH):
        replies = rig.send(cmd(command))
        assert acks(replies) == [(command, DENIED)]
        assert any("arm first" in t for t in texts(replies))


def test_land_goes_straight_down_slowing_for_the_last_metres_then_disarms():
    rig = Rig()
    high = state_at((3.0, 4.0, -10.0))
    rig.observe(high)
    rig.result(cmd(ARM, 1))
    assert rig.result(cmd(mavlink2.MAV_CMD_NAV_LAND, *(NAN,) * 7)) == ACCEPTED
    plan = rig.v.plan
    assert plan.kind == PlanKind.LAND and rig.v.mode == Mode.LAND
    assert [w.position_ned_m for w in plan.waypoints] == [(3.0, 4.0, -2.0), (3.0, 4.0, 0.0)]
    assert plan.waypoints[-1].speed_mps == rig.v.params.land_speed_mps
    assert rig.v.landed_state == mavlink2.MAV_LANDED_STATE_LANDING
    ground = state_at((3.0, 4.0, 0.0))
    rig.run(1.0, ground)
    assert rig.v.landed_state == mavlink2.MAV_LANDED_STATE_ON_GROUND
    assert rig.v.armed  # COM_DISARM_LAND is 2 s
    out = rig.run(1.5, ground)
    assert not rig.v.armed and rig.v.plan.kind == PlanKind.IDLE
    assert any("Landed" in t for t in texts(out))
    assert rig.v.mode == Mode.LOITER  # land ends with the flight


def test_return_climbs_flies_home_level_and_comes_down():
    rig = Rig()
    low = state_at((20.0, 0.0, -2.0))
    rig.observe(low)
    rig.result(cmd(ARM, 1))
    assert rig.result(cmd(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH)) == ACCEPTED
    plan = rig.v.plan
    assert plan.kind == PlanKind.RETURN and rig.v.mode == Mode.RTL
    assert [w.position_ned_m for w in plan.waypoints] == [
        (20.0, 0.0, -5.0), (0.0, 0.0, -5.0), (0.0, 0.0, -2.0), (0.0, 0.0, 0.0)]


def test_return_from_above_home_is_a_landing():
    rig = Rig()
    rig.observe(state_at((0.1, 0.0, -1.0)))
    rig.result(cmd(ARM, 1))
    rig.result(cmd(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    assert [w.position_ned_m for w in rig.v.plan.waypoints] == [(0.0, 0.0, 0.0)]


def test_do_set_mission_current_replans_and_refuses_out_of_range():
    rig = Rig().flying()
    epoch = rig.v.plan.epoch
    assert rig.result(cmd(mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT, 3)) == ACCEPTED
    assert rig.v.current_seq == 3 and rig.v.plan.epoch == epoch + 1
    assert [w.seq for w in rig.v.plan.waypoints] == [3]
    assert rig.result(cmd(mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT, 4)) == DENIED


def test_mission_set_current_message_replans_the_mission_being_flown():
    rig = Rig().flying()
    replies = rig.send(mavlink2.MAVLink_mission_set_current_message(1, 1, 2))
    assert of_type(replies, "MISSION_CURRENT")[0].seq == 2
    assert [w.seq for w in rig.v.plan.waypoints] == [2, 3]


def test_mission_set_current_answers_with_the_mission_state_in_force():
    rig = Rig()
    rig.observe()
    rig.v.load_mission(Mission(tuple(SQUARE), rig.v.home))
    assert rig.v.arm(rig.t) is None and rig.v.start_mission(rig.t) is None  # no tick since
    replies = rig.send(mavlink2.MAVLink_mission_set_current_message(1, 1, 2))
    assert [(m.seq, m.mission_state) for m in of_type(replies, "MISSION_CURRENT")] == [
        (2, mavlink2.MISSION_STATE_ACTIVE)] * 2  # the answer, then the on-change report
    assert rig.v.disarm(rig.t, force=True) is None
    replies = rig.send(mavlink2.MAVLink_mission_set_current_message(1, 1, 3))
    assert of_type(replies, "MISSION_CURRENT")[0].mission_state == mavlink2.MISSION_STATE_PAUSED


def test_unknown_commands_are_unsupported_and_others_targets_are_ignored():
    rig = Rig()
    assert rig.result(cmd(mavlink2.MAV_CMD_PREFLIGHT_STORAGE)) == UNSUPPORTED
    assert rig.result(cmd_int(mavlink2.MAV_CMD_DO_SET_SERVO)) == UNSUPPORTED
    assert rig.send(cmd(ARM, 1, target=(2, 1))) == []
    assert rig.send(cmd(ARM, 1, target=(1, 100))) == []
    assert rig.result(cmd(mavlink2.MAV_CMD_PREFLIGHT_STORAGE, target=(0, 0))) == UNSUPPORTED


def test_ack_is_addressed_to_the_requester():
    rig = Rig()
    rig.wire = Wire(gcs=(245, 190))
    ack = of_type(rig.send(cmd(mavlink2.MAV_CMD_PREFLIGHT_STORAGE)), "COMMAND_ACK")[0]
    assert (ack.target_system, ack.target_component) == (245, 190)


def test_request_message_home_autopilot_version_and_unknown():
    rig = Rig()
    replies = rig.send(cmd(mavlink2.MAV_CMD_REQUEST_MESSAGE, 242))
    assert types(replies)[:2] == ["COMMAND_ACK", "HOME_POSITION"]
    home = replies[1]
    assert (home.latitude, home.longitude, home.altitude) == (473977420, 85455940, 488000)
    replies = rig.send(cmd(mavlink2.MAV_CMD_REQUEST_MESSAGE, 148))
    version = of_type(replies, "AUTOPILOT_VERSION")[0]
    for cap in ("MISSION_INT", "COMMAND_INT", "PARAM_FLOAT", "MAVLINK2", "MISSION_FLOAT"):
        assert version.capabilities & getattr(mavlink2, f"MAV_PROTOCOL_CAPABILITY_{cap}")
    assert not version.capabilities & mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    assert rig.result(cmd(mavlink2.MAV_CMD_REQUEST_MESSAGE, 280)) == UNSUPPORTED
    assert rig.result(cmd(mavlink2.MAV_CMD_REQUEST_MESSAGE, 33)) == TEMP  # no state yet
    rig.observe()
    assert types(rig.send(cmd(mavlink2.MAV_CMD_REQUEST_MESSAGE, 33)))[1] == "GLOBAL_POSITION_INT"


def test_repeated_request_message_is_served_again():
    rig = Rig()
    for confirmation in range(3):
        replies = rig.send(cmd(mavlink2.MAV_CMD_REQUEST_MESSAGE, 242, confirmation=confirmation))
        assert "HOME_POSITION" in types(replies)


def test_get_home_and_capabilities_requests():
    rig = Rig()
    assert "HOME_POSITION" in types(rig.send(cmd(mavlink2.MAV_CMD_GET_HOME_POSITION)))
    replies = rig.send(cmd(mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1))
    assert "AUTOPILOT_VERSION" in types(replies)


# -- mission progress ----------------------------------------------------------------------


def test_progress_reports_every_item_including_do_items_then_completes_and_holds():
    rig = Rig().flying()
    out = rig.progress(1)
    assert [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")] == [0, 1]
    current = of_type(out, "MISSION_CURRENT")[-1]
    assert (current.seq, current.total, current.mission_state) == (2, 4, 3)
    out = rig.progress(2)
    assert [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")] == [2]
    assert of_type(out, "MISSION_CURRENT")[-1].seq == 3
    out = rig.progress(3, done=True, state=state_at((10.0, 10.0, -5.0)))
    assert [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")] == [3]
    current = of_type(out, "MISSION_CURRENT")[-1]
    assert current.mission_state == mavlink2.MISSION_STATE_COMPLETE
    assert rig.v.mode == Mode.LOITER
    assert rig.v.plan.kind == PlanKind.HOLD
    assert rig.v.plan.waypoints[0].position_ned_m == pytest.approx((10.0, 10.0, -5.0))
    assert any("complete" in t.lower() for t in texts(out))


def test_reached_waits_for_the_hold_to_end_before_completion():
    rig = Rig().flying([wp(0, 0, -5), wp(5, 0, -5, p1=3.0)])
    out = rig.progress(2)  # last waypoint reached, hold running
    assert [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")] == [0, 1]
    assert rig.v.mission_state == mavlink2.MISSION_STATE_ACTIVE
    rig.progress(2, done=True)
    assert rig.v.mission_state == mavlink2.MISSION_STATE_COMPLETE


def test_leading_do_items_are_passed_at_the_start():
    rig = Rig()
    rig.observe()
    rig.upload([SPEED, wp(5, 0, -5)])
    rig.result(cmd(ARM, 1))
    out = rig.send(mode_cmd(MISSION))
    assert [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")] == [0]
    assert rig.v.current_seq == 1
    assert [w.seq for w in rig.v.plan.waypoints] == [1]


def test_trailing_do_items_are_reached_with_the_last_waypoint():
    rig = Rig().flying([wp(0, 0, -5), SPEED])
    out = rig.progress(1, done=True)
    assert [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")] == [0, 1]
    assert rig.v.mission_state == mavlink2.MISSION_STATE_COMPLETE


def test_progress_of_an_old_epoch_is_ignored():
    rig = Rig().flying()
    stale = FlightProgress(rig.v.plan.epoch - 1, 3, True)
    out = rig.observe(AIR, stale)
    assert not of_type(out, "MISSION_ITEM_REACHED")
    assert rig.v.mission_state == mavlink2.MISSION_STATE_ACTIVE


def test_rtl_item_ends_the_mission_on_the_ground_and_disarms():
    rig = Rig().flying([wp(10, 0, -5), MissionItem(20, 2)])
    plan = rig.v.plan
    assert [w.seq for w in plan.waypoints] == [0, 1, 1, 1]
    assert [w.position_ned_m for w in plan.waypoints[1:]] == [
        (0.0, 0.0, -5.0), (0.0, 0.0, -2.0), (0.0, 0.0, 0.0)]
    out = rig.progress(3)  # the RTL item is not reached until its last waypoint
    assert [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")] == [0]
    out = rig.progress(4, done=True, state=LANDED)
    assert [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")] == [1]
    assert rig.v.plan.kind == PlanKind.LAND and rig.v.mode == Mode.MISSION
    rig.run(3.0, LANDED)
    assert not rig.v.armed
    assert rig.v.mission_state == mavlink2.MISSION_STATE_COMPLETE


def test_land_item_flies_level_then_straight_down():
    rig = Rig().flying([wp(0, 0, -8), wp(10, 0, 0, command=21)])
    assert [w.position_ned_m for w in rig.v.plan.waypoints] == [
        (0.0, 0.0, -8.0), (10.0, 0.0, -8.0), (10.0, 0.0, -2.0), (10.0, 0.0, 0.0)]


def test_mission_ending_at_ground_level_lands_and_disarms():
    rig = Rig().flying([wp(0, 0, -5), wp(10, 0, 0)])
    rig.progress(2, done=True, state=state_at((10.0, 0.0, 0.0)))
    assert rig.v.plan.kind == PlanKind.LAND
    rig.run(3.0, state_at((10.0, 0.0, 0.0)))
    assert not rig.v.armed


def test_takeoff_item_climbs_from_where_the_vehicle_is():
    rig = Rig()
    rig.observe(state_at((2.0, 3.0, 0.0)))
    rig.upload([wp(0, 0, -6, command=22), wp(10, 0, -6)])
    rig.result(cmd(ARM, 1))
    rig.result(mode_cmd(MISSION))
    assert rig.v.plan.waypoints[0].position_ned_m == (2.0, 3.0, -6.0)
    assert rig.v.landed_state == mavlink2.MAV_LANDED_STATE_TAKEOFF


def test_start_after_completion_restarts_from_item_zero():
    rig = Rig().flying([wp(0, 0, -5), wp(5, 0, -5)])
    rig.progress(2, done=True)
    assert rig.v.mission_state == mavlink2.MISSION_STATE_COMPLETE and rig.v.mode == Mode.LOITER
    assert rig.result(mode_cmd(MISSION)) == ACCEPTED
    assert rig.v.current_seq == 0 and [w.seq for w in rig.v.plan.waypoints] == [0, 1]
    assert rig.v.mission_state == mavlink2.MISSION_STATE_ACTIVE


def test_new_mission_committed_in_flight_is_flown_from_item_zero():
    rig = Rig().flying()
    rig.progress(2)
    epoch = rig.v.plan.epoch
    new = [wp(1, 1, -3), wp(2, 2, -3)]
    # Mid-upload the old mission is still in use.
    rig.send(mavlink2.MAVLink_mission_count_message(1, 1, 2, 0))
    rig.send(item_to_message(new[0], 0, target=(1, 1)))
    assert rig.v.plan.epoch == epoch and len(rig.v.mission.items) == 4
    replies = rig.send(item_to_message(new[1], 1, target=(1, 1)))
    assert any("item 0" in t for t in texts(replies))
    assert rig.v.plan.epoch > epoch and [w.seq for w in rig.v.plan.waypoints] == [0, 1]
    assert rig.v.current_seq == 0 and rig.v.mission_state == mavlink2.MISSION_STATE_ACTIVE


def test_same_mission_reuploaded_in_flight_still_restarts():
    rig = Rig().flying()
    epoch = rig.v.plan.epoch
    rig.upload(SQUARE)
    assert rig.v.plan.epoch == epoch + 1  # a new route, even if the waypoints are equal


def test_clear_while_flying_holds():
    rig = Rig().flying()
    rig.observe(AIR)
    replies = rig.send(mavlink2.MAVLink_mission_clear_all_message(1, 1, 0))
    assert rig.v.mode == Mode.LOITER and rig.v.plan.kind == PlanKind.HOLD
    assert any("cleared" in t for t in texts(replies))
    assert rig.v.mission_state == mavlink2.MISSION_STATE_NO_MISSION


def test_attitude_items_are_stored_but_refused_on_the_planar_hex():
    attitude = MissionItem(31000, 1, 5.0, 0.0, -5.0, 0.0, 10.0, 0.0, 0.0)
    rig = Rig()
    rig.observe()
    replies = rig.upload([wp(0, 0, -5), attitude])
    assert any("omni-hex" in t for t in texts(replies))
    assert len(rig.v.mission.items) == 2
    assert rig.result(mode_cmd(MISSION)) == DENIED
    omni = Rig("omni-hex")
    omni.observe()
    omni.upload([wp(0, 0, -5), attitude])
    omni.result(cmd(ARM, 1))
    assert omni.result(mode_cmd(MISSION)) == ACCEPTED
    assert omni.v.plan.waypoints[1].roll_rad == pytest.approx(math.radians(10.0))


def test_upload_failure_is_reported():
    rig = Rig()
    rig.send(mavlink2.MAVLink_mission_count_message(1, 1, 1, 0))
    bad = MissionItem(16, 6, 95.0, 8.0, 10.0)
    replies = rig.send(item_to_message(bad, 0, target=(1, 1)))
    assert of_type(replies, "MISSION_ACK")[0].type == mavlink2.MAV_MISSION_INVALID_PARAM5_X
    assert any("upload failed" in t for t in texts(replies))


def test_mission_current_streams_at_one_hertz():
    rig = Rig()
    out = rig.run(10.0)
    assert 9 <= len(of_type(out, "MISSION_CURRENT")) <= 11
    assert of_type(out, "MISSION_CURRENT")[-1].mission_state == mavlink2.MISSION_STATE_NO_MISSION


# -- the VehicleProtocol's direct API ------------------------------------------------------


def test_load_mission_arm_and_start_like_hexlink_sitl():
    v = Vehicle("planar-hex")
    home = (55.811, 37.5, 180.0)
    v.load_mission(Mission(tuple(SQUARE), home))
    assert v.home == home and len(v.mission.items) == 4
    assert v.arm(0.0) is not None  # no state yet
    v.observe(LANDED, [0.0] * 6, None, 0.0)
    assert v.arm(0.1) is None
    assert v.start_mission(0.1) is None
    assert v.plan.kind == PlanKind.MISSION and v.mode == Mode.MISSION
    out = v.tick(0.2)
    assert "STATUSTEXT" in types(out)  # "Armed" and friends go out with the next call


def test_load_mission_refuses_an_invalid_mission():
    v = Vehicle("planar-hex")
    with pytest.raises(MissionError, match="latitude"):
        v.load_mission(Mission((MissionItem(16, 3, 95.0, 0.0, 5.0),), DEFAULT_HOME))


def test_direct_hold_land_return_and_takeoff():
    v = Vehicle("planar-hex")
    v.observe(AIR, [0.0] * 6, None, 0.0)
    assert v.arm(0.0) is None
    assert v.takeoff(0.1, 8.0) is None and v.plan.kind == PlanKind.TAKEOFF
    assert v.hold(0.2) is None and v.plan.kind == PlanKind.HOLD
    assert v.return_to_launch(0.3) is None and v.plan.kind == PlanKind.RETURN
    assert v.land(0.4) is None and v.plan.kind == PlanKind.LAND
    assert v.disarm(0.5) is not None and v.armed
    assert v.disarm(0.5, force=True) is None and not v.armed


# -- telemetry content and rates -----------------------------------------------------------


def test_telemetry_rates_follow_px4_defaults():
    rig = Rig()
    out = rig.run(10.0)
    counts = {kind: len(of_type(out, kind)) for kind in set(types(out))}
    expected = {"HEARTBEAT": 10, "SYS_STATUS": 10, "EXTENDED_SYS_STATE": 10,
                "HOME_POSITION": 5, "GLOBAL_POSITION_INT": 50, "LOCAL_POSITION_NED": 50,
                "ATTITUDE": 100, "ATTITUDE_QUATERNION": 100, "ACTUATOR_OUTPUT_STATUS": 100}
    for kind, n in expected.items():
        assert abs(counts.get(kind, 0) - n) <= 1, (kind, counts.get(kind))


def test_set_message_interval_changes_disables_and_restores_a_stream():
    rig = Rig()
    interval = mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
    assert rig.result(cmd(interval, 30, 1e6)) == ACCEPTED
    assert 9 <= len(of_type(rig.run(10.0), "ATTITUDE")) <= 11
    assert rig.result(cmd(interval, 30, -1)) == ACCEPTED
    assert of_type(rig.run(2.0), "ATTITUDE") == []
    assert rig.result(cmd(interval, 30, 0)) == ACCEPTED
    assert 19 <= len(of_type(rig.run(2.0), "ATTITUDE")) <= 21
    assert rig.result(cmd(interval, 280, 1e5)) == DENIED
    replies = rig.send(cmd(mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL, 33))
    assert of_type(replies, "MESSAGE_INTERVAL")[0].interval_us == 200_000


def test_global_position_int_is_about_home():
    rig = Rig()
    state = state_at((10.0, 5.0, -20.0), velocity=(1.0, -2.0, 0.5), yaw=math.radians(90.0))
    rig.observe(state)
    msg = of_type(rig.send(cmd(mavlink2.MAV_CMD_REQUEST_MESSAGE, 33)), "GLOBAL_POSITION_INT")[0]
    lat, lon, alt = ned_to_geodetic(10.0, 5.0, -20.0, DEFAULT_HOME)
    assert msg.lat == round(lat * 1e7) and msg.lon == round(lon * 1e7)
    assert msg.relative_alt == 20000 and msg.alt == round(alt * 1000) == 508000
    assert (msg.vx, msg.vy, msg.vz) == (100, -200, 50)
    assert msg.hdg == 9000


def test_local_position_and_attitude_messages():
    rig = Rig()
    state = state_at((1.0, 2.0, -3.0), velocity=(0.1, 0.2, 0.3), yaw=0.5)
    rig.observe(state)
    local = of_type(rig.send(cmd(mavlink2.MAV_CMD_REQUEST_MESSAGE, 32)), "LOCAL_POSITION_NED")[0]
    assert (local.x, local.y, local.z) == pytest.approx((1.0, 2.0, -3.0))
    assert (local.vx, local.vy, local.vz) == pytest.approx((0.1, 0.2, 0.3))
    att = of_type(rig.send(cmd(mavlink2.MAV_CMD_REQUEST_MESSAGE, 30)), "ATTITUDE")[0]
    assert (att.roll, att.pitch, att.yaw) == pytest.approx((0.0, 0.0, 0.5), abs=1e-6)
    quat = of_type(rig.send(cmd(mavlink2.MAV_CMD_REQUEST_MESSAGE, 31)), "ATTITUDE_QUATERNION")[0]
    assert (quat.q1, quat.q4) == pytest.approx((math.cos(0.25), math.sin(0.25)))


def test_actuator_output_status_carries_normalised_outputs_as_px4():
    rig = Rig()  # the planar hex: 0..25 N per motor
    rig.t += 0.01
    rig.v.observe(LANDED, [1.0, 2.0, 3.0, 4.0, 5.0, 30.0], None, rig.t)
    msg = of_type(rig.tick(), "ACTUATOR_OUTPUT_STATUS")[0]
    assert msg.active == 0b111111
    assert msg.actuator[:7] == pytest.approx([0.04, 0.08, 0.12, 0.16, 0.2, 1.0, 0.0])


def test_sys_status_health_bits_follow_the_state_and_armability():
    sensors = 1 | 2 | 4 | 32
    prearm = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
    fence = mavlink2.MAV_SYS_STATUS_GEOFENCE
    rig = Rig()
    status = of_type(rig.tick(), "SYS_STATUS")[0]
    assert status.onboard_control_sensors_present & sensors == sensors
    assert status.onboard_control_sensors_enabled & sensors == sensors
    assert status.onboard_control_sensors_health & (sensors | prearm) == 0
    assert status.onboard_control_sensors_health & fence
    rig.observe()
    status = of_type(rig.run(1.0), "SYS_STATUS")[0]
    assert status.onboard_control_sensors_health & (sensors | prearm) == sensors | prearm


def test_extended_sys_state_landed_states():
    rig = Rig()
    assert rig.v.landed_state == mavlink2.MAV_LANDED_STATE_UNDEFINED
    assert of_type(rig.tick(), "EXTENDED_SYS_STATE")[0].landed_state == 0
    out = rig.observe()
    assert of_type(out, "EXTENDED_SYS_STATE")[0].landed_state == mavlink2.MAV_LANDED_STATE_ON_GROUND
    out = rig.observe(AIR)
    assert of_type(out, "EXTENDED_SYS_STATE")[0].landed_state == mavlink2.MAV_LANDED_STATE_IN_AIR
    rig.observe(LANDED)
    assert rig.v.landed_state == mavlink2.MAV_LANDED_STATE_IN_AIR  # debounced
    rig.run(0.5)
    assert rig.v.landed_state == mavlink2.MAV_LANDED_STATE_ON_GROUND


# -- state validity and link loss ----------------------------------------------------------


def test_missing_state_is_reported_once_and_clears_health():
    rig = Rig()
    rig.observe()
    out = rig.observe(None) + rig.observe(None)
    assert len([t for t in texts(out) if "state lost" in t]) == 1
    assert not rig.v.state_valid
    assert rig.v.landed_state == mavlink2.MAV_LANDED_STATE_UNDEFINED
    out = rig.observe()
    assert any("regained" in t for t in texts(out))
    nan_state = state_at((NAN, 0.0, 0.0))
    rig.observe(nan_state)
    assert not rig.v.state_valid


def test_a_stale_state_times_out_on_tick():
    rig = Rig()
    rig.observe()
    rig.tick(0.3)
    assert rig.v.state_valid
    out = rig.tick(0.3)
    assert not rig.v.state_valid and any("state lost" in t for t in texts(out))


def _gcs_heartbeat():
    return mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)


def _fly_until_link_loss(action):
    rig = Rig(link_loss_action=action) if action else Rig()
    rig.send(_gcs_heartbeat())
    rig.flying()
    out = []
    for _ in range(12):
        out += rig.run(1.0, AIR, rate_hz=10.0)
    return rig, out


def test_link_loss_default_continues():
    rig, out = _fly_until_link_loss(None)
    assert rig.v.link_lost and rig.v.mode == Mode.MISSION
    assert any("link lost" in t for t in texts(out))
    out = rig.send(_gcs_heartbeat())
    assert not rig.v.link_lost and any("regained" in t for t in texts(out))


@pytest.mark.parametrize(("action", "mode", "kind"), [
    ("hold", Mode.LOITER, PlanKind.HOLD),
    ("return", Mode.RTL, PlanKind.RETURN),
    ("land", Mode.LAND, PlanKind.LAND),
])
def test_link_loss_actions(action, mode, kind):
    rig, _out = _fly_until_link_loss(action)
    assert rig.v.mode == mode and rig.v.plan.kind == kind
    assert rig.v.mission_state == mavlink2.MISSION_STATE_PAUSED


def test_no_link_loss_without_a_ground_station_ever_seen():
    rig = Rig(link_loss_action="land").flying()
    rig.run(15.0, AIR, rate_hz=10.0)
    assert not rig.v.link_lost and rig.v.mode == Mode.MISSION


def test_link_loss_parameter_is_read_live():
    rig = Rig()
    rig.send(mavlink2.MAVLink_param_set_message(1, 1, b"NAV_DLL_ACT", 1.0, 9))
    assert rig.v.params.link_loss_action == "hold"


# -- parameters through the vehicle --------------------------------------------------------


def test_param_set_through_the_vehicle_and_refusal_sentence():
    params = Params()
    rig = Rig(params=params)
    value = of_type(rig.send(mavlink2.MAVLink_param_set_message(1, 1, b"LOC_K2", 3.0, 9)),
                    "PARAM_VALUE")[0]
    assert (value.param_id, value.param_value) == ("LOC_K2", 3.0)
    assert params.version == 1 and rig.v.params is params
    replies = rig.send(mavlink2.MAVLink_param_set_message(1, 1, b"LOC_K2", NAN, 9))
    assert of_type(replies, "PARAM_VALUE")[0].param_value == 3.0
    assert any("LOC_K2" in t for t in texts(replies))
    replies = rig.send(mavlink2.MAVLink_param_request_list_message(1, 1))
    assert len(of_type(replies, "PARAM_VALUE")) == len(params.names)


def test_mission_settings_go_into_the_next_plan():
    rig = Rig()
    rig.send(mavlink2.MAVLink_param_set_message(1, 1, b"NAV_ACC_RAD", 2.0, 9))
    rig.flying()
    assert all(w.acceptance_radius_m == 2.0 for w in rig.v.plan.waypoints)


def test_long_statustexts_are_chunked():
    rig = Rig()
    rig.observe()
    rig.upload(SQUARE)
    rig.send(mode_cmd(MISSION))
    rig.send(mavlink2.MAVLink_mission_clear_all_message(1, 1, 0))
    replies = rig.send(cmd(ARM, 1))
    chunks = of_type(replies, "STATUSTEXT")
    assert len(chunks) >= 2 and chunks[0].id != 0 and len({c.id for c in chunks}) == 1
    assert [c.chunk_seq for c in chunks] == list(range(len(chunks)))
    assert "mission" in "".join(c.text for c in chunks)


# -- telemetry builders and the scheduler on their own ---------------------------------------


def test_statustext_chunks_and_exact_multiples():
    assert len(telemetry.statustext("short")) == 1
    chunks = telemetry.statustext("x" * 100, chunk_id=7)
    assert [len(c.text) for c in chunks] == [50, 50, 0]  # an empty chunk ends the text
    assert {c.id for c in chunks} == {7}
    with pytest.raises(ValueError, match="chunk_id"):
        telemetry.statustext("y" * 60)


def test_scheduler_keeps_exact_rates_and_restarts_when_the_clock_goes_back():
    scheduler = telemetry.TelemetryScheduler({30: 10.0})
    times = [i * 0.013 for i in range(1000)]  # uneven ticks, 13 s
    assert sum(30 in scheduler.due(t) for t in times) == 130
    assert scheduler.due(0.0) == [30]  # time went back: the stream restarts at once
    assert scheduler.interval_us(30) == 100_000 and scheduler.interval_us(31) == 0
    assert not scheduler.set_interval(31, 1000) and not scheduler.set_interval(30, -5)


def test_flight_sw_version_encoding():
    assert telemetry.flight_sw_version("1.2.3") == 0x01020300
    assert telemetry.flight_sw_version("0.1.0.dev4") == 0x00010000


def test_heartbeat_builder_flags():
    beat = telemetry.heartbeat(custom_mode_of(Mode.RTL), True, mavlink2.MAV_STATE_ACTIVE)
    assert beat.base_mode == 129 and beat.custom_mode == 0x05040000
