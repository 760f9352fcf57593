"""MAVLink 2 on the wire, without sockets: framing, checksums and precompiled layouts.

What :mod:`hexlink.link` (the sockets) and the sans-IO code share: the companion core and
replay (:mod:`hexlink.plant_link`) pack and unpack the plant link's messages with
:class:`MessageLayout` and never need a socket for it. ``hexlink.link`` re-exports these
names, so ``from hexlink.link import MessageLayout`` keeps working.
"""

from __future__ import annotations

import functools
import hashlib
import re
import struct
import sys
from typing import Any, ClassVar, NamedTuple

from fastcrc import crc16
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from hexlink.signing import SignatureFirst

__all__ = [
    "LinkMAVLink",
    "MessageLayout",
    "Packet",
    "WireMessage",
    "crc_extra_bytes",
    "crc_ok",
    "frame_size",
    "mavlink",
    "packet_header",
    "resigned",
    "split_frames",
]

_V1, _V2 = 0xFE, 0xFD
_V1_OVERHEAD = 8  # magic, len, seq, sys, comp, msgid, crc16
_V2_OVERHEAD = 12  # magic, len, incompat, compat, seq, sys, comp, msgid(3), crc16
_SIGNATURE_LEN = 13
_IFLAG_SIGNED = 0x01
_CRC_EXTRA = {msgid: cls.crc_extra for msgid, cls in mavlink.mavlink_map.items()}
_EXTRA_BYTES = {msgid: bytes((extra,)) for msgid, extra in _CRC_EXTRA.items()}  # as the checksum takes it
_mcrf4xx = crc16.mcrf4xx


class LinkMAVLink(SignatureFirst, mavlink.MAVLink):
    """The dialect's parser with the signature checked before the stream timestamp moves
    (pymavlink 2.4.50 moves it first: one forged packet with a far-future timestamp would
    lock the genuine sender out; see :class:`hexlink.signing.SignatureFirst`). Here, not in
    :mod:`hexlink.link`: a class extending pymavlink's must stay interpreted, and the link is
    compiled (setup.py)."""


class Packet(NamedTuple):
    """One valid packet of a received datagram.

    ``msg`` is the decoded pymavlink message, or None when its id was not asked for
    (``raw`` is then CRC-checked but not decoded). ``raw`` is the packet exactly as it came.
    ``signed``: it carried a valid, fresh signature under the endpoint's key (always False
    on a link without a key), whether or not ``msg`` was decoded.
    """

    msgid: int
    sysid: int
    compid: int
    raw: bytes
    msg: object | None
    signed: bool = False


def frame_size(data: bytes, i: int) -> int:
    """Length of the MAVLink frame that would start at ``data[i]`` (0: no magic there or
    unknown incompat flags); it may run past the end of ``data``."""
    magic = data[i]
    n = len(data)
    if magic == _V2 and i + 3 <= n and not data[i + 2] & ~_IFLAG_SIGNED:
        return _V2_OVERHEAD + data[i + 1] + (_SIGNATURE_LEN if data[i + 2] & _IFLAG_SIGNED else 0)
    if magic == _V1 and i + 2 <= n:
        return _V1_OVERHEAD + data[i + 1]
    return 0


def packet_header(packet: bytes) -> tuple[int, int, int, int]:
    """(msgid, sysid, compid, trailer length: crc + signature) of a framed packet."""
    if packet[0] == _V2:
        trailer = 2 + (_SIGNATURE_LEN if packet[2] & _IFLAG_SIGNED else 0)
        return packet[7] | packet[8] << 8 | packet[9] << 16, packet[5], packet[6], trailer
    return packet[5], packet[3], packet[4], 2


def crc_extra_bytes() -> dict[int, bytes]:
    """Each dialect message id's CRC extra as the one byte the checksum takes last (a copy:
    for readers that write :func:`crc_ok` out in their own loop)."""
    return dict(_EXTRA_BYTES)


