"""One MAVLink message type's wire layout, precompiled (compiled with mypyc: setup.py).

:class:`MessageLayout` packs and unpacks the plant link's 250 Hz messages without pymavlink
objects; both processes of the lockstep pair use it for every state, so it lives here, in
a module the build compiles, and :mod:`hexlink.wire` (which extends pymavlink's parser and
so stays interpreted) re-exports it. The framing constants are MAVLink 2's
(https://mavlink.io/en/guide/serialization.html).
"""

from __future__ import annotations

import hashlib
import re
import struct
from typing import Any

from fastcrc import crc16

__all__ = ["IFLAG_SIGNED", "SIGNATURE_LEN", "V1_MAGIC", "V2_MAGIC", "MessageLayout", "packet_signature"]

V1_MAGIC, V2_MAGIC = 0xFE, 0xFD
SIGNATURE_LEN = 13
"""A signature block: link id, 48-bit timestamp, 6 bytes of SHA-256."""
IFLAG_SIGNED = 0x01
"""The incompatibility flag of a signed MAVLink 2 packet."""
_V2 = V2_MAGIC
_SIGNATURE_LEN = SIGNATURE_LEN
_IFLAG_SIGNED = IFLAG_SIGNED
_V2_HEADER = struct.Struct("<BBBBBBBHB")
_mcrf4xx = crc16.mcrf4xx
_NUMPY_CODES = {"B": "u1", "b": "i1", "H": "u2", "h": "i2", "I": "u4", "i": "i4", "Q": "u8",
                "q": "i8", "f": "f4", "d": "f8", "c": "S1", "s": "S"}


def packet_signature(signing: Any, packet: bytes | bytearray) -> bytes:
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
        self._dtype: Any = None  # numpy's view of the payload, made on first use

    def pack(self, seq: int, src_system: int, src_component: int, *values: Any, signing: Any = None) -> bytes:
        """The packet of ``values`` (wire order) with the given sequence number and identity;
        signed with ``signing`` (a pymavlink ``MAVLinkSigning`` with a key) if given."""
        payload = self.struct.pack(*values).rstrip(b"\x00") or b"\x00"
        flags = 0 if signing is None else _IFLAG_SIGNED
        header = _V2_HEADER.pack(_V2, len(payload), flags, 0, seq, src_system, src_component,
                                 self._id_low, self._id_high)
        crc = _mcrf4xx(self._extra, _mcrf4xx(payload, _mcrf4xx(header[1:])))
        packet = header + payload + crc.to_bytes(2, "little")
        if signing is not None:
            packet += packet_signature(signing, packet)
        return packet

    def unpack(self, raw: bytes | bytearray) -> tuple:
        """The values (wire order) of a CRC-checked packet of this type (v1 or v2)."""
        if raw[0] == _V2:
            start, end = 10, len(raw) - 2 - (_SIGNATURE_LEN if raw[2] & _IFLAG_SIGNED else 0)
        else:
            start, end = 6, len(raw) - 2
        if end - start >= self.size:  # the whole payload (or more, read up to the type's size)
            return self.struct.unpack_from(raw, start)
        payload = raw[start:end]  # MAVLink 2 strips trailing zeros
        return self.struct.unpack(payload + bytes(self.size - len(payload)))

    @property
    def dtype(self) -> Any:
        """The payload as a numpy structured dtype: the wire fields by pymavlink's names,
        in wire order, packed, little-endian; arrays as sub-arrays (ODOMETRY's ``q`` is
        ``(4,) float32``)."""
        if self._dtype is None:
            self._dtype = self._make_dtype()
        return self._dtype

    def _make_dtype(self) -> Any:
        import numpy as np

        tokens = re.findall(r"(\d*)([a-zA-Z?])", self.struct.format.lstrip("<"))
        if len(tokens) != len(self._fields):
            raise ValueError(f"{self.name}: its struct format does not match its fields")
        fields: list[Any] = []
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

    def unpack_many(self, data: bytes | bytearray, starts: Any, ends: Any) -> Any:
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

    def unpack_checked(self, raw: bytes | bytearray) -> tuple | None:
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
