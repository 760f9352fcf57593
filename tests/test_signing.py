"""MAVLink 2 signing (hexlink.signing) and the vehicle's refusal of unsigned changes.

Each exchange packs with one pymavlink object and parses with another, both with the
signing state a link would set up, so the signatures, timestamps and ``msg._signed`` are
real.
"""

from __future__ import annotations

import hashlib

import pytest
from pymavlink.dialects.v20 import common as mavlink2
from udp_vehicle_server import LANDED, Wire, types

from hexlink.signing import (
    SIGNING_EPOCH_UNIX_S,
    SignatureFirst,
    SigningKeyError,
    SigningMAVLink,
    is_harmless,
    is_trusted,
    key_from_passphrase,
    load_signing_key,
    new_mavlink,
    setup_signing,
    signing_timestamp,
)
from hexlink.vehicle import Vehicle

KEY = key_from_passphrase("correct horse battery staple")
OTHER = key_from_passphrase("wrong")
NOW = 1.7e9


def arm():
    return mavlink2.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)


def receiver(key=KEY, cls=SigningMAVLink):
    mav = cls(None)
    setup_signing(mav, key, unix_time_s=NOW)
    return mav


def test_key_is_sha256_of_the_passphrase_like_mavproxy():
    assert KEY == hashlib.sha256(b"correct horse battery staple").digest()
    assert len(KEY) == 32


def test_key_file_strips_the_newline(tmp_path):
    path = tmp_path / "key.txt"
    path.write_text("correct horse battery staple\n")
    assert load_signing_key(path) == KEY


def test_unusable_key_files_are_one_sentence(tmp_path):
    with pytest.raises(SigningKeyError, match="cannot read"):
        load_signing_key(tmp_path / "missing")
    empty = tmp_path / "empty"
    empty.write_text("  \n")
    with pytest.raises(SigningKeyError, match="no passphrase"):
        load_signing_key(empty)


def test_timestamp_counts_ten_microseconds_since_2015():
    assert signing_timestamp(SIGNING_EPOCH_UNIX_S + 1.0) == 100_000
    assert signing_timestamp(0.0) == 0


def test_setup_signing_checks_the_key_length():
    with pytest.raises(ValueError, match="32 bytes"):
        setup_signing(SigningMAVLink(None), b"short", unix_time_s=NOW)


def test_a_signed_message_is_trusted_by_a_receiver_with_the_same_key():
    sender = new_mavlink(255, 190, KEY, unix_time_s=NOW)
    msg = receiver().parse_char(arm().pack(sender))
    assert msg is not None and is_trusted(msg)


def test_unsigned_and_wrongly_signed_messages_arrive_untrusted():
    rx = receiver()
    unsigned = rx.parse_char(arm().pack(new_mavlink(255, 190)))
    assert unsigned is not None and not is_trusted(unsigned)
    wrong = receiver().parse_char(arm().pack(new_mavlink(255, 190, OTHER, unix_time_s=NOW)))
    assert wrong is not None and not is_trusted(wrong)


def test_without_a_key_nothing_is_trusted():
    sender = new_mavlink(255, 190, KEY, unix_time_s=NOW)
    msg = SigningMAVLink(None).parse_char(arm().pack(sender))
    assert msg is not None and not is_trusted(msg)


def test_a_replayed_packet_is_not_trusted():
    sender = new_mavlink(255, 190, KEY, unix_time_s=NOW)
    data = arm().pack(sender)
    rx = receiver()
    assert is_trusted(rx.parse_char(data))
    assert not is_trusted(rx.parse_char(data))


def _forged_future_packet() -> bytes:
    forger = new_mavlink(255, 190, OTHER, unix_time_s=NOW + 10**6)  # far-future timestamp
    return arm().pack(forger)


def test_pymavlink_lets_a_forged_timestamp_lock_out_the_real_sender():
    # Documents the pymavlink 2.4.50 behaviour that SigningMAVLink fixes.
    rx = receiver(cls=mavlink2.MAVLink)
    rx.parse_char(_forged_future_packet())
    genuine = rx.parse_char(arm().pack(new_mavlink(255, 190, KEY, unix_time_s=NOW)))
    assert not is_trusted(genuine)


def test_signing_mavlink_ignores_forged_timestamps():
    rx = receiver()
    assert not is_trusted(rx.parse_char(_forged_future_packet()))
    genuine = rx.parse_char(arm().pack(new_mavlink(255, 190, KEY, unix_time_s=NOW)))
    assert is_trusted(genuine)


