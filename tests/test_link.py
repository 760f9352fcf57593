"""hexlink.link: framing each datagram alone, the precompiled layouts, peers, signing and
the port-in-use sentence, on real sockets on 127.0.0.1."""

from __future__ import annotations

import math
import random
import socket

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from hexlink.errors import HexlinkError
from hexlink.link import MessageLayout, UdpEndpoint, parse_address


def _mav(system: int = 1, component: int = 1) -> mavlink.MAVLink:
    return mavlink.MAVLink(None, srcSystem=system, srcComponent=component)


def _heartbeat(mav: mavlink.MAVLink) -> bytes:
    return mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(mav)


def _statustext(mav: mavlink.MAVLink, text: bytes = b"hello") -> bytes:
    return mav.statustext_encode(mavlink.MAV_SEVERITY_INFO, text).pack(mav)


def _bad_crc(packet: bytes) -> bytes:
    return packet[:-1] + bytes(((packet[-1] + 1) & 0xFF,))


def test_each_datagram_is_parsed_alone():
    rx = UdpEndpoint()
    mav = _mav(255, 190)
    good = _statustext(mav)
    address = ("127.0.0.1", 9)
    # Garbage, a bad CRC, a truncated frame: none of them costs the next datagram anything.
    assert rx.parse(b"\x00\x01garbage\xfd\x05", address) == []
    assert rx.parse(_bad_crc(good), address) == []
    assert rx.parse(good[:-3], address) == []
    packets = rx.parse(good, address)
    assert [p.msg.get_type() for p in packets] == ["STATUSTEXT"]
    assert packets[0].raw == good
    assert rx.counters.bad_packets >= 3
    # Garbage before, between and after two packets in one datagram.
    packets = rx.parse(b"xx" + good + b"\xfe\x01" + _heartbeat(mav) + b"zz", address)
    assert [p.msg.get_type() for p in packets] == ["STATUSTEXT", "HEARTBEAT"]
    rx.close()


def test_random_garbage_never_hides_the_packet_behind_it():
    rng = random.Random(4)
    good = _statustext(_mav())
    rx = UdpEndpoint()
    for _ in range(300):
        blob = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 80)))
        packets = rx.parse(blob + good, ("127.0.0.1", 9))
        assert packets and packets[-1].raw == good
    for _ in range(300):
        blob = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 300)))
        rx.parse(blob, ("127.0.0.1", 9))
    assert rx.parse(good, ("127.0.0.1", 9))[0].msg.text == "hello"
    rx.close()


def test_undecoded_ids_are_crc_checked_but_not_decoded():
    rx = UdpEndpoint(decode_ids=())
    good = _statustext(_mav())
    [packet] = rx.parse(good, ("127.0.0.1", 9))
    assert packet.msg is None and packet.msgid == mavlink.MAVLINK_MSG_ID_STATUSTEXT and packet.raw == good
    assert rx.parse(_bad_crc(good), ("127.0.0.1", 9)) == []
    rx.close()


def _odometry_values(rng: random.Random) -> tuple:
    cov = [math.nan] + [0.0] * 20
    floats = [rng.uniform(-300, 300) for _ in range(13)]
    return (rng.randrange(1 << 40), *floats, *cov, *cov, 1, 1, 0, 1, 100)


def test_layouts_pack_exactly_what_pymavlink_packs():
    rng = random.Random(1)
    mav = _mav(1, 25)
    odometry = MessageLayout(mavlink.MAVLink_odometry_message)
    controls = MessageLayout(mavlink.MAVLink_hil_actuator_controls_message)
    hil = MessageLayout(mavlink.MAVLink_hil_state_quaternion_message)
    for _ in range(50):
        v = _odometry_values(rng)
        ours = odometry.pack(mav.seq, 1, 25, *v)
        theirs = mav.odometry_encode(v[0], v[56], v[57], *v[1:4], list(v[4:8]), *v[8:14], list(v[14:35]),
                                     list(v[35:56]), v[58], v[59], v[60]).pack(mav)
        assert ours == theirs
        decoded = mav.decode(bytearray(ours))
        assert decoded.time_usec == v[0] and decoded.child_frame_id == 1
        assert odometry.unpack(ours)[0] == v[0]
        c = [rng.choice((0.0, rng.random())) for _ in range(16)]
        ours = controls.pack(mav.seq, 1, 25, v[0], 1, *c, 128)
        assert ours == mav.hil_actuator_controls_encode(v[0], c, 128, 1).pack(mav)
        assert controls.unpack(ours) == (v[0], 1, *[struct_f32(x) for x in c], 128)
    ints = (123, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3, 473977420, 85455940, 488000, -5, 7, 0, 300, 300, 0, 0, -1000)
    assert hil.pack(0, 1, 25, *ints) == mav.hil_state_quaternion_encode(
        123, [1.0, 0.0, 0.0, 0.0], *ints[5:]).pack(mav)
    # All zeros: MAVLink 2 keeps one payload byte.
    zeros = controls.pack(mav.seq, 1, 25, 0, 0, *([0.0] * 16), 0)
    assert zeros == mav.hil_actuator_controls_encode(0, [0.0] * 16, 0, 0).pack(mav) and len(zeros) == 13
    assert controls.unpack(zeros) == (0, 0, *([0.0] * 16), 0)


def struct_f32(x: float) -> float:
    import struct

    return struct.unpack("<f", struct.pack("<f", x))[0]


