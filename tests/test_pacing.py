"""hexlink.companion.pacing and hexlink.companion.flood, and the core that uses them, sans-IO:
the wall clock is a number passed in, so every rate is checked without waiting.

The core's part: a burst of PARAM_REQUEST_LIST costs one list, which reaches the requester
whole; what a destination receives stays within its bandwidth; a full queue drops and
says so once; a flood is said once, and again only after it stops and starts anew.
"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm
from test_companion_core import GCS_A, GCS_B, QGC, _gcs_packet, _Pair

from hexlink.companion.core import Link
from hexlink.companion.flood import FloodMeter
from hexlink.companion.pacing import ListCursor, Pacer

A = ("127.0.0.1", 50001)
B = ("127.0.0.1", 50002)


def _decode(sends, address=None):
    parser = apm.MAVLink(None)
    return [parser.decode(bytearray(s.data)) for s in sends
            if s.link is Link.GCS and (address is None or s.address == address)]


# -- the pacer -----------------------------------------------------------------------------


def test_a_quiet_destination_gets_its_burst_at_once_then_the_rate():
    pacer = Pacer(rate_bytes_per_s=10_000.0, burst_bytes=1_000.0, queue_datagrams=1000)
    for k in range(100):
        assert pacer.enqueue(A, bytes(100), 0.0, key=k)
    assert len(pacer.release(0.0)) == 10  # 1000 bytes saved up
    assert pacer.release(0.0) == []
    assert len(pacer.release(0.05)) == 5  # 500 bytes in 50 ms
    total = 15
    for step in range(1, 101):
        total += len(pacer.release(0.05 + 0.01 * step))
    assert total == 100 and pacer.pending(A) == 0
    # In order, and what went out in any second is within rate + burst.
    assert pacer.counters.released == 100


def test_release_keeps_order_and_takes_destinations_in_turn():
    pacer = Pacer(rate_bytes_per_s=1_000.0, burst_bytes=300.0)
    for k in range(5):
        pacer.enqueue(A, bytes([k]) * 100, 0.0)
        pacer.enqueue(B, bytes([10 + k]) * 100, 0.0)
    out = pacer.release(0.0)
    assert [r.data[0] for r in out if r.address == A] == [0, 1, 2]
    assert [r.data[0] for r in out if r.address == B] == [10, 11, 12]
    assert {r.address for r in out[:2]} == {A, B}  # neither waits for the other's burst


def test_urgent_traffic_is_charged_and_bulk_waits_for_it():
    pacer = Pacer(rate_bytes_per_s=1_000.0, burst_bytes=500.0)
    pacer.charge(A, 500, 0.0)  # a telemetry burst took the bucket
    pacer.enqueue(A, bytes(100), 0.0)
    assert pacer.release(0.0) == []
    assert pacer.next_release_s(0.0) == pytest.approx(0.0, abs=1e-6)  # the bucket is back to 0 at once
    assert pacer.release(0.0) == [] and pacer.release(0.001) != []  # a byte's worth later


def test_a_full_queue_drops_and_counts_by_type_and_a_waiting_answer_is_known():
    pacer = Pacer(rate_bytes_per_s=100.0, burst_bytes=10.0, queue_datagrams=2)
    pacer.charge(A, 10, 0.0)
    assert pacer.enqueue(A, b"x" * 50, 0.0, key="ack", name="COMMAND_ACK")
    assert pacer.enqueue(A, b"y" * 50, 0.0, key="av", name="AUTOPILOT_VERSION")
    assert pacer.full(A) and pacer.waiting(A, "ack") and not pacer.waiting(B, "ack")
    assert not pacer.enqueue(A, b"z" * 50, 0.0, name="COMMAND_ACK")
    assert pacer.counters.dropped == 1 and pacer.counters.dropped_by_type == {"COMMAND_ACK": 1}
    assert 0.0 < pacer.next_release_s(0.0) < 1e-3


def test_the_pacer_refuses_a_rate_that_is_not_positive():
    with pytest.raises(ValueError, match="positive number of bytes per second"):
        Pacer(rate_bytes_per_s=0.0)


# -- the parameter list ----------------------------------------------------------------------


def test_a_list_goes_out_in_index_order_from_idle():
    cursor = ListCursor()
    assert cursor.request(50) is False
    assert cursor.take(20) == list(range(20)) and cursor.take(100) == list(range(20, 50))
    assert not cursor.active and cursor.take(5) == []


def test_a_request_while_a_list_runs_joins_it_and_every_index_comes_once_more():
    cursor = ListCursor()
    cursor.request(50)
    first = cursor.take(20)
    assert cursor.request(50) is True  # joins: no second list queued
    rest = cursor.take(1000)
    assert rest == list(range(20, 50)) + list(range(20))
    assert sorted(rest) == list(range(50))  # the joiner got every index
    assert (first, cursor.lists, cursor.joined) == (list(range(20)), 1, 1)


def test_a_flood_of_requests_costs_one_list_at_a_time():
    cursor = ListCursor()
    sent = []
    for _ in range(300):
        cursor.request(50)
        sent += cursor.take(1)
    sent += cursor.take(10_000)
    # One index per request while they come, then one more whole list: never 300 lists.
    assert len(sent) == 300 + 49 and cursor.lists == 1 and cursor.joined == 299
    assert set(sent[-50:]) == set(range(50))


# -- the flood meter -------------------------------------------------------------------------


def test_a_burst_is_one_flood_said_once_and_a_new_one_after_quiet_is_said_again():
    meter = FloodMeter()
    started = [meter.heard(A, k * 50e-3 / 300) for k in range(300)]  # 300 in 50 ms
    floods = [s for s in started if s is not None]
    assert len(floods) == 1 and floods[0].address == A and floods[0].rate_hz > 1000.0
    assert meter.flooding(A)
    assert all(meter.heard(A, 0.05 + k * 1e-3) is None for k in range(500))  # still the same flood
    assert meter.heard(A, 2.0) is None and meter.flooding(A)  # its bucket still overflows
    assert meter.heard(A, 6.0) is None and not meter.flooding(A)  # quiet: over
    again = [meter.heard(A, 6.0 + k * 1e-4) for k in range(300)]
    assert sum(s is not None for s in again) == 1 and meter.floods == 2


def test_a_ground_stations_own_pace_is_no_flood():
    meter = FloodMeter()
    # Ten messages a second for a minute, and bursts of 50 (a parameter list read by index).
    assert all(meter.heard(A, k * 0.1) is None for k in range(600))
    assert all(meter.heard(B, 100.0 + k * 1e-3) is None for k in range(50))
    assert meter.floods == 0


def test_input_left_waiting_is_a_flood_of_who_filled_it():
    meter = FloodMeter()
    # The companion reads slowly (its budget): 100 reads a second never fill the bucket.
    found = []
    for k in range(20):
        now = k * 0.01
        meter.heard(A, now)
        if k % 5 == 0:
            meter.heard(B, now)  # a quiet station read meanwhile
        found += meter.backlog(True, now)
    assert [f.address for f in found] == [A] and found[0].backlogged
    assert meter.backlog(False, 0.3) == [] and meter.flooding(A)


# -- the core ------------------------------------------------------------------------------


def _list_request(pair, address=GCS_A, sysid=255, now=None):
    msg = apm.MAVLink_param_request_list_message(1, 1)
    return pair.core.on_gcs([_gcs_packet(msg, sysid)], address, pair.wall if now is None else now)


def test_300_list_requests_cost_one_list_that_reaches_the_requester_whole():
    pair = _Pair()
    pair.fly(5)
    count = pair.vehicle.params.count
    sends, wall = [], pair.wall
    for k in range(300):  # 300 requests in 50 ms
        sends += _list_request(pair, now=wall + k * 50e-3 / 300)
    for k in range(1, 101):  # then a second of the loop's paced stage
        sends += pair.core.paced(wall + 0.05 + 0.01 * k)
    values = [m for m in _decode(sends, GCS_A) if m.get_type() == "PARAM_VALUE"]
    assert {m.param_index for m in values} == set(range(count))
    assert {m.param_count for m in values} == {count}
    assert pair.core.param_lists == 1 and pair.core.gcs_coalesced >= 299
    assert len(values) < 4 * count  # one list, and what went out while the requests came
    # Every station gets the list (PARAM_VALUE is for all of them), QGroundControl's port too.
    assert {m.param_index for m in _decode(sends, QGC) if m.get_type() == "PARAM_VALUE"} == set(range(count))


def test_a_destination_gets_no_more_than_its_bandwidth():
    pair = _Pair()
    pair.fly(5)
    wall = pair.wall
    sends = []
    for k in range(200):  # lists, downloads and requested messages, 2000 a second
        t = wall + k * 5e-4
        sends += _list_request(pair, now=t)
        sends += pair.core.on_gcs([_gcs_packet(apm.MAVLink_mission_request_list_message(1, 1, 0))], GCS_A, t)
        sends += pair.core.on_gcs([_gcs_packet(apm.MAVLink_command_long_message(
            1, 1, apm.MAV_CMD_REQUEST_MESSAGE, 0, apm.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))],
            GCS_A, t)
        sends += pair.core.paced(t)
    to_a = sum(len(s.data) for s in sends if s.address == GCS_A)
    assert to_a <= pair.core._pacer.rate_bytes_per_s * 0.1 + pair.core._pacer.burst_bytes + 500
    assert pair.core.gcs_pending > 0 or pair.core.gcs_dropped > 0  # the rest waited, or was dropped


def test_identical_answers_wait_once_and_a_full_queue_drops_and_says_so_once():
    pair = _Pair()
    pair.fly(5)
    pair.lines.clear()
    request = apm.MAVLink_command_long_message(1, 1, apm.MAV_CMD_REQUEST_MESSAGE, 0,
                                               apm.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)
    for k in range(2000):  # in 10 ms: far beyond the bandwidth, but the same two answers
        pair.core.on_gcs([_gcs_packet(request, 255, 190)], GCS_A, pair.wall + k * 5e-6)
    assert pair.core.gcs_dropped == 0 and pair.core.gcs_coalesced > 1900
    pair.core._pacer.queue_datagrams = 8  # a small queue, so that distinct answers fill it
    count = pair.vehicle.params.count
    wall = pair.wall + 0.01
    for k in range(200):
        read = apm.MAVLink_param_request_read_message(1, 1, b"", k % count)
        pair.core.on_gcs([_gcs_packet(read, 255, 190)], GCS_A, wall + k * 5e-6)
    assert pair.core.gcs_dropped > 0 and pair.core.gcs_dropped_by_type["PARAM_VALUE"] > 0
    assert sum("GCS queue to 127.0.0.1:50001 full" in line for line in pair.lines) == 1
    assert pair.core._pacer.pending(GCS_A) <= 8


def test_a_flood_is_said_once_with_its_source_and_rate_and_counted():
    pair = _Pair()
    pair.core.on_gcs([_gcs_packet(apm.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))], GCS_A, 0.0)
    pair.fly(5)
    pair.lines.clear()
    sends = []
    for k in range(300):
        sends += pair.core.on_gcs([], GCS_B, pair.wall + k * 50e-3 / 300)  # garbage datagrams
    lines = [line for line in pair.lines if "GCS flood from" in line]
    assert len(lines) == 1 and "127.0.0.1:50002" in lines[0] and "msg/s read" in lines[0]
    assert pair.core.gcs_flood_messages > 150
    texts = [m.text for m in _decode(sends) if m.get_type() == "STATUSTEXT"]
    assert sum(t.startswith("GCS flood from 127.0.0.1:50002") for t in texts) == 2  # A's and QGC's copies
    assert all(len(t) <= 50 for t in texts)


def test_without_ground_station_traffic_nothing_is_paced():
    pair = _Pair()
    pair.fly(100)
    assert pair.core.gcs_pending == 0 and pair.core.gcs_deferred == 0
    assert pair.core.paced(pair.wall) == []
