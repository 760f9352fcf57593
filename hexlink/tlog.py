"""Telemetry logs (``.tlog``): write them, read them robustly, pull a flight out of them.

Layout (docs/plant-link.md#logs), as MAVProxy writes and pymavlink's ``mavutil`` reads: a file
is a sequence of records, each an 8-byte big-endian unsigned timestamp in microseconds
(UNIX time for ground stations, plant time for hexlink SITL) followed by one raw MAVLink
v1 (0xFE) or v2 (0xFD) packet. There is no file header and no record length: a packet's
length comes from its own header, so a reader that loses step must search for the next
plausible packet.

:class:`TlogWriter` appends records; :func:`read_tlog` yields ``(time_us, msg)`` records,
skipping unknown message ids and packets with bad CRCs without losing step;
:func:`hexlink.tlog_flight.extract_flight` turns a log into arrays (track, attitude,
motors) plus the mission and home it holds, whichever autopilot wrote it. Replaying a hexlink flight log through its
controller is :func:`hexlink.replay.replay`'s (which reads logs with this module).
"""

from __future__ import annotations

import importlib
import struct
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from fastcrc import crc16

from hexlink.errors import HexlinkError
from hexlink.wire import MessageLayout, WireMessage

_mcrf4xx = crc16.mcrf4xx

if TYPE_CHECKING:  # annotations only, never evaluated at run time (typing.Self is 3.11+)
    from pymavlink.dialects.v20.ardupilotmega import MAVLink_message
    from typing_extensions import Self

__all__ = [
    "FAST_TYPES",
    "LogRecord",
    "Table",
    "TlogError",
    "TlogReader",
    "TlogWriter",
    "read_tlog",
]

_HEADER = struct.Struct(">Q")  # the record's timestamp, microseconds
_HEADER_LEN = _HEADER.size
_CRC = struct.Struct("<H")
_MAGIC_V1 = 0xFE
_MAGIC_V2 = 0xFD
_MAGICS = (_MAGIC_V1, _MAGIC_V2)
_V1_OVERHEAD = 8  # stx, len, seq, sys, comp, msgid + crc16
_V2_OVERHEAD = 12  # stx, len, incompat, compat, seq, sys, comp, msgid(3) + crc16
_V2_SIGNATURE_LEN = 13
_V2_IFLAG_SIGNED = 0x01
_MIN_PACKET = _V1_OVERHEAD  # a v1 packet with an empty payload
_MAX_PACKET = _V2_OVERHEAD + 255 + _V2_SIGNATURE_LEN
_SNIFF_BYTES = 65536  # a tlog must show a valid record this early, or it is not a tlog
_MAX_TIME_US = (1 << 64) - 1

# Decoded by their precompiled wire layout (hexlink.wire.MessageLayout) into WireMessage
# records instead of by pymavlink: the plant link's 250 Hz messages and the telemetry a
# flight is made of, which are nearly every record of a hexlink log. pymavlink's decode
# spends most of its time turning arrays (ODOMETRY's covariances, controls[16]) into lists.
FAST_TYPES = ("ODOMETRY", "HIL_STATE_QUATERNION", "HIL_ACTUATOR_CONTROLS", "ATTITUDE",
              "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
              "ACTUATOR_OUTPUT_STATUS", "SERVO_OUTPUT_RAW")



class TlogError(HexlinkError):
    """A log that cannot be read; the message is one sentence naming the file."""


class Table(NamedTuple):
    """The records of one message type as arrays, in file order (:meth:`TlogReader.tables`).

    Attributes
    ----------
    time_us : (N,) int64, the records' timestamps, microseconds.
    source : (N,) int64, sender as ``system << 8 | component``.
    values : (N,) structured array of the wire fields by name (arrays as sub-arrays,
        ``values["controls"]`` is (N, 16)); MessageLayout.dtype.
    """

    time_us: np.ndarray
    source: np.ndarray
    values: np.ndarray