def test_peers_are_remembered_and_broadcast_reaches_them_and_the_push_address():
    push = UdpEndpoint()
    a, b = UdpEndpoint(src_system=255, src_component=190), UdpEndpoint(src_system=245, src_component=190)
    gcs = UdpEndpoint(push_to=(push.address,))
    a.send(a.mav.heartbeat_encode(6, 8, 0, 0, 0), gcs.address)
    b.send(b.mav.heartbeat_encode(6, 8, 0, 0, 0), gcs.address)
    seen = 0
    while seen < 2:
        got = gcs.receive(2.0)
        assert got is not None, "the heartbeats did not arrive"
        seen += len(got[0])
    assert gcs.peers == {(255, 190): a.address, (245, 190): b.address}
    gcs.broadcast(gcs.mav.statustext_encode(mavlink.MAV_SEVERITY_INFO, b"to all"))
    for endpoint in (a, b, push):
        got = endpoint.receive(2.0)
        assert got is not None and got[0][0].msg.text == "to all"
        assert got[0][0].sysid == 1 and got[0][0].compid == 1
    for endpoint in (a, b, push, gcs):
        endpoint.close()


def test_port_in_use_is_one_sentence_naming_the_port():
    holder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    holder.bind(("127.0.0.1", 0))
    port = holder.getsockname()[1]
    try:
        with pytest.raises(HexlinkError) as caught:
            UdpEndpoint(("127.0.0.1", port))
        message = str(caught.value)
        assert str(port) in message and "\n" not in message and message.count(". ") == 0
    finally:
        holder.close()


def test_signing_signs_what_is_sent_and_marks_what_is_not_signed():
    key = bytes(range(32))
    signed = UdpEndpoint(signing_key=key)
    plain = UdpEndpoint(src_system=255, src_component=190)
    checker = _mav()
    checker.signing.secret_key = key
    data = signed.pack(signed.mav.statustext_encode(mavlink.MAV_SEVERITY_INFO, b"signed"))
    assert data[2] & 0x01  # the signed flag
    assert checker.decode(bytearray(data))._signed
    plain.send(plain.mav.statustext_encode(mavlink.MAV_SEVERITY_INFO, b"plain"), signed.address)
    got = signed.receive(2.0)
    assert got is not None and got[0][0].msg.text == "plain" and not got[0][0].msg._signed
    refusing = UdpEndpoint(signing_key=key, accept_unsigned=lambda msgid: False)
    plain.send(plain.mav.statustext_encode(mavlink.MAV_SEVERITY_INFO, b"plain"), refusing.address)
    got = refusing.receive(2.0)
    assert got is not None and got[0] == [] and refusing.counters.bad_packets == 1
    for endpoint in (signed, plain, refusing):
        endpoint.close()


def test_signed_layouts_pack_exactly_what_pymavlink_signs_and_share_its_timestamps():
    key = bytes(range(32))
    mav = _mav(1, 25)
    mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.link_id = key, True, 3
    mav.signing.timestamp = 123_456_789
    ours_mav = _mav(1, 25)
    ours_mav.signing.secret_key, ours_mav.signing.sign_outgoing, ours_mav.signing.link_id = key, True, 3
    ours_mav.signing.timestamp = 123_456_789
    controls = MessageLayout(mavlink.MAVLink_hil_actuator_controls_message)
    c = [0.25] * 6 + [0.0] * 10
    for seq in range(3):
        ours = controls.pack(seq, 1, 25, 4000 * seq, 1, *c, 128, signing=ours_mav.signing)
        mav.seq = seq
        assert ours == mav.hil_actuator_controls_encode(4000 * seq, c, 128, 1).pack(mav)
    assert ours_mav.signing.timestamp == mav.signing.timestamp == 123_456_792
    checker = _mav()
    checker.signing.secret_key = key
    assert checker.decode(bytearray(ours))._signed
    # Unsigned when not asked: exactly the bytes of before.
    assert controls.pack(0, 1, 25, 0, 1, *c, 128) == _mav(1, 25).hil_actuator_controls_encode(0, c, 128, 1).pack(
        _mav(1, 25))


def test_pack_fast_signs_with_a_key_and_the_receiver_marks_each_packet():
    key = bytes(range(32))
    controls = MessageLayout(mavlink.MAVLink_hil_actuator_controls_message)
    tx = UdpEndpoint(signing_key=key)
    rx = UdpEndpoint(signing_key=key, decode_ids=())
    c = [0.5] * 16
    signed = tx.pack_fast(controls, 4000, 1, *c, 128)
    assert signed[2] & 0x01
    plain = controls.pack(0, 1, 1, 4000, 1, *c, 128)
    [good], [bad] = rx.parse(signed, tx.address), rx.parse(plain, tx.address)
    assert good.signed and good.msg is None and not bad.signed
    assert not rx.parse(signed, tx.address)[0].signed  # the same bytes again are a replay
    keyless = UdpEndpoint(decode_ids=())
    assert [p.signed for p in keyless.parse(signed, tx.address)] == [False]
    for endpoint in (tx, rx, keyless):
        endpoint.close()


def test_parse_address():
    assert parse_address("127.0.0.1:4560") == ("127.0.0.1", 4560)
    assert parse_address("4561") == ("127.0.0.1", 4561)
    with pytest.raises(HexlinkError):
        parse_address("localhost:http")
