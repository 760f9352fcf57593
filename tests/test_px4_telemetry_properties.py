"""Property tests of the PX4 telemetry handlers (issue 15): PING, MAV_CMD_REQUEST_PROTOCOL_VERSION,
REQUEST_MESSAGE / SET_MESSAGE_INTERVAL of the new messages (PROTOCOL_VERSION, AVAILABLE_MODES,
CURRENT_MODE, VFR_HUD, ALTITUDE, SERVO_OUTPUT_RAW, ACTUATOR_OUTPUT_STATUS),
DO_SET_STANDARD_MODE, and the motor telemetry built from any thrusts and states.

Random fields everywhere (NaN, infinities, huge numbers, any ids), through the wire codec.
Properties: nothing raises; every reply encodes; every command addressed to the vehicle gets
exactly one COMMAND_ACK in the same call; afterwards the vehicle is not wedged: it still
answers a PING, serves PROTOCOL_VERSION and all nine AVAILABLE_MODES, and streams VFR_HUD.
"""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2
from udp_vehicle_server import LANDED, Wire

from hexlink.state import VehicleState
from hexlink.vehicle import Vehicle

NEW_IDS = [300, 435, 436, 74, 141, 36, 375, 0, 65535]
COMMANDS = [519, 512, 511, 510, 262]
TARGETS = [(1, 1), (0, 0), (1, 0), (2, 1), (1, 2)]

floats = st.one_of(
    st.sampled_from([0.0, -0.0, 1.0, -1.0, 2.0, 3.0, 5.0, 6.0, 7.0, 8.0, 1e6, -1e6, 3e38,
                     math.nan, math.inf, -math.inf]),
    st.sampled_from([float(i) for i in NEW_IDS]),
    st.floats(allow_nan=True, allow_infinity=True, width=32),
)
anything = st.floats(allow_nan=True, allow_infinity=True)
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
        *[draw(floats) for _ in range(4)], draw(st.integers(-(2**31), 2**31 - 1)),
        draw(st.integers(-(2**31), 2**31 - 1)), draw(floats))


@st.composite
def ping(draw):
    return mavlink2.MAVLink_ping_message(
        draw(st.integers(0, 2**64 - 1)), draw(st.integers(0, 2**32 - 1)),
        draw(st.sampled_from([0, 0, 1, 255])), draw(st.sampled_from([0, 0, 1, 190])))


finite = st.floats(-1e7, 1e7)
states = st.one_of(st.none(), st.builds(
    lambda p, v, q, w: VehicleState(0.0, p, v, q, w),
    st.tuples(finite, finite, finite), st.tuples(finite, finite, finite),
    st.tuples(finite, finite, finite, finite), st.tuples(finite, finite, finite)))
thrusts = st.lists(anything, min_size=0, max_size=8)

actions = st.lists(st.one_of(
    st.tuples(st.just("msg"), st.one_of(command_long(), command_int(), ping())),
    st.tuples(st.just("observe"), st.tuples(states, thrusts)),
    st.tuples(st.just("tick"), st.floats(0.0, 5.0)),
), max_size=30)


def _addressed(msg) -> bool:
    return msg.target_system in (0, 1) and msg.target_component in (0, 1)


def _still_answers(vehicle: Vehicle, wire: Wire, now: float) -> None:
    vehicle.observe(LANDED, [1.0] * 6, None, now)
    out = wire.send(vehicle, mavlink2.MAVLink_ping_message(7, 8, 0, 0), now + 0.01)
    assert [(m.seq, m.target_system) for m in out if m.get_type() == "PING"] == [(8, 255)]
    out = wire.send(vehicle, mavlink2.MAVLink_command_long_message(1, 1, 519, 0, 1, 0, 0, 0, 0, 0, 0), now + 0.02)
    assert [m.result for m in out if m.get_type() == "COMMAND_ACK"] == [mavlink2.MAV_RESULT_ACCEPTED]
    assert [m.get_type() for m in out].count("UNKNOWN_300") == 1  # PROTOCOL_VERSION
    out = wire.send(vehicle, mavlink2.MAVLink_command_long_message(1, 1, 512, 0, 435, 0, 0, 0, 0, 0, 0), now + 0.03)
    assert [m.get_type() for m in out].count("UNKNOWN_435") == 9  # AVAILABLE_MODES
    # Every stream back at its default rate, VFR_HUD among them, whatever the rates were.
    for msg_id in (74, 141, 36, 375):
        wire.send(vehicle, mavlink2.MAVLink_command_long_message(1, 1, 511, 0, msg_id, 0, 0, 0, 0, 0, 0), now + 0.04)
    out = []
    for k in range(1, 60):
        out += wire.to_gcs(vehicle.tick(now + 0.04 + 0.02 * k))
    assert any(m.get_type() == "VFR_HUD" for m in out)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(["planar-hex", "omni-hex"]), script=actions)
def test_new_handlers_never_raise_or_wedge(kind, script):
    vehicle = Vehicle(kind)
    wire = Wire()
    encoder = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    now = 0.0
    for action in script:
        now += 0.01
        if action[0] == "msg":
            msg = wire.to_vehicle(action[1])
            assert msg is not None
            replies = vehicle.handle(msg, now)
            if msg.get_type() in ("COMMAND_LONG", "COMMAND_INT") and _addressed(msg):
                acks = [r for r in replies if r.get_type() == "COMMAND_ACK"]
                assert len(acks) == 1 and acks[0].command == msg.command
        elif action[0] == "observe":
            state, values = action[1]
            replies = vehicle.observe(state, values, None, now)
        else:
            now += action[1]
            replies = vehicle.tick(now)
        for reply in replies:
            reply.pack(encoder)  # every reply encodes
    _still_answers(vehicle, wire, now + 1.0)