def test_harmless_messages():
    assert is_harmless(mavlink2.MAVLink_param_request_list_message(1, 1))
    assert is_harmless(mavlink2.MAVLink_mission_request_list_message(1, 1, 0))
    assert is_harmless(mavlink2.MAVLink_command_long_message(1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0))
    assert is_harmless(mavlink2.MAVLink_mission_ack_message(1, 1, 0, 0))
    assert not is_harmless(mavlink2.MAVLink_mission_ack_message(1, 1, 3, 0))  # cancels uploads
    assert not is_harmless(arm())
    assert not is_harmless(mavlink2.MAVLink_param_set_message(1, 1, b"LOC_K2", 1.0, 9))
    assert not is_harmless(mavlink2.MAVLink_mission_count_message(1, 1, 1, 0))
    assert not is_harmless(mavlink2.MAVLink_command_long_message(1, 1, 511, 0, 30, 1e6, 0, 0, 0,
                                                                 0, 0))


# -- the vehicle with signing required -----------------------------------------------------


def signed_rig():
    vehicle = Vehicle("planar-hex", require_signing=True)
    vehicle.observe(LANDED, [0.0] * 6, None, 0.0)
    return vehicle, Wire(gcs_key=KEY, vehicle_key=KEY), Wire(vehicle_key=KEY)


def test_signed_commands_are_obeyed_and_replies_are_signed():
    vehicle, signed, _ = signed_rig()
    replies = signed.send(vehicle, arm(), 0.1)
    ack = next(m for m in replies if m.get_type() == "COMMAND_ACK")
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED and vehicle.armed
    assert all(is_trusted(m) for m in replies)


def test_unsigned_changes_are_dropped_and_counted():
    vehicle, _, unsigned = signed_rig()
    replies = unsigned.send(vehicle, arm(), 0.1)
    assert "COMMAND_ACK" not in types(replies) and not vehicle.armed
    assert vehicle.refused_unsigned == 1
    assert [m.text for m in replies] == ["Unsigned COMMAND_LONG from 255/190 dropped"]
    replies = unsigned.send(vehicle, mavlink2.MAVLink_param_set_message(1, 1, b"LOC_K2", 3.0, 9),
                            0.2)
    assert replies == [] and vehicle.params.get("LOC_K2") == 2.4  # a note at most every 5 s
    unsigned.send(vehicle, mavlink2.MAVLink_mission_count_message(1, 1, 1, 0), 0.3)
    unsigned.send(vehicle, mavlink2.MAVLink_mission_clear_all_message(1, 1, 0), 0.4)
    assert vehicle.refused_unsigned == 4


def test_wrongly_signed_changes_are_dropped():
    vehicle, _, _ = signed_rig()
    stranger = Wire(gcs_key=OTHER, vehicle_key=KEY)
    stranger.send(vehicle, arm(), 0.1)
    assert not vehicle.armed and vehicle.refused_unsigned == 1


def test_unsigned_reads_are_answered():
    vehicle, _, unsigned = signed_rig()
    replies = unsigned.send(vehicle, mavlink2.MAVLink_param_request_list_message(1, 1), 0.1)
    assert "PARAM_VALUE" in types(replies)
    replies = unsigned.send(vehicle, mavlink2.MAVLink_mission_request_list_message(1, 1, 0), 0.2)
    assert "MISSION_COUNT" in types(replies)
    request = mavlink2.MAVLink_command_long_message(1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0)
    assert "HOME_POSITION" in types(unsigned.send(vehicle, request, 0.3))
    assert vehicle.refused_unsigned == 0


def test_only_signed_heartbeats_hold_off_link_loss():
    vehicle, signed, unsigned = signed_rig()
    heartbeat = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    signed.send(vehicle, heartbeat, 0.0)
    signed.send(vehicle, arm(), 0.1)
    for second in range(1, 13):
        unsigned.send(vehicle, heartbeat, float(second))
        vehicle.tick(float(second))
    assert vehicle.link_lost


def test_signature_first_mixes_into_another_dialect():
    from pymavlink.dialects.v20 import ardupilotmega

    class LinkMAVLink(SignatureFirst, ardupilotmega.MAVLink):
        pass

    rx = receiver(cls=LinkMAVLink)
    assert not is_trusted(rx.parse_char(_forged_future_packet()))
    assert is_trusted(rx.parse_char(arm().pack(new_mavlink(255, 190, KEY, unix_time_s=NOW))))


