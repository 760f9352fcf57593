"""Property tests of the vehicle: random message, time and observation sequences.

Whatever arrives, in whatever order: no exception escapes, every COMMAND_LONG or
COMMAND_INT addressed to the vehicle gets exactly one COMMAND_ACK in the same call, every
message the vehicle returns encodes, and the plan stays consistent with the arming state.
"""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2
from udp_vehicle_server import Wire

from hexlink.flight_plan import FlightProgress, PlanKind
from hexlink.mission.items import Mission, MissionError, MissionItem
from hexlink.params import PARAM_SPECS
from hexlink.state import VehicleState
from hexlink.vehicle import Vehicle

COMMANDS = [400, 176, 300, 224, 22, 21, 20, 512, 511, 510, 520, 410, 241, 31000, 0, 65535]
TARGETS = [(1, 1), (0, 0), (1, 0), (2, 1), (1, 2)]
PARAM_NAMES = [s.name for s in PARAM_SPECS] + ["NOPE", "A" * 16]

floats = st.one_of(
    st.sampled_from([0.0, 1.0, -1.0, 21196.0, 4.0, 3.0, 6.0, 242.0, 33.0, 1e6, -1.0]),
    st.floats(allow_nan=True, allow_infinity=True, width=32),
)
small_ints = st.integers(0, 10)
int32 = st.integers(-(2**31), 2**31 - 1)
targets = st.sampled_from(TARGETS)


@st.composite
def command_long(draw):
    return mavlink2.MAVLink_command_long_message(
        *draw(targets), draw(st.sampled_from(COMMANDS)), draw(st.integers(0, 3)),
        *[draw(floats) for _ in range(7)])


@st.composite
def command_int(draw):
    return mavlink2.MAVLink_command_int_message(
        *draw(targets), draw(st.integers(0, 21)), draw(st.sampled_from(COMMANDS)), 0, 0,
        *[draw(floats) for _ in range(4)], draw(int32), draw(int32), draw(floats))


@st.composite
def mission_item_int(draw):
    return mavlink2.MAVLink_mission_item_int_message(
        *draw(targets), draw(small_ints), draw(st.sampled_from([0, 1, 2, 3, 4, 5, 6, 10, 11, 7])),
        draw(st.sampled_from([16, 19, 20, 21, 22, 178, 31000, 17])), 0, 1,
        *[draw(floats) for _ in range(4)],
        draw(st.integers(-900_000_000, 900_000_000)), draw(st.integers(-1_800_000_000, 1_800_000_000)),
        draw(floats), draw(st.sampled_from([0, 0, 0, 1, 2])))


@st.composite
def other_message(draw):
    kind = draw(st.sampled_from([
        "count", "item", "request_list", "request_int", "request", "ack", "clear", "set_current",
        "param_set", "param_read", "param_list", "heartbeat", "set_mode"]))
    target = draw(targets)
    mission_type = draw(st.sampled_from([0, 0, 0, 1, 2, 255]))
    if kind == "count":
        return mavlink2.MAVLink_mission_count_message(*target, draw(small_ints), mission_type)
    if kind == "item":
        return mavlink2.MAVLink_mission_item_message(
            *target, draw(small_ints), draw(st.sampled_from([0, 1, 3])), 16, 0, 1,
            *[draw(floats) for _ in range(7)], mission_type)
    if kind == "request_list":
        return mavlink2.MAVLink_mission_request_list_message(*target, mission_type)
    if kind == "request_int":
        return mavlink2.MAVLink_mission_request_int_message(*target, draw(small_ints), mission_type)
    if kind == "request":
        return mavlink2.MAVLink_mission_request_message(*target, draw(small_ints), mission_type)
    if kind == "ack":
        return mavlink2.MAVLink_mission_ack_message(*target, draw(st.integers(0, 15)), mission_type)
    if kind == "clear":
        return mavlink2.MAVLink_mission_clear_all_message(*target, mission_type)
    if kind == "set_current":
        return mavlink2.MAVLink_mission_set_current_message(*target, draw(small_ints))
    if kind == "param_set":
        return mavlink2.MAVLink_param_set_message(
            *target, draw(st.sampled_from(PARAM_NAMES)).encode(), draw(floats), 9)
    if kind == "param_read":
        return mavlink2.MAVLink_param_request_read_message(
            *target, draw(st.sampled_from(PARAM_NAMES)).encode(), draw(st.integers(-1, 80)))
    if kind == "param_list":
        return mavlink2.MAVLink_param_request_list_message(*target)
    if kind == "heartbeat":
        return mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    return mavlink2.MAVLink_set_mode_message(target[0], draw(st.sampled_from([0, 1, 129])),
                                             draw(st.sampled_from([0, 0x04040000, 0x03040000,
                                                                   0x06040000, 3 << 16])))


