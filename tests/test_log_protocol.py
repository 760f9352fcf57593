"""The MAVLink log protocol: the vehicle's sans-IO side (hexlink/vehicle/log_transfer.py), the
companion's file store (hexlink/companion/log_store.py), a pymavlink peer over real UDP and
MAVSDK's LogFiles plugin against the pair."""

from __future__ import annotations

import os
import time
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2
from sitl_helpers import Probe, Process, free_udp_port, hexlink_command

from hexlink.companion.log_store import TlogStore
from hexlink.tlog import TlogWriter
from hexlink.vehicle import Vehicle
from hexlink.vehicle.log_transfer import PACKETS_PER_TICK, LogFile, LogTransfer


class MemoryStore:
    def __init__(self, *files: bytes) -> None:
        self.files = list(files)
        self.erased = 0

    def entries(self):
        return [LogFile(len(f), 1_700_000_000.0 + i) for i, f in enumerate(self.files)]

    def read(self, index, offset, count):
        return self.files[index][offset:offset + count]

    def erase(self):
        self.erased += 1
        return "Log erase: nothing to erase"


def _list(start=0, end=0xFFFF):
    return mavlink2.MAVLink_log_request_list_message(1, 1, start, end)


def _data(log_id, ofs, count):
    return mavlink2.MAVLink_log_request_data_message(1, 1, log_id, ofs, count)


def _download(transfer: LogTransfer, log_id: int, ofs: int = 0, count: int = 0xFFFFFFFF) -> list:
    packets = transfer.handle(_data(log_id, ofs, count))
    for _ in range(10_000):
        if not transfer.downloading:
            break
        batch = transfer.tick()
        assert len(batch) <= PACKETS_PER_TICK
        packets += batch
    assert not transfer.downloading
    return packets


def test_list_and_download_from_the_store():
    files = (bytes(range(256)) * 3, b"x" * 180)
    transfer = LogTransfer(1, 1)
    transfer.store = MemoryStore(*files)
    entries = transfer.handle(_list())
    assert [(e.id, e.num_logs, e.last_log_num, e.size) for e in entries] == [(0, 2, 1, 768), (1, 2, 1, 180)]
    assert entries[1].time_utc == 1_700_000_001
    assert [e.id for e in transfer.handle(_list(1, 1))] == [1]
    packets = _download(transfer, 0)
    assert [p.ofs for p in packets] == list(range(0, 768, 90))
    assert b"".join(bytes(p.data[:p.count]) for p in packets) == files[0]
    # An exact multiple of 90 bytes: the last packet is full, then nothing more.
    packets = _download(transfer, 1)
    assert [(p.ofs, p.count) for p in packets] == [(0, 90), (90, 90)]
    # A range inside the file, and an offset past its end.
    packets = _download(transfer, 0, 180, 200)
    assert [(p.ofs, p.count) for p in packets] == [(180, 90), (270, 90), (360, 20)]
    packets = _download(transfer, 0, 900, 90)
    assert [(p.ofs, p.count) for p in packets] == [(900, 0)]
    assert [(p.id, p.count) for p in transfer.handle(_data(7, 0, 90))] == [(7, 0)]  # no such log


def test_end_stops_a_download_and_erase_is_said():
    transfer = LogTransfer(1, 1)
    store = MemoryStore(b"y" * 9000)
    transfer.store = store
    transfer.handle(_data(0, 0, 0xFFFFFFFF))
    assert len(transfer.tick()) == PACKETS_PER_TICK and transfer.downloading
    transfer.handle(mavlink2.MAVLink_log_request_end_message(1, 1))
    assert not transfer.downloading and transfer.tick() == []
    transfer.handle(mavlink2.MAVLink_log_erase_message(1, 1))
    assert store.erased == 1 and transfer.notes == ["Log erase: nothing to erase"]
    # Another system's request is not ours.
    assert transfer.handle(mavlink2.MAVLink_log_request_list_message(2, 1, 0, 0xFFFF)) == []


def test_without_a_store_the_list_is_empty_as_mavsdk_reads_it():
    vehicle = Vehicle("planar-hex")
    replies = vehicle.handle(_as_gcs(_list()), 0.0)
    entries = [m for m in replies if m.get_type() == "LOG_ENTRY"]
    assert [(e.id, e.num_logs) for e in entries] == [(0, 0)]


