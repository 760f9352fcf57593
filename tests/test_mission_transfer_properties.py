"""Properties of the mission transfer under random traffic (hypothesis).

1. Any sequence of mission messages (valid or not, from several peers, to several targets,
   with time moving on) raises nothing, every reply encodes and goes to the right peer, and
   the committed mission is at every step either the one before or a complete new one that
   the uploader sent item by item after its MISSION_COUNT (an oracle tracks what was sent).
2. Valid missions in the int form download exactly as they were uploaded.
3. A lossy ground station that drops, repeats and skips items ends every upload in bounded
   time: committed exactly as sent, or refused with the old mission kept.
"""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from hexlink.mission.item_messages import item_from_message
from hexlink.mission.transfer import (
    AreaCommitted,
    CurrentRequested,
    MissionCleared,
    MissionCommitted,
    MissionTransfer,
    UploadFailed,
)

PEERS = [(255, 190), (245, 190), (255, 230)]
TARGETS = [(1, 1), (1, 1), (1, 1), (0, 0), (2, 1), (1, 5)]
CAPACITY = 4

_LINKS = {peer: mavlink2.MAVLink(None, srcSystem=peer[0], srcComponent=peer[1]) for peer in PEERS}
_PARSER = mavlink2.MAVLink(None)
_VEHICLE_LINK = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def wire(peer, msg):
    """``msg`` as the vehicle receives it from ``peer``: packed, then parsed."""
    return _PARSER.parse_char(msg.pack(_LINKS[peer]))


def encodes(reply) -> None:
    """The reply survives pymavlink's encoder and decoder (int ranges, field types)."""
    assert _PARSER.parse_char(reply.pack(_VEHICLE_LINK)) is not None


def key(item):
    """A comparable form of an item: NaN equals NaN."""
    return tuple("nan" if isinstance(v, float) and math.isnan(v) else v
                 for v in vars(item).values())


# -- strategies ------------------------------------------------------------------------------

f32 = st.floats(width=32, allow_nan=True, allow_infinity=True)
maybe_nan = st.one_of(st.just(math.nan), st.floats(-1e3, 1e3, width=32))
frames = st.sampled_from([6, 6, 6, 3, 0, 5, 10, 11, 1, 4, 2, 8, 99])
commands = st.sampled_from([16, 16, 16, 22, 21, 20, 19, 178, 31000, 999])
mission_types = st.sampled_from([0, 0, 0, 0, 1, 2, 255])
seqs = st.integers(0, 6)
lat_e7 = st.one_of(st.integers(-900000000, 900000000), st.integers(-2**31, 2**31 - 1))
lon_e7 = st.one_of(st.integers(-1800000000, 1800000000), st.integers(-2**31, 2**31 - 1))


def _item_int(t, seq, frame, command, x, y, z, params, mission_type):
    return mavlink2.MAVLink_mission_item_int_message(*t, seq, frame, command, 0, 1, *params,
                                                     x, y, z, mission_type)


def _item_float(t, seq, frame, command, x, y, z, params, mission_type):
    return mavlink2.MAVLink_mission_item_message(*t, seq, frame, command, 0, 1, *params,
                                                 x, y, z, mission_type)


params4 = st.tuples(maybe_nan, maybe_nan, maybe_nan, maybe_nan)
# Params every item takes (validate.py's sane ranges: radius up to 50 m, angles within
# +-180 degrees, holds up to an hour).
sane = st.one_of(st.just(math.nan), st.floats(-50, 50, width=32))
valid_params4 = st.tuples(sane, sane, sane, sane)
z_values = st.one_of(st.floats(-100, 500, width=32), f32)
targets = st.sampled_from(TARGETS)

item_int_msgs = st.builds(_item_int, targets, seqs, frames, commands, lat_e7, lon_e7, z_values,
                          params4, mission_types)
item_float_msgs = st.builds(_item_float, targets, seqs, frames, commands,
                            st.one_of(st.floats(-90, 90, width=32), f32),
                            st.one_of(st.floats(-180, 180, width=32), f32), z_values, params4,
                            mission_types)