messages = st.one_of(command_long(), command_int(), mission_item_int(), other_message())

positions = st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-30, 0.0))


@st.composite
def observation(draw):
    choice = draw(st.sampled_from(["landed", "air", "none", "nan"]))
    if choice == "none":
        state = None
    elif choice == "nan":
        state = VehicleState(0.0, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0),
                             (0.0, 0.0, 0.0))
    else:
        position = (0.0, 0.0, 0.0) if choice == "landed" else draw(positions)
        state = VehicleState(0.0, position, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    progress = draw(st.one_of(st.none(), st.tuples(st.integers(-1, 1), st.integers(-1, 8),
                                                   st.booleans())))
    return ("observe", state, progress)


direct = st.sampled_from(["arm", "start_mission", "hold", "land", "return_to_launch",
                          "takeoff", "disarm", "load_mission"])

actions = st.lists(st.one_of(
    st.tuples(st.just("msg"), messages),
    st.tuples(st.just("tick"), st.floats(0.0, 3.0)),
    observation(),
    st.tuples(st.just("direct"), direct),
), max_size=40)


def _addressed(msg) -> bool:
    return msg.target_system in (0, 1) and msg.target_component in (0, 1)


_MISSION = Mission((MissionItem(16, 1, 0.0, 0.0, -5.0), MissionItem(178, 2, 0.0, 0.0, 0.0, 1.0, 2.0),
                    MissionItem(21, 1, 5.0, 0.0, 0.0)))


def _check_plan(vehicle: Vehicle, last_epoch: int) -> int:
    plan = vehicle.plan
    assert plan.epoch >= last_epoch
    assert plan.armed == vehicle.armed
    if not vehicle.armed:
        assert plan.kind == PlanKind.IDLE
    for waypoint in plan.waypoints:
        assert all(math.isfinite(c) for c in waypoint.position_ned_m)
    return plan.epoch


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(["planar-hex", "omni-hex"]), script=actions)
def test_random_sequences_never_raise_and_every_command_is_acked(kind, script):
    vehicle = Vehicle(kind)
    wire = Wire()
    now = 0.0
    epoch = vehicle.plan.epoch
    encoder = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    for action in script:
        now += 0.01
        if action[0] == "msg":
            msg = wire.to_vehicle(action[1])
            assert msg is not None
            replies = vehicle.handle(msg, now)
            if msg.get_type() in ("COMMAND_LONG", "COMMAND_INT") and _addressed(msg):
                acks = [r for r in replies if r.get_type() == "COMMAND_ACK"]
                assert len(acks) == 1 and acks[0].command == msg.command
        elif action[0] == "tick":
            now += action[1]
            replies = vehicle.tick(now)
        elif action[0] == "observe":
            _, state, progress = action
            if progress is not None:
                progress = FlightProgress(vehicle.plan.epoch + progress[0], progress[1], progress[2])
            replies = vehicle.observe(state, [1.0] * 6, progress, now)
        else:
            name = action[1]
            if name == "load_mission":
                try:
                    vehicle.load_mission(_MISSION)
                except MissionError:
                    pass
                replies = []
            else:
                getattr(vehicle, name)(now)
                replies = vehicle.tick(now)
        for reply in replies:
            reply.pack(encoder)  # every reply encodes
        epoch = _check_plan(vehicle, epoch)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.booleans()), max_size=30))
def test_mission_progress_reports_each_item_once_and_in_order(steps):
    vehicle = Vehicle("planar-hex")
    wire = Wire()
    ground = VehicleState(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0),
                          (0.0, 0.0, 0.0))
    vehicle.observe(ground, [0.0] * 6, None, 0.0)
    vehicle.load_mission(Mission((
        MissionItem(178, 2, 0, 0, 0, 1.0, 2.0), MissionItem(16, 1, 0.0, 0.0, -5.0),
        MissionItem(178, 2, 0, 0, 0, 1.0, 3.0), MissionItem(20, 2),
        MissionItem(178, 2, 0, 0, 0, 1.0, 1.0)), vehicle.home))
    assert vehicle.arm(0.0) is None and vehicle.start_mission(0.0) is None
    reached = [m.seq for m in wire.to_gcs(vehicle.tick(0.0)) if m.get_type() == "MISSION_ITEM_REACHED"]
    now = 0.0
    for count, done in steps:
        now += 0.1
        plan = vehicle.plan
        out = vehicle.observe(ground, [0.0] * 6, FlightProgress(plan.epoch, count, done), now)
        reached += [m.seq for m in out if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == list(range(len(reached)))  # each once, in order
    if vehicle.mission_state == mavlink2.MISSION_STATE_COMPLETE:
        assert reached == [0, 1, 2, 3, 4]