def _as_gcs(msg):
    msg.pack(mavlink2.MAVLink(None, srcSystem=255, srcComponent=190))
    return msg


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["list", "data", "end", "erase"]), st.integers(0, 0xFFFF),
                          st.integers(0, 0xFFFF), st.integers(0, 0xFFFFFFFF), st.integers(0, 0xFFFFFFFF)),
                max_size=12), st.lists(st.binary(max_size=400), max_size=3))
def test_any_sequence_of_requests_never_raises_or_wedges(requests, files):
    transfer = LogTransfer(1, 1)
    transfer.store = MemoryStore(*files)
    for kind, a, b, ofs, count in requests:
        if kind == "list":
            transfer.handle(_list(a, b))
        elif kind == "data":
            transfer.handle(_data(a % 5, ofs, count))
        elif kind == "end":
            transfer.handle(mavlink2.MAVLink_log_request_end_message(1, 1))
        else:
            transfer.handle(mavlink2.MAVLink_log_erase_message(1, 1))
        for msg in transfer.tick():
            msg.pack(mavlink2.MAVLink(None))  # every field fits its type
    for _ in range(400 // 90 + 2):  # at most one packet per 90 bytes of the longest file, then done
        transfer.tick()
    assert not transfer.downloading


def test_tlog_store_lists_the_folder_oldest_first_and_flushes_the_active_log(tmp_path: Path):
    old = tmp_path / "old.tlog"
    old.write_bytes(b"\x00" * 8 + b"old flight")
    os.utime(old, (1_600_000_000, 1_600_000_000))
    (tmp_path / "notes.txt").write_text("not a log")
    with TlogWriter(tmp_path / "now.tlog") as writer:
        msg = mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 0, 3)
        writer.write(msg, 1234)
        store = TlogStore(writer)
        entries = store.entries()
        assert next(e.time_utc_s for e in entries) == 1_600_000_000
        assert entries[1].size_bytes > 8  # the record buffered was flushed
        assert store.read(0, 8, 100) == b"old flight"
        assert store.read(1, 0, 8) == (1234).to_bytes(8, "big")
        assert store.read(5, 0, 8) == b""
        assert "deletes no files" in store.erase()
    assert old.exists()


def test_pair_serves_its_logs_to_a_pymavlink_peer(tmp_path: Path):
    old = tmp_path / "earlier.tlog"
    content = bytes(range(256)) * 7  # 1792 bytes, not a multiple of 90
    old.write_bytes(content)
    os.utime(old, (1_600_000_000, 1_600_000_000))
    port = free_udp_port()
    with Process(hexlink_command("sitl", "--lockstep", "--gcs-port", str(port), "--log",
                                 str(tmp_path / "now.tlog"))) as sitl:
        sitl.wait_line(r"ground stations on", 30.0)
        with Probe(("127.0.0.1", port)) as probe:
            probe.wait_for(lambda m: m.get_type() == "HEARTBEAT", 10.0, "HEARTBEAT")
            send = probe.endpoint.send
            target = ("127.0.0.1", port)
            send(probe.endpoint.mav.log_request_list_encode(1, 1, 0, 0xFFFF), target)
            first = probe.wait_for(lambda m: m.get_type() == "LOG_ENTRY", 10.0, "LOG_ENTRY")
            assert first.num_logs == 2 and first.id == 0 and first.size == len(content)
            assert first.time_utc == 1_600_000_000
            send(probe.endpoint.mav.log_request_data_encode(1, 1, 0, 0, 0xFFFFFFFF), target)
            got: dict[int, bytes] = {}
            deadline = time.monotonic() + 20.0
            while sum(len(v) for v in got.values()) < len(content):
                msg = probe.wait_for(lambda m: m.get_type() == "LOG_DATA", max(0.1, deadline - time.monotonic()),
                                     "every LOG_DATA of the old log")
                got[msg.ofs] = bytes(msg.data[:msg.count])
            assert b"".join(got[k] for k in sorted(got)) == content