count_msgs = st.builds(lambda t, n, mt: mavlink2.MAVLink_mission_count_message(*t, n, mt),
                       targets, st.integers(0, CAPACITY + 1), mission_types)
other_msgs = st.one_of(
    st.builds(lambda t, mt: mavlink2.MAVLink_mission_request_list_message(*t, mt),
              targets, mission_types),
    st.builds(lambda t, s, mt: mavlink2.MAVLink_mission_request_int_message(*t, s, mt),
              targets, seqs, mission_types),
    st.builds(lambda t, s, mt: mavlink2.MAVLink_mission_request_message(*t, s, mt),
              targets, seqs, mission_types),
    st.builds(lambda t, r, mt: mavlink2.MAVLink_mission_ack_message(*t, r, mt),
              targets, st.sampled_from([0, 0, 1, 15]), mission_types),
    st.builds(lambda t, mt: mavlink2.MAVLink_mission_clear_all_message(*t, mt),
              targets, mission_types),
    st.builds(lambda t, s: mavlink2.MAVLink_mission_set_current_message(*t, s), targets, seqs),
)
messages = st.one_of(count_msgs, item_int_msgs, item_float_msgs, other_msgs)

valid_items = st.one_of(
    st.tuples(st.sampled_from([0, 3, 5, 6, 10, 11]), st.sampled_from([16, 19, 21, 22, 31000]),
              st.integers(-900000000, 900000000), st.integers(-1800000000, 1800000000),
              st.floats(-100, 1000, width=32), valid_params4),
    st.tuples(st.sampled_from([1, 4]), st.sampled_from([16, 19, 21, 22, 31000]),
              st.integers(-2**31, 2**31 - 1), st.integers(-2**31, 2**31 - 1),
              st.floats(-1000, 100, width=32), valid_params4),
)
# An answer to the vehicle's last MISSION_REQUEST_INT, so that uploads do complete: the
# fields of an item without its seq, mostly valid, in the int or the float form.
any_items = st.tuples(frames, commands, lat_e7, lon_e7, z_values, params4)
answers = st.tuples(st.sampled_from([valid_items] * 3 + [any_items]).flatmap(lambda s: s),
                    st.booleans())
# A well-formed start of a mission upload, so that there are uploads to complete.
starts = st.builds(lambda n: mavlink2.MAVLink_mission_count_message(1, 1, n, 0),
                   st.integers(1, CAPACITY))
# Weighted by repetition (st.one_of would flatten the nested choices and weigh them evenly):
# random noise, starts of uploads, answers to requests, and ticks (None).
step_kinds = st.sampled_from([messages] * 3 + [starts] + [answers] * 4 + [st.none()] * 2)
steps = st.tuples(
    st.sampled_from(PEERS),
    step_kinds.flatmap(lambda kind: kind),
    st.floats(0.0, 0.8),  # time passing before the step
)


def answer(request, fields, as_int):
    """The item the vehicle asked for in ``request``, addressed to it."""
    frame, command, x, y, z, params = fields
    if as_int:
        return _item_int((1, 1), request.seq, frame, command, x, y, z, params, 0)
    scale = 1e7 if frame in (0, 3, 5, 6, 10, 11) else 1e4 if frame in (1, 4) else 1.0
    return _item_float((1, 1), request.seq, frame, command, x / scale, y / scale, z, params, 0)


# -- 1. random traffic against an oracle ---------------------------------------------------