class LogRecord(NamedTuple):
    """One record: its timestamp (microseconds, the log's clock) and the decoded message,
    a :class:`~hexlink.wire.WireMessage` for the :data:`FAST_TYPES`, else pymavlink's."""

    time_us: int
    msg: MAVLink_message | WireMessage


# --------------------------------------------------------------------------------------
# Writing


class TlogWriter:
    """Write a ``.tlog``: one ``(timestamp, packet)`` record per :meth:`write`.

    Parameters
    ----------
    path : path of the file to create (an existing file is replaced).
    mav : pymavlink ``MAVLink`` instance used to pack messages that were never packed;
        by default one with system id 1, component id 1 (the companion's identity).
    buffer_size : bytes buffered before a write to disk; records reach the file at the
        latest on :meth:`flush` or :meth:`close`.

    Use it as a context manager so the file is flushed and closed on any exit.
    """

    def __init__(self, path: str | Path, *, mav: object | None = None, buffer_size: int = 1 << 16):
        self.path = Path(path)
        self._mav = mav
        try:
            # Held open across writes by design: closed in close() / __exit__.
            self._file = open(self.path, "wb", buffering=buffer_size)  # noqa: SIM115
        except OSError as exc:
            raise TlogError(f"cannot create log file {self.path}: {exc.strerror or exc}") from exc
        self.records = 0

    def write(self, packet: bytes | bytearray | MAVLink_message, time_us: int) -> None:
        """Append one record.

        Parameters
        ----------
        packet : a raw MAVLink v1/v2 packet, or a pymavlink message (its own buffer,
            ``msg.get_msgbuf()``, is written; a message never packed is packed first).
        time_us : int, microseconds, 0 <= time_us < 2**64.
        """
        if not isinstance(packet, (bytes, bytearray, memoryview)):
            packet = self._message_bytes(packet)
        if len(packet) < _MIN_PACKET or packet[0] not in _MAGICS:
            raise ValueError("a tlog record must hold a MAVLink v1 or v2 packet")
        try:
            header = _HEADER.pack(time_us)
        except struct.error as exc:
            raise ValueError(f"tlog timestamp {time_us!r} is not an integer in [0, 2**64)") from exc
        self._file.write(header)
        self._file.write(packet)
        self.records += 1

    def _message_bytes(self, msg: MAVLink_message) -> bytes | bytearray:
        buf = msg.get_msgbuf()
        if buf:
            return buf
        # Built but never sent: pack it as the companion would.
        if self._mav is None:
            self._mav = _dialect("ardupilotmega").MAVLink(None, srcSystem=1, srcComponent=1)
        return msg.pack(self._mav)

    def flush(self) -> None:
        """Push buffered records to the operating system."""
        self._file.flush()

    def close(self) -> None:
        """Flush and close the file; further writes raise ``ValueError``."""
        self._file.close()

    @property
    def closed(self) -> bool:
        return self._file.closed

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


# --------------------------------------------------------------------------------------
# Reading

_DIALECTS: dict[str, ModuleType] = {}


def _dialect(name: str) -> ModuleType:
    """The pymavlink MAVLink 2 dialect module ``name`` (it parses v1 packets too)."""
    if name not in _DIALECTS:
        try:
            _DIALECTS[name] = importlib.import_module(f"pymavlink.dialects.v20.{name}")
        except ImportError as exc:
            raise ValueError(f"pymavlink has no MAVLink dialect named {name!r}") from exc
    return _DIALECTS[name]


