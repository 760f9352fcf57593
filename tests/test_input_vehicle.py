"""Hostile input to the vehicle: random messages of every type it handles, every field
random (NaN, infinities, huge and negative numbers, any bytes), through the wire.

For each message type of :data:`hexlink.vehicle.HANDLED_MESSAGES` the fields are drawn
from pymavlink's own description of the message (type, array length), mixed with values
that reach deep into the handlers (known commands, parameter names, small sequence
numbers, our ids). Each message is packed and parsed as a socket would hand it over
(:class:`udp_vehicle_server.Wire`), so the vehicle sees float32 fields and real headers,
and every reply must encode. Only the vehicle's public API is used (``Vehicle``,
``handle``, ``observe``, ``tick``, ``armed``): the vehicle is being rewritten.

Properties: no message raises; afterwards the vehicle is not wedged: a ground station can
still set a mode, disarm, upload a mission, arm and start it.
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2
from udp_vehicle_server import LANDED, Wire

from hexlink.params import PARAM_SPECS
from hexlink.vehicle import HANDLED_MESSAGES, Vehicle

_INT_RANGES = {
    "uint8_t": (0, 2**8 - 1), "int8_t": (-(2**7), 2**7 - 1),
    "uint16_t": (0, 2**16 - 1), "int16_t": (-(2**15), 2**15 - 1),
    "uint32_t": (0, 2**32 - 1), "int32_t": (-(2**31), 2**31 - 1),
    "uint64_t": (0, 2**64 - 1), "int64_t": (-(2**63), 2**63 - 1),
}
_COMMANDS = [16, 19, 20, 21, 22, 176, 178, 179, 241, 242, 246, 300, 400, 410, 510, 511, 512,
             519, 520, 2500, 31000, 0, 65535]
_PARAM_NAMES = [spec.name.encode() for spec in PARAM_SPECS] + [b"NOPE", b"A" * 16, b""]

# Values that reach the handlers' logic, per field name; everything else is full range.
_INTERESTING: dict[str, list] = {
    "target_system": [0, 1, 1, 1, 2],
    "target_component": [0, 1, 1, 1, 2],
    "command": _COMMANDS,
    "confirmation": [0, 1, 3],
    "frame": [0, 1, 2, 3, 4, 5, 6, 10, 11, 7],
    "seq": [0, 1, 2, 3],
    "count": [0, 1, 2, 3, 1000, 1001],
    "mission_type": [0, 0, 0, 1, 2, 255],
    "start_index": [-1, 0, 1, 2],
    "end_index": [-1, 0, 1, 2],
    "param_id": _PARAM_NAMES,
    "param_index": [-1, 0, 1, 1000],
    "param_type": [9, 6, 1, 0, 255],
    "custom_mode": [4 << 16 | s << 24 for s in range(2, 8)] + [0],
    "base_mode": [1, 4, 129, 0],
    "type": [0, 1, 2, 6, 15, 30],
    "current": [0, 1, 2],
    "autocontinue": [0, 1, 2],
}
_FLOATS = st.one_of(
    st.sampled_from([0.0, -0.0, 1.0, -1.0, 2.0, 3.0, 4.0, 5.0, 21196.0, 1e6, -1e6, 3e38, -3e38,
                     float("nan"), float("inf"), float("-inf"), 1e-45]),
    st.floats(allow_nan=True, allow_infinity=True, width=32),
)

HANDLED_CLASSES = {name: mavlink2.mavlink_map[getattr(mavlink2, f"MAVLINK_MSG_ID_{name}")]
                   for name in sorted(HANDLED_MESSAGES)}


def _field(name: str, kind: str, length: int) -> st.SearchStrategy:
    if kind == "char":
        return st.one_of(st.sampled_from(_INTERESTING.get(name, [b""])),
                         st.binary(max_size=max(length, 1)))
    if kind in ("float", "double"):
        scalar = _FLOATS
    else:
        low, high = _INT_RANGES[kind]
        scalar = st.integers(low, high)
        if name in _INTERESTING:
            scalar = st.one_of(st.sampled_from(_INTERESTING[name]), scalar)
    if length:
        return st.lists(scalar, min_size=length, max_size=length)
    return scalar


def message_of(name: str) -> st.SearchStrategy:
    cls = HANDLED_CLASSES[name]
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    fields = [_field(f, t, lengths.get(f, 0)) for f, t in zip(cls.fieldnames, cls.fieldtypes)]
    return st.builds(cls, *fields)


any_message = st.sampled_from(sorted(HANDLED_CLASSES)).flatmap(message_of)
senders = st.sampled_from([(255, 190), (255, 0), (250, 1), (1, 1), (1, 2), (0, 0)])
GCS = (255, 190)


@st.composite
def completed_upload(draw):
    """A whole upload of random items from one station, then arm and start: the random
    items reach validation, the flight plan and the mission progress, not only the parser."""
    count = draw(st.integers(1, 4))
    script = [(GCS, mavlink2.MAVLink_mission_count_message(1, 1, count, 0), 0.01)]
    item_cls = draw(st.sampled_from(["MISSION_ITEM_INT", "MISSION_ITEM"]))
    for seq in range(count):
        item = draw(message_of(item_cls))
        item.target_system, item.target_component, item.seq, item.mission_type = 1, 1, seq, 0
        script.append((GCS, item, 0.01))
    for command in (400, 300):  # arm, MISSION_START
        script.append((GCS, mavlink2.MAVLink_command_long_message(
            1, 1, command, 0, 1.0 if command == 400 else 0.0, 0, 0, 0, 0, 0, 0), 0.01))
    return script


steps = st.one_of(st.tuples(senders, any_message, st.floats(0.0, 3.0)).map(lambda step: [step]),
                  completed_upload())
scripts = st.lists(steps, max_size=12).map(lambda parts: [step for part in parts for step in part])


def _wires():
    """One wire (GCS packer, vehicle parser, reply packer) per sender, made on first use."""
    made: dict[tuple[int, int], Wire] = {}

    def wire(sender):
        if sender not in made:
            made[sender] = Wire(gcs=sender)
        return made[sender]

    return wire


def _ack(replies, command):
    acks = [m for m in replies if m.get_type() == "COMMAND_ACK" and m.command == command]
    assert len(acks) == 1, [m.get_type() for m in replies]
    return acks[0]


def _still_works(vehicle: Vehicle, now_s: float) -> None:
    """A ground station that arrives afterwards can fly: mode, disarm, upload, arm, start."""
    gcs = Wire(gcs=(245, 190))
    vehicle.observe(LANDED, [0.0] * 6, None, now_s)
    vehicle.tick(now_s)

    def command(cmd, *params, t):
        msg = mavlink2.MAVLink_command_long_message(1, 1, cmd, 0, *(list(params) + [0.0] * 7)[:7])
        return _ack(gcs.send(vehicle, msg, t), cmd).result

    t = now_s + 0.1
    assert command(176, 1.0, 4.0, 3.0, t=t) == mavlink2.MAV_RESULT_ACCEPTED  # AUTO.LOITER
    assert command(400, 0.0, 21196.0, t=t + 0.1) == mavlink2.MAV_RESULT_ACCEPTED  # disarm
    items = [(16, 1, (0.0, 0.0, 0.0, float("nan")), 0.0, 0.0, -5.0),
             (16, 1, (0.0, 0.0, 0.0, float("nan")), 3.0, 0.0, -5.0),
             (21, 1, (0.0, 0.0, 0.0, float("nan")), 3.0, 0.0, 0.0)]
    replies = gcs.send(vehicle, mavlink2.MAVLink_mission_count_message(1, 1, len(items), 0), t + 0.2)
    for step in range(10):
        # Ours only: the upload this one cuts off is told so (OPERATION_CANCELLED).
        acks = [m for m in replies if m.get_type() == "MISSION_ACK" and m.target_system == 245]
        if acks:
            assert acks[0].type == mavlink2.MAV_MISSION_ACCEPTED, acks[0]
            break
        requests = [m for m in replies if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST")
                    and m.target_system == 245]
        assert requests, [m.get_type() for m in replies]
        seq = requests[0].seq
        cmd, frame, p, x, y, z = items[seq]
        item = mavlink2.MAVLink_mission_item_int_message(
            1, 1, seq, frame, cmd, 0, 1, *p, round(x * 1e4), round(y * 1e4), z, 0)
        replies = gcs.send(vehicle, item, t + 0.3 + 0.01 * step)
    else:
        raise AssertionError("the upload did not end")
    assert command(400, 1.0, t=t + 0.5) == mavlink2.MAV_RESULT_ACCEPTED
    assert vehicle.armed
    assert command(300, 0.0, t=t + 0.6) == mavlink2.MAV_RESULT_ACCEPTED  # MISSION_START


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(["planar-hex", "omni-hex"]),
       script=scripts)
def test_random_messages_never_raise_and_never_wedge_the_vehicle(kind, script):
    vehicle = Vehicle(kind)
    vehicle.observe(LANDED, [0.0] * 6, None, 0.0)
    wire = _wires()
    now = 0.0
    for sender, msg, dt in script:
        now += dt
        wire(sender).send(vehicle, msg, now)  # raises if a reply does not encode
        vehicle.observe(LANDED, [0.0] * 6, None, now)
        wire(sender).to_gcs(vehicle.tick(now))
    # Abandoned transfers time out, then a new station flies.
    now += 120.0
    vehicle.tick(now)
    _still_works(vehicle, now)


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(HANDLED_CLASSES)), data=st.data())
def test_each_message_type_alone_never_raises(name, data):
    # Every type gets examples of its own (the mixed script may draw few of one kind).
    vehicle = Vehicle("planar-hex")
    vehicle.observe(LANDED, [0.0] * 6, None, 0.0)
    wire = Wire()
    for k in range(5):
        wire.send(vehicle, data.draw(message_of(name)), 0.1 * k)
    _still_works(vehicle, 60.0)