class Oracle:
    """What the committed mission may become: the items the current uploader sent.

    The upload under way is the last MISSION_COUNT (mission type 0) addressed to us, from
    anyone; it ends at a clear (of any list: one upload at a time), a COUNT for the fence
    or rally list, a cancelling ACK from its peer, or any failure the vehicle reports. For each seq it records every item version its peer sent since the COUNT.
    """

    def __init__(self) -> None:
        self.peer = None
        self.count = 0
        self.sent: dict[int, set] = {}

    def start(self, peer, count) -> None:
        self.peer, self.count, self.sent = peer, count, {}

    def end(self) -> None:
        self.peer = None

    def observe(self, peer, msg) -> None:
        """Note a message addressed to us, before the vehicle handles it."""
        kind = msg.get_type()
        mission_type = getattr(msg, "mission_type", 0)
        clears = kind == "MISSION_CLEAR_ALL" and mission_type in (0, 1, 2, 255)
        cancels = kind == "MISSION_ACK" and peer == self.peer and mission_type == 0 and msg.type
        other_upload = kind == "MISSION_COUNT" and mission_type in (1, 2)
        if kind == "MISSION_COUNT" and mission_type == 0:
            self.start(peer, msg.count)
        elif clears or cancels or other_upload:
            self.end()
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and peer == self.peer \
                and mission_type == 0:
            self.sent.setdefault(msg.seq, set()).add(key(item_from_message(msg)))

    def check_commit(self, peer, msg, mission) -> None:
        """The vehicle committed ``mission`` on ``msg`` from ``peer``: was it ours to take?"""
        assert msg is not None and msg.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM")
        assert peer == self.peer, "committed an upload that is not the one under way"
        assert len(mission) == self.count <= CAPACITY and msg.seq == self.count - 1
        assert key(mission[-1]) == key(item_from_message(msg))
        for seq, item in enumerate(mission):
            assert key(item) in self.sent.get(seq, set()), f"item {seq} was never sent"


def addressed_to_vehicle(msg) -> bool:
    return (getattr(msg, "target_system", 0) in (0, 1)
            and getattr(msg, "target_component", 0) in (0, 1))


def check_replies(replies, peer, msg, uploaders) -> None:
    for reply in replies:
        encodes(reply)
        if not hasattr(reply, "target_system"):
            continue
        to = (reply.target_system, reply.target_component)
        if msg is None:
            assert to in uploaders  # ticks talk only to peers that started uploads
        else:
            # Mostly the sender; a cut-off uploader may hear OPERATION_CANCELLED too.
            assert to == peer or (to in uploaders and reply.get_type() == "MISSION_ACK")


@FAST
@given(st.lists(steps, min_size=10, max_size=80))
def test_random_traffic_commits_only_complete_uploads(script):
    vehicle = MissionTransfer(capacity=CAPACITY, retry_s=1.0, max_retries=2)
    oracle = Oracle()
    uploaders = set()
    now = 0.0
    last_request = None
    for peer, msg, dt in script:
        now += dt
        before = vehicle.mission
        if isinstance(msg, tuple):  # answer the last request, from the peer it went to
            if last_request is None:
                continue
            peer = (last_request.target_system, last_request.target_component)
            msg = answer(last_request, *msg)
        if msg is None:
            replies = vehicle.tick(now)
        else:
            msg = wire(peer, msg)
            if addressed_to_vehicle(msg):
                oracle.observe(peer, msg)
                if msg.get_type() == "MISSION_COUNT":
                    uploaders.add(peer)
            replies = vehicle.handle(msg, now)
            if not addressed_to_vehicle(msg):
                assert replies == [] and vehicle.events == []
        check_replies(replies, peer, msg, uploaders)
        requests = [r for r in replies if r.get_type() == "MISSION_REQUEST_INT"]
        last_request = requests[-1] if requests else last_request

        events = vehicle.pop_events()
        kinds = [type(e) for e in events]
        assert set(kinds) <= {MissionCommitted, MissionCleared, CurrentRequested, UploadFailed,
                              AreaCommitted}
        if UploadFailed in kinds and msg is not None \
                and msg.get_type() not in ("MISSION_COUNT", "MISSION_CLEAR_ALL"):
            oracle.end()  # on a COUNT or a clear the failure is the upload they cut off
        if MissionCommitted in kinds:
            assert kinds.count(MissionCommitted) == 1
            assert MissionCommitted(len(vehicle.mission)) in events
            oracle.check_commit(peer, msg, vehicle.mission)
            oracle.end()
        elif MissionCleared in kinds:
            assert vehicle.mission == ()
            assert msg.get_type() in ("MISSION_COUNT", "MISSION_CLEAR_ALL")
            oracle.end()
        elif AreaCommitted in kinds:
            assert vehicle.mission is before
            oracle.end()
        else:
            assert vehicle.mission is before
        assert 0 <= vehicle.current_seq < max(1, len(vehicle.mission))
        if vehicle.upload_mission_type == 0:
            assert oracle.peer is not None

    # Never stuck: with nothing more arriving, any upload ends within its retry budget
    # (max_retries repeats, then the cancel), a tick a little over retry_s apart.
    for k in range(1, 4):
        for reply in vehicle.tick(now + 1.1 * k):
            encodes(reply)
    assert not vehicle.upload_in_progress


