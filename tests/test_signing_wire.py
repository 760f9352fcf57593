"""MAVLink 2 signing on the wire: pymavlink ground stations against the companion's own
GCS link (hexlink.link.UdpEndpoint, real UDP on 127.0.0.1), with clocks right and wrong.

The rules (mavlink.io "Message Signing", "Timestamp handling"): a packet is accepted if its
signature is right and its timestamp is newer than the last one of its stream (link id,
system, component); a packet that opens a stream only if it is at most a minute older than
the receiver's timestamp, which follows the newest accepted one. hexlink adds: a timestamp
more than a minute ahead of our own clock is suspect (refused, not remembered, reported
once), so one packet from a ground station with a wrong clock cannot lock the others out.
"""

from __future__ import annotations

import time

import pytest
from signed_peers import LinkVehicle, SignedGcs, m
from sitl_helpers import Process, free_udp_port, hexlink_command, wait_until

from hexlink.signing import key_from_passphrase, signing_timestamp

KEY = key_from_passphrase("hexlink wire test")
DAY_S = 86_400.0


@pytest.fixture
def stations():
    opened: list[SignedGcs] = []

    def open_station(port: int, **kwargs) -> SignedGcs:
        gcs = SignedGcs(port, KEY, **kwargs)
        opened.append(gcs)
        return gcs

    yield open_station
    for gcs in opened:
        gcs.close()


@pytest.mark.parametrize("already_armed", [False, True], ids=["arm", "arm-again"])
def test_the_first_reply_after_a_companion_restart_reaches_a_station_that_knew_us(
        stations, already_armed):
    # A station 30 s ahead (within the minute the rules allow) knew the vehicle's stream;
    # the companion restarts on the same port. The station's ARM carries exactly the last
    # timestamp it saw from the vehicle (it follows the newest it accepted): a reply stamped
    # with that same timestamp is "not newer" and dropped, although the ARM was executed.
    # Disarmed, the first reply is the "Armed" STATUSTEXT; armed already, the ACK itself.
    port = free_udp_port()
    gcs = stations(port, clock_ahead_s=30.0)
    with LinkVehicle(KEY, port) as first:
        gcs.vehicle_heartbeat()
    last_sent = first.link.mav.signing.timestamp - 1  # stamped on the last packet it sent
    gcs.read_until(lambda: gcs.seen_from_vehicle == last_sent, 5.0,
                   "the station to read everything the first companion sent")
    assert gcs.mav.signing.timestamp == last_sent  # it follows what it accepted
    refused = gcs.mav.signing.badsig_count
    with LinkVehicle(KEY, port) as second:
        if already_armed:
            with second.lock:  # armed by its runner, its "Armed" said to nobody yet
                assert second.vehicle.arm(0.0) is None
                second.vehicle.tick(0.0)
        gcs.conn.mav.send(gcs.arm_message())  # nothing else first: the ARM opens the stream
        got: dict[str, object] = {}
        wanted = {"ack"} if already_armed else {"ack", "Armed"}

        def note(msg) -> bool:
            if msg.get_type() == "COMMAND_ACK" and msg.command == m.MAV_CMD_COMPONENT_ARM_DISARM:
                got["ack"] = msg
            elif msg.get_type() == "STATUSTEXT" and msg.text == "Armed":
                got["Armed"] = msg
            return set(got) >= wanted

        gcs.wait(note, 3.0, f"the replies to the ARM ({', '.join(sorted(wanted))})")
        assert got["ack"].result == m.MAV_RESULT_ACCEPTED and second.vehicle.armed
        assert gcs.mav.signing.badsig_count == refused, "the station refused a reply"


def test_replies_are_stamped_after_the_timestamp_they_answer(stations):
    # Steady state, one station: every reply is newer than the command it answers.
    with LinkVehicle(KEY) as vehicle:
        gcs = stations(vehicle.port)
        gcs.vehicle_heartbeat()
        gcs.conn.mav.send(gcs.arm_message())
        ack = gcs.ack_of(m.MAV_CMD_COMPONENT_ARM_DISARM)
        assert ack.result == m.MAV_RESULT_ACCEPTED and vehicle.vehicle.armed
        assert ack.get_signed()


