"""Precompiled MAVLink 2 packers for messages sent every control period whose last fields never change.

The plant's ODOMETRY carries 42 covariance values, its frames, its reset counter, its
estimator type and its quality, always the same for one plant, behind the 14 values that
change with each state. :class:`HeadPacker` packs such a message from its varying head
alone: the constant tail is packed once, when the packer is made, and each packet is one
``struct`` call for the MAVLink header and the head, the tail's bytes, and the checksum.

The bytes are exactly what :meth:`hexlink.message_layout.MessageLayout.pack` (and so pymavlink's
``pack``) gives for the same values, sequence number, identity and signing state; the tests
compare them. A tail must end in a byte that is not zero (ODOMETRY's ``quality`` 100 does):
MAVLink 2 strips a payload's trailing zeros, and with a fixed last byte the payload's
length is fixed too, so the header can be packed with the head.
"""

from __future__ import annotations

import re
import struct
from typing import Any

from fastcrc import crc16

from hexlink.message_layout import MessageLayout, packet_signature

__all__ = ["HeadPacker"]

_V2 = 0xFD
_IFLAG_SIGNED = 0x01
_HEADER_FORMAT = "BBBBBBBHB"  # magic, len, incompat, compat, seq, sys, comp, msgid low 16, msgid high 8
_CRC = struct.Struct("<H")
_mcrf4xx = crc16.mcrf4xx


def _value_codes(fmt: str) -> list[str]:
    """One struct code per wire value of a layout's format (``4f`` is four values, ``8s`` one)."""
    codes: list[str] = []
    for count, code in re.findall(r"(\d*)([a-zA-Z?])", fmt.lstrip("<")):
        if code == "s":
            codes.append(f"{count}s")
        else:
            codes.extend([code] * int(count or 1))
    return codes


class HeadPacker:
    """Packs one message type (``layout``) whose wire values after the first ``head`` are
    always ``tail`` (wire order, pymavlink's ``ordered_fieldnames``, arrays flattened).

    Raises ValueError if ``head`` and ``tail`` are not the layout's value count together,
    or if the tail's packed bytes end in zero (module docstring).
    """

    def __init__(self, layout: MessageLayout, head: int, tail: tuple[Any, ...]) -> None:
        codes = _value_codes(layout.struct.format)
        if head + len(tail) != len(codes):
            raise ValueError(f"{layout.name} has {len(codes)} wire values, not {head} + {len(tail)}")
        head_format = "".join(codes[:head])
        head_size = struct.calcsize("<" + head_format)
        zeros = tuple(b"" if code.endswith("s") else 0 for code in codes[:head])
        self.tail_bytes: bytes = layout.struct.pack(*zeros, *tail)[head_size:]
        if not self.tail_bytes or self.tail_bytes[-1] == 0:
            raise ValueError(f"{layout.name}: a constant tail must end in a byte that is not zero")
        self.layout = layout
        self.tail = tail
        self._frame = struct.Struct("<" + _HEADER_FORMAT + head_format)
        self._size = layout.size
        self._id_low, self._id_high = layout.msgid & 0xFFFF, layout.msgid >> 16
        self._extra = layout._extra

    def pack(self, seq: int, src_system: int, src_component: int, *head: Any, signing: Any = None) -> bytes:
        """The packet of the head values ``head`` and the tail, with the given sequence number
        and identity; signed with ``signing`` (a pymavlink ``MAVLinkSigning``) if given."""
        frame = self._frame.pack(_V2, self._size, 0 if signing is None else _IFLAG_SIGNED, 0, seq, src_system,
                                 src_component, self._id_low, self._id_high, *head) + self.tail_bytes
        packet = frame + _CRC.pack(_mcrf4xx(self._extra, _mcrf4xx(frame[1:])))
        if signing is not None:
            packet += packet_signature(signing, packet)
        return packet

