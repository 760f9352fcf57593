"""hexlink.tlog: the .tlog writer and reader, damage handling, and flights from logs."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from hexlink.errors import HexlinkError
from hexlink.tlog import TlogError, TlogWriter, read_tlog
from hexlink.tlog_flight import extract_flight

SHARED_TLOGS = Path(__file__).resolve().parents[2] / "shared" / "tlogs"
LOG_A = SHARED_TLOGS / "ardupilot_sitl_copter_a.tlog"
LOG_B = SHARED_TLOGS / "ardupilot_sitl_copter_b.tlog"
needs_shared = pytest.mark.skipif(not SHARED_TLOGS.is_dir(),
                                  reason=f"shared third-party logs not found at {SHARED_TLOGS}")

T0_US = 1_700_000_000_000_000  # a UNIX-time start, as ground stations stamp records
MAVLOGDUMP = Path(sys.executable).with_name("mavlogdump.py")


def _mav(system: int = 1, component: int = 1) -> apm.MAVLink:
    return apm.MAVLink(None, srcSystem=system, srcComponent=component)


def _odometry(mav: apm.MAVLink, t_us: int, xyz, q=(1.0, 0.0, 0.0, 0.0)) -> bytes:
    msg = mav.odometry_encode(t_us, 1, 12, *xyz, list(q), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                              [0.0] * 21, [0.0] * 21)
    return msg.pack(mav)


def _mixed_messages(count: int = 300) -> list[tuple[int, bytes]]:
    """(time_us, packet) of HEARTBEAT, ODOMETRY, MISSION_COUNT/ITEM_INT, v1 ATTITUDE."""
    mav = _mav()
    out: list[tuple[int, bytes]] = []
    for k in range(count):
        t = T0_US + k * 4000 + (k % 7)  # uneven microseconds, to see they survive
        kind = k % 5
        if kind == 0:
            packet = mav.heartbeat_encode(13, 12, 129, 0x04040000, 4).pack(mav)
        elif kind == 1:
            packet = _odometry(mav, k * 4000, (0.01 * k, -0.02 * k, -1.0 - 0.001 * k))
        elif kind == 2:
            packet = mav.mission_item_int_encode(255, 190, k % 4, 6, 16, 0, 1, 0.0, 0.5, 0.0,
                                                 math.nan, 473977420 + k, 85455940, 10.0).pack(mav)
        elif kind == 3:
            packet = mav.mission_count_encode(255, 190, 4).pack(mav)
        else:  # MAVLink 1 framing, as older autopilots and logs have it
            packet = mav.attitude_encode(k, 0.01 * k, -0.01, 0.5, 0.0, 0.0, 0.0).pack(
                mav, force_mavlink1=True)
        out.append((t, bytes(packet)))
    return out


def _write(path: Path, records) -> Path:
    with TlogWriter(path) as writer:
        for t, packet in records:
            writer.write(packet, t)
    return path


# -- writer / reader round trip ---------------------------------------------------------


def test_round_trip_keeps_packets_and_timestamps(tmp_path):
    records = _mixed_messages()
    path = _write(tmp_path / "mixed.tlog", records)
    assert path.stat().st_size == sum(8 + len(p) for _, p in records)
    reader = read_tlog(path)
    got = list(reader)
    assert [r.time_us for r in got] == [t for t, _ in records]
    assert [bytes(r.msg.get_msgbuf()) for r in got] == [p for _, p in records]
    assert {r.msg.get_type() for r in got} == {"HEARTBEAT", "ODOMETRY", "MISSION_ITEM_INT",
                                               "MISSION_COUNT", "ATTITUDE"}
    odometry = next(r.msg for r in got if r.msg.get_type() == "ODOMETRY")
    assert odometry.q == [1.0, 0.0, 0.0, 0.0]
    assert reader.warnings == [] and reader.records == len(records)


def test_writer_packs_messages_from_their_own_buffer_or_fresh(tmp_path):
    mav = _mav(7, 3)
    sent = mav.heartbeat_encode(13, 12, 1, 0, 3)
    sent_bytes = bytes(sent.pack(mav))
    fresh = apm.MAVLink_heartbeat_message(13, 12, 1, 0, 3, 3)  # never packed
    path = tmp_path / "msgs.tlog"
    with TlogWriter(path) as writer:
        writer.write(sent, 10)
        writer.write(fresh, 20)
        with pytest.raises(ValueError):
            writer.write(b"not mavlink", 30)
        with pytest.raises(ValueError):
            writer.write(sent_bytes, -1)
    got = list(read_tlog(path))
    assert bytes(got[0].msg.get_msgbuf()) == sent_bytes
    assert (got[0].msg.get_srcSystem(), got[1].msg.get_srcSystem()) == (7, 1)
    assert [r.time_us for r in got] == [10, 20]


@pytest.fixture
def mavutil_v2(monkeypatch):
    """pymavlink's mavutil on the MAVLink 2 ardupilotmega dialect (ODOMETRY is id 331)."""
    from pymavlink import mavutil

    previous = mavutil.current_dialect
    monkeypatch.setenv("MAVLINK20", "1")
    mavutil.set_dialect("ardupilotmega")
    yield mavutil
    monkeypatch.delenv("MAVLINK20", raising=False)
    mavutil.set_dialect(previous)