class TlogReader:
    """Iterator over the records of a ``.tlog``, robust to damage; see :func:`read_tlog`.

    The whole log is framed when the first record is asked for (``skipped_bytes`` and
    ``truncated_at`` are then final); the other counters move as records are taken, by
    iteration or all at once by :meth:`tables`. After iteration they say what was skipped:

    Attributes
    ----------
    records : int, records decoded and yielded.
    filtered : int, good records of types not asked for (framed, not decoded).
    unknown_ids : Counter, message id -> records skipped because the dialect lacks it.
    bad_crc : int, records skipped for a bad checksum (or an undecodable payload).
    skipped_bytes : int, bytes stepped over to find the next record after damage.
    truncated_at : int or None, byte offset of a partial last record that was dropped.
    first_time_us, last_time_us : int or None, timestamps of the first and last record
        framed (of any type), microseconds.
    """

    def __init__(self, path: str | Path, *, types: Iterable[str] | None = None,
                 dialect: str = "ardupilotmega", fast: bool = True):
        self.path = Path(path)
        self._mod = _dialect(dialect)
        self._map = self._mod.mavlink_map
        self._mav = self._mod.MAVLink(None)
        self._mav.robust_parsing = True
        by_name = {cls.msgname: msg_id for msg_id, cls in self._map.items()}
        self._wanted = None if types is None else frozenset(by_name[n] for n in types if n in by_name)
        # id -> (checked unpack, message maker) of the types decoded by their wire layout
        self._fast: dict[int, tuple[Callable, Callable, MessageLayout]] = {}
        for name in FAST_TYPES if fast else ():
            if name in by_name:
                cls = WireMessage.class_for(self._map[by_name[name]])
                self._fast[by_name[name]] = (cls.layout.unpack_checked, cls.of, cls.layout)
        self._data = _read_log_bytes(self.path)
        self.records = 0
        self.filtered = 0
        self.unknown_ids: Counter = Counter()
        self.bad_crc = 0
        self.skipped_bytes = 0
        self.truncated_at: int | None = None
        self.first_time_us: int | None = None
        self.last_time_us: int | None = None
        self._pos = self._first_record_offset()
        self._entries: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._taken = 0  # index entries taken so far
        self._iterator: Iterator[LogRecord] | None = None

    # -- framing ------------------------------------------------------------------------

    def _packet_end(self, pos: int) -> int | None:
        """End offset of the record at ``pos`` from its packet header; None if no magic."""
        data = self._data
        stx = pos + _HEADER_LEN
        if stx + 2 >= len(data):
            return None if stx >= len(data) or data[stx] not in _MAGICS else len(data) + 1
        magic = data[stx]
        if magic == _MAGIC_V2:
            signed = _V2_SIGNATURE_LEN if data[stx + 2] & _V2_IFLAG_SIGNED else 0
            return stx + _V2_OVERHEAD + data[stx + 1] + signed
        if magic == _MAGIC_V1:
            return stx + _V1_OVERHEAD + data[stx + 1]
        return None

    def _msg_id(self, pos: int) -> int:
        data = self._data
        stx = pos + _HEADER_LEN
        if data[stx] == _MAGIC_V2:
            return data[stx + 7] | data[stx + 8] << 8 | data[stx + 9] << 16
        return data[stx + 5]

    def _next_looks_framed(self, end: int) -> bool:
        """Whether a record could start at ``end``: the test that keeps us in step."""
        data = self._data
        if len(data) - end <= _HEADER_LEN:  # end of file, or a partial header at the end
            return True
        return data[end + _HEADER_LEN] in _MAGICS

    def _crc_ok(self, pos: int, end: int, msg_id: int) -> bool:
        packet = self._data[pos + _HEADER_LEN:end]
        signed = packet[0] == _MAGIC_V2 and packet[2] & _V2_IFLAG_SIGNED
        crc_end = len(packet) - (_V2_SIGNATURE_LEN if signed else 0)
        crcbuf = bytearray(packet[1:crc_end - 2])
        crcbuf.append(self._map[msg_id].crc_extra)
        return self._mod.x25crc(crcbuf).crc == _CRC.unpack_from(packet, crc_end - 2)[0]

    def _verified_at(self, pos: int) -> bool:
        """A record of a known message with a good CRC starts at ``pos``, and another
        record (or the end of the file) could follow it.

        The second test matters in random bytes: a 16-bit CRC matches by chance once in
        65536 candidates, a magic byte in the right place after it once in 128 more.
        """
        end = self._packet_end(pos)
        if end is None or end > len(self._data):
            return False
        msg_id = self._msg_id(pos)
        return (msg_id in self._map and self._crc_ok(pos, end, msg_id)
                and self._next_looks_framed(end))

    def _find_verified(self, start: int, limit: int | None = None) -> int | None:
        """Offset of the first verified record at or after ``start`` (within ``limit``)."""
        data = self._data
        stop = len(data) if limit is None else min(len(data), start + limit)
        search = start + _HEADER_LEN
        while search < stop:
            hits = [i for i in (data.find(b"\xfe", search, stop), data.find(b"\xfd", search, stop))
                    if i >= 0]
            if not hits:
                return None
            candidate = min(hits) - _HEADER_LEN
            if self._verified_at(candidate):
                return candidate
            search = candidate + _HEADER_LEN + 1
        return None

    def _first_record_offset(self) -> int:
        first = self._find_verified(0, _SNIFF_BYTES)
        if first is None:
            raise TlogError(_not_a_tlog_sentence(self.path, self._data))
        self.skipped_bytes += first
        return first

    def _resync(self, pos: int) -> None:
        """Lost step at ``pos``: jump to the next verified record, or to the end."""
        found = self._find_verified(pos + 1)
        if found is None:
            rest = len(self._data) - pos
            # A damaged tail short enough to be one record is a truncation, not garbage.
            if self.truncated_at is None and rest < _HEADER_LEN + _MAX_PACKET:
                self.truncated_at = pos
            else:
                self.skipped_bytes += rest
            self._pos = len(self._data)
            return
        self.skipped_bytes += found - pos
        self._pos = found

    # -- the index ----------------------------------------------------------------------
    #
    # The log is framed once, before the first record is taken: the offset of every record
    # that will be stepped to, in file order. A stretch of clean records (each one whole,
    # and a magic byte where the next would start) is followed with numpy, all at once: in
    # such a stretch every record's successor is its end whatever it holds, because the
    # loop above steps to the end of a record whose next one looks framed, CRC good or
    # bad. Wherever a record is not clean, the record-by-record rules (_packet_end,
    # _next_looks_framed, _crc_ok, _resync) decide, as they always did, and the index goes
    # on from where they land. CRCs of the records to decode are checked when they are
    # taken, by the iterator or by tables().

    def _frame(self) -> None:
        """Build the index: ``self._entries``, the records' (positions, ends, ids)."""
        data = self._data
        size = len(data)
        arr = np.frombuffer(data, dtype=np.uint8)
        after = arr[_HEADER_LEN:]
        starts = np.flatnonzero((after == _MAGIC_V2) | (after == _MAGIC_V1))  # candidates
        stx = starts + _HEADER_LEN
        head = np.minimum(stx, size - 3) if size >= 3 else stx
        has_header = stx + 2 < size
        v2 = arr[stx] == _MAGIC_V2
        length = arr[head + 1].astype(np.int64)
        signed = np.where(arr[head + 2] & _V2_IFLAG_SIGNED, _V2_SIGNATURE_LEN, 0)
        ends = np.where(v2, stx + _V2_OVERHEAD + length + signed, stx + _V1_OVERHEAD + length)
        ends[~has_header] = size + 1
        whole = ends <= size
        follower = arr[np.minimum(ends + _HEADER_LEN, size - 1)]
        next_framed = (size - ends <= _HEADER_LEN) | (follower == _MAGIC_V2) | (follower == _MAGIC_V1)
        clean = (whole & next_framed).tolist()
        successor = np.searchsorted(starts, ends)
        inside = successor < len(starts)
        successor[~inside] = -1
        successor[inside & (starts[np.minimum(successor, len(starts) - 1)] != ends)] = -1
        successor_of = successor.tolist()

        chain: list[int] = []  # candidate numbers of the records, in file order
        take = chain.append
        while self._pos < size:
            pos = self._pos
            i = int(np.searchsorted(starts, pos))
            i = i if i < len(starts) and starts[i] == pos else -1
            taken = len(chain)
            while i >= 0 and clean[i]:
                take(i)
                i = successor_of[i]
            if len(chain) > taken:
                self._pos = int(ends[chain[-1]])
            elif self._step(pos):  # a record that is not clean, by the old rules
                take(i)  # a record has a magic byte after its timestamp: a candidate
        picked = np.asarray(chain, dtype=np.int64)
        positions = starts[picked]
        magic_v2 = v2[picked]
        at = positions + _HEADER_LEN
        ids = np.where(magic_v2, arr[np.minimum(at + 7, size - 1)].astype(np.int64)
                       | arr[np.minimum(at + 8, size - 1)].astype(np.int64) << 8
                       | arr[np.minimum(at + 9, size - 1)].astype(np.int64) << 16,
                       arr[np.minimum(at + 5, size - 1)])
        self._entries = (positions, ends[picked], ids)

    def _step(self, pos: int) -> bool:
        """One record that is not clean, by the record-by-record rules: True if it is a
        record to step over (to decode, or to count), False if the reader resynchronised."""
        data = self._data
        end = self._packet_end(pos)
        if end is None or end > len(data):
            self._resync(pos)
            return False
        msg_id = self._msg_id(pos)
        known = msg_id in self._map
        if known and (self._wanted is None or msg_id in self._wanted):
            good = self._decode(msg_id, data[pos + _HEADER_LEN:end]) is not None
        else:
            good = known and self._crc_ok(pos, end, msg_id)
        if self._next_looks_framed(end) or good:
            self._pos = end
            return True
        self._resync(pos)
        return False

    def _decode(self, msg_id: int, raw: bytes):
        """The message of a framed packet of a known id, or None (bad checksum)."""
        decoder = self._fast.get(msg_id)
        if decoder is None:
            return self._pymavlink_decode(raw)
        values = decoder[0](raw)
        return None if values is None else decoder[1](raw, values)

    def _index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._entries is None:
            self._frame()
        assert self._entries is not None
        return self._entries

    # -- iteration ----------------------------------------------------------------------

    def __iter__(self) -> Iterator[LogRecord]:
        if self._iterator is None:
            self._iterator = self._records()
        return self._iterator

    def __next__(self) -> LogRecord:
        return next(iter(self))

    def _records(self) -> Iterator[LogRecord]:
        """The records, in file order, from the index; the counters move as they are taken.
        (What :meth:`_decode` does is written out here: this runs once per record.)"""
        positions, ends, ids = self._index()
        first = self._taken
        data = self._data
        known_ids = self._map
        wanted = self._wanted
        fast = self._fast
        pymavlink_decode = self._pymavlink_decode
        record = tuple.__new__
        times = _timestamps(data, positions[first:]).tolist()
        for k, pos, end, msg_id, time_us in zip(range(first, len(positions)), positions[first:].tolist(),
                                                ends[first:].tolist(), ids[first:].tolist(), times):
            self._taken = k + 1
            known = msg_id in known_ids
            if known and (wanted is None or msg_id in wanted):
                raw = data[pos + _HEADER_LEN:end]
                decoder = fast.get(msg_id)
                if decoder is None:
                    msg = pymavlink_decode(raw)
                else:
                    values = decoder[0](raw)
                    msg = None if values is None else decoder[1](raw, values)
                if msg is None:
                    self.bad_crc += 1
                    continue
                self.records += 1
            elif known:
                self.filtered += 1
                msg = None
            else:
                self.unknown_ids[msg_id] += 1
                msg = None
            if self.first_time_us is None:
                self.first_time_us = time_us
            self.last_time_us = time_us
            if msg is not None:
                yield record(LogRecord, (time_us, msg))

    # -- tables -------------------------------------------------------------------------

    def tables(self, names: Iterable[str]) -> tuple[dict[str, Table], list[LogRecord]]:
        """Take every record left at once: those of the types ``names`` (of the
        :data:`FAST_TYPES` asked for) as one :class:`Table` per type, every other one as
        the iterator would give it. The counters end as a full iteration leaves them.

        What :func:`hexlink.tlog_flight.extract_flight` reads a log with: no message object per record.

        Returns
        -------
        dict, type name -> Table (types without records left out), and the list of the
        other records, in file order.
        """
        positions, ends, ids = self._index()
        rest = slice(self._taken, len(positions))
        positions, ends, ids = positions[rest], ends[rest], ids[rest]
        self._taken = rest.stop
        self._iterator = iter(())  # nothing left to iterate
        known = np.isin(ids, np.fromiter(self._map, dtype=np.int64))
        wanted = known if self._wanted is None else known & np.isin(ids, np.fromiter(self._wanted, dtype=np.int64))
        by_name = {self._map[i].msgname: i for i in self._fast}
        as_table = {by_name[n] for n in names if n in by_name} & (set(self._wanted) if self._wanted is not None
                                                                   else set(self._fast))
        in_table = np.isin(ids, np.fromiter(as_table, dtype=np.int64)) if as_table else np.zeros(len(ids), bool)
        good = np.ones(len(ids), dtype=bool)
        others: list[tuple[int, object]] = []
        data = self._data
        for k in np.flatnonzero(wanted & ~in_table).tolist():  # few: one message each
            msg = self._decode(int(ids[k]), data[int(positions[k]) + _HEADER_LEN:int(ends[k])])
            good[k] = msg is not None
            if msg is not None:
                others.append((k, msg))
        table_rows = np.flatnonzero(in_table)
        good[table_rows] = self._crcs_ok(positions[table_rows], ends[table_rows], ids[table_rows])
        self.bad_crc += int(np.count_nonzero(wanted & ~good))
        self.records += int(np.count_nonzero(wanted & good))
        self.filtered += int(np.count_nonzero(known & ~wanted))
        self.unknown_ids.update(dict(zip(*(v.tolist() for v in np.unique(ids[~known], return_counts=True)))))
        noted = np.flatnonzero(good)
        times = _timestamps(data, positions[noted])
        if len(noted):
            if self.first_time_us is None:
                self.first_time_us = int(times[0])
            self.last_time_us = int(times[-1])
        time_of = dict(zip(noted.tolist(), times.tolist())) if others else {}
        records = [tuple.__new__(LogRecord, (time_of[k], msg)) for k, msg in others]
        tables = {}
        for msg_id in sorted(as_table):
            rows = table_rows[(ids[table_rows] == msg_id) & good[table_rows]]
            if len(rows):
                layout = self._fast[msg_id][2]
                # int64, as flights compute with them (a stamp past 2**63 is damage anyway)
                tables[layout.name] = Table(_timestamps(data, positions[rows]).astype(np.int64),
                                            _sources(data, positions[rows]),
                                            layout.unpack_many(data, positions[rows] + _HEADER_LEN,
                                                               ends[rows]))
        return tables, records

    def _crcs_ok(self, positions: np.ndarray, ends: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """Whether each record's checksum is right (records of known ids): pymavlink's
        check, :meth:`hexlink.wire.MessageLayout.unpack_checked`'s, one C call per record."""
        data = self._data
        arr = np.frombuffer(data, dtype=np.uint8)
        stx = positions + _HEADER_LEN
        signed = (arr[stx] == _MAGIC_V2) & (arr[stx + 2] & _V2_IFLAG_SIGNED != 0)
        crc_ends = ends - 2 - np.where(signed, _V2_SIGNATURE_LEN, 0)
        stored = arr[crc_ends].astype(np.int64) | arr[crc_ends + 1].astype(np.int64) << 8
        extra = {msg_id: bytes((self._map[msg_id].crc_extra,)) for msg_id in np.unique(ids).tolist()}
        crc = _mcrf4xx
        computed = [crc(extra[i], crc(data[s:e])) for s, e, i in zip((stx + 1).tolist(), crc_ends.tolist(),
                                                                     ids.tolist())]
        return np.asarray(computed, dtype=np.int64).reshape(-1) == stored

    def _pymavlink_decode(self, raw: bytes) -> MAVLink_message | None:
        """pymavlink's message of a framed packet of a known id; None if its checksum (or
        payload) is bad."""
        try:
            return self._mav.decode(bytearray(raw))
        except self._mod.MAVError:
            return None

    @property
    def warnings(self) -> list[str]:
        """One sentence per kind of damage met so far (empty for a clean log)."""
        notes = []
        if self.truncated_at is not None:
            notes.append(f"{self.path.name} is truncated at byte {self.truncated_at}: "
                         "its partial last record was dropped")
        if self.skipped_bytes:
            notes.append(f"{self.skipped_bytes} damaged bytes in {self.path.name} were skipped")
        if self.bad_crc:
            notes.append(f"{self.bad_crc} records with a bad checksum were skipped")
        if self.unknown_ids:
            ids = ", ".join(f"{k} (x{v})" for k, v in sorted(self.unknown_ids.items()))
            notes.append(f"records with message ids unknown to the dialect were skipped: {ids}")
        return notes


def read_tlog(path: str | Path, *, types: Iterable[str] | None = None,
              dialect: str = "ardupilotmega", fast: bool = True) -> TlogReader:
    """Read a ``.tlog`` as :class:`LogRecord` ``(time_us, msg)`` tuples, in file order.

    Unknown message ids and records with a bad CRC are skipped and counted; after damage
    the reader searches for the next record whose CRC checks, so one bad record never
    costs the rest. A partial last record is dropped with a warning (``truncated_at``).

    Parameters
    ----------
    path : the log file.
    types : message names to decode (others are stepped over without decoding, which is
        much faster); None decodes everything.
    dialect : pymavlink MAVLink 2 dialect; ``ardupilotmega`` (default) includes
        ``common``.
    fast : decode the :data:`FAST_TYPES` with their precompiled wire layouts into
        :class:`~hexlink.wire.WireMessage` objects (same field names, ``get_type()``,
        ``get_msgbuf()``, ``get_srcSystem()``, ``pack()``; about ten times faster); False
        makes every message pymavlink's. The checksum is checked either way.

    Returns
    -------
    TlogReader, an iterator of LogRecord with counters of what was skipped.

    Raises
    ------
    TlogError
        Missing, unreadable or empty file, or one with no valid MAVLink record in its first
        64 KiB (a text file, a mission file, random bytes). Raised here, not on iteration.
    """
    return TlogReader(path, types=types, dialect=dialect, fast=fast)


def _timestamps(data: bytes, positions: np.ndarray) -> np.ndarray:
    """(N,) uint64 record timestamps (big-endian u64 at each position), microseconds."""
    if not len(positions):
        return np.zeros(0, dtype=np.uint64)
    arr = np.frombuffer(data, dtype=np.uint8)
    rows = arr[positions[:, None] + np.arange(_HEADER_LEN)]
    return rows.view(">u8").ravel().astype(np.uint64)


def _sources(data: bytes, positions: np.ndarray) -> np.ndarray:
    """(N,) ``system << 8 | component`` of the packets of the records at ``positions``."""
    arr = np.frombuffer(data, dtype=np.uint8)
    stx = positions + _HEADER_LEN
    offset = np.where(arr[stx] == _MAGIC_V2, 5, 3)
    return arr[stx + offset].astype(np.int64) << 8 | arr[stx + offset + 1]


def _read_log_bytes(path: Path) -> bytes:
    # Whole-file read: logs are tens of MB at most and random access makes resync simple.
    if not path.exists():
        raise TlogError(f"log file {path} does not exist")
    if path.is_dir():
        raise TlogError(f"{path} is a directory, not a log file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise TlogError(f"cannot read log file {path}: {exc.strerror or exc}") from exc
    if not data:
        raise TlogError(f"log file {path} is empty")
    return data


def _not_a_tlog_sentence(path: Path, data: bytes) -> str:
    head = data[:4096]
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        text = None
    if text is not None and all(c.isprintable() or c in "\r\n\t" for c in text):
        if text.lstrip().startswith(("{", "[")):
            kind = "a JSON file (a QGroundControl .plan?)"
        else:
            kind = "a text file"
        return f"{path} is {kind}, not a MAVLink telemetry log (.tlog)"
    span = min(len(data), _SNIFF_BYTES)
    return (f"{path} is not a MAVLink telemetry log (.tlog): its first {span} bytes hold no "
            "valid MAVLink record")


# --------------------------------------------------------------------------------------
# Flights
