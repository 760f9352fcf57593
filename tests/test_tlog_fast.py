"""hexlink.tlog's fast reading: the index, WireMessage records and tables, each checked
against the slow ways they replace (pymavlink's decode, the record-by-record loop)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from hexlink.tlog import FAST_TYPES, TlogReader, TlogWriter, read_tlog
from hexlink.tlog_flight import _TABLE_TYPES
from hexlink.wire import MessageLayout, WireMessage

DATA = Path(__file__).resolve().parent / "data"
T0_US = 1_700_000_000_000_000


def _every_fast_type(count: int = 40) -> list[tuple[int, bytes]]:
    """(time_us, packet) of each FAST_TYPE from two senders, v2 (some signed-flagged, with
    trailing zeros stripped) and v1, plus a HEARTBEAT and a STATUSTEXT between them."""
    out: list[tuple[int, bytes]] = []
    for k in range(count):
        mav = apm.MAVLink(None, srcSystem=1 + k % 2, srcComponent=1 + 24 * (k % 3 == 0))
        mav.seq = k % 256
        f = 0.25 * k - 3.0
        messages = [
            mav.odometry_encode(k, 1, 12, f, -f, 0.0, [1.0, 0.0, f, 0.0], 0, 0, 0, 0, 0, 0,
                                [f] * 21, [0.0] * 21, k % 3, 0, -k % 100),
            mav.hil_state_quaternion_encode(k, [1.0, 0, 0, 0], f, 0, 0, 473977420 + k,
                                            85455940, 488000, 1, -2, 3, 4, 5, 6, 7, 8),
            mav.hil_actuator_controls_encode(k, [f / 10] * 6 + [0.0] * 10, 1, k),
            mav.attitude_encode(k, f, -f, 0.5, 0, 0, 0),
            mav.attitude_quaternion_encode(k, 1.0, 0.0, 0.0, 0.0, 0, 0, 0, [0.0] * 4),
            mav.local_position_ned_encode(k, f, 2 * f, -1.0, 0, 0, 0),
            mav.global_position_int_encode(k, 473977420 + k, 85455940 - k, 500_000, 12_000,
                                           1, -1, 0, 65535),
            mav.actuator_output_status_encode(k, 63, [f] * 6 + [0.0] * 26),
            mav.servo_output_raw_encode(k, k % 2, *([1500 + k] * 8)),
            mav.heartbeat_encode(2, 3, 129, 0, 4),
            mav.statustext_encode(6, f"note {k}".encode()),
        ]
        for j, msg in enumerate(messages):
            packet = bytearray(msg.pack(mav, force_mavlink1=(k + j) % 7 == 0 and msg.id < 256))
            if packet[0] == 0xFD and (k + j) % 5 == 0:  # signed: flag and a 13-byte block
                packet[2] |= 0x01
                packet = _recrc(packet, msg.crc_extra) + bytes(range(13))
            out.append((T0_US + 1000 * k + j, bytes(packet)))
    return out


def _recrc(packet: bytearray, extra: int) -> bytearray:
    from fastcrc import crc16

    body = packet[:-2]
    crc = crc16.mcrf4xx(bytes((extra,)), crc16.mcrf4xx(bytes(body[1:])))
    return body + crc.to_bytes(2, "little")


def _write(path: Path, records) -> Path:
    with TlogWriter(path) as writer:
        for t, packet in records:
            writer.write(packet, t)
    return path


def _counters(reader: TlogReader) -> tuple:
    return (reader.records, reader.filtered, dict(reader.unknown_ids), reader.bad_crc,
            reader.skipped_bytes, reader.truncated_at, reader.first_time_us, reader.last_time_us)


# -- the record-by-record loop, as the reader was before its index ----------------------


def _reference(path: Path, types=None) -> tuple[list, tuple]:
    """(time_us, packet bytes) of each record, and the counters, stepping record by record
    with the reader's own rules (the loop the index replaces, kept here to check it)."""
    reader = TlogReader(path, types=types, fast=False)
    data, out = reader._data, []
    while reader._pos < len(data):
        pos = reader._pos
        end = reader._packet_end(pos)
        if end is None or end > len(data):
            reader._resync(pos)
            continue
        msg_id = reader._msg_id(pos)
        known = msg_id in reader._map
        if known and (reader._wanted is None or msg_id in reader._wanted):
            msg = reader._pymavlink_decode(data[pos + 8:end])
            if msg is not None:
                out.append((reader._note(pos), bytes(msg.get_msgbuf())))
                reader.records += 1
                reader._pos = end
            elif reader._next_looks_framed(end):
                reader.bad_crc += 1
                reader._pos = end
            else:
                reader._resync(pos)
        elif reader._next_looks_framed(end) or (known and reader._crc_ok(pos, end, msg_id)):
            if known:
                reader.filtered += 1
            else:
                reader.unknown_ids[msg_id] += 1
            reader._note(pos)
            reader._pos = end
        else:
            reader._resync(pos)
    return out, _counters(reader)


