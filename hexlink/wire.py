"""MAVLink 2 on the wire, without sockets: framing, checksums and precompiled layouts.

What :mod:`hexlink.link` (the sockets) and the sans-IO code share: the companion core and
replay (:mod:`hexlink.plant_link`) pack and unpack the plant link's messages with
:class:`MessageLayout` and never need a socket for it. ``hexlink.link`` re-exports these
names, so ``from hexlink.link import MessageLayout`` keeps working.
"""

from __future__ import annotations

import sys
from typing import Any, ClassVar, NamedTuple

from fastcrc import crc16
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from hexlink.message_layout import IFLAG_SIGNED as _IFLAG_SIGNED
from hexlink.message_layout import SIGNATURE_LEN as _SIGNATURE_LEN
from hexlink.message_layout import V1_MAGIC as _V1
from hexlink.message_layout import V2_MAGIC as _V2
from hexlink.message_layout import MessageLayout
from hexlink.message_layout import packet_signature as _signature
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

_V1_OVERHEAD = 8  # magic, len, seq, sys, comp, msgid, crc16
_V2_OVERHEAD = 12  # magic, len, incompat, compat, seq, sys, comp, msgid(3), crc16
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