def test_a_far_future_packet_locks_no_new_station_out_and_is_reported_once(stations):
    with LinkVehicle(KEY) as vehicle:
        wrong = stations(vehicle.port, clock_ahead_s=115 * DAY_S, link_id=7)
        for _ in range(3):
            wrong.conn.mav.send(wrong.arm_message())
        wait_until(lambda: vehicle.handled >= 3, 5.0, "the vehicle to handle the three ARMs")
        # Our clock did not follow it (the rules let a timestamp within a minute through).
        ahead_s = (vehicle.link.mav.signing.timestamp - signing_timestamp(time.time())) / 1e5
        assert ahead_s < 60.0
        # A new station with a correct clock opens its stream and is obeyed at once.
        right = stations(vehicle.port)
        right.conn.mav.send(right.arm_message())
        ack = right.ack_of(m.MAV_CMD_COMPONENT_ARM_DISARM)
        assert ack.result == m.MAV_RESULT_ACCEPTED and vehicle.vehicle.armed
        # The three ARMs dated 115 days ahead were refused (not trusted, so dropped), all
        # three counted, and reported once.
        assert vehicle.vehicle.refused_unsigned == 3
        assert vehicle.link.mav.signing.suspect_count == 3
        wait_until(lambda: vehicle.events, 5.0, "the link to report the suspect timestamp")
        assert len(vehicle.events) == 1
        event = vehicle.events[0]
        assert (event.link_id, event.system_id, event.component_id) == (7, 255, 190)
        assert 114 * DAY_S < event.ahead_s < 116 * DAY_S
        sentence = event.sentence()
        assert "255/190" in sentence and "115 days" in sentence and "\n" not in sentence
        assert event.statustext().startswith("Signed msg from 255/190 115 days ahead")
        assert len(event.statustext().encode()) <= 50


def test_a_station_whose_clock_was_wrong_is_obeyed_once_its_clock_is_right(stations):
    # The refused stream was not remembered: the same station (same ids, same link id)
    # with its clock put right is not "older than its last packet".
    with LinkVehicle(KEY) as vehicle:
        wrong = stations(vehicle.port, clock_ahead_s=115 * DAY_S)
        wrong.conn.mav.send(wrong.arm_message())
        wait_until(lambda: vehicle.handled >= 1, 5.0, "the vehicle to handle the ARM")
        wrong.close()
        fixed = stations(vehicle.port)
        fixed.conn.mav.send(fixed.arm_message())
        assert fixed.ack_of(m.MAV_CMD_COMPONENT_ARM_DISARM).result == m.MAV_RESULT_ACCEPTED
        assert vehicle.vehicle.armed and vehicle.vehicle.refused_unsigned == 1


def test_the_sitl_pair_obeys_a_correct_station_after_one_dated_115_days_ahead(stations, tmp_path):
    # The report's case, through the real console script: ``hexlink sitl --signing-key``.
    key_file = tmp_path / "signing.key"
    key_file.write_text("hexlink wire test\n")
    port = free_udp_port()
    with Process(hexlink_command("sitl", "--speed", "5", "--gcs-port", str(port),
                                 "--signing-key", str(key_file))) as sitl:
        sitl.wait_line(r"ground stations on", 30.0)
        wrong = stations(port, clock_ahead_s=115 * DAY_S)
        wrong.conn.mav.send(wrong.mav.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", 7.0,
                                                       m.MAV_PARAM_TYPE_REAL32))
        # The companion says so (stderr here; a STATUSTEXT to the stations it knows).
        sitl.wait_line(r"refused a signed message from \d+/\d+ .* ahead of our clock", 15.0)
        # A new station with a correct clock: its very first message is answered (had
        # the vehicle followed the far-future clock, it would be "more than a minute old").
        right = stations(port, link_id=1)
        deadline = time.monotonic() + 15.0
        while True:  # until the plant's first state reaches the vehicle
            right.conn.mav.send(right.arm_message())
            ack = right.ack_of(m.MAV_CMD_COMPONENT_ARM_DISARM)
            assert ack.get_signed()
            if ack.result == m.MAV_RESULT_ACCEPTED:
                break
            assert ack.result == m.MAV_RESULT_TEMPORARILY_REJECTED, ack
            assert time.monotonic() < deadline, "the vehicle never got a state to arm with"
            right.wait(lambda x: x.get_type() == "SYS_STATUS", 3.0, "the next SYS_STATUS")
        right.conn.mav.send(right.arm_message(arm=False))
        assert right.ack_of(m.MAV_CMD_COMPONENT_ARM_DISARM).result == m.MAV_RESULT_ACCEPTED
        right.conn.mav.send(right.mav.param_request_read_encode(1, 1, b"MIS_TAKEOFF_ALT", -1))
        value = right.wait(lambda x: x.get_type() == "PARAM_VALUE"
                           and x.param_id == "MIS_TAKEOFF_ALT", 3.0, "MIS_TAKEOFF_ALT")
        assert value.param_value != 7.0  # the far-future PARAM_SET was refused