def _note(self, pos: int) -> int:
    time_us = int.from_bytes(self._data[pos:pos + 8], "big")
    if self.first_time_us is None:
        self.first_time_us = time_us
    self.last_time_us = time_us
    return time_us


TlogReader._note = _note  # the reference's helper only


def _damaged(data: bytes, seed: int) -> bytes:
    """``data`` with random damage: flipped bytes, inserted junk (with magic bytes), cuts."""
    rng = np.random.default_rng(seed)
    out = bytearray(data)
    for _ in range(rng.integers(1, 12)):
        kind = rng.integers(0, 4)
        at = int(rng.integers(0, len(out)))
        if kind == 0:
            out[at] ^= int(rng.integers(1, 256))
        elif kind == 1:
            junk = bytes([0xFD, 0xFE][rng.integers(0, 2)]) + rng.integers(0, 256, rng.integers(1, 300),
                                                                          dtype=np.uint8).tobytes()
            out[at:at] = junk
        elif kind == 2:
            del out[at:at + int(rng.integers(1, 200))]
        else:
            out[at] = 0xFD
    if rng.integers(0, 3) == 0:
        del out[len(out) - int(rng.integers(1, 60)):]
    return bytes(out)


@pytest.mark.parametrize("seed", range(40))
@pytest.mark.parametrize("types", [None, ("ODOMETRY", "HIL_ACTUATOR_CONTROLS", "HEARTBEAT")])
def test_the_index_steps_as_the_record_by_record_loop_did(tmp_path, seed, types):
    clean = _write(tmp_path / "clean.tlog", _every_fast_type()).read_bytes()
    path = tmp_path / "damaged.tlog"
    path.write_bytes(_damaged(clean, seed))
    expected, counters = _reference(path, types)
    reader = read_tlog(path, types=types)
    got = [(r.time_us, bytes(r.msg.get_msgbuf())) for r in reader]
    assert got == expected
    assert _counters(reader) == counters
    # tables() takes the same records and leaves the same counters.
    tables_reader = read_tlog(path, types=types)
    tables, others = tables_reader.tables(_TABLE_TYPES)
    assert _counters(tables_reader) == counters
    assert sum(len(t.time_us) for t in tables.values()) + len(others) == counters[0]


def test_a_clean_log_takes_no_step_of_the_slow_rules(tmp_path, monkeypatch):
    path = _write(tmp_path / "clean.tlog", _every_fast_type())
    calls = []
    monkeypatch.setattr(TlogReader, "_resync", lambda self, pos: calls.append(pos))
    reader = read_tlog(path)
    assert sum(1 for _ in reader) == 40 * 11 and calls == []


# -- WireMessage records ----------------------------------------------------------------