def crc_ok(packet: bytes, msgid: int, trailer: int) -> bool:
    """True if ``packet``'s checksum is right for ``msgid`` (False for an id the dialect
    does not know: its checksum cannot be checked)."""
    extra = _EXTRA_BYTES.get(msgid)
    if extra is None:
        return False
    end = len(packet) - trailer
    return _mcrf4xx(extra, _mcrf4xx(packet[1:end])) == packet[end] | packet[end + 1] << 8


_V2_HEADER = struct.Struct("<BBBBBBBHB")


_NUMPY_CODES = {"B": "u1", "b": "i1", "H": "u2", "h": "i2", "I": "u4", "i": "i4", "Q": "u8",
                "q": "i8", "f": "f4", "d": "f8", "c": "S1", "s": "S"}


def _signature(signing, packet: bytes) -> bytes:
    """The 13-byte signature block of a framed, signed-flagged packet (MAVLink 2 signing:
    link id, 48-bit timestamp, first 6 bytes of SHA-256(key + packet + link id + timestamp)).

    ``signing`` is a pymavlink ``MAVLinkSigning``: its timestamp is used, then moved on by
    one tick, as pymavlink's own packer does, so packets packed either way share one
    strictly increasing stream of timestamps.
    """
    stamp = signing.timestamp
    signing.timestamp = stamp + 1
    block = bytes((signing.link_id,)) + stamp.to_bytes(6, "little")
    return block + hashlib.sha256(signing.secret_key + packet + block).digest()[:6]


def resigned(data: bytes, signing) -> bytes:
    """``data`` (framed packets, as sent) with every signed packet signed again, afresh.

    A re-sent datagram must not be a byte-identical copy on a signed link: the receiver has
    seen its signatures' timestamps and takes the copy for a replay. The packets' contents
    (sequence numbers included) stay as they were; only the signature blocks are new.
    """
    out = []
    i, n = 0, len(data)
    while i < n:
        size = frame_size(data, i) or n - i
        packet = data[i:i + size]
        if packet[0] == _V2 and len(packet) > 3 and packet[2] & _IFLAG_SIGNED:
            body = packet[:-_SIGNATURE_LEN]
            packet = body + _signature(signing, body)
        out.append(packet)
        i += size
    return b"".join(out)