def test_mavutil_reads_our_file(tmp_path, mavutil_v2):
    records = _mixed_messages()
    path = _write(tmp_path / "mixed.tlog", records)
    log = mavutil_v2.mavlink_connection(str(path))
    got = []
    while (msg := log.recv_match()) is not None:
        got.append(msg)
    log.close()
    assert [m.get_type() for m in got] == [r.msg.get_type() for r in read_tlog(path)]
    assert [bytes(m.get_msgbuf()) for m in got] == [p for _, p in records]
    assert all(abs(m._timestamp * 1e6 - t) < 1.0 for m, (t, _) in zip(got, records))


@pytest.mark.skipif(not MAVLOGDUMP.exists(), reason="mavlogdump.py is not in the venv")
def test_mavlogdump_reads_our_file(tmp_path):
    path = _write(tmp_path / "mixed.tlog", _mixed_messages(100))
    result = subprocess.run([sys.executable, str(MAVLOGDUMP), "--types", "ODOMETRY,HEARTBEAT",
                             str(path)], capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert sum("ODOMETRY" in line for line in lines) == 20
    assert sum("HEARTBEAT" in line for line in lines) == 20


# -- damage ---------------------------------------------------------------------------


def _unknown_id_packet(msg_id: int = 60000) -> bytes:
    payload = bytes(range(10))
    header = bytes([0xFD, len(payload), 0, 0, 0, 1, 1, msg_id & 0xFF, msg_id >> 8 & 0xFF,
                    msg_id >> 16])
    return header + payload + b"\x12\x34"  # nobody can check this CRC: the id is unknown


def test_unknown_ids_and_bad_crcs_are_skipped_in_step(tmp_path):
    records = _mixed_messages(50)
    bad = bytearray(records[10][1])
    bad[12] ^= 0xFF  # a payload byte: the checksum no longer matches
    damaged = records[:5] + [(T0_US, _unknown_id_packet())] + records[5:10] + \
        [(records[10][0], bytes(bad))] + records[11:]
    reader = read_tlog(_write(tmp_path / "damaged.tlog", damaged))
    got = list(reader)
    assert len(got) == len(records) - 1
    assert reader.unknown_ids == {60000: 1}
    assert reader.bad_crc == 1
    assert reader.skipped_bytes == 0  # the framing held
    assert [r.time_us for r in got] == [t for t, _ in records[:10] + records[11:]]


def test_garbage_between_records_costs_only_itself(tmp_path):
    records = _mixed_messages(60)
    path = _write(tmp_path / "clean.tlog", records)
    data = path.read_bytes()
    cut = sum(8 + len(p) for _, p in records[:30])
    junk = np.random.default_rng(1).integers(0, 256, 777, dtype=np.uint8).tobytes()
    junk = b"\xfd\xfe" + junk  # start with magic bytes to tempt the framer
    path.write_bytes(data[:cut] + junk + data[cut:])
    reader = read_tlog(path)
    got = list(reader)
    assert [r.time_us for r in got] == [t for t, _ in records]
    assert reader.skipped_bytes == len(junk)
    assert any("damaged bytes" in w for w in reader.warnings)


def test_truncated_last_record_is_dropped_with_a_warning(tmp_path):
    records = _mixed_messages(40)
    path = _write(tmp_path / "cut.tlog", records)
    data = path.read_bytes()
    last = len(data) - (8 + len(records[-1][1]))
    path.write_bytes(data[:last + 13])
    reader = read_tlog(path)
    got = list(reader)
    assert len(got) == len(records) - 1
    assert reader.truncated_at == last
    assert reader.warnings == [(f"cut.tlog is truncated at byte {last}: its partial last "
                                "record was dropped")]


def test_filtered_read_yields_only_those_types(tmp_path):
    path = _write(tmp_path / "mixed.tlog", _mixed_messages(100))
    reader = read_tlog(path, types=["ODOMETRY"])
    got = list(reader)
    assert {r.msg.get_type() for r in got} == {"ODOMETRY"} and len(got) == 20
    assert reader.filtered == 80


@pytest.mark.parametrize("case", ["missing", "empty", "text", "plan", "random", "directory"])
def test_unreadable_files_raise_one_sentence(tmp_path, case):
    path = tmp_path / f"{case}.tlog"
    if case == "empty":
        path.write_bytes(b"")
    elif case == "text":
        path.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.39\t8.54\t488\t1\n")
    elif case == "plan":
        path.write_text('{"fileType": "Plan", "version": 1, "mission": {"items": []}}\n')
    elif case == "random":
        path.write_bytes(np.random.default_rng(7).integers(0, 256, 20_000, dtype=np.uint8).tobytes())
    elif case == "directory":
        path.mkdir()
    with pytest.raises(TlogError) as info:
        read_tlog(path)
    assert isinstance(info.value, HexlinkError)
    text = str(info.value)
    assert str(path) in text and "\n" not in text and text.count(". ") == 0
    with pytest.raises(TlogError):
        extract_flight(path)


# -- flights --------------------------------------------------------------------------


def test_flight_prefers_odometry_and_keeps_the_last_complete_mission(tmp_path):
    mav, gcs = _mav(), _mav(255, 190)
    records = [(T0_US, mav.heartbeat_encode(13, 12, 129, 0, 4).pack(mav))]
    # Mission A (2 items) completes; mission B (3 items) never does; a fence is ignored.
    records.append((T0_US + 1, gcs.mission_count_encode(1, 1, 2).pack(gcs)))
    for seq in (0, 1, 1):  # a repeat is harmless
        item = gcs.mission_item_int_encode(1, 1, seq, 1, 16, 0, 1, 0, 0, 0, 0,
                                           10000 * (seq + 1), 0, -5.0)
        records.append((T0_US + 2 + seq, item.pack(gcs)))
    records.append((T0_US + 10, gcs.mission_count_encode(1, 1, 1, 1).pack(gcs)))  # fence
    records.append((T0_US + 11, gcs.mission_item_int_encode(1, 1, 0, 6, 5001, 0, 1, 0, 0, 0, 0,
                                                            1, 1, 1.0, 1).pack(gcs)))
    records.append((T0_US + 12, gcs.mission_count_encode(1, 1, 3).pack(gcs)))
    records.append((T0_US + 13, gcs.mission_item_int_encode(1, 1, 0, 1, 16, 0, 1, 0, 0, 0, 0,
                                                            999, 0, -5.0).pack(gcs)))
    for k in range(20):
        t = T0_US + 1000 + k * 20_000
        records.append((t, _odometry(mav, k * 20_000, (0.1 * k, 0.0, -1.0),
                                     (math.cos(0.25), 0.0, 0.0, math.sin(0.25)))))
        local = mav.local_position_ned_encode(k * 20, 99.0, 99.0, 99.0, 0, 0, 0)
        records.append((t + 5, local.pack(mav)))
    flight = extract_flight(_write(tmp_path / "f.tlog", records))
    assert flight.source["position"] == "ODOMETRY"
    assert flight.source["attitude"] == "ODOMETRY"
    np.testing.assert_allclose(flight.position_ned_m[:, 0], 0.1 * np.arange(20), atol=1e-6)
    np.testing.assert_allclose(flight.time_s, (1000 + 20_000 * np.arange(20)) / 1e6)
    np.testing.assert_allclose(flight.attitude_rad[:, 2], 0.5, atol=1e-6)
    assert [(i.command, i.frame, i.x) for i in flight.mission] == [(16, 1, 1.0), (16, 1, 2.0)]
    assert flight.home is None and any("HOME_POSITION" in m for m in flight.missing)
    assert flight.autopilot == 12
    with pytest.raises(ValueError):
        flight.position_ned_m[0, 0] = 1.0  # read-only


def test_flight_from_global_positions_about_the_first_fix(tmp_path):
    mav = _mav()
    lat0, lon0 = 47.3977420, 8.5455940
    north_deg = 10.0 / 111_194.9  # about 10 m of latitude
    records = [(T0_US, mav.global_position_int_encode(0, 0, 0, 0, 0, 0, 0, 0, 0).pack(mav))]
    for k in range(1, 4):
        lat = round((lat0 + (k - 1) * north_deg) * 1e7)
        msg = mav.global_position_int_encode(k, lat, round(lon0 * 1e7), 500_000, 2000 * k, 0, 0, 0, 0)
        records.append((T0_US + k * 200_000, msg.pack(mav)))
    flight = extract_flight(_write(tmp_path / "gpi.tlog", records))
    assert flight.source["position"] == "GLOBAL_POSITION_INT"
    assert len(flight.time_s) == 3  # the no-fix sample (0, 0) is not a position
    assert flight.first_fix == pytest.approx((lat0, lon0, 500.0))
    np.testing.assert_allclose(flight.position_ned_m[:, 0], [0.0, 10.0, 20.0], atol=0.05)
    np.testing.assert_allclose(flight.position_ned_m[:, 2], [-2.0, -4.0, -6.0], atol=1e-3)


# -- the shared third-party logs ------------------------------------------------------


@needs_shared
@pytest.mark.parametrize("path, expected", [(LOG_A, 10_277), (LOG_B, 6_948)])
def test_shared_logs_read_completely(path, expected):
    reader = read_tlog(path)
    count = sum(1 for _ in reader)
    assert abs(count - expected) <= 0.03 * expected
    assert reader.bad_crc == 0 and reader.skipped_bytes == 0 and reader.truncated_at is None


@needs_shared
def test_shared_log_a_unknown_id_is_skipped_not_fatal():
    # The README's "unknown id 11030" is ESC_TELEMETRY_1_TO_4: unknown to mavutil's default
    # MAVLink 1 dialect and to "common", known to MAVLink 2 ardupilotmega.
    common = read_tlog(LOG_A, dialect="common")
    records = list(common)
    assert common.unknown_ids[11030] == 263
    assert common.records + sum(common.unknown_ids.values()) == 10_277
    assert records[-1].time_us == common.last_time_us
    full = read_tlog(LOG_A)
    assert sum(r.msg.get_type() == "ESC_TELEMETRY_1_TO_4" for r in full) == 263


@needs_shared
@pytest.mark.parametrize("path", [LOG_A, LOG_B])
def test_shared_logs_give_a_flight(path):
    flight = extract_flight(path)
    # LOCAL_POSITION_NED starts late in both: the global one covers the flight.
    assert flight.source["position"] == "GLOBAL_POSITION_INT"
    assert flight.position_coverage["GLOBAL_POSITION_INT"] > 0.99
    assert flight.position_coverage["LOCAL_POSITION_NED"] < 0.8
    assert flight.source["attitude"] == "ATTITUDE"
    assert flight.home is not None and flight.autopilot == 3
    assert len(flight.time_s) > 10 and np.all(np.diff(flight.time_s) > 0)
    assert flight.mission == ()  # only ArduPilot's home item was fetched, with no count

