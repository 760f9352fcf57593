"""MAVLink 2 on the wire, without sockets: framing, checksums and precompiled layouts.

What :mod:`hexlink.link` (the sockets) and the sans-IO code share: the companion core and
replay (:mod:`hexlink.plant_link`) pack and unpack the plant link's messages with
:class:`MessageLayout` and never need a socket for it. ``hexlink.link`` re-exports these
names, so ``from hexlink.link import MessageLayout`` keeps working.
"""

from __future__ import annotations

import hashlib
import struct
from typing import Any, NamedTuple

from fastcrc import crc16
from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = [
    "MessageLayout",
    "Packet",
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
_mcrf4xx = crc16.mcrf4xx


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


def crc_ok(packet: bytes, msgid: int, trailer: int) -> bool:
    """True if ``packet``'s checksum is right for ``msgid`` (False for an id the dialect
    does not know: its checksum cannot be checked)."""
    extra = _CRC_EXTRA.get(msgid)
    if extra is None:
        return False
    end = len(packet) - trailer
    crc = _mcrf4xx(bytes((extra,)), _mcrf4xx(packet[1:end]))
    return crc == packet[end] | packet[end + 1] << 8


_V2_HEADER = struct.Struct("<BBBBBBBHB")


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
            end = len(raw) - 2 - (_SIGNATURE_LEN if raw[2] & _IFLAG_SIGNED else 0)
            payload = raw[10:end]
        else:
            payload = raw[6:-2]
        if len(payload) < self.size:  # MAVLink 2 strips trailing zeros
            payload = payload + bytes(self.size - len(payload))
        return self.struct.unpack(payload[:self.size])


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