class MessageLayout:
    """One message type's wire layout, precompiled: pack and unpack without pymavlink objects.

    The 250 Hz messages of the plant link (ODOMETRY, HIL_STATE_QUATERNION,
    HIL_ACTUATOR_CONTROLS) go through this: the bytes are exactly pymavlink's (MAVLink 2,
    trailing zeros stripped, signed when given a signing state; tests compare them), at a
    fraction of the cost. Values are in wire order (pymavlink's ``ordered_fieldnames``,
    arrays flattened).
    """

    def __init__(self, msgclass: Any) -> None:  # a pymavlink message class
        self.msgid: int = msgclass.id
        self.name: str = msgclass.msgname
        self.struct: struct.Struct = msgclass.unpacker
        self.size = self.struct.size
        self._extra = bytes((msgclass.crc_extra,))
        self._id_low, self._id_high = self.msgid & 0xFFFF, self.msgid >> 16
        self._fields = tuple(zip(msgclass.ordered_fieldnames, msgclass.lengths))

    def pack(self, seq: int, src_system: int, src_component: int, *values, signing=None) -> bytes:
        """The packet of ``values`` (wire order) with the given sequence number and identity;
        signed with ``signing`` (a pymavlink ``MAVLinkSigning`` with a key) if given."""
        payload = self.struct.pack(*values).rstrip(b"\x00") or b"\x00"
        flags = 0 if signing is None else _IFLAG_SIGNED
        header = _V2_HEADER.pack(_V2, len(payload), flags, 0, seq, src_system, src_component,
                                 self._id_low, self._id_high)
        crc = _mcrf4xx(self._extra, _mcrf4xx(payload, _mcrf4xx(header[1:])))
        packet = header + payload + crc.to_bytes(2, "little")
        if signing is not None:
            packet += _signature(signing, packet)
        return packet

    def unpack(self, raw: bytes) -> tuple:
        """The values (wire order) of a CRC-checked packet of this type (v1 or v2)."""
        if raw[0] == _V2:
            start, end = 10, len(raw) - 2 - (_SIGNATURE_LEN if raw[2] & _IFLAG_SIGNED else 0)
        else:
            start, end = 6, len(raw) - 2
        if end - start >= self.size:  # the whole payload (or more, read up to the type's size)
            return self.struct.unpack_from(raw, start)
        payload = raw[start:end]  # MAVLink 2 strips trailing zeros
        return self.struct.unpack(payload + bytes(self.size - len(payload)))

    @functools.cached_property
    def dtype(self):
        """The payload as a numpy structured dtype: the wire fields by pymavlink's names,
        in wire order, packed, little-endian; arrays as sub-arrays (ODOMETRY's ``q`` is
        ``(4,) float32``)."""
        import numpy as np

        tokens = re.findall(r"(\d*)([a-zA-Z?])", self.struct.format.lstrip("<"))
        if len(tokens) != len(self._fields):
            raise ValueError(f"{self.name}: its struct format does not match its fields")
        fields = []
        for (count, code), (name, _) in zip(tokens, self._fields):
            n = int(count or 1)
            if code == "s":
                fields.append((name, f"S{n}"))
            else:
                fields.append((name, "<" + _NUMPY_CODES[code]) if n == 1
                              else (name, "<" + _NUMPY_CODES[code], (n,)))
        dtype = np.dtype(fields)
        if dtype.itemsize != self.size:
            raise ValueError(f"{self.name}: its numpy layout is not its wire layout")
        return dtype

    def unpack_many(self, data: bytes, starts, ends):
        """The values of many CRC-checked packets of this type in ``data`` at once: packet
        ``k`` is ``data[starts[k]:ends[k]]`` (v1 or v2, signed or not; trailing zeros
        stripped as MAVLink 2 does). Returns an (N,) structured array of :attr:`dtype`,
        the same numbers :meth:`unpack` gives, as numpy scalars."""
        import numpy as np

        starts = np.asarray(starts, dtype=np.int64)
        ends = np.asarray(ends, dtype=np.int64)
        arr = np.frombuffer(data, dtype=np.uint8)
        v2 = arr[starts] == _V2
        signed = v2 & (arr[np.minimum(starts + 2, len(arr) - 1)] & _IFLAG_SIGNED != 0)
        first = starts + np.where(v2, 10, 6)
        length = np.minimum(ends - 2 - np.where(signed, _SIGNATURE_LEN, 0) - first, self.size)
        if len(starts) and int(first.max()) + self.size > len(arr):  # a window past the end
            arr = np.concatenate([arr, np.zeros(self.size, dtype=np.uint8)])
        windows = np.lib.stride_tricks.sliding_window_view(arr, self.size)
        out = windows[first]  # each payload and what follows it, then what follows zeroed
        out *= np.arange(self.size) < length[:, None]
        return out.view(self.dtype).reshape(len(starts))

    def unpack_checked(self, raw: bytes) -> tuple | None:
        """The values (wire order) of one framed packet of this type (v1 or v2, signed or
        not, its length as its header says), or None if its checksum is wrong.

        The check is pymavlink's (CRC-16/MCRF4XX over the packet after the magic byte, up
        to the checksum, then this type's CRC extra); a signature is neither checked nor
        needed, as pymavlink does without a key. A payload longer than the type's is read
        up to the type's size, as pymavlink reads it.
        """
        if raw[0] == _V2:
            start, end = 10, len(raw) - 2 - (_SIGNATURE_LEN if raw[2] & _IFLAG_SIGNED else 0)
        else:
            start, end = 6, len(raw) - 2
        if _mcrf4xx(self._extra, _mcrf4xx(raw[1:end])) != raw[end] | raw[end + 1] << 8:
            return None
        payload = raw[start:end]
        if len(payload) < self.size:  # MAVLink 2 strips trailing zeros
            payload += bytes(self.size - len(payload))
        return self.struct.unpack_from(payload)