# -- timestamps: hexlink.signing.SigningState's rules --------------------------------------


class FakeClock:
    def __init__(self, unix_s: float = NOW) -> None:
        self.unix_s = unix_s

    def __call__(self) -> float:
        return self.unix_s


def stamp_of(data: bytes) -> int:
    return int.from_bytes(data[-12:-6], "little")


def clocked(clock, ids=(255, 190), link_id=0):
    return new_mavlink(*ids, KEY, unix_time_s=clock(), clock=clock, link_id=link_id)


def test_what_we_send_is_stamped_from_our_clock_however_little_we_send():
    clock = FakeClock()
    tx = clocked(clock)
    first = stamp_of(arm().pack(tx))
    assert first == signing_timestamp(NOW)
    assert stamp_of(arm().pack(tx)) == first + 1  # faster than the clock: one tick each
    clock.unix_s += 3600.0
    assert stamp_of(arm().pack(tx)) == signing_timestamp(NOW + 3600.0)


def test_a_new_stream_may_start_up_to_a_minute_behind_us():
    clock = FakeClock()
    rx = clocked(clock, ids=(1, 1))
    assert is_trusted(rx.parse_char(arm().pack(clocked(FakeClock(NOW - 59.0), link_id=1))))
    assert not is_trusted(rx.parse_char(arm().pack(clocked(FakeClock(NOW - 61.0), link_id=2))))
    assert (2, 255, 190) not in rx.signing.stream_timestamps  # refused: not remembered


def test_after_accepting_a_timestamp_we_stamp_newer_than_it():
    # The sender follows the newest timestamp it accepted, so what it stamps may be exactly
    # the last timestamp it saw from us; a reply stamped the same would be dropped.
    clock = FakeClock()
    rx = clocked(clock, ids=(1, 1))
    sender = clocked(FakeClock(NOW + 30.0))
    data = arm().pack(sender)
    assert is_trusted(rx.parse_char(data))
    assert stamp_of(arm().pack(rx)) == stamp_of(data) + 1


def test_a_timestamp_more_than_a_minute_ahead_is_refused_forgotten_and_reported_once():
    clock = FakeClock()
    rx = clocked(clock, ids=(1, 1))
    ours = rx.signing.timestamp
    ahead = clocked(FakeClock(NOW + 115 * 86400.0))
    for _ in range(3):
        assert not is_trusted(rx.parse_char(arm().pack(ahead)))
    assert rx.signing.timestamp == ours and rx.signing.stream_timestamps == {}
    assert rx.signing.suspect_count == 3
    events = rx.signing.pop_events()
    assert [(e.link_id, e.system_id, e.component_id) for e in events] == [(0, 255, 190)]
    assert round(events[0].ahead_s / 86400.0) == 115
    assert rx.signing.pop_events() == []
    # Within a minute ahead is believed, and followed.
    near = clocked(FakeClock(NOW + 50.0), link_id=3)
    assert is_trusted(rx.parse_char(arm().pack(near)))
    assert rx.signing.timestamp > signing_timestamp(NOW + 50.0)
    # The same station with its clock put right is obeyed (its stream was not remembered).
    assert is_trusted(rx.parse_char(arm().pack(clocked(FakeClock(NOW)))))


def test_the_limit_ahead_is_measured_against_our_clock_not_our_timestamp():
    # Stations 50 s ahead, one after the other, cannot walk our timestamp into the future.
    clock = FakeClock()
    rx = clocked(clock, ids=(1, 1))
    for link_id in range(1, 4):
        station = clocked(FakeClock(rx.signing.timestamp / 1e5 + SIGNING_EPOCH_UNIX_S + 50.0),
                          link_id=link_id)
        trusted = is_trusted(rx.parse_char(arm().pack(station)))
        assert trusted == (link_id == 1)
    assert rx.signing.timestamp <= signing_timestamp(NOW + 60.0)


def test_suspect_event_sentences():
    from hexlink.signing import SuspectTimestamp

    event = SuspectTimestamp(7, 255, 190, 115 * 86400.0 + 5.0)
    assert event.sentence().startswith("refused a signed message from 255/190 (link 7) dated "
                                       "115 days ahead of our clock")
    assert event.statustext() == "Signed msg from 255/190 115 days ahead: refused"
    assert len(SuspectTimestamp(255, 255, 255, 1e12).statustext().encode()) <= 50
    assert "3 hours" in SuspectTimestamp(0, 1, 2, 3 * 3600.0).sentence()