# -- 2. exact round trip of valid missions -------------------------------------------------

GLOBAL_INT_FRAME = {0: 5, 5: 5, 3: 6, 6: 6, 10: 11, 11: 11}



@FAST
@given(st.lists(valid_items, min_size=1, max_size=CAPACITY))
def test_valid_int_missions_download_exactly(rows):
    vehicle = MissionTransfer(capacity=CAPACITY)
    peer = PEERS[0]
    sent = [wire(peer, _item_int((1, 1), seq, *row, 0)) for seq, row in enumerate(rows)]
    vehicle.handle(wire(peer, mavlink2.MAVLink_mission_count_message(1, 1, len(sent))), 0.0)
    for msg in sent:
        replies = vehicle.handle(msg, 0.0)
    assert [r.type for r in replies] == [mavlink2.MAV_MISSION_ACCEPTED]

    for msg in sent:
        (back,) = vehicle.handle(wire(peer, mavlink2.MAVLink_mission_request_int_message(
            1, 1, msg.seq)), 0.0)
        encodes(back)
        assert back.frame == GLOBAL_INT_FRAME.get(msg.frame, msg.frame)
        assert (back.x, back.y, back.z, back.command) == (msg.x, msg.y, msg.z, msg.command)
        assert key(item_from_message(back))[2:] == key(item_from_message(msg))[2:]


# -- 3. lossy ground station: bounded, and all or nothing ---------------------------------

@FAST
@given(st.lists(valid_items, min_size=1, max_size=CAPACITY), st.data())
def test_lossy_upload_ends_all_or_nothing(rows, data):
    vehicle = MissionTransfer(capacity=CAPACITY, retry_s=1.0, max_retries=3)
    peer = PEERS[1]
    old = vehicle.mission
    items = [_item_int((1, 1), seq, *row, 0) for seq, row in enumerate(rows)]
    now = 0.0
    inbox = vehicle.handle(wire(peer, mavlink2.MAVLink_mission_count_message(1, 1, len(items))),
                           now)
    result = None
    for _ in range(200):
        requests = [m for m in inbox if m.get_type() == "MISSION_REQUEST_INT"]
        acks = [m for m in inbox if m.get_type() == "MISSION_ACK"]
        if acks:
            result = acks[-1].type
            break
        inbox = []
        for request in requests:
            action = data.draw(st.sampled_from(["answer", "answer", "drop", "twice", "skip"]))
            if action == "drop":
                continue
            seq = min(request.seq + 1, len(items) - 1) if action == "skip" else request.seq
            for _ in range(2 if action == "twice" else 1):
                inbox += vehicle.handle(wire(peer, items[seq]), now)
        now += data.draw(st.sampled_from([0.25, 0.5, 1.0]))
        inbox += vehicle.tick(now)
    assert result is not None, "the upload never ended"
    assert not vehicle.upload_in_progress
    if result == mavlink2.MAV_MISSION_ACCEPTED:
        assert [key(i) for i in vehicle.mission] == [key(item_from_message(wire(peer, m)))
                                                     for m in items]
    else:
        assert result == mavlink2.MAV_MISSION_OPERATION_CANCELLED and vehicle.mission is old