class _Scalar:
    """A scalar field of a :class:`WireMessage`: the value at ``index`` of its wire values.

    A non-data descriptor, so that a value set on the message (``msg.mode = 0``) is kept
    in the instance and read back before this one, as on a pymavlink message.
    """

    __slots__ = ("index",)

    def __init__(self, index: int) -> None:
        self.index = index

    def __get__(self, msg, owner=None):
        return self if msg is None else msg._values[self.index]


class _Array:
    """An array field of a :class:`WireMessage`: a list of wire values ``start:stop``,
    made on first read and kept (so that changing an element sticks, as on pymavlink's)."""

    __slots__ = ("name", "start", "stop")

    def __init__(self, name: str, start: int, stop: int) -> None:
        self.name, self.start, self.stop = name, start, stop

    def __get__(self, msg, owner=None):
        if msg is None:
            return self
        value = msg.__dict__[self.name] = list(msg._values[self.start:self.stop])
        return value


class WireMessage:
    """A received message as its layout's values: a light stand-in for a pymavlink message.

    What a reader builds when it decodes a message type with :class:`MessageLayout`
    instead of pymavlink (``hexlink.tlog`` does it for the 250 Hz and telemetry types):
    one object holding the raw packet and the values in wire order, with the fields read
    by pymavlink's names (arrays as lists, extensions a v2 packet stripped read 0) and the
    methods readers use: :meth:`get_type`, :meth:`get_msgbuf`, :meth:`get_srcSystem`,
    :meth:`get_srcComponent`, :meth:`get_seq`, :meth:`to_dict`, :meth:`pack`. A field
    set on it is kept and packed. :meth:`to_mavlink` gives the pymavlink message itself for
    anything else. Equality is identity, not pymavlink's field comparison.

    One subclass per message type, made by :meth:`class_for`; build instances with
    ``cls.of(raw, values)``.
    """

    __slots__ = ("__dict__", "_raw", "_values")
    _raw: bytes
    _values: tuple

    layout: ClassVar[MessageLayout]
    id: ClassVar[int]
    msgname: ClassVar[str]
    fieldnames: ClassVar[list[str]]
    ordered_fieldnames: ClassVar[list[str]]
    flat_names: ClassVar[tuple[str, ...]]  # one per wire value: "x", "q[0]", ...
    mavlink_class: ClassVar[Any]
    _classes: ClassVar[dict[Any, type[WireMessage]]] = {}

    @classmethod
    def class_for(cls, msgclass: Any) -> type[WireMessage]:
        """The subclass for a pymavlink message class (made once, then cached).

        Raises TypeError for a type with a text (char array) field: pymavlink turns those
        into strings its own way, so they stay pymavlink's.
        """
        made = cls._classes.get(msgclass)
        if made is not None:
            return made
        values = msgclass.unpacker.unpack(bytes(msgclass.unpacker.size))
        attrs: dict[str, Any] = {"__slots__": (), "layout": MessageLayout(msgclass),
                                 "id": msgclass.id, "msgname": msgclass.msgname,
                                 "fieldnames": list(msgclass.fieldnames),
                                 "ordered_fieldnames": list(msgclass.ordered_fieldnames),
                                 "mavlink_class": msgclass}
        flat: list[str] = []
        for name, length in zip(msgclass.ordered_fieldnames, msgclass.lengths):
            start = len(flat)
            if isinstance(values[start], bytes):
                raise TypeError(f"{msgclass.msgname} has a text field ({name}); "
                                 "decode it with pymavlink")
            if length == 1:  # pymavlink reads a one-element array as a scalar too
                attrs[name] = _Scalar(start)
                flat.append(name)
            else:
                attrs[name] = _Array(name, start, start + length)
                flat.extend(f"{name}[{k}]" for k in range(length))
        attrs["flat_names"] = tuple(flat)
        made = type(f"Wire_{msgclass.msgname}", (cls,), attrs)
        cls._classes[msgclass] = made
        return made

    @classmethod
    def of(cls, raw: bytes, values: tuple) -> WireMessage:
        """The message of packet ``raw`` whose wire values are ``values``
        (:meth:`MessageLayout.unpack_checked`'s)."""
        msg = object.__new__(cls)
        msg._raw = raw
        msg._values = values
        return msg

    # -- pymavlink's accessors ---------------------------------------------------------

    def get_type(self) -> str:
        return self.msgname

    def get_msgId(self) -> int:
        return self.id

    def get_msgbuf(self) -> bytearray:
        """The packet as received (a copy)."""
        return bytearray(self._raw)

    def get_srcSystem(self) -> int:
        raw = self._raw
        return raw[5] if raw[0] == _V2 else raw[3]

    def get_srcComponent(self) -> int:
        raw = self._raw
        return raw[6] if raw[0] == _V2 else raw[4]

    def get_seq(self) -> int:
        raw = self._raw
        return raw[4] if raw[0] == _V2 else raw[2]

    def get_crc(self) -> int:
        trailer = packet_header(self._raw)[3]
        end = len(self._raw) - trailer
        return self._raw[end] | self._raw[end + 1] << 8

    def get_signed(self) -> bool:
        """False: the signature is not checked (pymavlink without a key says False too)."""
        return False

    def get_fieldnames(self) -> list[str]:
        return self.fieldnames

    def get_header(self):
        """pymavlink's header object of the packet."""
        raw = self._raw
        module = sys.modules[self.mavlink_class.__module__]
        if raw[0] == _V2:
            return module.MAVLink_header(self.id, raw[2], raw[3], raw[1], raw[4], raw[5], raw[6])
        return module.MAVLink_header(self.id, 0, 0, raw[1], raw[2], raw[3], raw[4])

    def wire_values(self) -> tuple:
        """The values in wire order, as :meth:`MessageLayout.unpack` gives them (fields
        set on the message since are not in them)."""
        return self._values

    # -- conversions -------------------------------------------------------------------

    def to_mavlink(self):
        """The pymavlink message with these fields (including any set) and this header."""
        msg = self.mavlink_class(*(getattr(self, name) for name in self.fieldnames))
        msg._header = self.get_header()
        msg._msgbuf = self.get_msgbuf()
        msg._crc = self.get_crc()
        return msg

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        """Pack the fields (including any set) with ``mav``'s identity and sequence, as
        pymavlink's ``pack`` does; the message then holds the new packet."""
        packet = self.to_mavlink().pack(mav, force_mavlink1=force_mavlink1)
        self._raw = bytes(packet)
        return packet

    def to_dict(self) -> dict:
        out: dict = {"mavpackettype": self.msgname}
        for name in self.fieldnames:
            out[name] = getattr(self, name)
        return out

    def __str__(self) -> str:
        fields = ", ".join(f"{name} : {getattr(self, name)}" for name in self.fieldnames)
        return f"{self.msgname} {{{fields}}}"

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self}>"


def split_frames(datagram: bytes) -> list[Packet]:
    """The packets of a datagram from a peer in this very process (``sim.plant.PlantServer``
    and the companion core joined without sockets): framing only, no checksum check, ``msg``
    None. Raises ValueError if the bytes are not whole MAVLink frames."""
    out: list[Packet] = []
    i, n = 0, len(datagram)
    while i < n:
        size = frame_size(datagram, i)
        if not size or i + size > n:
            raise ValueError("the datagram holds bytes that are not a whole MAVLink packet")
        raw = datagram[i:i + size]
        msgid, sysid, compid, _ = packet_header(raw)
        out.append(Packet(msgid, sysid, compid, raw, None))
        i += size
    return out