def test_wire_messages_read_as_pymavlink_messages(tmp_path):
    path = _write(tmp_path / "all.tlog", _every_fast_type())
    fast = list(read_tlog(path))
    slow = list(read_tlog(path, fast=False))
    assert len(fast) == len(slow) == 40 * 11
    kinds = set()
    for (t1, a), (t2, b) in zip(fast, slow):
        assert t1 == t2 and a.get_type() == b.get_type()
        assert (isinstance(a, WireMessage)) == (a.get_type() in FAST_TYPES)
        kinds.add(a.get_type())
        assert a.to_dict() == b.to_dict()
        assert bytes(a.get_msgbuf()) == bytes(b.get_msgbuf())
        assert (a.get_srcSystem(), a.get_srcComponent(), a.get_seq(), a.get_msgId()) == \
            (b.get_srcSystem(), b.get_srcComponent(), b.get_seq(), b.get_msgId())
        assert a.get_crc() == b.get_crc() and str(a) == str(b)
        for name in a.get_fieldnames():  # same Python types too (lists for arrays)
            assert type(getattr(a, name)) is type(getattr(b, name))
    assert kinds >= set(FAST_TYPES)


def test_a_wire_message_keeps_what_is_set_on_it_and_packs_it():
    mav = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    raw = bytes(mav.hil_actuator_controls_encode(5, [0.5] * 16, 1, 0).pack(mav))
    cls = WireMessage.class_for(apm.MAVLink_hil_actuator_controls_message)
    msg = cls.of(raw, cls.layout.unpack_checked(raw))
    msg.controls[2] = 0.75  # the list is kept, as pymavlink's is
    msg.mode = 0
    assert msg.controls[2] == 0.75 and msg.mode == 0 and msg.time_usec == 5
    repacked = msg.pack(apm.MAVLink(None, srcSystem=9, srcComponent=8))
    back = apm.MAVLink(None).decode(bytearray(repacked))
    assert back.controls[2] == 0.75 and back.mode == 0 and back.get_srcSystem() == 9
    assert bytes(msg.get_msgbuf()) == repacked


def test_a_bad_checksum_is_refused_by_the_layout():
    mav = apm.MAVLink(None)
    raw = bytearray(mav.attitude_encode(1, 0.1, 0.2, 0.3, 0, 0, 0).pack(mav))
    layout = MessageLayout(apm.MAVLink_attitude_message)
    assert layout.unpack_checked(bytes(raw)) is not None
    raw[12] ^= 0x10
    assert layout.unpack_checked(bytes(raw)) is None


def test_text_types_stay_pymavlink():
    with pytest.raises(TypeError):
        WireMessage.class_for(apm.MAVLink_statustext_message)


# -- tables ---------------------------------------------------------------------------------


@pytest.mark.parametrize("log", sorted(DATA.glob("*.tlog")), ids=lambda p: p.stem)
def test_tables_hold_what_the_records_hold(log):
    tables, others = read_tlog(log).tables(FAST_TYPES)
    by_type: dict[str, list] = {}
    rest = []
    for record in read_tlog(log):
        if record.msg.get_type() in tables:
            by_type.setdefault(record.msg.get_type(), []).append(record)
        else:
            rest.append(record)
    assert [(r.time_us, bytes(r.msg.get_msgbuf())) for r in others] == \
        [(r.time_us, bytes(r.msg.get_msgbuf())) for r in rest]
    assert set(by_type) == set(tables) and "ODOMETRY" in tables
    for name, records in by_type.items():
        table = tables[name]
        assert table.time_us.tolist() == [r.time_us for r in records]
        assert table.source.tolist() == [r.msg.get_srcSystem() << 8 | r.msg.get_srcComponent()
                                         for r in records]
        rows = np.array([r.msg.wire_values() for r in records], dtype=float)
        values = np.column_stack([table.values[f].reshape(len(records), -1).astype(float)
                                  for f in table.values.dtype.names])
        assert np.array_equal(rows, values, equal_nan=True)


def test_nan_and_stripped_zeros_survive_the_tables(tmp_path):
    mav = apm.MAVLink(None)
    records = [(T0_US + k, bytes(mav.local_position_ned_encode(k, math.nan if k == 1 else 1.0,
                                                                0.0, 0.0, 0, 0, 0).pack(mav)))
               for k in range(3)]
    tables, _ = read_tlog(_write(tmp_path / "nan.tlog", records)).tables(["LOCAL_POSITION_NED"])
    values = tables["LOCAL_POSITION_NED"].values
    assert values["x"][0] == 1.0 and math.isnan(values["x"][1]) and values["vz"].tolist() == [0, 0, 0]
